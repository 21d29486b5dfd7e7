"""The ``hil`` command line. Bad arguments or configuration exit with code 2 and name the value."""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import signal
import sys
import tomllib
from typing import Sequence

from hil import scenarios, zenoh_session
from hil.descriptor import ConfigError

HEADLINE = "ch5-lemniscate"


def _zetas(text: str) -> list[float]:
    out = []
    for part in text.split(","):
        try:
            z = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"zeta {part!r} is not a number") from None
        if not 0.0 < z < 1.0:
            raise argparse.ArgumentTypeError(f"zeta {part!r} must be in (0, 1)")
        out.append(z)
    return out


def _non_negative(text: str, noun: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a {noun}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite {noun} >= 0")
    return value


def _seconds(text: str) -> float:
    return _non_negative(text, "number of seconds")


class Assignment(tuple):
    """(key, value) of a ``--set KEY=VALUE``, remembering the text it came from."""

    text: str


def _assignment(text: str) -> Assignment:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"{text!r} is not of the form key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word, e.g. mode=ca
    out = Assignment((key.strip(), value))
    out.text = text
    return out


def _robot_id(text: str) -> str:
    from hil import keys

    if not keys.valid_id(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a robot id (letters, digits, '-' and '_')")
    return text


def _robot(text: str) -> str:
    from robot_agent.adapters.arcos import ArcosUrl

    if text != "twin":
        try:
            ArcosUrl.parse(text)
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT (a port in 1-65535)")
    return host, int(port)


def _sip_cycle(text: str) -> float:
    try:
        ms = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of milliseconds") from None
    if not 1 <= ms <= 255:
        raise argparse.ArgumentTypeError(f"{text!r}: the SIP cycle is 1-255 ms (CONFIG's byte)")
    return ms / 1000.0


def _accels(text: str) -> tuple[int, int, int, int]:
    parts = text.split(",")
    if len(parts) != 4 or not all(p.strip().isdigit() and int(p) <= 32767 for p in parts):
        raise argparse.ArgumentTypeError(f"{text!r} is not four whole numbers 0-32767 (mm/s^2, mm/s^2, deg/s^2, deg/s^2)")
    return tuple(int(p) for p in parts)  # type: ignore[return-value]


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def _positive_seconds(text: str) -> float:
    value = _seconds(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a number of seconds > 0")
    return value


def _zeta(text: str) -> float:
    if "," in text:
        raise argparse.ArgumentTypeError(f"zeta {text!r}: give one value")
    return _zetas(text)[0]


def _margin(text: str) -> str | float:
    return text if text == "auto" else _non_negative(text, "number")


def _netem_spec(text: str) -> str:
    from netem import parse

    try:
        parse(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _run_options(p: argparse.ArgumentParser) -> None:
    """The options that select and change a scenario's runs (hil sim, controller, demo)."""
    p.add_argument("--mode", choices=("tt", "ca", "sc"), help="keep the runs of this mode and the tt baseline")
    p.add_argument("--zeta", type=_zetas, help="trigger parameter(s), comma-separated, each in (0, 1)")
    p.add_argument("--delay-sc", type=_seconds, metavar="S", help="robot-to-controller delay [s]")
    p.add_argument("--delay-ca", type=_seconds, metavar="S", help="controller-to-robot delay [s]")
    p.add_argument("--netem-sc", metavar="SPEC", help='robot-to-controller impairments, as tc netem writes them, '
                   'e.g. "delay 100ms 10ms loss 1%%" (docs/netem.md)')
    p.add_argument("--netem-ca", metavar="SPEC", help="controller-to-robot impairments (as --netem-sc)")
    p.add_argument("--set", type=_assignment, action="append", default=[], metavar="KEY=VALUE",
                   help="override a run key in every run, e.g. T=30 or gains.c2=[4,4] (docs/scenarios.md)")
    p.add_argument("--seed", type=int, help="seed of every random source")
    p.add_argument("--json", action="store_true", help='print {"runs": [...]} instead of the table')


def _agents(text: str) -> list[str]:
    ids = [a.strip() for a in text.split(",")]
    if not all(a == "leader" or (a[:1] == "f" and a[1:].isdigit() and int(a[1:]) >= 1) for a in ids):
        raise argparse.ArgumentTypeError(f"{text!r}: agents are leader, f1, f2, ... (comma-separated)")
    if len(set(ids)) != len(ids):
        raise argparse.ArgumentTypeError(f"{text!r} names an agent twice")
    return ids


def _port(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (1-65535)")
    return int(text)


def _fleet_options(p: argparse.ArgumentParser) -> None:
    """The options that choose and change a fleet scenario's runs (as hil sim's)."""
    p.add_argument("--fleet", type=_robot_id, default="fleet", help="the fleet's id, the prefix of its agents' keys")
    p.add_argument("--mode", choices=("tt", "ca"), help="keep the runs of this mode and the tt baseline")
    p.add_argument("--zeta", type=_zetas, help="trigger parameter(s), comma-separated, each in (0, 1)")
    p.add_argument("--set", type=_assignment, action="append", default=[], metavar="KEY=VALUE",
                   help="change a run key in every run (TOML value), e.g. --set netem='\"loss 10%%\"'")
    p.add_argument("--seed", type=int, help="seed of every link's random streams")
    p.add_argument("--timeout", type=_positive_seconds, default=10.0, metavar="S",
                   help="give up when an agent is silent this long (default 10)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil", description="Networked event-triggered control of mobile robots.")
    sub = parser.add_subparsers(dest="command", required=True)

    ls = sub.add_parser("scenarios", help="list the shipped scenarios")
    ls.add_argument("--json", action="store_true", help="print them as JSON")

    sim = sub.add_parser("sim", help="run a scenario in-process and print its figures")
    sim.add_argument("scenario", help="a shipped scenario's name or a TOML file")
    _run_options(sim)
    sim.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")

    robot = sub.add_parser("robot", help="the robot agent: serve runs over Zenoh")
    robot.add_argument("--id", type=_robot_id, default="r1", help="the robot's id, the namespace of its keys (default r1)")
    robot.add_argument("--robot", type=_robot, default="twin", metavar="ROBOT",
                       help="twin (in-process, default), arcos+tcp://HOST[:PORT] (MobileSim, hil twin, a "
                       "serial bridge) or arcos+serial:///dev/ttyUSB0[?baud=9600] (docs/arcos.md)")
    robot.add_argument("--give-up", type=_positive_seconds, default=30.0, metavar="S",
                       help="exit non-zero when a controller lost mid-run is not back within S seconds")
    robot.add_argument("--runs", type=_count, help="exit after this many runs (default: serve until stopped)")
    robot.add_argument("--timeout", type=_positive_seconds, default=10.0, metavar="S",
                       help="in lockstep, a controller silent for S seconds is lost")
    robot.add_argument("--safety-timeout", type=_positive_seconds, default=0.5, metavar="S",
                       help="in real time, halt the robot when nothing (command or heartbeat) has come from "
                       "the controller for S seconds (default 0.5)")
    zenoh_session.add_arguments(robot, listen=[f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"])

    twin = sub.add_parser("twin", help="serve the PatrolBot twin over ARCOS on TCP, as MobileSim does")
    twin.add_argument("--listen", type=_host_port, default=("127.0.0.1", 8101), metavar="HOST:PORT",
                      help="where to listen (default 127.0.0.1:8101)")
    twin.add_argument("--sip-cycle", type=_sip_cycle, default=0.1, metavar="MS",
                      help="SIP period in ms (default 100)")
    twin.add_argument("--watchdog", type=_positive_seconds, default=2.0, metavar="S",
                      help="stop the robot S seconds after the last client packet (default 2)")
    twin.add_argument("--uncertain", action="store_true", help="time-varying parameters (section 5.3.3)")
    twin.add_argument("--accel", type=_accels, metavar="A,D,RA,RD",
                      help="the accelerations every session starts with, as CONFIG reports them: TransAccel, "
                      "TransDecel [mm/s^2], RotAccel, RotDecel [deg/s^2]; 0: none (default: the PatrolBot's "
                      "300,300,100,100)")

    ctrl = sub.add_parser("controller", help="the controller agent: run a scenario against a robot agent")
    ctrl.add_argument("--id", type=_robot_id, default="r1", help="the robot's id (default r1)")
    ctrl.add_argument("--scenario", required=True, help="a shipped scenario's name or a TOML file")
    ctrl.add_argument("--clock", choices=("lockstep", "realtime"), help="the run's clock (default: the scenario's)")
    _run_options(ctrl)
    ctrl.add_argument("--timeout", type=_positive_seconds, default=10.0, metavar="S",
                      help="give up when the robot does not appear or stops answering for S seconds")
    zenoh_session.add_arguments(ctrl, connect=[f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"])

    channel = sub.add_parser("channel", help="read or switch a running pair's channel configuration")
    csub = channel.add_subparsers(dest="action", required=True)
    show = csub.add_parser("show", help="both agents' configuration version and channel settings")
    show.add_argument("--id", type=_robot_id, default="r1", help="the robot's id (default r1)")
    show.add_argument("--json", action="store_true", help="print the agents' answers as JSON")
    zenoh_session.add_arguments(show, connect=[f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"])
    cset = csub.add_parser("set", help="switch the configuration on both agents at one step boundary")
    cset.add_argument("--id", type=_robot_id, default="r1", help="the robot's id (default r1)")
    cset.add_argument("--mode", choices=("tt", "ca", "sc"), help="channel mode")
    cset.add_argument("--zeta", type=_zeta, help="trigger parameter, in (0, 1)")
    cset.add_argument("--trigger-form", choices=("thesis", "space", "dynamic"),
                      help="the triggers' form (docs/robust-triggering.md)")
    cset.add_argument("--trigger-margin", type=_margin, metavar="M", help='the robust forms\' margin: "auto" or a number >= 0')
    cset.add_argument("--compensation", choices=("none", "eta", "predictor"), help="delay compensation")
    cset.add_argument("--netem-sc", type=_netem_spec, metavar="SPEC", help='robot-to-controller impairments, '
                      'e.g. "delay 100ms loss 1%%" ("" for none)')
    cset.add_argument("--netem-ca", type=_netem_spec, metavar="SPEC", help="controller-to-robot impairments")
    cset.add_argument("--delay-sc", type=_seconds, metavar="S", help="robot-to-controller delay [s]")
    cset.add_argument("--delay-ca", type=_seconds, metavar="S", help="controller-to-robot delay [s]")
    cset.add_argument("--json", action="store_true", help="print the outcome as JSON")
    zenoh_session.add_arguments(cset, connect=[f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"])

    status = sub.add_parser("status", help="the agents that are up: clock, mode, version, step, last figures")
    status.add_argument("--json", action="store_true", help="print them as JSON")
    zenoh_session.add_arguments(status, connect=[f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"])

    estop = sub.add_parser("estop", help="stop the robot now (zero velocity; its run ends; no run starts until "
                           "--release)")
    estop.add_argument("--id", type=_robot_id, default="r1", help="the robot's id (default r1)")
    estop.add_argument("--release", action="store_true", help="release the e-stop: the robot agent serves runs again")
    zenoh_session.add_arguments(estop, connect=[f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"])

    fleet = sub.add_parser("fleet", help="a chapter-6 fleet over Zenoh: host its agents, or launch it on localhost")
    fsub = fleet.add_subparsers(dest="fleet_command", required=True)
    frun = fsub.add_parser("run", help="run a fleet scenario over Zenoh on localhost, one process per agent "
                                       "or --processes K, and print its figures")
    frun.add_argument("scenario", help="a shipped fleet scenario's name or a TOML file")
    frun.add_argument("--processes", type=_count, metavar="K",
                      help="host the agents in K processes (default: one process per agent)")
    frun.add_argument("--port", type=_port, default=7460, metavar="PORT",
                      help="the launcher's router listens on tcp/127.0.0.1:PORT (default 7460)")
    _fleet_options(frun)
    frun.add_argument("--json", action="store_true", help='print {"runs": [...]} instead of the table')
    fhost = fsub.add_parser("host", help="run some agents of a fleet scenario (every run) over Zenoh")
    fhost.add_argument("scenario", help="a shipped fleet scenario's name or a TOML file")
    fhost.add_argument("--agents", type=_agents, required=True, metavar="IDS",
                       help="comma-separated agent ids: leader, f1, f2, ...")
    _fleet_options(fhost)
    zenoh_session.add_arguments(fhost, connect=[f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"])

    router = sub.add_parser("router", help="a Zenoh router for agents that cannot reach each other directly")
    zenoh_session.add_arguments(router, listen=[f"tcp/0.0.0.0:{zenoh_session.DEFAULT_PORT}"], modes=())

    demo = sub.add_parser("demo", help="start a twin robot agent and a controller agent on localhost and run")
    demo.add_argument("--scenario", default=HEADLINE, help=f"scenario (default {HEADLINE})")
    demo.add_argument("--clock", choices=("lockstep", "realtime"), default="lockstep")
    _run_options(demo)
    demo.add_argument("--timeout", type=_positive_seconds, default=10.0, metavar="S",
                      help="the agents' timeout for each other [s]")
    return parser


def _finite(obj):
    """JSON has no NaN: write it as null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj


def _make_directory(path: str) -> None:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--plots {path!r}: cannot create the directory ({exc.strerror})") from None


def cmd_scenarios(args) -> int:
    from hil.strict_feedback import benchmark

    rows = []
    for name in scenarios.available():
        origin, data = scenarios.read(name)
        if benchmark.is_benchmark(data):
            sc = benchmark.load(origin, data)
        elif data.get("kind") == scenarios.FLEET:
            from hil.consensus import scenario as fleet_scenario

            sc = fleet_scenario.load(origin, data)
        else:
            sc = scenarios.load(name)
        rows.append({"name": name, "title": sc.title, "source": sc.source, "runs": len(sc.runs)})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        width = max(len(r["name"]) for r in rows)
        for r in rows:
            print(f"{r['name'].ljust(width)}  {r['title']} ({r['source']}; {r['runs']} runs)")
    return 0


def _scenario(args, name: str):
    """The scenario with the command line's overrides applied, validated."""
    overrides = list(args.set)
    for key, value in (("delay_sc", args.delay_sc), ("delay_ca", args.delay_ca), ("netem_sc", args.netem_sc),
                       ("netem_ca", args.netem_ca), ("seed", args.seed), ("clock", getattr(args, "clock", None))):
        if value is not None:
            overrides.append((key, value))
    scenario = scenarios.load(name, overrides, mode=args.mode, zetas=args.zeta)
    if args.mode and args.mode != "tt" and not any(s.descriptor.mode == args.mode for s in scenario.runs):
        raise ConfigError(f"scenario {scenario.name!r} has no run of mode {args.mode!r}")
    return scenario


def _print_figures(args, scenario, figures: list[dict]) -> None:
    from hil import report

    if args.json:
        runs = [{**fig, "thesis": spec.thesis} for fig, spec in zip(figures, scenario.runs)]
        print(json.dumps(_finite({"runs": runs}), indent=2))
    else:
        print(report.table(scenario, figures))


def cmd_sim(args) -> int:
    from hil import sim
    from hil.strict_feedback import benchmark

    origin, data = scenarios.read(args.scenario)
    if benchmark.is_benchmark(data):
        return _sim_benchmark(args, origin, data)
    if data.get("kind") == scenarios.FLEET:
        return _sim_fleet(args, origin, data)
    scenario = _scenario(args, args.scenario)
    if args.plots:
        _make_directory(args.plots)
    results = [sim.run(spec.descriptor) for spec in scenario.runs]
    _print_figures(args, scenario, [r.figures for r in results])
    if args.plots:
        from hil import plots

        for path in plots.write(results, args.plots, scenario.name):
            print(f"wrote {path}", file=sys.stderr)
    return 0


# the options of hil sim that a strict-feedback benchmark has no use for: it has no robot channels or netem
NOT_FOR_BENCHMARKS = ("mode", "delay_sc", "delay_ca", "netem_sc", "netem_ca")


def _sim_benchmark(args, origin: str, data: dict) -> int:
    """hil sim on a chapter-2 or -3 benchmark: its runs in-process, Table 2.1's layout."""
    from hil.strict_feedback import benchmark
    from hil.strict_feedback import report as bench_report

    for option in NOT_FOR_BENCHMARKS:
        if getattr(args, option) is not None:
            raise ConfigError(f"--{option.replace('_', '-')} does not apply to {origin!r}, a strict-feedback benchmark"
                              f" (its delays are the runs' tau; use --set tau=S)")
    seed = [("seed", args.seed)] if args.seed is not None else []  # of the measurement noise (sensor_noise)
    bench = benchmark.load(origin, data, list(args.set) + seed, args.zeta)
    if args.plots:
        _make_directory(args.plots)
    results = [benchmark.simulate_run(run) for run in bench.runs]
    return _emit(args, bench, results, bench_report.table, "hil.strict_feedback.plots")


def _emit(args, scenario, results: list, table, plots: str) -> int:
    """Print a benchmark's or a fleet's runs (JSON, or ``table(scenario, figures)``) and write
    the figures of module ``plots`` when --plots asks."""
    figures = [r.figures for r in results]
    if args.json:
        print(json.dumps(_finite({"runs": [{**f, "thesis": t} for f, t in zip(figures, scenario.thesis)]}), indent=2))
    else:
        print(table(scenario, figures))
    if args.plots:
        import importlib

        for path in importlib.import_module(plots).write(results, args.plots, scenario.name):
            print(f"wrote {path}", file=sys.stderr)
    return 0


def _fleet(args, origin: str, data: dict):
    """A fleet scenario with the command line's changes: --set, --zeta, --seed, --mode."""
    from hil.consensus import scenario as fleet_scenario

    for option in ("delay_sc", "delay_ca", "netem_sc", "netem_ca"):
        if getattr(args, option, None) is not None:
            raise ConfigError(f"--{option.replace('_', '-')} does not apply to {origin!r}, a fleet: its links are set"
                              f" with --set netem=SPEC (every link) and its input delay with --set tau=S")
    fleet = fleet_scenario.load(origin, data, args.set, args.zeta, seed=args.seed)
    if args.mode:
        if args.mode == "sc" or not any(r.mode == args.mode for r in fleet.runs):
            raise ConfigError(f"scenario {fleet.name!r} has no run of mode {args.mode!r}")
        keep = [i for i, r in enumerate(fleet.runs) if r.mode in (args.mode, "tt")]
        fleet.runs, fleet.thesis = [fleet.runs[i] for i in keep], [fleet.thesis[i] for i in keep]
    return fleet


def _sim_fleet(args, origin: str, data: dict) -> int:
    """hil sim on a chapter-6 fleet: its runs in-process, Tables 6.1 / 6.2's layout."""
    from hil.consensus import fleet as fleet_sim
    from hil.consensus import report as fleet_report

    fleet = _fleet(args, origin, data)
    if args.plots:
        _make_directory(args.plots)
    results = [fleet_sim.simulate(run) for run in fleet.runs]
    return _emit(args, fleet, results, fleet_report.table, "hil.consensus.plots")


def cmd_fleet(args) -> int:
    import zenoh

    from hil.consensus import process

    origin, data = scenarios.read(args.scenario)
    if data.get("kind") != scenarios.FLEET:
        raise ConfigError(f"scenario {origin!r} is not a fleet (kind = \"consensus\")")
    fleet = _fleet(args, origin, data)
    if args.fleet_command == "host":
        unknown = [a for a in args.agents if a not in process.agent_ids(fleet.runs[0])]
        if unknown:
            raise ConfigError(f"--agents: {', '.join(unknown)} not in the fleet of {fleet.name!r}")
        return process.host(zenoh_session.config(args), args.fleet, fleet.runs, args.agents, args.timeout)
    host_args = [args.scenario, *(x for a in args.set for x in ("--set", a.text))]
    for option in ("mode", "seed"):
        if getattr(args, option) is not None:
            host_args += [f"--{option}", str(getattr(args, option))]
    if args.zeta:
        host_args += ["--zeta", ",".join(repr(z) for z in args.zeta)]
    try:
        figures = process.launch(zenoh.Config(), f"tcp/127.0.0.1:{args.port}", args.fleet, fleet.runs, host_args,
                                 args.processes, args.timeout)
    except (process.FleetFailed, zenoh_session.SessionUnavailable) as exc:
        print(f"hil fleet run: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(_finite({"runs": [{**f, "thesis": t} for f, t in zip(figures, fleet.thesis)]}), indent=2))
    else:
        from hil.consensus import report as fleet_report

        print(fleet_report.table(fleet, figures))
    return 0


def cmd_robot(args) -> int:
    from robot_agent import process

    from robot_agent.adapters.arcos import ArcosError

    try:
        return process.main(zenoh_session.config(args), args.id, args.robot, args.give_up, args.runs, args.timeout,
                            args.safety_timeout)
    except (zenoh_session.SessionUnavailable, ArcosError) as exc:
        print(f"hil robot: {exc}", file=sys.stderr)
        return 1


def cmd_twin(args) -> int:
    from robot_agent.arcos import server

    try:
        listener = server.listen(args.listen)
    except OSError as exc:
        print(f"hil twin: cannot listen on {args.listen[0]}:{args.listen[1]}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    return server.main(listener, args.sip_cycle, args.watchdog, args.uncertain, args.accel)


def cmd_controller(args) -> int:
    from controller_agent import process

    scenario = _scenario(args, args.scenario)
    conf = zenoh_session.config(args)
    try:
        figures = process.main(conf, args.id, [s.descriptor for s in scenario.runs], args.timeout)
    except process.RunFailed as exc:
        print(f"hil controller: {exc}", file=sys.stderr)
        return 1
    _print_figures(args, scenario, figures)
    return 0


def cmd_demo(args) -> int:
    from hil import demo

    scenario = _scenario(args, args.scenario)
    code, figures = demo.run(args, scenario)
    if figures is not None:
        _print_figures(args, scenario, figures)
    return code


def _console(args, command):
    """Open a session for an operator command, run command(session); ConsoleError exits 1."""
    from hil import console
    from hil.zenoh_session import SessionUnavailable, close_session, open_session

    conf = zenoh_session.config(args)
    if json.loads(conf.get_json("transport/unicast/open_timeout")) == 10000:  # Zenoh's default
        conf.insert_json5("transport/unicast/open_timeout", "1500")  # a frozen agent: fail in 1.5 s, not 10
    try:
        session = open_session(conf, 0.0)
    except SessionUnavailable as exc:
        print(f"hil {args.command}: {exc}", file=sys.stderr)
        return 1
    try:
        return command(session)
    except console.ConsoleError as exc:
        print(f"hil {args.command}: {exc}", file=sys.stderr)
        return 1
    finally:
        close_session(session)


def cmd_channel(args) -> int:
    from hil import console

    if args.action == "show":
        def show(session):
            agents = console.read(session, args.id)
            print(json.dumps(_finite({"id": args.id, "agents": agents}), indent=2) if args.json
                  else console.format_agents(agents))
            return 0
        return _console(args, show)
    from hil.descriptor import CHANNEL_FIELDS

    changes = {k: getattr(args, k) for k in CHANNEL_FIELDS if getattr(args, k) is not None}
    if not changes:
        raise ConfigError("nothing to change: give --mode, --zeta, --trigger-form, --trigger-margin, --compensation, "
                          "--netem-sc, --netem-ca, --delay-sc or --delay-ca")

    def switch(session):
        result = console.change(session, args.id, changes)
        if args.json:
            print(json.dumps(_finite(result), indent=2))
        else:
            settings = " ".join(f"{k}={v!r}" for k, v in changes.items())
            print(f"robot {args.id}: version {result['version']} in force on both agents from step "
                  f"{result['step']} (t = {result['t']:.3f} s): {settings}")
        return 0
    return _console(args, switch)


def cmd_status(args) -> int:
    from hil import console

    def status(session):
        agents = console.status(session)
        if args.json:
            print(json.dumps(_finite({"agents": agents}), indent=2))
        else:
            print(console.format_agents(agents) if agents else "no agent is up (that this host can reach)")
        return 0
    return _console(args, status)


def cmd_estop(args) -> int:
    import socket

    from hil import console

    def stop(session):
        answer = console.estop(session, args.id, f"hil estop on {socket.gethostname()}", args.release)
        print(f"robot {args.id}: {answer.get('message')}")
        return 0 if answer.get("ok") else 1
    return _console(args, stop)


def cmd_router(args) -> int:
    from hil import router

    try:
        return router.main(zenoh_session.config(args))
    except zenoh_session.SessionUnavailable as exc:
        print(f"hil router: {exc}", file=sys.stderr)
        return 1


def _exit_on_sigterm() -> None:
    """SIGTERM ends an agent as Ctrl-C does: through its finally blocks, closing the Zenoh session."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command in ("robot", "controller", "demo", "twin", "router", "fleet"):
        _exit_on_sigterm()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        commands = {"scenarios": cmd_scenarios, "sim": cmd_sim, "robot": cmd_robot, "twin": cmd_twin,
                    "controller": cmd_controller, "demo": cmd_demo, "channel": cmd_channel, "status": cmd_status,
                    "estop": cmd_estop, "router": cmd_router, "fleet": cmd_fleet}
        return commands[args.command](args)
    except KeyboardInterrupt:
        print(f"hil {args.command}: interrupted", file=sys.stderr)
        return 130
    except ConfigError as exc:
        print(f"hil {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
