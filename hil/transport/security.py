"""Certificates, mutual TLS and access control for the Zenoh sessions of ``hil`` programs.

One flat folder holds a certificate authority (``ca.pem``, ``ca.key``) and one certificate and key
per role: ``robot-<id>`` and ``controller-<id>`` for each robot id, ``operator`` and ``observer``.
A certificate's common name is its role; over mutual TLS (endpoints ``tls/HOST:PORT``) Zenoh
gives that name to the access control of the session at the other end, so that the robot agent's
own peer session (or a router) can allow each role exactly its messages (``POLICY_TABLE``).

Zenoh's access control decides per message type, per flow and per key expression, for the
subject at the other end of a transport: *ingress* is what the remote sends to the enforcing
session, *egress* what the enforcing session sends to it. A rule allows a message when one of
its key expressions *includes* the message's key: a subscriber or a query on a wider key than the
rules' (``hil/**``) is denied as a whole. A role's capability is therefore a set of (message,
flow) pairs (``CAPABILITIES``): to put on a key the remote sends ``put`` (ingress) and must
learn of the subscribers there (``declare_subscriber``, egress); to subscribe it declares its
subscriber (ingress) and receives the ``put`` (egress); to query it sends the ``query`` and gets
the ``declare_queryable`` and the ``reply``; to serve a queryable the other way round; a
liveliness token is a ``liveliness_token``, watching tokens is a ``declare_liveliness_subscriber``
or a ``liveliness_query`` (ingress) answered with the tokens (``liveliness_token``, egress).
Access control sees no payload: a query that reads ``hil/<id>/channel/robot`` cannot be told from
one that changes the channel, nor an e-stop status read from an e-stop.
"""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import re
import secrets
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import zenoh
from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from hil.errors import ConfigError
from hil.protocol import keys

CA = "ca"
CA_NAME = "zenoh-hil CA"
OPERATOR, OBSERVER, ROUTER = "operator", "observer", "router"
LOCALHOST = ("localhost", "127.0.0.1")  # in every certificate's subject alternative names
SKEW = datetime.timedelta(minutes=5)  # a certificate is valid from a little before it was made

# what a remote role may do on a key -> the (messages, flow) the enforcing session must allow it.
# Verified on loopback (zenoh 1.10): each of put/declare_subscriber, query/declare_queryable/reply
# is needed by a remote peer; a remote client sends puts and queries without having been told of
# the subscribers or queryables (the ingress rules alone decide). Between peers the tokens are
# pushed (egress liveliness_token is what lets a peer see them); a client asks with an interest,
# its liveliness subscriber (declare_liveliness_subscriber) or its liveliness query.
CAPABILITIES: dict[str, tuple[tuple[tuple[str, ...], str], ...]] = {
    "put": ((("put",), "ingress"), (("declare_subscriber",), "egress")),
    "subscribe": ((("declare_subscriber",), "ingress"), (("put",), "egress")),
    "query": ((("query",), "ingress"), (("declare_queryable", "reply"), "egress")),
    "serve": ((("declare_queryable", "reply"), "ingress"), (("query",), "egress")),
    "token": ((("liveliness_token",), "ingress"),),
    "watch": ((("declare_liveliness_subscriber", "liveliness_query"), "ingress"), (("liveliness_token",), "egress")),
    # the remote may be told of the subscribers (measured, zenoh 1.10: without it, the puts of a client
    # that has a subscriber of its own matching them never reached the other clients of its router)
    "heard": ((("declare_subscriber",), "egress"),),
}

