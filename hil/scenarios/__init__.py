"""Scenario files: TOML, shipped in this package or given by path (schema: docs/scenarios.md).

A scenario has a header (``name``, ``title``, ``source``, ``table``), a ``[defaults]`` table of
run keys and a list of ``[[runs]]`` that override them. Each run becomes one validated
``RunDescriptor``; a run may carry ``thesis = {...}``, the thesis's figures for the table.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Iterable

from hil.protocol.descriptor import ConfigError, RunDescriptor, _suggest
from hil.control.metrics import THESIS_FIGURES

HEADER_KEYS = {"name", "title", "source", "table", "defaults", "runs"}
BENCHMARK = "strict-feedback"  # the kind of the chapter-2 and -3 benchmarks (hil.strict_feedback.benchmark)
FLEET = "consensus"  # the kind of the chapter-6 fleets (hil.consensus.scenario)
NESTED = ("plant", "reference", "gains")


@dataclass
class RunSpec:
    """A validated run and the thesis's figures for it (empty when the thesis has none)."""

    descriptor: RunDescriptor
    thesis: dict = field(default_factory=dict)


@dataclass
class Scenario:
    """A loaded scenario: header and runs."""

    name: str
    title: str
    source: str
    table: str
    runs: list[RunSpec]

    @property
    def thesis(self) -> list[dict]:
        """The thesis's figures of each run, in run order."""
        return [r.thesis for r in self.runs]


def available() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.name[:-5] for p in resources.files(__package__).iterdir() if p.name.endswith(".toml"))


