"""The common Zenoh options of every ``hil`` program, and the session configuration they make.

Options follow zenoh's own example programs, with the session mode renamed so that it cannot be
confused with the channel mode: ``--zenoh-mode peer|client``, ``--connect ENDPOINT``,
``--listen ENDPOINT``, ``--cfg KEY:VALUE`` (a JSON5 value), ``--zenoh-config FILE``. Multicast
scouting is off unless ``--cfg scouting/multicast/enabled:true``: explicit endpoints work
everywhere, multicast only on some LANs (docs/runtime.md).
"""

from __future__ import annotations

import argparse
import json
import logging
import threading
import time
from typing import Any

import msgpack
import zenoh
from pydantic import BaseModel

from hil.errors import ConfigError
from hil.protocol import control

DEFAULT_PORT = 7447


def add_arguments(parser: argparse.ArgumentParser, listen: list[str] | None = None,
                  connect: list[str] | None = None, modes: tuple[str, ...] = ("peer", "client"),
                  role: str = "operator", guarded: bool = False) -> None:
    """Add the Zenoh options, with the program's default endpoints (and no ``--zenoh-mode`` if
    the program has one mode, as ``hil router``), and the security options: ``--secure DIR`` (mutual
    TLS with ``role``'s certificate, ``{id}`` standing for ``--id``; a ``guarded`` program, which
    others command, also enforces the access control) and, for a guarded program, ``--insecure``."""
    g = parser.add_argument_group("zenoh")
    if modes:
        g.add_argument("--zenoh-mode", choices=modes, help="Zenoh session mode (default peer)")
    else:
        parser.set_defaults(zenoh_mode=None)
    g.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"endpoint to connect to, e.g. tcp/10.0.0.2:{DEFAULT_PORT} (default: {connect or 'none'})")
    g.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help=f"endpoint to listen on (default: {listen or 'none'})")
    g.add_argument("--cfg", action="append", default=[], metavar="KEY:VALUE",
                   help="any Zenoh configuration key, with a JSON5 value, e.g. transport/link/tx/lease:1000")
    g.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh configuration file")
    sec = parser.add_argument_group("security (docs/security.md)")
    sec.add_argument("--secure", metavar="DIR", help="mutual TLS on tls/ endpoints with the certificates of DIR "
                     f"(hil secure init), presenting the role's (default {role})"
                     + ("; enforces the access control of DIR's roles" if guarded else ""))
    sec.add_argument("--role", help=f"the certificate of DIR to present (default {role})")
    if guarded:
        sec.add_argument("--insecure", action="store_true",
                         help="listen off loopback without --secure: anyone who reaches the port may command "
                         "the robot (closed lab networks only)")
    parser.set_defaults(_default_listen=listen or [], _default_connect=connect or [], _role=role,
                        _guarded=guarded)


def config(args: argparse.Namespace) -> zenoh.Config:
    """The zenoh.Config the options describe; ConfigError names a bad value.

    Without ``--zenoh-config`` the program's defaults apply (peer mode, its default endpoints,
    multicast scouting off); with it, the file is the base and only the options given override it.
    """
    if args.zenoh_config:
        try:
            conf = zenoh.Config.from_file(args.zenoh_config)
        except Exception as exc:  # zenoh raises its own error type with the parser's message
            raise ConfigError(f"--zenoh-config {args.zenoh_config!r}: {exc}") from None
        settings = []
    else:
        conf = zenoh.Config()
        settings = [("mode", json.dumps("peer")), ("scouting/multicast/enabled", "false"),
                    ("listen/endpoints", json.dumps(args._default_listen)),
                    ("connect/endpoints", json.dumps(args._default_connect)), ("connect/timeout_ms", "2000")]
    if args.zenoh_mode:
        settings.append(("mode", json.dumps(args.zenoh_mode)))
        if args.zenoh_mode == "client" and args.listen is None:  # a client does not listen
            settings.append(("listen/endpoints", "[]"))
    if args.listen is not None:
        settings.append(("listen/endpoints", json.dumps(args.listen)))
    if args.connect is not None:
        settings.append(("connect/endpoints", json.dumps(args.connect)))
    for item in args.cfg:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise ConfigError(f"--cfg {item!r} is not of the form KEY:VALUE")
        settings.append((key, value))
    _endpoints(args, settings)
    for key, value in settings:
        try:
            conf.insert_json5(key, value)
        except Exception as exc:
            raise ConfigError(f"Zenoh configuration {key}={value}: {exc}") from None
    if getattr(args, "secure", None):
        _secure(args, conf)
    return conf


