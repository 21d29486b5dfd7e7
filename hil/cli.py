"""The ``hil`` command line. Bad arguments or configuration exit with code 2 and name the value."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tomllib
from typing import Any, Sequence

from hil import scenarios
from hil.descriptor import ConfigError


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


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number of seconds >= 0")
    return value


def _assignment(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"{text!r} is not of the form key=value")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word, e.g. mode=ca
    return key.strip(), value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hil", description="Networked event-triggered control of mobile robots.")
    sub = parser.add_subparsers(dest="command", required=True)

    ls = sub.add_parser("scenarios", help="list the shipped scenarios")
    ls.add_argument("--json", action="store_true", help="print them as JSON")

    sim = sub.add_parser("sim", help="run a scenario in-process and print its figures")
    sim.add_argument("scenario", help="a shipped scenario's name or a TOML file")
    sim.add_argument("--mode", choices=("tt", "ca", "sc"), help="keep the runs of this mode and the tt baseline")
    sim.add_argument("--zeta", type=_zetas, help="trigger parameter(s), comma-separated, each in (0, 1)")
    sim.add_argument("--delay-sc", type=_seconds, metavar="S", help="robot-to-controller delay [s]")
    sim.add_argument("--delay-ca", type=_seconds, metavar="S", help="controller-to-robot delay [s]")
    sim.add_argument("--set", type=_assignment, action="append", default=[], metavar="KEY=VALUE",
                     help="override a run key in every run, e.g. T=30 or gains.c2=[4,4] (docs/scenarios.md)")
    sim.add_argument("--seed", type=int, help="seed of every random source")
    sim.add_argument("--json", action="store_true", help='print {"runs": [...]} instead of the table')
    sim.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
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
    rows = []
    for name in scenarios.available():
        sc = scenarios.load(name)
        rows.append({"name": name, "title": sc.title, "source": sc.source, "runs": len(sc.runs)})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        width = max(len(r["name"]) for r in rows)
        for r in rows:
            print(f"{r['name'].ljust(width)}  {r['title']} ({r['source']}; {r['runs']} runs)")
    return 0


def cmd_sim(args) -> int:
    from hil import report, sim

    overrides = list(args.set)
    for key, value in (("delay_sc", args.delay_sc), ("delay_ca", args.delay_ca), ("seed", args.seed)):
        if value is not None:
            overrides.append((key, value))
    scenario = scenarios.load(args.scenario, overrides, mode=args.mode, zetas=args.zeta)
    if args.mode and args.mode != "tt" and not any(s.descriptor.mode == args.mode for s in scenario.runs):
        raise ConfigError(f"scenario {scenario.name!r} has no run of mode {args.mode!r}")
    if args.plots:
        _make_directory(args.plots)
    results = [sim.run(spec.descriptor) for spec in scenario.runs]
    figures = [r.figures for r in results]
    if args.json:
        runs = [{**fig, "thesis": spec.thesis} for fig, spec in zip(figures, scenario.runs)]
        print(json.dumps(_finite({"runs": runs}), indent=2))
    else:
        print(report.table(scenario, figures))
    if args.plots:
        from hil import plots

        for path in plots.write(results, args.plots, scenario.name):
            print(f"wrote {path}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return {"scenarios": cmd_scenarios, "sim": cmd_sim}[args.command](args)
    except ConfigError as exc:
        print(f"hil {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
