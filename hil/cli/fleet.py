"""``hil fleet host`` and ``hil fleet run``: a chapter-6 fleet over Zenoh."""

from __future__ import annotations

import argparse
from typing import get_args

from hil import scenarios
from hil.cli import common, record
from hil.consensus.fleet import Mode
from hil.errors import ConfigError


def register(sub) -> None:
    fleet = sub.add_parser("fleet", help="a chapter-6 fleet over Zenoh: host its agents, or launch it on localhost")
    fsub = fleet.add_subparsers(dest="fleet_command", required=True)
    frun = fsub.add_parser("run", help="run a fleet scenario over Zenoh on localhost, one process per agent "
                                       "or --processes K, and print its figures")
    frun.add_argument("scenario", help="a shipped fleet scenario's name or a TOML file")
    frun.add_argument("--processes", type=common.count, metavar="K",
                      help="host the agents in K processes (default: one process per agent)")
    frun.add_argument("--port", type=common.port, default=7460, metavar="PORT",
                      help="the launcher's router listens on tcp/127.0.0.1:PORT (tls/ with --secure; default 7460)")
    frun.add_argument("--secure", metavar="DIR", help="mutual TLS and access control (docs/security.md), each host "
                      "holding its first agent's certificate from DIR, made with hil secure init if DIR does not exist")
    frun.add_argument("--auth", metavar="FILE", help="user-password authentication and access control instead, the "
                      "users of FILE (hil secure passwords)")
    _options(frun)
    common.json_option(frun)
    common.quiet_option(frun)
    record.recording_options(frun, plots=False)
    fhost = fsub.add_parser("host", help="run some agents of a fleet scenario (every run) over Zenoh")
    fhost.add_argument("scenario", help="a shipped fleet scenario's name or a TOML file")
    fhost.add_argument("--agents", type=common.agents, required=True, metavar="IDS",
                       help="comma-separated agent ids: leader, f1, f2, ...")
    _options(fhost)
    common.json_option(fhost, "print the figures of this host's followers in every run (agents, links, "
                       "dropped_messages) as one JSON object")
    common.zenoh_client(fhost, role="robot-{fleet}-{agents[0]}")
    fleet.set_defaults(func=cmd_fleet, agent=True)


def _options(p: argparse.ArgumentParser) -> None:
    """The options that choose and change a fleet scenario's runs (as hil sim's)."""
    p.add_argument("--fleet", type=common.robot_id, default="fleet",
                   help="the fleet's id, the prefix of its agents' keys")
    p.add_argument("--mode", choices=get_args(Mode), help="keep the runs of this mode and the tt baseline")
    p.add_argument("--zeta", type=common.zetas, help="trigger parameter(s), comma-separated, each in (0, 1)")
    p.add_argument("--set", type=common.assignment, action="append", default=[], metavar="KEY=VALUE",
                   help="change a run key in every run (TOML value), e.g. --set netem='\"loss 10%%\"'")
    p.add_argument("--seed", type=int, help="seed of every link's random streams")
    common.timeout_option(p, "give up when an agent is silent this long")


def overrides(args: argparse.Namespace) -> list[tuple]:
    """The run keys the command line changes: each --set (key, value), then --seed."""
    return [tuple(a) for a in args.set] + ([("seed", args.seed)] if args.seed is not None else [])


def fleet_scenario(args: argparse.Namespace):
    """A fleet scenario with the command line's changes: --set, --zeta, --seed, --mode."""
    for option in ("delay_sc", "delay_ca", "netem_sc", "netem_ca"):
        if getattr(args, option, None) is not None:
            raise ConfigError(f"--{option.replace('_', '-')} does not apply to {args.scenario!r}, a fleet: its links"
                              f" are set with --set netem=SPEC (every link) and its input delay with --set tau=S")
    fleet = scenarios.load(args.scenario, overrides(args), mode=args.mode, zetas=args.zeta,
                           kinds=[scenarios.FLEET])
    if args.mode and (args.mode == "sc" or not any(r.mode == args.mode for r in fleet.runs)):
        raise ConfigError(f"scenario {fleet.name!r} has no run of mode {args.mode!r}")
    return fleet


def cmd_fleet(args: argparse.Namespace) -> int:
    import zenoh

    from hil.consensus import process, report
    from hil.transport import zenoh_session

    fleet = fleet_scenario(args)
    if args.fleet_command == "host":
        unknown = [a for a in args.agents if a not in process.agent_ids(fleet.runs[0])]
        if unknown:
            raise ConfigError(f"--agents: {', '.join(unknown)} not in the fleet of {fleet.name!r}")
        try:
            runs = process.host(zenoh_session.config(args), args.fleet, fleet.runs, args.agents, args.timeout)
        except (process.FleetFailed, zenoh_session.SessionUnavailable) as exc:
            return common.fail(args, exc, "fleet host")
        if args.json:
            common.print_json({"runs": [{"agents": [s["agent"] for s in run.values()],
                                         "links": [x for s in run.values() for x in s["links"]],
                                         "dropped_messages": process.summed(s["dropped"] for s in run.values())}
                                        for run in runs]})
        return 0
    host_args = [args.scenario, *(x for a in args.set for x in ("--set", a.text))]
    for option in ("mode", "seed"):
        if getattr(args, option) is not None:
            host_args += [f"--{option}", str(getattr(args, option))]
    if args.zeta:
        host_args += ["--zeta", ",".join(repr(z) for z in args.zeta)]
    if record.wanted(args):
        if args.secure or args.auth:
            raise ConfigError("--record and --foxglove: a fleet's recorder has no role under --secure or --auth yet")
        record.check(args)
    conf, endpoint = zenoh.Config(), f"{'tls' if args.secure else 'tcp'}/127.0.0.1:{args.port}"
    if args.secure or args.auth:
        host_args += secured_launcher(args, conf, process.split(process.agent_ids(fleet.runs[0]), args.processes))
    recorder: list[record.Recorder] = []
    about = {"scenario": args.scenario, "overrides": overrides(args), "mode": args.mode, "zetas": args.zeta}

    def start_recorder() -> None:  # once the launcher's router is up, before the hosts
        recorder.append(record.Recorder(args, ["--fleet", args.fleet],
                                        ["--zenoh-mode", "client", "--connect", endpoint], 1))

    complete = False
    try:
        with common.progress(len(fleet.runs), "runs", args.quiet) as bar:
            figures = process.launch(conf, endpoint, args.fleet, fleet.runs, host_args, args.processes, args.timeout,
                                     lambda n: bar.update(n - bar.n), about,
                                     start_recorder if record.wanted(args) else None)
        complete = True
    except (process.FleetFailed, zenoh_session.SessionUnavailable) as exc:
        return common.fail(args, exc, "fleet run")
    finally:
        recorded = all([r.finish(complete) for r in recorder])
    common.print_figures(args, fleet, figures, report.table)
    return 0 if recorded else 1


def secured_launcher(args: argparse.Namespace, conf, groups: list[list[str]]) -> list[str]:
    """Make the launcher's router enforce the fleet's access control (each host may put only its own
    agents' keys), creating the certificate folder if missing; the hosts' security options."""
    from hil.transport import security

    hosts = [[f"{args.fleet}-{a}" for a in group] for group in groups]
    if args.secure:
        security.ensure(args.secure, [a for group in hosts for a in group])
    security.protect(conf, security.ROUTER, args.secure, args.auth, acl_ids=[], fleet_hosts=hosts)
    return ["--secure", args.secure] if args.secure else ["--auth", args.auth]
