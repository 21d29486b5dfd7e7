"""Scenario files: TOML, shipped in this package or given by path (schema: docs/scenarios.md), and the
one loader of every kind.

A scenario has a header (``name``, ``title``, ``source``, ``table``, ``kind``), a ``[defaults]``
table of run keys and a list of ``[[runs]]`` that override them; a run may carry ``thesis = {...}``,
the thesis's figures for the table. The header is a union of models discriminated on ``kind``:
the robot's runs (no kind) become ``RunDescriptor``s (hil.protocol.descriptor), the strict-feedback
benchmarks' ``BenchmarkRun``s (hil.strict_feedback.scenario), the fleets' ``FleetRun``s
(hil.consensus.scenario). Every message names the file, the run and the key (exit 2).
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import Discriminator, Field, Tag, TypeAdapter, ValidationError
from pydantic_core import ErrorDetails, InitErrorDetails

from hil.consensus import scenario as fleet_scenario
from hil.control.metrics import THESIS_FIGURES
from hil.errors import ConfigError
from hil.protocol.descriptor import PLANT_MODELS, REFERENCE_MODELS, RunDescriptor, netem_replaces_delay
from hil.protocol.validation import Model, Number, Text, config_error, key_table, suggest, validate
from hil.strict_feedback.scenario import THESIS_KEYS, BenchmarkRun

ROBOT: Final = "robot"
BENCHMARK: Final = "strict-feedback"
FLEET: Final = "consensus"


class _Header(Model):
    name: Text | None = None
    title: Text | None = None
    source: Text = ""
    table: Text | Number = ""
    defaults: dict = Field(default_factory=dict)
    runs: list[dict] = Field(min_length=1)


class RobotFile(_Header):
    kind: Literal["robot"] = ROBOT


class BenchmarkFile(_Header):
    kind: Literal["strict-feedback"]


class FleetFile(_Header):
    kind: Literal["consensus"]


def _kind(data: Any) -> str | None:
    kind = data.get("kind", ROBOT) if isinstance(data, dict) else None
    return kind if isinstance(kind, str) else None


SCENARIO_FILE = TypeAdapter(Annotated[Annotated[RobotFile, Tag(ROBOT)] | Annotated[BenchmarkFile, Tag(BENCHMARK)]
                                      | Annotated[FleetFile, Tag(FLEET)], Discriminator(_kind)])


@dataclass(frozen=True)
class Kind:
    """How the loader treats the runs of one kind of scenario."""

    nested: tuple[str, ...]  # run keys that are tables, merged key by key
    build: Callable[[str, dict, str], Any]  # (scenario name, merged run, where) -> the run
    thesis: Callable[[Any, Any, str], dict]  # (the run's thesis table, the run, where) -> its figures
    sweeps: Callable[[dict], bool]  # --zeta applies to this merged run
    keeps_thesis: frozenset = frozenset({"seed"})  # overrides after which the thesis's figures still apply


@dataclass
class Scenario:
    """A loaded scenario: header, runs (of its kind) and the thesis's figures of each run."""

    name: str
    title: str
    source: str
    table: str
    kind: str
    runs: list
    thesis: list[dict] = field(default_factory=list)


def available() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.name[:-5] for p in resources.files(__package__).iterdir() if p.name.endswith(".toml"))


