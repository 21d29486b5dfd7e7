"""Sweeps of a chapter 4-5 scenario: the cartesian product of trigger parameters, seeds and run keys,
run in-process in parallel worker processes, with the mean and spread of each figure over the seeds.

A sweep is a list of ``Point`` (a seed, if swept, and one value per swept run key); ``hil sweep`` loads
the scenario at each point with those values and the swept trigger parameters (``hil.cli.sweep.plan``:
every event-triggered run once per value of zeta, the time-triggered run once) into ``Task``, so that
each run is exactly the run ``hil sim SCENARIO --zeta Z --seed S --set KEY=V`` makes. The runs are
independent: their figures do not depend on the number of worker processes or on their order.
"""

from __future__ import annotations

import itertools
import math
import signal
import statistics
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

from hil.mobile import sim
from hil.protocol.descriptor import RunDescriptor

# the columns of a sweep's table: figure key, heading
COLUMNS = (("usage_sensor_pct", "usage_sc_%"), ("usage_actuator_pct", "usage_ca_%"), ("ise", "ISE"),
           ("max_err_second_half", "max_err_2nd_half"), ("l2_u", "L2(u)"), ("events", "events"))


@dataclass(frozen=True)
class Point:
    """One combination of swept values: the seed (None: the scenario's) and the run keys' values."""

    seed: int | None
    sets: tuple[tuple[str, Any], ...] = ()

    def overrides(self) -> list[tuple[str, Any]]:
        return list(self.sets) + ([("seed", self.seed)] if self.seed is not None else [])

    def swept(self) -> dict[str, Any]:
        return dict(self.sets) | ({"seed": self.seed} if self.seed is not None else {})


@dataclass(frozen=True)
class Task:
    """A run of the sweep: its descriptor, the values it was swept at and the thesis's figures."""

    descriptor: RunDescriptor
    swept: dict[str, Any]
    thesis: dict[str, Any]


def points(seeds: Sequence[int] | None, sets: Sequence[tuple[str, Sequence[Any]]]) -> list[Point]:
    """The cartesian product of the seeds (None: not swept) and of each run key's values, in order."""
    keys = [k for k, _ in sets]
    return [Point(seed, tuple(zip(keys, values)))
            for seed in (seeds if seeds is not None else [None])
            for values in itertools.product(*(v for _, v in sets))]


def figures(desc: RunDescriptor) -> dict[str, Any]:
    """One run's figures, as ``hil sim`` gives them (the worker processes' job)."""
    return sim.run(desc).figures


def run(tasks: Sequence[Task], jobs: int, done: Callable[[Task], None] | None = None) -> list[dict[str, Any]]:
    """The figures of every task, in the tasks' order, each with ``swept``, ``events`` and ``thesis``
    added; ``jobs`` worker processes (1: in this process). ``done`` is called with each task as its
    run ends (for a progress bar). Ctrl-C stops the sweep: the workers ignore it, the runs not
    started are cancelled."""
    results: dict[int, dict[str, Any]] = {}
    if jobs <= 1:
        for i, t in enumerate(tasks):
            results[i] = figures(t.descriptor)
            if done:
                done(t)
    else:
        pool = ProcessPoolExecutor(max_workers=jobs, initializer=signal.signal,
                                   initargs=(signal.SIGINT, signal.SIG_IGN))
        try:
            futures = {pool.submit(figures, t.descriptor): i for i, t in enumerate(tasks)}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                if done:
                    done(tasks[futures[future]])
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return [{**results[i], "events": events(results[i]), "swept": t.swept, "thesis": t.thesis}
            for i, t in enumerate(tasks)]


def events(fig: dict[str, Any]) -> int:
    """The triggering events of a run: transmissions on its triggered channel (the sensor's for sc, the
    actuator's otherwise; every step for tt)."""
    return fig["tx_sensor"] if fig["mode"] == "sc" else fig["tx_actuator"]


def usage_key(mode: str) -> str:
    """The figure of the triggered channel's usage [%] (the actuator's for tt)."""
    return "usage_sensor_pct" if mode == "sc" else "usage_actuator_pct"


def summary(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each group of runs that differ only by seed: its mode, label and swept values (seed left out),
    the number of seeds, and per column of ``COLUMNS`` the mean and the sample standard deviation
    (0 for one seed), in the order groups first appear."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        swept = {k: v for k, v in r["swept"].items() if k != "seed"}
        groups.setdefault((r["mode"], r["label"], repr(sorted(swept.items()))), []).append(r)
    out = []
    for members in groups.values():
        first = members[0]
        entry = {"mode": first["mode"], "label": first["label"],
                 "swept": {k: v for k, v in first["swept"].items() if k != "seed"}, "seeds": len(members)}
        for key, _ in COLUMNS:
            values = [float(m[key]) for m in members if m[key] is not None and math.isfinite(m[key])]
            entry[key] = {"mean": statistics.fmean(values) if values else math.nan,
                          "std": statistics.stdev(values) if len(values) > 1 else 0.0}
        out.append(entry)
    return out
