"""Fleet scenarios (``kind = "consensus"``): a leader, N followers and their graph (schema: docs/scenarios.md).

A fleet scenario has the robot scenarios' header, ``[defaults]`` and ``[[runs]]``; every run
becomes a validated ``FleetRun``. A run may carry ``thesis = { agents = [...] }``, the thesis's
figures per follower for the table.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, Iterable

from hil.consensus.fleet import FleetRun
from hil.consensus.graph import LeaderFollowerGraph
from hil.protocol.descriptor import ConfigError, _choice, _number, _suggest, trigger_form, validate_sensing
from hil.scenarios import parts
from hil.control.models import TorqueRobot
from hil.control.references import Circle
from hil.control.regularisation import KEYS as TRIGGER_KEYS
from netem.spec import parse

KIND = "consensus"
HEADER_KEYS = {"name", "title", "source", "table", "kind", "defaults", "runs"}
SENSING = {"sensing": "ideal", "sensor_noise": [0.0] * 5, "sip_period": 0.1, "odometry_drift": [0.0, 0.0]}
RUN_KEYS = {"label", "mode", "T", "dt", "zeta", "tau", "compensation", "seed", "netem", "plant", "gains", "leader",
            "graph", "followers", "formation", "thesis", *SENSING, *TRIGGER_KEYS}
NESTED = ("plant", "gains", "leader", "graph", "formation")
PLANT_KEYS = {"m", "r", "b", "d", "I", "u_max"}
GAINS = {"c1": (0.5, 0.5, 1.0), "c2": (2.0, 2.0), "kappa1": 2.0}
AGENT_FIGURES = {"events", "bandwidth_usage_pct", "iet_mean", "iet_max"}


@dataclass
class FleetScenario:
    """A loaded fleet scenario: header, runs and the thesis's figures of each."""

    name: str
    title: str
    source: str
    table: str
    runs: list[FleetRun]
    thesis: list[dict]


def load(origin: str, data: dict, overrides: Iterable[tuple[str, Any]] = (), zetas: list[float] | None = None,
         netem: str | None = None, seed: int | None = None) -> FleetScenario:
    """Validate parsed scenario data; ``overrides`` (dotted key, value) apply to every run,
    ``zetas`` replaces zeta in every event-triggered run with each value, ``netem`` sets every
    link's impairments and ``seed`` their seed. Changed runs lose the thesis's figures."""
    defaults, raw, name = parts(origin, data, HEADER_KEYS)
    overrides = list(overrides) + [(k, v) for k, v in (("netem", netem), ("seed", seed)) if v is not None]
    runs, thesis = [], []
    for i, run in enumerate(raw):
        if not isinstance(run, dict):
            raise ConfigError(f"{origin}: runs[{i}] must be a table")
        merged = _merge(defaults, run, f"{origin}: runs[{i}]")
        figures = merged.pop("thesis", {})
        for key, value in overrides:
            head, _, rest = key.partition(".")
            if rest and head in NESTED:
                merged.setdefault(head, {})[rest] = value
            elif rest:
                raise ConfigError(f"--set {key}: {head!r} has no sub-keys (those that do: {', '.join(NESTED)})")
            else:
                merged[key] = value
        changed = any(key != "seed" for key, _ in overrides)
        for zeta in zetas if zetas is not None and merged.get("mode", "ca") == "ca" else [None]:
            one = dict(merged, zeta=zeta) if zeta is not None else merged
            where = f"{origin}: run {i + 1} ({merged.get('label', merged.get('mode'))})"
            runs.append(_run(name, one, where))
            thesis.append({} if changed or zeta is not None else _thesis(figures, runs[-1].graph.size, where))
    sizes = sorted({r.graph.size for r in runs})
    if len(sizes) > 1:
        raise ConfigError(f"{origin}: every run of a fleet has the same followers, but the runs' graphs have "
                          f"{' and '.join(map(str, sizes))}")
    return FleetScenario(name, str(data.get("title", name)), str(data.get("source", "")), str(data.get("table", "")),
                         runs, thesis)


def _merge(defaults: dict, run: dict, where: str) -> dict:
    merged = copy.deepcopy(defaults)
    for key, value in run.items():
        if key in NESTED and isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **copy.deepcopy(value)}
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _thesis(figures: Any, n: int, where: str) -> dict:
    if not isinstance(figures, dict) or set(figures) - {"agents"}:
        raise ConfigError(f"{where}: thesis must be a table {{ agents = [...] }}, got {figures!r}")
    if not figures:
        return {}
    agents = figures.get("agents", [])
    if not isinstance(agents, list) or len(agents) != n or not all(isinstance(a, dict) for a in agents):
        raise ConfigError(f"{where}: thesis.agents must list {n} tables, one per follower")
    for a in agents:
        for key, value in a.items():
            if key not in AGENT_FIGURES:
                raise ConfigError(f"{where}: thesis.agents: unknown figure {key!r}{_suggest(key, AGENT_FIGURES)}")
            _number(f"{where}: thesis.agents.{key}", value, finite_only=True)
    return {"agents": agents}


def _table(where: str, key: str, value: Any, known: set) -> dict:
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: {key} must be a table, got {value!r}")
    for k in value:
        if k not in known:
            raise ConfigError(f"{where}: unknown {key} key {k!r}{_suggest(k, known)}")
    return value