R = "{R}"  # the robot id in POLICY_TABLE's templates
# (role, capability, key expression): what each remote role may do, for each robot id R
POLICY_TABLE: tuple[tuple[str, str, str], ...] = (
    (f"controller-{R}", "query", keys.run(R)),
    (f"controller-{R}", "token", keys.alive(R, "controller/**")),
    (f"controller-{R}", "put", keys.cmd(R)),
    (f"controller-{R}", "put", keys.heartbeat(R)),
    (f"controller-{R}", "put", keys.tick(R, "controller")),
    (f"controller-{R}", "heard", keys.received(keys.cmd(R))),  # the robot's one subscriber to both
    (f"controller-{R}", "put", keys.figures(R)),
    (f"controller-{R}", "put", keys.descriptor(R)),
    (f"controller-{R}", "serve", keys.channel(R, "controller/**")),
    (f"controller-{R}", "subscribe", keys.received(keys.state(R))),  # the states and the robot's ticks
    (f"controller-{R}", "subscribe", keys.summary(R)),
    (f"controller-{R}", "watch", keys.alive(R, "**")),
    (f"controller-{R}", "query", keys.channel(R, "robot")),
    (f"robot-{R}", "put", keys.state(R)),
    (f"robot-{R}", "put", keys.tick(R, "robot")),
    (f"robot-{R}", "heard", keys.received(keys.state(R))),  # the controller's one subscriber to both
    (f"robot-{R}", "put", keys.summary(R)),
    (f"robot-{R}", "put", keys.trace(R)),
    (f"robot-{R}", "token", keys.alive(R, "robot")),
    (f"robot-{R}", "serve", keys.run(R)),
    (f"robot-{R}", "serve", keys.estop(R)),
    (f"robot-{R}", "serve", keys.channel(R, "robot")),
    (f"robot-{R}", "subscribe", keys.received(keys.cmd(R))),  # the commands and the controller's ticks
    (f"robot-{R}", "subscribe", keys.heartbeat(R)),
    (f"robot-{R}", "query", keys.channel(R, "controller/**")),
    (f"robot-{R}", "watch", keys.alive(R, "controller/**")),
    (OPERATOR, "query", keys.estop(R)),
    (OPERATOR, "query", keys.channel(R, "robot")),
    (OPERATOR, "query", keys.channel("*", "robot")),  # hil status asks every robot at once
    (OPERATOR, "watch", keys.alive("*", "**")),
    (OBSERVER, "subscribe", f"hil/{R}/**"),
    (OBSERVER, "watch", keys.alive("*", "**")),
)
A, F, G = "{A}", "{F}", "{G}"  # a fleet agent's id, its fleet's and a host's group's in the FLEET tables
# (capability, key expression): what a fleet host may do for each agent A that it runs ...
FLEET_OWN: tuple[tuple[str, str], ...] = (
    ("put", keys.summary(A)),
)
# ... for the group G of its agents (keys.fleet_group: the key names the agents whose states it carries) ...
FLEET_GROUP: tuple[tuple[str, str], ...] = (
    ("put", keys.states(G)),
    ("serve", keys.history(G)),
    ("token", keys.alive(G, "*")),
)
# ... and what it may read of every agent of its fleet F (its neighbours' states and histories)
FLEET_READ: tuple[tuple[str, str], ...] = (
    ("subscribe", keys.states(keys.fleet_agents(F))),
    ("heard", keys.states(keys.fleet_agents(F))),  # its own subscriber matches its own puts
    ("query", keys.history(keys.fleet_agents(F))),
    ("watch", keys.alive(keys.fleet_agents(F), "*")),
)

_ROLE = re.compile(r"^[A-Za-z0-9_-]+$")
_LABEL = r"[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
_DNS = re.compile(rf"^(?=.{{1,253}}$){_LABEL}(\.{_LABEL})*$")
_IP_PROTOCOLS = {"tcp", "udp", "tls", "quic", "ws"}
_LOCAL_PROTOCOLS = {"unixsock-stream", "unixpipe"}  # not reachable from another host


# ---- certificates ----------------------------------------------------------------------------

def role_names(ids: Iterable[str]) -> list[str]:
    """Every role of the robot ids ``ids``: ``robot-<id>``, ``controller-<id>``, then operator,
    observer and router (a ``hil router`` that enforces the access control for them all)."""
    ids = _checked_ids(ids)
    return [f"{side}-{r}" for r in ids for side in ("robot", "controller")] + [OPERATOR, OBSERVER, ROUTER]


def robot_ids(directory: str | os.PathLike, fleet_hosts: Iterable[Sequence[str]] = ()) -> list[str]:
    """The robot ids that the folder has a ``robot-<id>`` certificate for (its key need not be
    there: a router knows the robots by their certificates), fleet agents of ``fleet_hosts`` left out."""
    return _robots(sorted(p.stem for p in _folder(directory).glob("robot-*.pem")), fleet_hosts)


