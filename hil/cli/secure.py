"""``hil secure``: the certificates and the access control of a secured deployment (docs/security.md)."""

from __future__ import annotations

import argparse
import json

from hil.cli import common
from hil.errors import ConfigError


def register(sub) -> None:
    sec = sub.add_parser("secure", help="certificates and access control for --secure DIR (docs/security.md)")
    actions = sec.add_subparsers(dest="action", required=True)
    init = actions.add_parser("init", help="a certificate authority and a certificate and key per role, in DIR")
    init.add_argument("directory", metavar="DIR")
    init.add_argument("--id", dest="ids", type=common.robot_id, action="append", required=True, metavar="R",
                      help="a robot id (repeat for more): roles robot-R and controller-R")
    init.add_argument("--host", dest="hosts", action="append", default=[], metavar="NAME_OR_IP",
                      help="a host name or address the certificates name (localhost and 127.0.0.1 always)")
    init.add_argument("--days", type=common.count, default=365, help="validity in days (default 365)")
    init.add_argument("--force", action="store_true", help="replace the certificates of an existing DIR")
    init.set_defaults(func=cmd_init)
    show = actions.add_parser("show", help="each certificate's role, hosts and expiry")
    show.add_argument("directory", metavar="DIR")
    common.json_option(show, "print the certificates as JSON")
    show.set_defaults(func=cmd_show)
    pol = actions.add_parser("policy", help="the access control a robot agent enforces, as Zenoh's JSON")
    pol.add_argument("directory", metavar="DIR", nargs="?", help="the certificate folder (or give --auth FILE)")
    pol.add_argument("--id", dest="ids", type=common.robot_id, action="append", metavar="R",
                     help="the robot id (repeat for a router's; default: every robot of DIR)")
    pol.add_argument("--fleet-host", dest="fleet_host", type=common.fleet_host, action="append", default=[],
                     metavar="FLEET:AGENTS", help="a fleet host and its agents, e.g. fleet:leader,f1 (repeat per host)")
    pol.add_argument("--auth", metavar="FILE", help="the policy of a password file's users (default: DIR's roles)")
    pol.set_defaults(func=cmd_policy)
    pw = actions.add_parser("passwords", help="a password file for --auth FILE: a random password per role")
    pw.add_argument("file", metavar="FILE")
    pw.add_argument("--id", dest="ids", type=common.robot_id, action="append", required=True, metavar="R",
                    help="a robot id (repeat for more): roles robot-R and controller-R")
    pw.add_argument("--force", action="store_true", help="replace an existing FILE")
    pw.set_defaults(func=cmd_passwords)


def cmd_init(args: argparse.Namespace) -> int:
    from hil.transport import security

    written = security.init(args.directory, args.ids, args.hosts, args.days, args.force)
    print(f"{len(written)} files in {args.directory}: " + ", ".join(p.name for p in written))
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from hil.transport import security

    rows = security.show(args.directory)
    if args.json:
        common.print_json({"certificates": rows})
        return 0
    for r in rows:
        state = "EXPIRED" if r.get("expired") else "valid"
        signed = "" if r.get("signed_by_ca", True) else ", NOT signed by ca.pem"
        print(f"{r['role']:<16} {state} until {r['not_after']}{signed}; hosts {', '.join(r['hosts'])}")
    return 0


def cmd_policy(args: argparse.Namespace) -> int:
    from hil.transport import security

    if (args.directory is None) == (args.auth is None):
        raise ConfigError("hil secure policy: give DIR (mutual TLS) or --auth FILE (user-password), one of them")
    ids = args.ids or (security.auth_robot_ids(args.auth, args.fleet_host) if args.auth
                       else security.robot_ids(args.directory, args.fleet_host))
    subject = "usernames" if args.auth else "cert_common_names"
    print(json.dumps(security.policy(ids, args.fleet_host, subject), indent=2))
    return 0


def cmd_passwords(args: argparse.Namespace) -> int:
    from hil.transport import security

    names = security.init_passwords(args.file, args.ids, args.force)
    print(f"{len(names)} roles in {args.file} (mode 0600): {', '.join(names)}; give each host its own line")
    return 0
