"""``hil demo``: a twin-backed robot agent and a controller agent as two processes on localhost.

The robot agent listens on a free loopback port, the controller agent connects to it; both are
``hil`` processes started exactly as a user would start them by hand (``hil robot``,
``hil controller``). The demo collects the controller's JSON and returns the runs' figures.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

from hil.cli import common, record
from hil.cli.common import free_port


def register(sub) -> None:
    demo = sub.add_parser("demo", help="start a twin robot agent and a controller agent on localhost and run")
    demo.add_argument("--scenario", default=common.HEADLINE, help=f"scenario (default {common.HEADLINE})")
    common.clock_option(demo, "lockstep")
    common.run_options(demo)
    common.json_option(demo)
    common.timeout_option(demo, "the agents' timeout for each other [s]")
    demo.add_argument("--secure", metavar="DIR", help="run over mutual TLS with access control, the certificates "
                      "of DIR (made with hil secure init --id demo if DIR does not exist)")
    common.quiet_option(demo)
    record.recording_options(demo)
    demo.add_argument("-v", "--verbose", action="store_true",
                      help="show the agents' routine log lines (run started, zero velocity commanded)")
    demo.set_defaults(func=cmd_demo, agent=True)


def cmd_demo(args: argparse.Namespace) -> int:
    scenario = common.robot_scenario(args, args.scenario)
    record.check(args)  # a bad --record or --plots is refused before the agents start
    code, figures = run(args, scenario)
    if figures is not None:
        common.print_figures(args, scenario, figures)
    return code


def _forwarded(args) -> list[str]:
    out = []
    for flag, value in (("--mode", args.mode), ("--delay-sc", args.delay_sc), ("--delay-ca", args.delay_ca),
                        ("--netem-sc", args.netem_sc), ("--netem-ca", args.netem_ca),
                        ("--seed", args.seed), ("--clock", args.clock), ("--timeout", args.timeout)):
        if value is not None:
            out += [flag, str(value)]
    if args.quiet:
        out += ["--quiet"]
    if args.foxglove:
        out += ["--foxglove", ":".join(map(str, args.foxglove))]
    for flag, path in (("--record", args.record), ("--plots", args.plots)):
        if path:
            out += [flag, path]
    if args.zeta:
        out += ["--zeta", ",".join(repr(z) for z in args.zeta)]
    for assignment in args.set:
        out += ["--set", assignment.text]
    return out


def _certificates(directory: str, robot_id: str) -> list[str]:
    """The agents' ``--secure`` option, the folder made first if it does not exist."""
    from hil.transport import security

    security.ensure(directory, [robot_id])
    return ["--secure", directory]


def run(args, scenario, robot_id: str = "demo") -> tuple[int, list[dict] | None]:
    """Start both agents, run ``scenario``; (exit code, the figures of the runs done: all of them, or,
    if the controller failed, those before the failure, None if none)."""
    endpoint = f"{'tls' if args.secure else 'tcp'}/127.0.0.1:{free_port()}"
    secure = _certificates(args.secure, robot_id) if args.secure else []
    level = "info" if getattr(args, "verbose", False) else "warning"  # the table and nothing else, unless amiss
    hil = [sys.executable, "-m", "hil.cli", "--log-level", level]
    if getattr(args, "log_file", None):
        hil += ["--log-file", args.log_file]
    robot = subprocess.Popen([*hil, "robot", "--id", robot_id, "--listen", endpoint,
                              "--runs", str(len(scenario.runs)), *secure], stdin=subprocess.DEVNULL)
    ctrl = subprocess.Popen([*hil, "controller", "--id", robot_id, "--scenario", args.scenario,
                             "--connect", endpoint, "--json", *_forwarded(args), *secure],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)
    try:
        out, _ = ctrl.communicate()
    finally:
        for agent, patience in ((ctrl, 0.0), (robot, 10 if ctrl.returncode == 0 else 0.1)):
            common.end_process(agent, patience)  # the controller through its finally blocks: its recorder stops too
    if ctrl.returncode != 0:
        print(f"hil demo: the controller agent failed (exit {ctrl.returncode})", file=sys.stderr)
        try:  # the runs done before the failure, if it printed them
            completed = json.loads(out)["runs"] if out.strip() else None
        except (json.JSONDecodeError, KeyError, TypeError):
            completed = None
        return ctrl.returncode, completed
    return 0, json.loads(out)["runs"]