def _robots(roles: Iterable[str], fleet_hosts: Iterable[Sequence[str]]) -> list[str]:
    """The ids of the roles ``robot-<id>``, in order, the agents of ``fleet_hosts`` left out."""
    agents = {a for group in fleet_hosts for a in ([group] if isinstance(group, str) else group)}
    ids = (r.removeprefix("robot-") for r in roles if r.startswith("robot-"))
    return [r for r in ids if r not in agents]


def ensure(directory: str | os.PathLike, ids: Sequence[str]) -> None:
    """A certificate folder with the roles of ``ids``: made (``init``) if it does not exist, else
    checked (ConfigError naming the ``hil secure init`` that would make the missing roles)."""
    if not Path(directory).exists():
        init(directory, ids)
        return
    missing = sorted(set(role_names(ids)) - set(roles(directory)) - {ROUTER, OPERATOR, OBSERVER})
    if missing:
        raise ConfigError(f"certificate folder {str(directory)!r} has no certificate and key for {', '.join(missing)}"
                          f" (hil secure init DIR {' '.join('--id ' + i for i in ids)} makes them)")


def init(directory: str | os.PathLike, ids: Iterable[str], hosts: Iterable[str] = (), days: int = 365,
         force: bool = False, now: datetime.datetime | None = None) -> list[Path]:
    """Make a certificate authority and a certificate with its key for every role, in one folder.

    Parameters
    ----------
    directory : the folder (made if missing); a non-empty one is refused unless ``force``
    ids : the robot ids (a ``robot-<id>`` and a ``controller-<id>`` role each)
    hosts : host names or IP addresses the certificates are also valid for (always localhost
        and 127.0.0.1): every address a peer may connect to a listening session by
    days : validity [days]
    force : replace the folder's certificates and keys (every ``*.pem`` and ``*.key`` in it)
    now : the start of validity (default now, UTC); a date in the past makes expired certificates

    Returns
    -------
    The files written: ``ca.pem``, ``ca.key``, then ``<role>.pem`` and ``<role>.key`` per role.
    """
    folder = Path(directory)
    names = role_names(ids)
    sans = _sans(hosts)
    start = _start(now)
    if days < 1:
        raise ConfigError(f"certificate validity {days!r} days: must be at least 1")
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"certificate folder {str(folder)!r} is not a folder")
    if folder.is_dir() and any(folder.iterdir()):
        if not force:
            raise ConfigError(f"certificate folder {str(folder)!r} is not empty (use --force to replace its "
                              "certificates and keys)")
        for old in [*folder.glob("*.pem"), *folder.glob("*.key")]:
            old.unlink()
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_cert = _ca_certificate(ca_key, start, days)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        written = _write(folder, CA, ca_cert, ca_key)
        for name in names:
            written += _issue(folder, name, ca_cert, ca_key, sans, start, days)
    except OSError as exc:
        raise ConfigError(f"certificate folder {str(folder)!r}: {exc.strerror or exc}") from None
    return written


def issue(directory: str | os.PathLike, role: str, hosts: Iterable[str] = (), days: int = 365,
          now: datetime.datetime | None = None) -> list[Path]:
    """A new certificate and key for ``role`` (a new robot's, or a renewal), signed by the folder's CA.

    Parameters are those of ``init``; the folder's ``ca.pem`` and ``ca.key`` must exist. Without
    ``hosts``, a renewal keeps the hosts of the certificate it replaces. Returns the two files
    written (``<role>.pem``, ``<role>.key``), replacing any the role had.
    """
    folder = Path(directory)
    old = folder / f"{role}.pem"
    if not hosts and old.is_file():
        hosts = [h for h in _hosts(_load_cert(old)) if h not in LOCALHOST]
    if not _ROLE.match(role) or role == CA:
        raise ConfigError(f"role {role!r}: must be letters, digits, '-' and '_' (and not {CA!r})")
    if days < 1:
        raise ConfigError(f"certificate validity {days!r} days: must be at least 1")
    ca_cert = _load_cert(_need(folder, f"{CA}.pem"))
    ca_key = serialization.load_pem_private_key(_need(folder, f"{CA}.key").read_bytes(), password=None)
    if not isinstance(ca_key, ec.EllipticCurvePrivateKey):
        raise ConfigError(f"{folder / (CA + '.key')}: not an EC private key")
    return _issue(folder, role, ca_cert, ca_key, _sans(hosts), _start(now), days)