def _pose(where: str, value: Any) -> tuple[float, float, float]:
    p = _table(where, "pose", value, {"x", "y", "heading_deg"})
    for k in ("x", "y", "heading_deg"):
        _number(f"{where}.{k}", p.get(k, 0.0), finite_only=True)
    return float(p.get("x", 0.0)), float(p.get("y", 0.0)), math.radians(p.get("heading_deg", 0.0))


def _run(name: str, run: dict, where: str) -> FleetRun:
    for key in run:
        if key not in RUN_KEYS:
            raise ConfigError(f"{where}: unknown run key {key!r}{_suggest(key, RUN_KEYS)}")
    try:
        mode = run.get("mode", "ca")
        _choice("mode", mode, ("ca", "tt"))
        T, dt = run.get("T", 30.0), run.get("dt", 0.02)
        _number("T", T, 0.0)
        _number("dt", dt, 0.0)
        if T < dt:
            raise ConfigError(f"T={T!r} is shorter than one sample, dt={dt!r}")
        zeta = run.get("zeta", 0.6)
        _number("zeta", zeta, 0.0, 1.0)
        tau = run.get("tau", 0.0)
        _number("tau", tau, 0.0, closed=True)
        if abs(round(tau / dt) * dt - tau) > 1e-9:
            raise ConfigError(f"tau={tau!r} must be a whole number of samples dt={dt!r}")
        compensation = run.get("compensation", "eta")
        _choice("compensation", compensation, ("eta", "predictor", "none"))
        seed = run.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise ConfigError(f"seed must be an integer, got {seed!r}")
        netem = run.get("netem", "")
        if not isinstance(netem, str):
            raise ConfigError(f"netem must be netem words, got {netem!r}")
        parse(netem)
        graph = _graph(run.get("graph"))
        robot = _robot(run.get("plant", {}))
        c1, c2, kappa1 = _gains(run.get("gains", {}))
        followers = run.get("followers")
        if not isinstance(followers, list) or len(followers) != graph.size:
            raise ConfigError(f"followers must list the {graph.size} followers' initial poses of the graph, "
                              f"got {len(followers) if isinstance(followers, list) else followers!r}")
        poses = tuple(_pose(f"followers[{i + 1}]", p) for i, p in enumerate(followers))
        leader = _leader(run.get("leader", {}))
        radius = _table(where, "formation", run.get("formation", {}), {"radius"}).get("radius", 0.0)
        _number("formation.radius", radius, 0.0, closed=True)
        sensing = {k: run.get(k, v) for k, v in SENSING.items()}
        validate_sensing(*sensing.values())
        trigger = trigger_form(run, dt)
    except ValueError as exc:  # ConfigError, and netem's spec errors
        raise ConfigError(f"{where}: {exc}") from None
    return FleetRun(name, str(run.get("label", mode)), mode, graph, robot, leader, poses,
                    formation(graph.size, radius), c1, c2, kappa1, zeta, tau, compensation, T, dt, netem, seed,
                    sensing["sensing"], tuple(map(float, sensing["sensor_noise"])), float(sensing["sip_period"]),
                    tuple(map(float, sensing["odometry_drift"])), trigger)


def _graph(value: Any) -> LeaderFollowerGraph:
    g = _table("graph", "graph", value if value is not None else {}, {"A", "B"})
    if "A" not in g or "B" not in g:
        raise ConfigError("graph needs A (the adjacency, one row per follower) and B (the leader links)")
    return LeaderFollowerGraph.from_config(g["A"], g["B"])


def _robot(value: Any) -> TorqueRobot:
    p = _table("plant", "plant", value, PLANT_KEYS)
    for k, v in p.items():
        _number(f"plant.{k}", v, 0.0)
    return TorqueRobot(**p)


def _gains(value: Any) -> tuple[tuple, tuple, float]:
    g = {**GAINS, **_table("gains", "gains", value, set(GAINS))}
    for k in ("c1", "c2"):
        v = g[k]
        if not isinstance(v, (list, tuple)) or len(v) != len(GAINS[k]):
            raise ConfigError(f"gains.{k} must be a list of {len(GAINS[k])} numbers, got {v!r}")
        for j, x in enumerate(v):
            _number(f"gains.{k}", x, 0.0, index=j)
    _number("gains.kappa1", g["kappa1"], 0.5)  # kappa_i > 1/2 (6.4)
    return tuple(map(float, g["c1"])), tuple(map(float, g["c2"])), float(g["kappa1"])


def _leader(value: Any) -> Circle:
    lead = _table("leader", "leader", value, {"radius", "omega", "start"})
    radius, omega = lead.get("radius", 1.0), lead.get("omega", 0.5)
    _number("leader.radius", radius, 0.0)
    _number("leader.omega", omega, finite_only=True)
    if omega == 0:
        raise ConfigError("leader.omega must not be 0 (the leader's heading would be undefined)")
    return Circle.through(_pose("leader.start", lead.get("start", {})), float(radius), float(omega))


def formation(n: int, radius: float) -> tuple[tuple[float, float, float], ...]:
    """Delta_i of (6.29), with ERRATA's correction: (R cos(2 pi (i - 1) / N), R sin(2 pi (i - 1) / N), 0);
    all zero for radius 0 (consensus)."""
    return tuple((radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n), 0.0)
                 for i in range(n))