def read(name_or_path: str) -> tuple[str, dict]:
    """Parse a shipped scenario by name, or a TOML file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            why = "is not a file" if path.exists() else "does not exist"
            raise ConfigError(f"scenario file {name_or_path!r} {why}")
        text, origin = path.read_text(), str(path)
    elif name_or_path in available():
        text = resources.files(__package__).joinpath(f"{name_or_path}.toml").read_text()
        origin = name_or_path
    else:
        raise ConfigError(f"unknown scenario {name_or_path!r}{suggest(name_or_path, available())};"
                          f" known: {', '.join(available())}")
    try:
        return origin, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario {origin!r} is not valid TOML: {exc}") from None


def kind_of(name_or_path: str) -> str:
    """The kind of a scenario (robot, strict-feedback or consensus), from its file."""
    return _kind(read(name_or_path)[1]) or ROBOT


def load(name_or_path: str, overrides: Iterable[tuple[str, Any]] = (), mode: str | None = None,
         zetas: list[float] | None = None, kinds: Iterable[str] | None = None) -> Scenario:
    """Load a scenario of any kind (of ``kinds``, if given), apply ``overrides`` (dotted key, value)
    to every run, expand ``zetas``, keep the runs of ``mode`` and the time-triggered baseline.

    ``zetas`` replaces the trigger parameter of every run it applies to with each of the given
    values. A run's thesis figures are dropped when an override (other than the seed, and for robot
    runs the clock) or a new zeta changed it. A direction's netem spec given replaces its delay
    shorthand (``netem_replaces_delay``).
    """
    return parse(*read(name_or_path), overrides, mode, zetas, kinds)


def parse(origin: str, data: dict, overrides: Iterable[tuple[str, Any]] = (), mode: str | None = None,
          zetas: list[float] | None = None, kinds: Iterable[str] | None = None) -> Scenario:
    """``load`` of scenario data already parsed from TOML; ``origin`` names it in messages."""
    try:
        return _parse(origin, data, overrides, mode, zetas, kinds)
    except (TypeError, OverflowError) as exc:  # a value of the wrong type or size, past the models' checks
        raise ConfigError(f"{origin}: {exc}") from None


def _parse(origin: str, data: dict, overrides: Iterable[tuple[str, Any]], mode: str | None,
           zetas: list[float] | None, kinds: Iterable[str] | None) -> Scenario:
    header = _header(origin, data)
    if kinds is not None and header.kind not in kinds:
        raise ConfigError(_refusal(origin, header.kind))
    kind, name = KINDS[header.kind], header.name or Path(origin).stem
    overrides = list(overrides)
    given = dict(overrides)
    if header.kind == ROBOT:
        overrides += [(k, v) for k, v in netem_replaces_delay(given).items() if k not in given]
    changed = any(key not in kind.keeps_thesis for key, _ in overrides)
    merged = []
    for raw in header.runs:
        run = _merge(header.defaults, raw, kind.nested)
        figures = run.pop("thesis", {})
        for key, value in overrides:
            _set(run, key, value, kind.nested, origin)
        merged.append((run, {} if changed else figures))
    if zetas is not None:
        merged = _expand_zetas(merged, zetas, kind.sweeps)
    runs, thesis = [], []
    for i, (run, figures) in enumerate(merged):
        where = f"{origin}: run {i + 1} ({run.get('label', run.get('mode', run.get('scheme')))})"
        built = kind.build(name, run, where)
        if mode is not None and built.mode not in (mode, "tt"):
            continue
        runs.append(built)
        thesis.append(kind.thesis(figures, built, f"{where}: "))
    if header.kind == FLEET and len({r.graph.size for r in runs}) > 1:
        raise ConfigError(f"{origin}: every run of a fleet has the same followers, but the runs' graphs have "
                          f"{' and '.join(map(str, sorted({r.graph.size for r in runs})))}")
    return Scenario(name, header.title or name, header.source, str(header.table), header.kind, runs, thesis)


def _header(origin: str, data: dict):
    """The validated header of parsed scenario data; ConfigError names the file and the key."""
    try:
        return SCENARIO_FILE.validate_python(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        if err["type"] in ("union_tag_invalid", "union_tag_not_found"):
            given = data.get("kind") if isinstance(data, dict) else data
            raise ConfigError(f"{origin}: kind={given!r} is not one of {ROBOT} (no kind), {BENCHMARK}, {FLEET}"
                              f"{suggest(str(_kind(data)), (BENCHMARK, FLEET))}") from None
        if err["loc"][1:] == ("runs",) or err["loc"][1:] == ("defaults",):
            raise ConfigError(f"{origin}: a scenario needs a [defaults] table and at least one [[runs]]") from None
        models: dict[str | None, type[Model]] = {ROBOT: RobotFile, BENCHMARK: BenchmarkFile, FLEET: FleetFile}
        stripped = ValidationError.from_exception_data(exc.title, [_untagged(e) for e in exc.errors()])
        raise config_error(stripped, models[_kind(data)], "scenario", prefix=f"{origin}: ") from None


def _untagged(err: ErrorDetails) -> InitErrorDetails:
    """``err`` as the file's own model reports it: its location without the union's tag."""
    out = InitErrorDetails(type=err["type"], loc=err["loc"][1:], input=err["input"])
    if "ctx" in err:
        out["ctx"] = err["ctx"]
    return out


def _refusal(origin: str, kind: str) -> str:
    if kind == BENCHMARK:
        return (f"scenario {origin!r} is a strict-feedback benchmark (chapters 2 and 3): it runs in-process,"
                f" with hil sim")
    if kind == FLEET:
        return f"scenario {origin!r} is a fleet (chapter 6): run it with hil sim, or over Zenoh with hil fleet"
    return f"scenario {origin!r} is a robot scenario, not a fleet (kind = \"consensus\")"


def _merge(defaults: dict, run: dict, nested: tuple[str, ...]) -> dict:
    merged = copy.deepcopy(defaults)
    for key, value in run.items():
        if key in nested and isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **copy.deepcopy(value)}
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _set(run: dict, dotted: str, value: Any, nested: tuple[str, ...], origin: str) -> None:
    head, _, rest = dotted.partition(".")
    if not rest:
        run[head] = value
        return
    tables = (*nested, "initial_pose") if "reference" in nested else nested
    if head not in tables or not isinstance(run.setdefault(head, {}), dict):
        raise ConfigError(f"--set {dotted}: {head!r} has no sub-keys (those that do: {', '.join(tables)})")
    run[head][rest] = value


def _expand_zetas(runs: list[tuple[dict, dict]], zetas: list[float], sweeps: Callable[[dict], bool]):
    """Every run ``sweeps`` applies to, once per zeta; the thesis's figures where a run had that zeta."""
    out, seen = [], []
    for run, thesis in runs:
        if not sweeps(run):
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