def _checked_ids(ids: Iterable[str]) -> list[str]:
    if isinstance(ids, str):
        raise ConfigError(f"robot ids {ids!r}: give a list of ids, not one string")
    out: list[str] = []
    for r in ids:
        if not isinstance(r, str) or not keys.valid_id(r):
            raise ConfigError(f"robot id {r!r}: must be one key chunk (letters, digits, '-' and '_')")
        if r in out:
            raise ConfigError(f"robot id {r!r} is given twice")
        out.append(r)
    return out


def _sans(hosts: Iterable[str]) -> list[x509.GeneralName]:
    """The subject alternative names: localhost, 127.0.0.1 and each host (an IP if it parses as one)."""
    if isinstance(hosts, str):
        hosts = [hosts]
    out: list[x509.GeneralName] = []
    for h in [*LOCALHOST, *hosts]:
        name: x509.GeneralName
        try:
            name = x509.IPAddress(ipaddress.ip_address(h))
        except ValueError:
            if not isinstance(h, str) or not _DNS.match(h):
                raise ConfigError(f"certificate host {h!r}: neither an IP address nor a DNS name") from None
            name = x509.DNSName(h.lower())
        if name not in out:
            out.append(name)
    return out


def _start(now: datetime.datetime | None) -> datetime.datetime:
    if now is None:
        return datetime.datetime.now(datetime.UTC)
    if now.tzinfo is None:
        raise ConfigError(f"certificate start {now.isoformat()!r}: give a time zone (e.g. UTC)")
    return now


def _ca_certificate(key: ec.EllipticCurvePrivateKey, start: datetime.datetime, days: int) -> x509.Certificate:
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, CA_NAME)])
    return (x509.CertificateBuilder()
            .subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start - SKEW).not_valid_after(start + datetime.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False),
                           critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))


def _issue(folder: Path, role: str, ca_cert: x509.Certificate, ca_key: ec.EllipticCurvePrivateKey,
           sans: list[x509.GeneralName], start: datetime.datetime, days: int) -> list[Path]:
    key = ec.generate_private_key(ec.SECP256R1())
    ca_ski = ca_cert.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, role)]))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start - SKEW).not_valid_after(start + datetime.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False),
                           critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(x509.SubjectAlternativeName(sans), critical=False)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(ca_ski), critical=False)
            .sign(ca_key, hashes.SHA256()))
    return _write(folder, role, cert, key)


def _write(folder: Path, name: str, cert: x509.Certificate, key: ec.EllipticCurvePrivateKey) -> list[Path]:
    """``<name>.pem`` (mode 0644) and ``<name>.key`` (PKCS#8, mode 0600, never readable by others)."""
    pem, key_file = folder / f"{name}.pem", folder / f"{name}.key"
    key_file.unlink(missing_ok=True)
    fd = os.open(key_file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                  serialization.NoEncryption()))
    os.chmod(key_file, 0o600)  # whatever the umask
    pem.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    os.chmod(pem, 0o644)
    return [pem, key_file]


def _need(folder: Path, name: str) -> Path:
    path = folder / name
    if not path.is_file():
        raise ConfigError(f"{str(path)!r} is missing (make the certificates with init first)")
    return path


def _load_cert(path: Path) -> x509.Certificate:
    try:
        return x509.load_pem_x509_certificate(path.read_bytes())
    except ValueError as exc:
        raise ConfigError(f"{str(path)!r} is not a PEM certificate: {exc}") from None


def _common_name(name: x509.Name) -> str:
    cns = name.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(cns[0].value) if cns else name.rfc4514_string()


def _signed_by(cert: x509.Certificate, ca: x509.Certificate | None) -> bool:
    if ca is None:
        return False
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        return False
    return True


