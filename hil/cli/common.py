"""What every ``hil`` command shares: argument types (a bad value exits 2 naming it), the shared
option groups (a robot's id, a scenario's run options, the Zenoh options with each role's default
endpoint), and the printing of figures."""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import tomllib

from hil.errors import ConfigError
from hil.protocol import keys
from hil.protocol.descriptor import CLOCKS, MODES
from hil.transport import zenoh_session

HEADLINE = "ch5-lemniscate"
LOCAL = f"tcp/127.0.0.1:{zenoh_session.DEFAULT_PORT}"


def zetas(text: str) -> list[float]:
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


def non_negative(text: str, noun: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a {noun}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite {noun} >= 0")
    return value


def seconds(text: str) -> float:
    return non_negative(text, "number of seconds")


class Assignment(tuple):
    """(key, value) of a ``--set KEY=VALUE``, remembering the text it came from."""

    text: str


def assignment(text: str) -> Assignment:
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


def robot_id(text: str) -> str:
    from hil.protocol import keys

    if not keys.valid_id(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a robot id (letters, digits, '-' and '_')")
    return text


def robot_url(text: str) -> str:
    from robot_agent.adapters.arcos import ArcosUrl

    if text != "twin":
        try:
            ArcosUrl.parse(text)
        except ConfigError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT (a port in 1-65535)")
    return host, int(port)


def sip_cycle(text: str) -> float:
    try:
        ms = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of milliseconds") from None
    if not 1 <= ms <= 255:
        raise argparse.ArgumentTypeError(f"{text!r}: the SIP cycle is 1-255 ms (CONFIG's byte)")
    return ms / 1000.0


def accels(text: str) -> tuple[int, int, int, int]:
    parts = text.split(",")
    if len(parts) != 4 or not all(p.strip().isdigit() and int(p) <= 32767 for p in parts):
        raise argparse.ArgumentTypeError(f"{text!r} is not four whole numbers 0-32767"
                                         f" (mm/s^2, mm/s^2, deg/s^2, deg/s^2)")
    return tuple(int(p) for p in parts)  # type: ignore[return-value]


def maxima(text: str) -> tuple[int, int]:
    parts = text.split(",")
    if len(parts) != 2 or not all(p.strip().isdigit() and 1 <= int(p) <= 32767 for p in parts):
        raise argparse.ArgumentTypeError(f"{text!r} is not two whole numbers 1-32767 (mm/s, deg/s)")
    return int(parts[0]), int(parts[1])


def sigmas(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 5 or not all(math.isfinite(v) and v >= 0 for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} is not five standard deviations >= 0 "
                                         f"(x [m], y [m], theta [rad], v [m/s], w [rad/s])")
    return values


def whole(text: str) -> int:
    if not text.strip().isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 0")
    return int(text)


def count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def positive_seconds(text: str) -> float:
    value = seconds(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a number of seconds > 0")
    return value


def zeta(text: str) -> float:
    if "," in text:
        raise argparse.ArgumentTypeError(f"zeta {text!r}: give one value")
    return zetas(text)[0]


def margin(text: str) -> str | float:
    return text if text == "auto" else non_negative(text, "number")


def netem_spec(text: str) -> str:
    from netem import SpecError, parse

    try:
        parse(text)
    except SpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def agents(text: str) -> list[str]:
    ids = [a.strip() for a in text.split(",")]
    if not all(a == keys.LEADER_ID or keys.follower_number(a) is not None for a in ids):
        raise argparse.ArgumentTypeError(f"{text!r}: agents are leader, f1, f2, ... (comma-separated)")
    if len(set(ids)) != len(ids):
        raise argparse.ArgumentTypeError(f"{text!r} names an agent twice")
    return ids


def fleet_host(text: str) -> list[str]:
    """A fleet host's agents as key ids, ``FLEET:AGENTS`` (``fleet:leader,f1``) -> fleet-leader, fleet-f1."""
    fleet, sep, rest = text.partition(":")
    if not sep or not fleet:
        raise argparse.ArgumentTypeError(f"{text!r}: a fleet host is FLEET:AGENTS, e.g. fleet:leader,f1")
    return [f"{robot_id(fleet)}-{a}" for a in agents(rest)]


def port(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (1-65535)")
    return int(text)




def robot_id_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--id", type=robot_id, default="r1", help="the robot's id, the namespace of its keys (default r1)")


def zenoh_client(p: argparse.ArgumentParser, role: str = "operator", acl: bool = False) -> None:
    """The Zenoh options of a program that connects to the agents (default: the local robot agent's),
    presenting ``role``'s certificate under ``--secure``, enforcing the access control if ``acl``."""
    zenoh_session.add_arguments(p, connect=[LOCAL], role=role, acl=acl)


def zenoh_server(p: argparse.ArgumentParser) -> None:
    """The Zenoh options of the robot agent, which the others connect to (default: it listens
    locally) and which enforces the access control under ``--secure``."""
    zenoh_session.add_arguments(p, listen=[LOCAL], role="robot-{id}", guarded=True)


def run_options(p: argparse.ArgumentParser, modes: tuple[str, ...] = MODES) -> None:
    """The options that select and change a scenario's runs (hil sim, controller, demo, fleet)."""
    p.add_argument("--mode", choices=modes, help="keep the runs of this mode and the tt baseline")
    p.add_argument("--zeta", type=zetas, help="trigger parameter(s), comma-separated, each in (0, 1)")
    p.add_argument("--delay-sc", type=seconds, metavar="S", help="robot-to-controller delay [s]")
    p.add_argument("--delay-ca", type=seconds, metavar="S", help="controller-to-robot delay [s]")
    p.add_argument("--netem-sc", metavar="SPEC", help='robot-to-controller impairments, as tc netem writes them, '
                   'e.g. "delay 100ms 10ms loss 1%%" (docs/netem.md); it replaces the scenario\'s delay_sc')
    p.add_argument("--netem-ca", metavar="SPEC", help="controller-to-robot impairments (as --netem-sc)")
    p.add_argument("--set", type=assignment, action="append", default=[], metavar="KEY=VALUE",
                   help="override a run key in every run, e.g. T=30 or gains.c2=[4,4] (docs/scenarios.md)")
    p.add_argument("--seed", type=int, help="seed of every random source")


def clock_option(p: argparse.ArgumentParser, default: str | None = None) -> None:
    p.add_argument("--clock", choices=CLOCKS, default=default,
                   help="the runs' clock (default: " + (default or "the scenario's") + ")")


def timeout_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--timeout", type=positive_seconds, default=10.0, metavar="S", help=what + " (default 10)")


def json_option(p: argparse.ArgumentParser, what: str = 'print {"runs": [...]} instead of the table') -> None:
    p.add_argument("--json", action="store_true", help=what)


def finite(obj):
    """JSON has no NaN: write it as null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [finite(v) for v in obj]
    return obj


def print_json(obj) -> None:
    print(json.dumps(finite(obj), indent=2))


def make_directory(path: str) -> None:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--plots {path!r}: cannot create the directory ({exc.strerror})") from None


def fail(args: argparse.Namespace, why: object, command: str | None = None) -> int:
    """A run that could not be done (not a bad value): say why, exit 1."""
    print(f"hil {command or args.command}: {why}", file=sys.stderr)
    return 1


def quiet_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar (shown on a terminal's stderr)")


def progress(total: int, unit: str, quiet: bool):
    """A progress bar (tqdm) of ``total`` items on stderr, shown only when stderr is a terminal and
    not ``quiet``; a context manager whose ``update(1)`` marks an item done."""
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, file=sys.stderr, disable=quiet or not sys.stderr.isatty(), leave=False,
                dynamic_ncols=True)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def end_process(proc: subprocess.Popen, patience: float) -> None:
    """Wait ``patience`` [s] for ``proc`` to end, then SIGTERM it (as Ctrl-C would), then SIGKILL it
    if it has not ended 10 s later."""
    try:
        proc.wait(timeout=patience)
    except subprocess.TimeoutExpired:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def robot_scenario(args: argparse.Namespace, name: str):
    """A robot scenario with the command line's changes applied (--set, --delay-*, --netem-*, --seed,
    --clock, --mode, --zeta), validated."""
    from hil import scenarios

    overrides = list(args.set)
    for key in ("delay_sc", "delay_ca", "netem_sc", "netem_ca", "seed", "clock"):
        value = getattr(args, key, None)
        if value is not None:
            overrides.append((key, value))
    scenario = scenarios.load(name, overrides, mode=args.mode, zetas=args.zeta, kinds=[scenarios.ROBOT])
    if args.mode and args.mode != "tt" and not any(s.mode == args.mode for s in scenario.runs):
        raise ConfigError(f"scenario {scenario.name!r} has no run of mode {args.mode!r}")
    return scenario


def print_figures(args: argparse.Namespace, scenario, figures: list[dict], table=None) -> None:
    """A scenario's figures as JSON (``--json``, with the thesis's) or as its table."""
    if args.json:
        print_json({"runs": [{**f, "thesis": t} for f, t in zip(figures, scenario.thesis)]})
        return
    if table is None:
        from hil.mobile.report import table
    print(table(scenario, figures))
