"""``hil router``: a Zenoh router, for setups where the agents cannot reach each other directly.

The agents then run as clients of it (``--zenoh-mode client --connect tcp/ROUTER:7447``); the
router forwards every key between them, and ``hil status`` connected to it sees every agent.
"""

from __future__ import annotations

import argparse
import json
import logging
import threading

import zenoh

from hil.cli import common
from hil.transport import zenoh_session
from hil.transport.zenoh_session import close_session, open_session

log = logging.getLogger("hil.cli.router")


def main(conf: zenoh.Config, stop: threading.Event | None = None) -> int:
    """Route until ``stop`` is set (default: until interrupted); the exit code."""
    conf.insert_json5("mode", json.dumps("router"))
    listening = conf.get_json("listen/endpoints")
    session = open_session(conf, 0.0)
    try:
        log.info("router %s up, listening on %s", session.info.zid(), listening)
        (stop or threading.Event()).wait()
        return 0
    finally:
        close_session(session)


def register(sub) -> None:
    router = sub.add_parser("router", help="a Zenoh router for agents that cannot reach each other directly")
    zenoh_session.add_arguments(router, listen=[f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"], modes=(),
                                role="router", guarded=True)
    router.add_argument("--fleet-host", dest="fleet_host", type=common.fleet_host, action="append", default=[],
                        metavar="FLEET:AGENTS", help="under --secure or --auth: a fleet host and the agents it runs "
                        "(e.g. fleet:leader,f1; repeat per host), allowed to put only its agents' keys")
    router.set_defaults(func=cmd_router, agent=True)


def cmd_router(args: argparse.Namespace) -> int:
    try:
        return main(zenoh_session.config(args))
    except zenoh_session.SessionUnavailable as exc:
        return common.fail(args, exc)