def show(directory: str | os.PathLike) -> list[dict[str, Any]]:
    """What each certificate of a folder is, the CA's first.

    Returns
    -------
    One dict per ``*.pem``: ``file`` (its name), ``role`` (common name), ``hosts`` (subject
    alternative names), ``not_after`` (ISO 8601, UTC), ``expired``, ``issuer`` (its common name),
    ``signed_by_ca`` (verified with the folder's ``ca.pem``; the CA signs itself) and ``key``
    (whether the matching ``.key`` is there).
    """
    folder = _folder(directory)
    ca_path = folder / f"{CA}.pem"
    ca = _load_cert(ca_path) if ca_path.is_file() else None
    now = datetime.datetime.now(datetime.UTC)
    out = []
    for path in sorted(folder.glob("*.pem"), key=lambda p: (p.stem != CA, p.name)):
        cert = _load_cert(path)
        out.append({"file": path.name, "role": _common_name(cert.subject), "hosts": _hosts(cert),
                    "not_after": cert.not_valid_after_utc.isoformat(), "expired": cert.not_valid_after_utc < now,
                    "issuer": _common_name(cert.issuer), "signed_by_ca": _signed_by(cert, ca),
                    "key": path.with_suffix(".key").is_file()})
    return out


def _hosts(cert: x509.Certificate) -> list[str]:
    """A certificate's subject alternative names: host names, then addresses."""
    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return []
    return [str(v) for v in san.get_values_for_type(x509.DNSName)] + [
        str(v) for v in san.get_values_for_type(x509.IPAddress)]


def roles(directory: str | os.PathLike) -> list[str]:
    """The roles a folder has a certificate and a key for (the CA left out), sorted."""
    folder = _folder(directory)
    return sorted(p.stem for p in folder.glob("*.pem") if p.stem != CA and p.with_suffix(".key").is_file())


def _folder(directory: str | os.PathLike) -> Path:
    folder = Path(directory)
    if not folder.is_dir():
        raise ConfigError(f"certificate folder {str(folder)!r} does not exist")
    return folder


# ---- access control --------------------------------------------------------------------------

def rules_table(ids: Iterable[str], fleet_hosts: Iterable[Sequence[str]] = ()) -> list[tuple[str, tuple[str, ...],
                                                                                        str, str]]:
    """The access control of ``policy`` as rows (role, messages, key expression, flow).

    A row allows the remote session holding the role's certificate to send (``ingress``) or be
    sent (``egress``) those messages on keys that the key expression includes. The rows of
    ``POLICY_TABLE`` come once per robot id (a wildcard row once); each fleet host (the agent ids
    it runs, ``<fleet>-<agent>``) holds the certificate of its first agent, ``robot-<agent>``, and
    gets the rows of ``FLEET_OWN`` for each of its agents, of ``FLEET_GROUP`` for their group and of
    ``FLEET_READ`` for its fleet.
    """
    ids = _checked_ids(ids)
    rows: list[tuple[str, tuple[str, ...], str, str]] = []

    def add(role: str, capability: str, key: str) -> None:
        for messages, flow in CAPABILITIES[capability]:
            row = (role, messages, key, flow)
            if row not in rows:
                rows.append(row)

    for r in ids:
        for role, capability, key in POLICY_TABLE:
            add(role.replace(R, r), capability, key.replace(R, r))
    for fleet, agents in fleet_groups(fleet_hosts):
        role = f"robot-{agents[0]}"
        for a in agents:
            for capability, key in FLEET_OWN:
                add(role, capability, key.replace(A, a))
        group = keys.fleet_group(fleet, [a[len(fleet) + 1:] for a in agents])
        for capability, key in FLEET_GROUP:
            add(role, capability, key.replace(G, group))
        for capability, key in FLEET_READ:
            add(role, capability, key.replace(F, fleet))
    return rows


def fleet_groups(fleet_hosts: Iterable[Sequence[str]]) -> list[tuple[str, list[str]]]:
    """Each fleet host's agents (ids ``<fleet>-<agent>``: ``F-leader``, ``F-f1``) with their fleet,
    checked: one fleet per host, each agent on one host."""
    out: list[tuple[str, list[str]]] = []
    seen: set[str] = set()
    for group in fleet_hosts:
        agents = [group] if isinstance(group, str) else list(group)
        fleets = set()
        for a in agents:
            fleet, sep, agent = a.rpartition("-") if isinstance(a, str) else ("", "", "")
            if not keys.valid_id(a) or not sep or not fleet or not (
                    agent == keys.LEADER_ID or keys.follower_number(agent) is not None):
                raise ConfigError(f"fleet agent id {a!r}: must be <fleet>-<agent>, the agent leader, f1, f2, ... "
                                  "(e.g. F-leader, F-f1)")
            if a in seen:
                raise ConfigError(f"fleet agent {a!r} is on two hosts")
            seen.add(a)
            fleets.add(fleet)
        if len(fleets) != 1:
            raise ConfigError(f"fleet host {agents!r}: runs agents of {len(fleets)} fleets, not one")
        out.append((fleets.pop(), agents))
    return out