def thesis_figures(figures: Any, known, prefix: str) -> dict:
    """A run's ``thesis`` table, checked: a table of numbers, each a figure in ``known``;
    ConfigError messages start with ``prefix``."""
    if not isinstance(figures, dict):
        raise ConfigError(f"{prefix}thesis must be a table of figures, got {figures!r}")
    for key, value in figures.items():
        if key not in known:
            raise ConfigError(f"{prefix}thesis: unknown figure {key!r}{suggest(key, known)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{prefix}thesis.{key} must be a number, got {value!r}")
    return dict(figures)


def _robot_run(name: str, run: dict, where: str) -> RunDescriptor:
    run = {"scenario": name, **run, "initial_pose": _pose(run.get("initial_pose", {}), where)}
    return validate(RunDescriptor, run, prefix=f"{where}: ")


def _pose(pose: Any, where: str) -> Any:
    """initial_pose = {x [m], y [m], heading_deg [deg] or heading [rad]} -> [x, y, heading rad]."""
    if isinstance(pose, (list, tuple)):
        return list(pose)
    if not isinstance(pose, dict):
        raise ConfigError(f"{where}: initial_pose must be a table {{x, y, heading_deg}}, got {pose!r}")
    allowed = {"x", "y", "heading", "heading_deg"}
    for key in pose:
        if key not in allowed:
            raise ConfigError(f"{where}: unknown key 'initial_pose.{key}'{suggest(key, allowed)}")
    if "heading" in pose and "heading_deg" in pose:
        raise ConfigError(f"{where}: initial_pose has both heading and heading_deg")
    heading = pose.get("heading", None)
    if heading is None:
        deg = pose.get("heading_deg", 0.0)
        heading = math.radians(deg) if isinstance(deg, (int, float)) and not isinstance(deg, bool) else deg
    return [pose.get("x", 0.0), pose.get("y", 0.0), heading]


def _benchmark_run(name: str, run: dict, where: str) -> BenchmarkRun:
    return validate(BenchmarkRun, {"scenario": name, "label": run.get("scheme", ""), **run}, prefix=f"{where}: ")


KINDS = {
    ROBOT: Kind(("plant", "reference", "gains"), _robot_run,
                lambda figures, run, where: thesis_figures(figures, THESIS_FIGURES, where),
                lambda run: run.get("mode", "tt") != "tt", frozenset({"seed", "clock"})),
    BENCHMARK: Kind(("gains",), _benchmark_run, lambda figures, run, where: thesis_figures(figures, THESIS_KEYS, where),
                    lambda run: run.get("scheme") == "etac"),
    FLEET: Kind(("plant", "gains", "leader", "graph", "formation"), fleet_scenario.build, fleet_scenario.thesis,
                lambda run: run.get("mode", "ca") == "ca"),
}


def key_tables() -> dict[str, str]:
    """The key tables of docs/scenarios.md, generated from the models: the run keys of each kind, and
    the robot runs' plant models and reference kinds."""
    tables = {ROBOT: key_table(RunDescriptor), BENCHMARK: key_table(BenchmarkRun),
              FLEET: key_table(fleet_scenario.FleetKeys)}
    tables.update({f"plant {name}": key_table(model) for name, model in PLANT_MODELS.items()})
    tables.update({f"reference {name}": key_table(model) for name, model in REFERENCE_MODELS.items()})
    return tables