def read(name_or_path: str) -> tuple[str, dict]:
    """Parse a shipped scenario by name, or a TOML file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ConfigError(f"scenario file {name_or_path!r} {'is not a file' if path.exists() else 'does not exist'}")
        text, origin = path.read_text(), str(path)
    elif name_or_path in available():
        text = resources.files(__package__).joinpath(f"{name_or_path}.toml").read_text()
        origin = name_or_path
    else:
        raise ConfigError(f"unknown scenario {name_or_path!r}{_suggest(name_or_path, available())};"
                          f" known: {', '.join(available())}")
    try:
        return origin, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario {origin!r} is not valid TOML: {exc}") from None


def parts(origin: str, data: dict, header_keys) -> tuple[dict, list, str]:
    """The ``[defaults]``, the ``[[runs]]`` and the name of parsed scenario data (of any kind);
    ConfigError on a header key not in ``header_keys`` or a missing part."""
    for key in data:
        if key not in header_keys:
            raise ConfigError(f"{origin}: unknown scenario key {key!r}{_suggest(key, header_keys)}")
    defaults, raw = data.get("defaults", {}), data.get("runs", [])
    if not isinstance(defaults, dict) or not isinstance(raw, list) or not raw:
        raise ConfigError(f"{origin}: a scenario needs a [defaults] table and at least one [[runs]]")
    return defaults, raw, str(data.get("name", Path(origin).stem))


def thesis_figures(figures: Any, known, prefix: str) -> dict:
    """A run's ``thesis`` table, checked: a table of numbers, each a figure in ``known``;
    ConfigError messages start with ``prefix``."""
    if not isinstance(figures, dict):
        raise ConfigError(f"{prefix}thesis must be a table of figures, got {figures!r}")
    for key, value in figures.items():
        if key not in known:
            raise ConfigError(f"{prefix}thesis: unknown figure {key!r}{_suggest(key, known)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{prefix}thesis.{key} must be a number, got {value!r}")
    return dict(figures)


def load(name_or_path: str, overrides: Iterable[tuple[str, Any]] = (), mode: str | None = None,
         zetas: list[float] | None = None) -> Scenario:
    """Load, apply ``overrides`` (dotted key, value) to every run, filter by mode, expand zetas.

    ``mode`` keeps the runs of that mode and the time-triggered baseline; ``zetas`` replaces
    the trigger parameter of every event-triggered run with each of the given values. The
    thesis's figures are dropped from runs that an override (other than the seed or the clock)
    or a zeta changed.
    """
    origin, data = read(name_or_path)
    if data.get("kind") == BENCHMARK:
        raise ConfigError(f"scenario {origin!r} is a strict-feedback benchmark (chapters 2 and 3): it runs in-process,"
                          f" with hil sim")
    if data.get("kind") == FLEET:
        raise ConfigError(f"scenario {origin!r} is a fleet (chapter 6): run it with hil sim, or over Zenoh with hil fleet")
    defaults, raw_runs, name = parts(origin, data, HEADER_KEYS)
    runs = [_merge(defaults, run, origin, i) for i, run in enumerate(raw_runs)]
    overrides = list(overrides)
    given = {key for key, _ in overrides}
    for run, thesis in runs:
        for key, value in overrides:
            _set(run, key, value)
        for d in ("sc", "ca"):  # a netem spec given now replaces the scenario's delay shorthand
            if f"netem_{d}" in given and f"delay_{d}" not in given:
                run[f"delay_{d}"] = 0.0
        if any(key not in ("seed", "clock") for key, _ in overrides):
            thesis.clear()  # the thesis's figures are for the runs as the scenario defines them
    if mode is not None:
        runs = [r for r in runs if r[0].get("mode", "tt") in (mode, "tt")]
    if zetas is not None:
        runs = _expand_zetas(runs, zetas)
    specs = []
    for i, (run, thesis) in enumerate(runs):
        run.setdefault("scenario", name)
        run["initial_pose"] = _pose(run.get("initial_pose", {}), origin)
        try:
            specs.append(RunSpec(RunDescriptor.from_dict(run), thesis))
        except ConfigError as exc:
            raise ConfigError(f"{origin}: run {i + 1} ({run.get('label', run.get('mode'))}): {exc}") from None
    return Scenario(name, data.get("title", name), data.get("source", ""), str(data.get("table", "")), specs)


def _merge(defaults: dict, run: dict, origin: str, index: int) -> tuple[dict, dict]:
    if not isinstance(run, dict):
        raise ConfigError(f"{origin}: runs[{index}] must be a table")
    merged = copy.deepcopy(defaults)
    thesis = thesis_figures(run.get("thesis", {}), THESIS_FIGURES, f"{origin}: runs[{index}].")
    for key, value in run.items():
        if key == "thesis":
            continue
        if key in NESTED and isinstance(value, dict):
            merged[key] = {**merged.get(key, {}), **value}
        else:
            merged[key] = copy.deepcopy(value)
    return merged, dict(thesis)


def _set(run: dict, dotted: str, value: Any) -> None:
    head, _, rest = dotted.partition(".")
    if rest:
        if head not in NESTED and head != "initial_pose" or not isinstance(run.setdefault(head, {}), dict):
            raise ConfigError(f"--set {dotted}: {head!r} has no sub-keys (those that do: {', '.join(NESTED)}, initial_pose)")
        run[head][rest] = value
    else:
        run[head] = value


def _pose(pose: Any, origin: str) -> list:
    """initial_pose = {x [m], y [m], heading_deg [deg] or heading [rad]} -> [x, y, heading rad]."""
    if isinstance(pose, (list, tuple)):
        return list(pose)
    if not isinstance(pose, dict):
        raise ConfigError(f"{origin}: initial_pose must be a table {{x, y, heading_deg}}, got {pose!r}")
    allowed = {"x", "y", "heading", "heading_deg"}
    for key in pose:
        if key not in allowed:
            raise ConfigError(f"{origin}: unknown key 'initial_pose.{key}'{_suggest(key, allowed)}")
    if "heading" in pose and "heading_deg" in pose:
        raise ConfigError(f"{origin}: initial_pose has both heading and heading_deg")
    heading = pose.get("heading", None)
    if heading is None:
        deg = pose.get("heading_deg", 0.0)
        heading = math.radians(deg) if isinstance(deg, (int, float)) and not isinstance(deg, bool) else deg
    return [pose.get("x", 0.0), pose.get("y", 0.0), heading]


def _expand_zetas(runs: list[tuple[dict, dict]], zetas: list[float]) -> list[tuple[dict, dict]]:
    out, seen = [], []
    for run, thesis in runs:
        if run.get("mode", "tt") == "tt":
            out.append((run, thesis))
            continue
        template = {k: v for k, v in run.items() if k != "zeta"}
        if template in seen:
            continue
        seen.append(template)
        for z in zetas:
            match = [t for r, t in runs if {k: v for k, v in r.items() if k != "zeta"} == template
                     and r.get("zeta") == z]
            out.append(({**copy.deepcopy(template), "zeta": z}, match[0] if match else {}))
    return out