def policy(ids: Iterable[str], fleet_hosts: Iterable[Sequence[str]] = (), subject: str = "cert_common_names"
           ) -> dict[str, Any]:
    """The ``access_control`` configuration of a robot agent's session (or a router's): deny by
    default, allow each role the rows of ``rules_table``.

    Parameters
    ----------
    ids : the robot ids
    fleet_hosts : the agent ids each fleet host runs (``<fleet>-<agent>``); a host presents the
        certificate (or user name) of its first agent and may put only its own agents' keys
    subject : how a role is recognised: ``cert_common_names`` (mutual TLS) or ``usernames``
        (user-password authentication, ``--auth``)
    """
    rules: list[dict[str, Any]] = []
    policies: dict[str, dict[str, Any]] = {}  # one per role
    for n, (role, messages, key, flow) in enumerate(rules_table(ids, fleet_hosts)):
        rule = {"id": f"r{n}-{role}", "permission": "allow", "flows": [flow], "messages": list(messages),
                "key_exprs": [key]}
        rules.append(rule)
        entry = policies.setdefault(role, {"id": f"p-{role}", "rules": [], "subjects": [f"s-{role}"]})
        entry["rules"].append(rule["id"])
    subjects = [{"id": f"s-{role}", subject: [role]} for role in policies]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": list(policies.values())}


# ---- session configuration -------------------------------------------------------------------

def apply(conf: zenoh.Config, directory: str | os.PathLike, role: str, acl_ids: Iterable[str] | None = None,
          fleet_hosts: Iterable[Sequence[str]] = ()) -> None:
    """Make ``conf`` a mutual-TLS session holding ``role``'s certificate, with access control.

    Parameters
    ----------
    conf : the session configuration, changed in place
    directory : the certificate folder (``init``)
    role : whose certificate and key the session presents, both listening and connecting
    acl_ids : the robot ids of the access control to enforce (``policy``); None: none
    fleet_hosts : the fleet hosts of the access control, if any (``policy``)

    The session accepts and opens tls links only, so that a tcp/ endpoint cannot bypass
    authentication (Zenoh refuses to open it: "Unsupported protocol: tcp"). A link is closed when
    either certificate expires (``close_link_on_expiration``).
    """
    folder = _folder(directory)
    missing = [str(folder / n) for n in (f"{CA}.pem", f"{role}.pem", f"{role}.key") if not (folder / n).is_file()]
    if missing:
        known = ", ".join(roles(folder)) or "none"
        raise ConfigError(f"role {role!r}: missing {', '.join(missing)} (roles in {str(folder)!r}: {known})")
    pem, key = str((folder / f"{role}.pem").resolve()), str((folder / f"{role}.key").resolve())
    settings: list[tuple[str, Any]] = [
        ("transport/link/tls/root_ca_certificate", str((folder / f"{CA}.pem").resolve())),
        ("transport/link/tls/listen_certificate", pem), ("transport/link/tls/listen_private_key", key),
        ("transport/link/tls/connect_certificate", pem), ("transport/link/tls/connect_private_key", key),
        ("transport/link/tls/enable_mtls", True),
        ("transport/link/tls/close_link_on_expiration", True), ("transport/link/protocols", ["tls"])]
    if acl_ids is not None:
        settings.append(("access_control", policy(acl_ids, fleet_hosts)))
    for name, value in settings:
        try:
            conf.insert_json5(name, json.dumps(value))
        except Exception as exc:  # zenoh raises its own error type with the parser's message
            raise ConfigError(f"Zenoh configuration {name}={value}: {exc}") from None


# ---- user-password authentication (--auth FILE) ------------------------------------------