def _endpoints(args: argparse.Namespace, settings: list[tuple[str, str]]) -> None:
    """Endpoints as security asks: with ``--secure`` the defaults become tls/ and a given tcp/ one is
    refused; without it, a guarded program listens off loopback only with ``--insecure``."""
    secure = getattr(args, "secure", None)
    last = {key: i for i, (key, _) in enumerate(settings)}  # the value in force of each key
    for key in ("listen/endpoints", "connect/endpoints"):
        if key not in last:
            continue
        i, value = last[key], settings[last[key]][1]
        endpoints = json.loads(value)
        given = (args.listen if key.startswith("listen") else args.connect) is not None
        if secure and not given:
            endpoints = ["tls/" + e.partition("/")[2] if e.startswith("tcp/") else e for e in endpoints]
            settings[i] = (key, json.dumps(endpoints))
        if secure and given:
            plain = [e for e in endpoints if not e.startswith("tls/")]
            if plain:
                raise ConfigError(f"{plain[0]!r}: with --secure every endpoint is tls/ (e.g. tls/"
                                  f"{plain[0].partition('/')[2]})")
        if not secure and key.startswith("listen") and args._guarded and not getattr(args, "insecure", False):
            from hil.transport import security

            exposed = security.check_loopback(endpoints)
            if exposed:
                raise ConfigError(f"listening on {exposed[0]!r}, off loopback, needs --secure DIR (mutual TLS and "
                                  "access control; hil secure init) or --insecure (anyone who reaches the port "
                                  "may command the robot)")


def _secure(args: argparse.Namespace, conf: zenoh.Config) -> None:
    """Mutual TLS with the role's certificate; a guarded program also enforces the access control
    of the robot ids it serves (a robot agent: its own; a router: every id of the folder). A robot
    agent that is a client of a router leaves it to the router, whose links carry every role's traffic."""
    from hil.transport import security

    role = args.role or args._role.format(id=getattr(args, "id", ""))
    acl_ids = None
    if args._guarded and args.zenoh_mode != "client":
        robot_id = getattr(args, "id", None)
        acl_ids = [robot_id] if robot_id else security.robot_ids(args.secure)
    security.apply(conf, args.secure, role, acl_ids)


class Presence:
    """The liveliness tokens up under a key expression, kept current by a liveliness subscriber."""

    def __init__(self, session: zenoh.Session, key_expr: str):
        self.up: set[str] = set()
        self._changed = threading.Condition()
        self._sub = session.liveliness().declare_subscriber(key_expr, self._on_change, history=True)

    def _on_change(self, sample: zenoh.Sample) -> None:
        with self._changed:
            if sample.kind == zenoh.SampleKind.PUT:
                self.up.add(str(sample.key_expr))
            else:
                self.up.discard(str(sample.key_expr))
            self._changed.notify_all()

    def wait(self, timeout: float) -> bool:
        """Until a token is up (True), or ``timeout`` [s] has passed (False)."""
        with self._changed:
            return self._changed.wait_for(lambda: bool(self.up), timeout=timeout)

    def undeclare(self) -> None:
        self._sub.undeclare()


def answers(session: zenoh.Session, key: str, request: BaseModel | None = None, timeout: float = 2.0,
            kind: Any = dict) -> list:
    """The answers of the queryables under ``key`` to a query (with ``request``, a control-plane
    message, hil.protocol.control) within ``timeout`` [s], each a valid ``kind`` (a model, or
    ``dict`` for any msgpack map); error replies and anything else are left out."""
    payload = None if request is None else control.pack(request)  # None: a query without one
    out = []
    for reply in session.get(key, timeout=timeout, payload=payload):
        if reply.ok is None:
            continue
        if kind is dict:
            try:
                answer = msgpack.unpackb(reply.ok.payload.to_bytes(), raw=False)
            except Exception:
                continue
        else:
            answer, _ = control.unpack(reply.ok.payload.to_bytes(), kind)
        if isinstance(answer, dict) or (kind is not dict and answer is not None):
            out.append(answer)
    return out


class SessionUnavailable(Exception):
    """The Zenoh session could not be opened (e.g. no router to connect to yet)."""


def open_session(conf: zenoh.Config, timeout: float) -> zenoh.Session:
    """Open a session, retrying for ``timeout`` [s] (a client waits for its router)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return zenoh.open(conf)
        except Exception as exc:
            if time.monotonic() > deadline:
                raise SessionUnavailable(f"cannot open the Zenoh session: {exc}") from None
            time.sleep(0.5)


def close_session(session: zenoh.Session) -> None:
    """Close, logging rather than raising if Zenoh's close times out (e.g. a frozen peer)."""
    try:
        session.close()
    except Exception as exc:
        logging.getLogger(__name__).warning("closing the Zenoh session: %s", exc)
