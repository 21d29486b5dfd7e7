"""Certificates, mutual TLS and access control (hil.transport.security), the last over real Zenoh
sessions on loopback."""

import datetime
import ipaddress
import json
import shutil
import stat
import time

import pytest
import zenoh
from cryptography import x509
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID

from hil.cli.common import free_port
from hil.errors import ConfigError
from hil.transport import security
from hil.transport.zenoh_session import close_session
from tests.waiting import POLL, connected, matched, until

ROLES = ["controller-r1", "controller-r2", "observer", "operator", "robot-r1", "robot-r2", "router"]
PAST = datetime.datetime.now(datetime.UTC) - datetime.timedelta(days=400)  # + 365 days: expired a month ago
QUIET = 2.5  # [s] that something denied must stay undone


def _cert(path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def _never(condition, seconds: float = QUIET, what: str = "the condition") -> None:
    """``condition()`` stays falsy for ``seconds``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        assert not condition(), f"{what} happened"
        time.sleep(POLL)


# ---- certificates ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    """A folder for r1 and r2, valid on one more host name and address."""
    folder = tmp_path_factory.mktemp("certs")
    security.init(folder, ["r1", "r2"], hosts=["robot1.lan", "10.0.0.2"])
    return folder


def test_init_writes_a_ca_and_one_certificate_and_key_per_role(tmp_path):
    written = security.init(tmp_path / "pki", ["r1"], hosts=["robot1.lan", "10.0.0.2", "::1"])
    folder = tmp_path / "pki"
    names = ["ca", "robot-r1", "controller-r1", "operator", "observer", "router"]
    assert written == [folder / f"{n}{ext}" for n in names for ext in (".pem", ".key")]
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in written)  # one flat folder
    assert security.roles(folder) == ["controller-r1", "observer", "operator", "robot-r1", "router"]
    for n in names:
        assert stat.S_IMODE((folder / f"{n}.key").stat().st_mode) == 0o600
        assert stat.S_IMODE((folder / f"{n}.pem").stat().st_mode) == 0o644
    ca = _cert(folder / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert ca.extensions.get_extension_for_class(x509.KeyUsage).value.key_cert_sign
    for n in names[1:]:
        cert = _cert(folder / f"{n}.pem")
        assert cert.subject.rfc4514_string() == f"CN={n}"
        assert isinstance(cert.public_key(), ec.EllipticCurvePublicKey)
        assert cert.public_key().curve.name == "secp256r1"
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        usage = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert set(usage) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert san.get_values_for_type(x509.DNSName) == ["localhost", "robot1.lan"]
        assert san.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address(a) for a in
                                                           ("127.0.0.1", "10.0.0.2", "::1")]
        cert.verify_directly_issued_by(ca)
        days = (cert.not_valid_after_utc - datetime.datetime.now(datetime.UTC)).days
        assert 363 <= days <= 365


def test_init_refuses_a_non_empty_folder_unless_forced(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match=f"{tmp_path}.*--force"):
        security.init(tmp_path, ["r1"])
    assert not (tmp_path / "ca.pem").exists()
    security.init(tmp_path, ["r1"], force=True)
    old_ca = (tmp_path / "ca.pem").read_bytes()
    security.init(tmp_path, ["r2"], force=True)  # the old certificates and keys go, other files stay
    assert security.roles(tmp_path) == ["controller-r2", "observer", "operator", "robot-r2", "router"]
    assert (tmp_path / "ca.pem").read_bytes() != old_ca
    assert (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize(("kwargs", "named"), [
    ({"ids": ["r/1"]}, "'r/1'"),
    ({"ids": ["r1", "r1"]}, "'r1' is given twice"),
    ({"ids": "r1"}, "'r1'"),
    ({"ids": ["r1"], "hosts": ["bad host!"]}, "'bad host!'"),
    ({"ids": ["r1"], "days": 0}, "0 days"),
    ({"ids": ["r1"], "now": datetime.datetime(2020, 1, 1)}, "2020-01-01"),
])
def test_init_names_a_bad_value(tmp_path, kwargs, named):
    with pytest.raises(ConfigError, match=named):
        security.init(tmp_path / "pki", **kwargs)


def test_show_tells_each_certificate_and_whether_the_folder_ca_signed_it(tmp_path, certs):
    folder = tmp_path / "mixed"
    shutil.copytree(certs, folder)
    other = tmp_path / "other"
    security.init(other, ["r1"])
    shutil.copy(other / "operator.pem", folder / "operator.pem")  # a certificate of another CA
    security.issue(folder, "observer", now=PAST)
    rows = {row["file"]: row for row in security.show(folder)}
    assert next(iter(rows)) == "ca.pem"
    assert set(rows) == {"ca.pem", *(f"{r}.pem" for r in ROLES)}
    assert rows["ca.pem"] | {"not_after": None} == {
        "file": "ca.pem", "role": "zenoh-hil CA", "hosts": [], "not_after": None, "expired": False,
        "issuer": "zenoh-hil CA", "signed_by_ca": True, "key": True}
    robot = rows["robot-r1.pem"]
    assert robot["role"] == "robot-r1" and robot["issuer"] == "zenoh-hil CA" and robot["signed_by_ca"]
    assert robot["hosts"] == ["localhost", "robot1.lan", "127.0.0.1", "10.0.0.2"]
    assert datetime.datetime.fromisoformat(robot["not_after"]) == _cert(certs / "robot-r1.pem").not_valid_after_utc
    assert not rows["operator.pem"]["signed_by_ca"]
    observer = rows["observer.pem"]
    assert observer["expired"] and observer["signed_by_ca"]
    assert datetime.datetime.fromisoformat(observer["not_after"]) < datetime.datetime.now(datetime.UTC)


def test_init_with_a_past_start_makes_expired_certificates(tmp_path):
    security.init(tmp_path, ["r1"], now=PAST)
    rows = security.show(tmp_path)
    assert rows and all(row["expired"] and row["signed_by_ca"] for row in rows)


def test_a_missing_folder_or_role_is_named(tmp_path, certs):
    with pytest.raises(ConfigError, match="nowhere"):
        security.show(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="nowhere"):
        security.roles(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="robot-r9.pem.*robot-r9.key"):
        security.apply(zenoh.Config(), certs, "robot-r9")
    with pytest.raises(ConfigError, match="ca.pem"):
        security.issue(tmp_path, "operator")


def test_apply_sets_mutual_tls_with_the_role_certificate_and_the_acl(certs):
    conf = zenoh.Config()
    security.apply(conf, certs, "robot-r1", acl_ids=["r1"])
    tls = json.loads(conf.get_json("transport/link/tls"))
    assert tls["root_ca_certificate"] == str((certs / "ca.pem").resolve())
    for side in ("listen", "connect"):
        assert tls[f"{side}_certificate"] == str((certs / "robot-r1.pem").resolve())
        assert tls[f"{side}_private_key"] == str((certs / "robot-r1.key").resolve())
    assert tls["enable_mtls"] is True
    assert json.loads(conf.get_json("transport/link/protocols")) == ["tls"]
    acl = json.loads(conf.get_json("access_control"))
    expected = security.policy(["r1"])
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert [(r["id"], r["messages"], r["key_exprs"], r["flows"]) for r in acl["rules"]] == [
        (r["id"], r["messages"], r["key_exprs"], r["flows"]) for r in expected["rules"]]
    assert [s["cert_common_names"] for s in acl["subjects"]] == [s["cert_common_names"] for s in expected["subjects"]]
    plain = zenoh.Config()
    security.apply(plain, certs, "operator")
    assert not json.loads(plain.get_json("access_control"))["enabled"]


def test_check_loopback_lists_the_endpoints_other_hosts_can_reach():
    local = ["tcp/127.0.0.1:7447", "tls/127.0.0.1:7447", "tcp/[::1]:7447", "tcp/localhost:7447", "udp/127.0.0.2:7447",
             "tcp/127.0.0.1:7447#iface=lo", "unixsock-stream//tmp/zenoh.sock"]
    remote = ["tcp/0.0.0.0:7447", "tcp/[::]:7447", "tls/10.0.0.2:7447", "tcp/robot1.lan:7447", "serial//dev/ttyUSB0"]
    assert security.check_loopback(local) == []
    assert security.check_loopback(local + remote) == remote
    with pytest.raises(ConfigError, match="'127.0.0.1:7447'"):
        security.check_loopback(["127.0.0.1:7447"])


# ---- the policy ------------------------------------------------------------------------------

MESSAGES = {"put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
            "liveliness_query", "declare_liveliness_subscriber"}


def _allowed(role: str, message: str, flow: str, key: str, ids=("r1", "r2")) -> bool:
    """Whether a row of rules_table allows exactly ``key`` (the rows' own key expressions)."""
    return any(r == role and message in m and f == flow and k == key for r, m, k, f in security.rules_table(ids))


def test_the_policy_denies_by_default_and_names_subjects_by_certificate():
    acl = security.policy(["r1", "r2"])
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert {s["cert_common_names"][0] for s in acl["subjects"]} == set(ROLES) - {"router"}  # it enforces
    rules = {r["id"]: r for r in acl["rules"]}
    assert len(rules) == len(acl["rules"])
    for rule in acl["rules"]:
        assert rule["permission"] == "allow" and set(rule["messages"]) <= MESSAGES
        assert rule["flows"] in (["ingress"], ["egress"])
    for p in acl["policies"]:
        role = next(s["cert_common_names"][0] for s in acl["subjects"] if [s["id"]] == p["subjects"])
        assert all(rules[r]["id"].endswith(f"-{role}") for r in p["rules"])
    assert sum(len(p["rules"]) for p in acl["policies"]) == len(rules)
    assert len(security.rules_table(["r1", "r2"])) == len(rules)


def test_each_role_may_send_only_its_own_messages():
    rows = security.rules_table(["r1", "r2"])
    sent = {(r, m, k) for r, ms, k, f in rows if f == "ingress" for m in ms}
    assert ("controller-r1", "put", "hil/r1/cmd") in sent
    assert ("controller-r1", "query", "hil/r1/run") in sent
    assert ("controller-r1", "liveliness_token", "hil/r1/alive/controller/**") in sent
    assert ("controller-r1", "declare_queryable", "hil/r1/channel/controller/**") in sent
    assert ("robot-r1", "declare_queryable", "hil/r1/estop") in sent
    assert not [k for r, _, k in sent if r.endswith("-r1") and "r2" in k]  # r1's agents never touch r2's keys
    assert {m for r, m, _ in sent if r == "operator"} == {"query", "declare_liveliness_subscriber", "liveliness_query"}
    assert {k for r, m, k in sent if r == "operator" and m == "query"} == {
        "hil/r1/estop", "hil/r2/estop", "hil/r1/channel/robot", "hil/r2/channel/robot", "hil/*/channel/robot"}
    assert {m for r, m, _ in sent if r == "observer"} == {"declare_subscriber", "declare_liveliness_subscriber",
                                                          "liveliness_query"}
    assert not [row for row in sent if row[1] in ("put", "delete") and row[0] in ("operator", "observer")]
    assert not _allowed("controller-r1", "put", "ingress", "hil/r1/state")
    assert _allowed("controller-r1", "put", "egress", "hil/r1/state/**")  # it reads the state and the ticks under it
    assert _allowed("controller-r1", "declare_subscriber", "egress", "hil/r1/cmd/**")  # it hears the robot's subscriber


def test_a_fleet_host_may_put_only_its_own_agents_keys_and_read_its_fleets():
    rows = security.rules_table([], [["F-leader", "F-f2"], ["F-f1"]])
    assert {r for r, *_ in rows} == {"robot-F-leader", "robot-F-f1"}  # a host presents its first agent's
    puts = {(r, k) for r, m, k, flow in rows if m == ("put",) and flow == "ingress"}
    # the states of a host's agents go on its group's key, which names them (keys.fleet_group)
    assert puts == {("robot-F-leader", "hil/F-leader+f2/states"), ("robot-F-f1", "hil/F-f1/states"),
                    ("robot-F-leader", "hil/F-leader/telemetry/summary"),
                    ("robot-F-leader", "hil/F-f2/telemetry/summary"), ("robot-F-f1", "hil/F-f1/telemetry/summary")}
    assert ("robot-F-f1", ("declare_subscriber",), "hil/F-$*/states", "ingress") in rows  # it reads the others
    assert ("robot-F-f1", ("declare_queryable", "reply"), "hil/F-f1/history", "ingress") in rows
    assert not [row for row in rows if row[1] == ("declare_queryable", "reply") and row[0] == "robot-F-f1"
                and row[3] == "ingress" and row[2] != "hil/F-f1/history"]
    assert security.policy([], [["F-f1"]], subject="usernames")["subjects"] == [
        {"id": "s-robot-F-f1", "usernames": ["robot-F-f1"]}]
    for hosts, match in (([["leader"]], "'leader'"), ([["F-f1"], ["F-f1"]], "two hosts"),
                         ([["F-f1", "G-f2"]], "2 fleets")):
        with pytest.raises(ConfigError, match=match):
            security.policy([], hosts)


def test_a_password_file_has_one_random_password_per_role_and_is_private(tmp_path):
    file = tmp_path / "pw.txt"
    assert security.init_passwords(file, ["r1"]) == ["robot-r1", "controller-r1", "operator", "observer", "router"]
    assert stat.S_IMODE(file.stat().st_mode) == 0o600
    known = security.passwords(file)
    assert list(known) == security.role_names(["r1"]) and len(set(known.values())) == 5
    assert all(len(p) >= 32 for p in known.values())
    assert security.auth_robot_ids(file) == ["r1"]
    with pytest.raises(ConfigError, match="exists"):
        security.init_passwords(file, ["r1"])
    security.init_passwords(file, ["r1"], force=True)
    assert security.passwords(file) != known  # new passwords
    (tmp_path / "bad.txt").write_text("operator:x\nno colon here\n")
    with pytest.raises(ConfigError, match="line 2: not ROLE:PASSWORD"):
        security.passwords(tmp_path / "bad.txt")
    with pytest.raises(ConfigError, match="'robot-r2': no line"):
        security.apply_auth(zenoh.Config(), file, "robot-r2")


# ---- real sessions ---------------------------------------------------------------------------

def _open(folder, role: str | None, listen=(), connect=(), acl=None, fleet=(), mode: str = "peer",
          auth=None) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("connect/timeout_ms", "0")  # open at once; a peer goes on trying to connect
    if role is not None:
        security.protect(conf, role, folder, auth, acl_ids=acl, fleet_hosts=fleet)
    return zenoh.open(conf)


@pytest.fixture
def sessions():
    opened: list[zenoh.Session] = []

    def open_(*args, **kwargs) -> zenoh.Session:
        opened.append(_open(*args, **kwargs))
        return opened[-1]

    yield open_
    for s in reversed(opened):
        close_session(s)


def test_two_peers_with_mutual_tls_exchange_a_put(certs, sessions):
    ep = f"tls/127.0.0.1:{free_port()}"
    robot = sessions(certs, "robot-r1", listen=[ep])
    controller = sessions(certs, "controller-r1", connect=[ep])
    connected(robot, controller)
    got = []
    robot.declare_subscriber("hil/r1/cmd", lambda s: got.append(s.payload.to_bytes()))
    publisher = controller.declare_publisher("hil/r1/cmd")
    matched(publisher)
    publisher.put(b"go")
    assert until(lambda: got) == [b"go"]


def test_a_tls_only_session_refuses_a_tcp_endpoint(certs):
    with pytest.raises(zenoh.ZError, match="Unsupported protocol: tcp"):
        _open(certs, "robot-r1", listen=[f"tcp/127.0.0.1:{free_port()}"])


@pytest.mark.parametrize("peer", ["another CA", "plain tcp", "expired certificate"])
def test_a_peer_without_a_valid_certificate_of_the_ca_cannot_connect(tmp_path, certs, sessions, peer):
    port = free_port()
    robot = sessions(certs, "robot-r1", listen=[f"tls/127.0.0.1:{port}"])
    if peer == "another CA":
        security.init(tmp_path, ["r1"])
        intruder = sessions(tmp_path, "controller-r1", connect=[f"tls/127.0.0.1:{port}"])
    elif peer == "plain tcp":
        intruder = sessions(None, None, connect=[f"tcp/127.0.0.1:{port}"])
    else:
        shutil.copytree(certs, tmp_path / "copy")
        security.issue(tmp_path / "copy", "controller-r1", now=PAST)  # the same CA, an expired certificate
        intruder = sessions(tmp_path / "copy", "controller-r1", connect=[f"tls/127.0.0.1:{port}"])
    _never(lambda: list(intruder.info.peers_zid()) or list(robot.info.peers_zid()), what=f"a peer with {peer}")
    controller = sessions(certs, "controller-r1", connect=[f"tls/127.0.0.1:{port}"])  # the listener works
    connected(robot, controller)
    assert list(robot.info.peers_zid()) == [controller.info.zid()]


@pytest.mark.parametrize("mode", ["peer", "client"])
def test_the_robot_session_acl_lets_each_role_do_its_part_only(certs, sessions, mode):
    """The robot's own session enforces policy(["r1", "r2"]) (as a router would): the operator and
    r2's controller cannot command r1, r1's controller can; the operator can e-stop, the observer
    cannot. Remote clients send their puts and queries unasked: the ingress rules stop them."""
    ep = f"tls/127.0.0.1:{free_port()}"
    robot = sessions(certs, "robot-r1", listen=[ep], acl=["r1", "r2"])
    remote = {role: sessions(certs, role, connect=[ep], mode=mode)
              for role in ("controller-r1", "controller-r2", "operator", "observer")}
    connected(*remote.values())
    if mode == "peer":  # a session lists its peers, not its clients
        until(lambda: len(list(robot.info.peers_zid())) == 4, what="four peers of the robot")
    cmd: list[bytes] = []
    robot.declare_subscriber("hil/r1/cmd", lambda s: cmd.append(s.payload.to_bytes()))
    cmd_r2: list[bytes] = []
    robot.declare_subscriber("hil/r2/cmd", lambda s: cmd_r2.append(s.payload.to_bytes()))
    robot.declare_queryable("hil/r1/estop", lambda q: q.reply("hil/r1/estop", b"stopped"))
    robot.declare_queryable("hil/r1/run", lambda q: q.reply_err(b"refused: busy"))
    tokens: list[str] = []
    robot.liveliness().declare_subscriber("hil/r1/alive/controller/**", lambda s: tokens.append(str(s.key_expr)),
                                          history=True)
    declared = [s.liveliness().declare_token(f"hil/r1/alive/controller/{role}") for role, s in remote.items()]

    def estop(role: str) -> list[bytes]:
        return [r.ok.payload.to_bytes() for r in remote[role].get("hil/r1/estop", timeout=0.5) if r.ok is not None]

    assert until(lambda: estop("operator"), what="the operator's e-stop answered") == [b"stopped"]
    until(lambda: (remote["controller-r1"].put("hil/r1/cmd", b"controller-r1"), cmd)[1], what="r1's command")
    until(lambda: (remote["controller-r2"].put("hil/r2/cmd", b"controller-r2"), cmd_r2)[1], what="r2's command")
    run = [r.err.payload.to_bytes() for r in remote["controller-r1"].get("hil/r1/run", timeout=2.0) if r.err]
    assert run == [b"refused: busy"]  # an error reply is a reply too
    until(lambda: tokens == ["hil/r1/alive/controller/controller-r1"], what="r1's controller's token")

    def forbidden():
        for role in ("operator", "controller-r2", "observer"):
            remote[role].put("hil/r1/cmd", role.encode())
        return set(cmd) - {b"controller-r1"} or estop("observer") or estop("controller-r2")

    _never(forbidden, what="a forbidden command or e-stop")
    assert set(cmd) == {b"controller-r1"} and set(cmd_r2) == {b"controller-r2"}
    assert tokens == ["hil/r1/alive/controller/controller-r1"]
    for token in declared:
        token.undeclare()


def test_fleet_hosts_reach_each_other_through_a_router_enforcing_the_fleet_policy(tmp_path, sessions):
    agents = ["F-leader", "F-f1"]
    security.init(tmp_path, agents)
    ep = f"tls/127.0.0.1:{free_port()}"
    router = sessions(tmp_path, "router", listen=[ep], acl=[], fleet=[["F-leader"], ["F-f1"]], mode="router")
    summaries: list[str] = []
    router.declare_subscriber("hil/F-$*/telemetry/summary", lambda s: summaries.append(str(s.key_expr)))
    routed: list[str] = []
    router.declare_subscriber("hil/F-$*/states", lambda s: routed.append(str(s.key_expr)))
    leader = sessions(tmp_path, "robot-F-leader", connect=[ep], mode="client")
    follower = sessions(tmp_path, "robot-F-f1", connect=[ep], mode="client")
    connected(leader, follower)
    tokens: list[str] = []
    follower.liveliness().declare_subscriber("hil/F-$*/alive/*", lambda s: tokens.append(str(s.key_expr)),
                                             history=True)
    states: list[bytes] = []
    follower.declare_subscriber("hil/F-$*/states", lambda s: states.append(str(s.key_expr)))
    leader.declare_queryable("hil/F-leader/history", lambda q: q.reply("hil/F-leader/history", b"k=0"))
    token = leader.liveliness().declare_token("hil/F-leader/alive/run0")
    until(lambda: tokens == ["hil/F-leader/alive/run0"], what="the leader's token at the follower")
    until(lambda: (leader.put("hil/F-leader/states", b"0"), states)[1], what="the leader's state at the follower")
    until(lambda: (follower.put("hil/F-f1/telemetry/summary", b"{}"), summaries)[1], what="the follower's summary")
    history = [r.ok.payload.to_bytes() for r in follower.get("hil/F-leader/history", timeout=2.0) if r.ok]
    assert history == [b"k=0"]
    mine = {"hil/F-f1/telemetry/summary"}

    def forged():
        follower.put("hil/G-f1/telemetry/summary", b"{}")  # another fleet's agent
        follower.put("hil/F-leader/telemetry/summary", b"{}")  # another host's agent
        for group in ("F-leader", "F-leader+f1", "F-f1..f2"):  # states in another host's agent's name
            follower.put(f"hil/{group}/states", b"1")
        return (set(summaries) - mine) | (set(routed) - {"hil/F-leader/states"})

    _never(forged, 1.0, "a summary or states the follower's host may not put")
    token.undeclare()


def test_with_user_password_only_the_robots_own_controller_commands_it(tmp_path, sessions):
    """--auth FILE: a session logs in as its role; the robot's session checks the password and
    enforces the policy by user name. A wrong password reaches no peer; the operator's put is dropped."""
    file = tmp_path / "pw.txt"
    security.init_passwords(file, ["r1"])
    known = security.passwords(file)
    own = {}
    for role, password in (("controller-r1", known["controller-r1"]), ("operator", known["operator"]),
                           ("controller-r1-bad", "wrong")):
        own[role] = tmp_path / f"{role}.txt"  # each host holds its own line only
        own[role].write_text(f"{role.removesuffix('-bad')}:{password}\n")
    ep = f"tcp/127.0.0.1:{free_port()}"
    robot = sessions(None, "robot-r1", listen=[ep], acl=["r1"], auth=file)
    cmd: list[bytes] = []
    robot.declare_subscriber("hil/r1/cmd", lambda s: cmd.append(s.payload.to_bytes()))
    controller = sessions(None, "controller-r1", connect=[ep], auth=own["controller-r1"])
    operator = sessions(None, "operator", connect=[ep], auth=own["operator"])
    bad = sessions(None, "controller-r1", connect=[ep], auth=own["controller-r1-bad"])
    connected(controller, operator)
    until(lambda: (controller.put("hil/r1/cmd", b"controller-r1"), cmd)[1], what="the controller's command")
    _never(lambda: (operator.put("hil/r1/cmd", b"operator"), bad.put("hil/r1/cmd", b"bad"),
                    set(cmd) - {b"controller-r1"})[2] or list(bad.info.peers_zid()), 1.0,
           "a command from the operator, or a session with a wrong password")


def test_a_router_knows_the_robots_by_their_certificates_and_a_renewal_keeps_its_hosts(tmp_path):
    security.init(tmp_path, ["r1", "F-leader"], hosts=["robot1.lan", "10.0.0.2"])
    (tmp_path / "robot-r1.key").unlink()  # a router's host holds the robots' certificates, not their keys
    assert security.robot_ids(tmp_path) == ["F-leader", "r1"]
    assert security.robot_ids(tmp_path, [["F-leader"]]) == ["r1"]  # a fleet agent is not a robot
    security.issue(tmp_path, "controller-r1")  # renewed: the same hosts
    renewed = {c["role"]: c for c in security.show(tmp_path)}["controller-r1"]
    assert set(renewed["hosts"]) == {"robot1.lan", "localhost", "10.0.0.2", "127.0.0.1"}


def test_ensure_makes_a_missing_folder_and_names_the_roles_an_existing_one_lacks(tmp_path):
    security.ensure(tmp_path / "new", ["demo"])
    assert {"robot-demo", "controller-demo"} <= set(security.roles(tmp_path / "new"))
    security.ensure(tmp_path / "new", ["demo"])  # complete: nothing to do
    with pytest.raises(ConfigError, match="no certificate and key for controller-r9, robot-r9 .*--id r9"):
        security.ensure(tmp_path / "new", ["r9"])


def test_a_controller_session_takes_states_from_its_robot_only(certs, sessions):
    """hil controller under --secure enforces the policy too: a certificate holder that reaches it
    (here the observer, and r2's robot) cannot feed it forged states."""
    ep = f"tls/127.0.0.1:{free_port()}"
    controller = sessions(certs, "controller-r1", listen=[ep], acl=["r1"])
    remote = {role: sessions(certs, role, connect=[ep]) for role in ("robot-r1", "robot-r2", "observer")}
    connected(*remote.values())
    states: list[bytes] = []
    controller.declare_subscriber("hil/r1/state", lambda s: states.append(s.payload.to_bytes()))
    until(lambda: (remote["robot-r1"].put("hil/r1/state", b"robot-r1"), states)[1], what="r1's state")
    _never(lambda: (remote["robot-r2"].put("hil/r1/state", b"robot-r2"), remote["observer"].put(
        "hil/r1/state", b"observer"), set(states) - {b"robot-r1"})[2], 1.0, "a forged state")
