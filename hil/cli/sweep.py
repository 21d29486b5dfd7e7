"""``hil sweep``: a chapter 4-5 scenario over a grid of trigger parameters, seeds and run keys, in parallel."""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tomllib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from hil import scenarios
from hil.cli import common
from hil.errors import ConfigError
from hil.tables import cell, grid

if TYPE_CHECKING:
    from hil.mobile import sweep


def zeta_grid(text: str) -> list[float]:
    """``A:B:N`` (N values from A to B inclusive) or ``Z,Z,...``; each in (0, 1)."""
    if ":" not in text:
        return common.zetas(text)
    parts = text.split(":")
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2]) if len(parts) == 3 else -1
    except (ValueError, IndexError):
        raise argparse.ArgumentTypeError(f"--zeta {text!r}: give A:B:N (N values from A to B) or Z,Z,...") from None
    if len(parts) != 3 or n < 1 or (n == 1 and a != b):
        raise argparse.ArgumentTypeError(f"--zeta {text!r}: give A:B:N with N >= 1 (N = 1 only when A = B)")
    values = [a + (b - a) * i / (n - 1) for i in range(n)] if n > 1 else [a]
    return common.zetas(",".join(repr(round(v, 12)) for v in values))


def seed_range(text: str) -> list[int]:
    """``A:B`` (seeds A to B inclusive) or ``S,S,...``."""
    try:
        if ":" in text:
            a, b = (int(p) for p in text.split(":"))
            if b < a:
                raise ValueError
            return list(range(a, b + 1))
        return [int(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds {text!r}: give A:B (A <= B, inclusive) or S,S,...") from None


def swept_assignment(text: str) -> tuple[str, list[Any]]:
    """``KEY=V1,V2,...``: the values as TOML reads a list of them (``T=10,20``, ``netem_ca='"loss 1%","loss 5%"'``,
    ``gains.c2=[4,4],[8,8]``); a bare word stands for itself (``mode=ca,sc``)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip() or not raw:
        raise argparse.ArgumentTypeError(f"--set {text!r} is not of the form KEY=V1,V2,...")
    try:
        values = tomllib.loads(f"v = [{raw}]")["v"]
    except tomllib.TOMLDecodeError:
        values = raw.split(",")  # bare words
    return key.strip(), values


def plan(scenario: str, zetas: list[float] | None, mode: str | None, grid: Sequence[sweep.Point]) -> list[sweep.Task]:
    """Every run of the sweep, point by point (ConfigError names a bad value, as ``hil sim`` does);
    an event-triggered run's zeta is always one of its swept values, given or the scenario's."""
    from hil.mobile.sweep import Task

    tasks = []
    for point in grid:
        sc = scenarios.load(scenario, point.overrides(), mode=mode, zetas=zetas, kinds=[scenarios.ROBOT])
        for desc, thesis in zip(sc.runs, sc.thesis):
            swept = point.swept() | ({"zeta": desc.zeta} if desc.mode != "tt" else {})
            tasks.append(Task(desc, swept, thesis))
    if mode and mode != "tt" and not any(t.descriptor.mode == mode for t in tasks):
        raise ConfigError(f"scenario {scenario!r} has no run of mode {mode!r}")
    return tasks


def register(sub) -> None:
    sw = sub.add_parser("sweep", help="run a scenario over a grid of zeta, seeds and run keys, in parallel, "
                                      "with the mean and spread over seeds and a trade-off plot")
    sw.add_argument("scenario", help="a shipped chapter 4-5 scenario's name or a TOML file")
    sw.add_argument("--mode", choices=common.MODES, help="keep the runs of this mode and the tt baseline")
    sw.add_argument("--zeta", type=zeta_grid, metavar="A:B:N|Z,Z...",
                    help="trigger parameters: N values from A to B inclusive, or a list (default: the scenario's)")
    sw.add_argument("--seeds", type=seed_range, metavar="A:B", help="seeds A to B inclusive, or a list")
    sw.add_argument("--set", type=swept_assignment, action="append", default=[], metavar="KEY=V1,V2",
                    help="a run key and its values (TOML, comma-separated); repeat for a grid")
    sw.add_argument("--jobs", type=common.count, default=os.cpu_count() or 1, metavar="N",
                    help="worker processes (default: one per core)")
    out = sw.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help='print {"runs": [...]}: every key of hil sim --json\'s '
                     "runs, and the swept values (swept)")
    out.add_argument("--csv", metavar="FILE", help="write one row per run to FILE (and print the table)")
    sw.add_argument("--plots", metavar="DIR", help="write the trade-off figure (usage against second-half error)")
    common.quiet_option(sw)
    sw.set_defaults(func=cmd_sweep)


def cmd_sweep(args: argparse.Namespace) -> int:
    from hil.mobile import sweep

    keys = [k for k, _ in args.set]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ConfigError(f"--set {twice[0]} is given twice: give its values once")
    for key, option, given in (("seed", "--seeds", args.seeds), ("zeta", "--zeta", True)):
        if key in keys and given:
            raise ConfigError(f"--set {key}: sweep it with {option}")
    if args.plots:
        common.make_directory(args.plots)
    if args.csv:
        write_csv(args.csv, [])  # a bad path fails now, not after the runs
    tasks = plan(args.scenario, args.zeta, args.mode, sweep.points(args.seeds, args.set))
    with common.progress(len(tasks), "runs", args.quiet) as bar:

        def done(task: sweep.Task) -> None:
            bar.set_postfix_str(_label(task), refresh=False)
            bar.update(1)

        rows = sweep.run(tasks, args.jobs, done)
    if args.json:
        common.print_json({"runs": rows})
    else:
        print(table(rows, sweep.summary(rows) if args.seeds and len(args.seeds) > 1 else None))
    if args.csv:
        write_csv(args.csv, rows)
    if args.plots:
        from hil.mobile import plots

        path = plots.tradeoff(sweep.summary(rows), _thesis_points(tasks), args.plots, tasks[0].descriptor.scenario)
        print(f"wrote {path}", file=sys.stderr)
    return 0


def _label(task) -> str:
    d = task.descriptor
    return " ".join([d.label or d.mode, *(f"{k}={v}" for k, v in task.swept.items())])


def _thesis_points(tasks) -> list[dict]:
    """The thesis's figures (usage and second-half error) of the runs that have them: the loader keeps
    them only for a run the sweep did not change (its zeta, T, ... as printed)."""
    return [{"mode": t.descriptor.mode, "label": t.descriptor.label, "zeta": t.descriptor.zeta, **t.thesis}
            for t in tasks if "max_err_second_half" in t.thesis
            and ("usage_sensor_pct" in t.thesis or "usage_actuator_pct" in t.thesis)]


def _swept_cells(row: dict) -> list[str]:
    return [f"{k}={cell(v)}" for k, v in row["swept"].items()]


def table(rows: list[dict], summary: list[dict] | None) -> str:
    """One row per run; with several seeds, the mean and standard deviation of each group."""
    from hil.mobile.sweep import COLUMNS

    head = [["mode", "run", "swept"] + [h for _, h in COLUMNS]]
    body = [[r["mode"], r["label"] or r["mode"], " ".join(_swept_cells(r))] + [cell(r[k]) for k, _ in COLUMNS]
            for r in rows]
    parts = [grid(head, body)]
    if summary:
        body = [[g["mode"], g["label"] or g["mode"], " ".join(_swept_cells(g)) + f" ({g['seeds']} seeds)"]
                + [f"{cell(g[k]['mean'])} ± {cell(g[k]['std'])}" for k, _ in COLUMNS] for g in summary]
        parts += ["", "mean ± standard deviation over the seeds", grid(head, body)]
    return "\n".join(parts)


def write_csv(path: str, rows: list[dict]) -> None:
    """One line per run: the swept values, then every scalar figure (no rows: an empty file)."""
    swept = list(dict.fromkeys(k for r in rows for k in r["swept"]))
    scalars = [k for k, v in rows[0].items() if isinstance(v, (int, float, str, bool)) or v is None] if rows else []
    try:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            if rows:
                w.writerow([f"swept.{k}" for k in swept] + scalars)
            for r in rows:
                w.writerow([r["swept"].get(k, "") for k in swept] + [r.get(k) for k in scalars])
    except OSError as exc:
        raise ConfigError(f"--csv {path!r}: {exc.strerror}") from None