def init_passwords(path: str | os.PathLike, ids: Iterable[str], force: bool = False) -> list[str]:
    """Write a password file: one ``role:password`` line per role of ``ids`` (``role_names``), each
    password 24 random bytes (``secrets``), the file mode 0600; an existing file is refused unless
    ``force``. Returns the roles. A host needs only its own role's line (the robot agent, or the
    router, which checks the others, all of them)."""
    file = Path(path)
    names = role_names(ids)
    if file.exists() and not force:
        raise ConfigError(f"password file {str(file)!r} exists (use --force to replace it)")
    try:
        file.unlink(missing_ok=True)
        fd = os.open(file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as f:
            f.writelines(f"{name}:{secrets.token_urlsafe(24)}\n" for name in names)
        os.chmod(file, 0o600)
    except OSError as exc:
        raise ConfigError(f"password file {str(file)!r}: {exc.strerror or exc}") from None
    return names


def passwords(path: str | os.PathLike) -> dict[str, str]:
    """The roles and passwords of a password file (``init_passwords``)."""
    file = Path(path)
    try:
        lines = file.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"password file {str(file)!r}: {exc}") from None
    out: dict[str, str] = {}
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        user, sep, password = line.partition(":")
        if not sep or not _ROLE.match(user) or not password:
            raise ConfigError(f"password file {str(file)!r} line {n}: not ROLE:PASSWORD")
        out[user] = password
    return out


def auth_robot_ids(path: str | os.PathLike, fleet_hosts: Iterable[Sequence[str]] = ()) -> list[str]:
    """The robot ids that a password file has a ``robot-<id>`` line for, fleet agents left out."""
    return _robots(passwords(path), fleet_hosts)


def apply_auth(conf: zenoh.Config, path: str | os.PathLike, role: str, acl_ids: Iterable[str] | None = None,
               fleet_hosts: Iterable[Sequence[str]] = ()) -> None:
    """Make ``conf`` a session that logs in as ``role`` with its password from the file and accepts
    only the file's users, with access control by user name (``policy``). Weaker than ``apply``:
    nothing is encrypted, the traffic can be read and the passwords are shared secrets in files."""
    known = passwords(path)
    if role not in known:
        raise ConfigError(f"role {role!r}: no line in password file {str(path)!r} (roles there: "
                          f"{', '.join(known) or 'none'})")
    settings: list[tuple[str, Any]] = [("transport/auth/usrpwd", {
        "user": role, "password": known[role], "dictionary_file": str(Path(path).resolve())})]
    if acl_ids is not None:
        settings.append(("access_control", policy(acl_ids, fleet_hosts, subject="usernames")))
    for name, value in settings:
        try:
            conf.insert_json5(name, json.dumps(value))
        except Exception as exc:
            raise ConfigError(f"Zenoh configuration {name}: {exc}") from None


def protect(conf: zenoh.Config, role: str, certificates: str | os.PathLike | None = None,
            password_file: str | os.PathLike | None = None, acl_ids: Iterable[str] | None = None,
            fleet_hosts: Iterable[Sequence[str]] = ()) -> None:
    """``apply`` with the certificate folder, or ``apply_auth`` with the password file: exactly one."""
    if certificates is not None and password_file is None:
        apply(conf, certificates, role, acl_ids, fleet_hosts)
    elif password_file is not None and certificates is None:
        apply_auth(conf, password_file, role, acl_ids, fleet_hosts)
    else:
        raise ConfigError("give a certificate folder (--secure DIR) or a password file (--auth FILE), one of them")


def check_loopback(endpoints: Sequence[str]) -> list[str]:
    """The endpoints of ``endpoints`` that another host may reach: neither on a loopback address
    (127.0.0.0/8, ::1, localhost) nor local (unix sockets). ``tcp/0.0.0.0:7447`` listens on every
    interface; a host name other than localhost counts as reachable."""
    out = []
    for endpoint in endpoints:
        if not isinstance(endpoint, str) or "/" not in endpoint:
            raise ConfigError(f"endpoint {endpoint!r} is not of the form PROTOCOL/ADDRESS")
        protocol, _, address = endpoint.partition("/")
        address = re.split(r"[?#]", address, maxsplit=1)[0]
        if protocol in _LOCAL_PROTOCOLS:
            continue
        if protocol not in _IP_PROTOCOLS or not _loopback(address):
            out.append(endpoint)
    return out


def _loopback(address: str) -> bool:
    if address.startswith("["):
        host = address[1:].partition("]")[0]
    else:
        host = address.rpartition(":")[0] if ":" in address else address
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
