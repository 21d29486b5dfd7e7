"""A run of a fleet scenario (``kind = "consensus"``, docs/scenarios.md): a leader, N followers and
their graph; the validated model the one scenario loader (hil.scenarios) builds from each
``[[runs]]`` table, and the ``FleetRun`` it describes."""

from __future__ import annotations

import math
from typing import Any

from pydantic import Field, field_validator, model_validator

from hil.consensus.fleet import Compensation, FleetRun, Mode
from hil.consensus.graph import LeaderFollowerGraph
from hil.control.models import TorqueRobot
from hil.control.references import Circle
from hil.control.sampling import delay_steps
from hil.protocol.descriptor import SensingKeys, TriggerKeys
from hil.protocol.validation import Integer, Model, Number, Text, Vector2, Vector3, validate
from netem import SpecError, parse

AGENT_FIGURES = frozenset({"events", "bandwidth_usage_pct", "iet_mean", "iet_max"})


class Pose(Model):
    """A pose in a scenario file: x [m], y [m], heading [deg]."""

    x: Number = 0.0
    y: Number = 0.0
    heading_deg: Number = 0.0

    def radians(self) -> tuple[float, float, float]:
        return self.x, self.y, math.radians(self.heading_deg)


class Plant(Model):
    """The followers' torque robot (identical agents), section 4.5's by default."""

    m: Number = Field(10.0, gt=0)
    r: Number = Field(0.1, gt=0)
    b: Number = Field(0.5, gt=0)
    d: Number = Field(0.5, gt=0)
    I: Number = Field(2.5, gt=0)
    u_max: Number = Field(100.0, gt=0)


class Gains(Model):
    """C_i1, C_i2 and kappa_i of (6.4)-(6.22)."""

    c1: Vector3 = (0.5, 0.5, 1.0)
    c2: Vector2 = (2.0, 2.0)
    kappa1: Number = Field(2.0, gt=0.5)  # kappa_i > 1/2 (6.4)

    @field_validator("c1", "c2")
    @classmethod
    def _positive(cls, value, info):
        for i, x in enumerate(value):
            if x <= 0:
                raise ValueError(f"gains.{info.field_name}[{i}]={x!r} must be > 0")
        return value


class Leader(Model):
    """The leader's circle through its start pose."""

    radius: Number = Field(1.0, gt=0)
    omega: Number = 0.5
    start: Pose = Pose()

    @field_validator("omega")
    @classmethod
    def _moving(cls, value):
        if value == 0:
            raise ValueError("leader.omega must not be 0 (the leader's heading would be undefined)")
        return value


class Graph(Model):
    """A (adjacency, one row per follower) and B (leader links)."""

    A: list
    B: list


class Formation(Model):
    radius: Number = Field(0.0, ge=0)


class FleetKeys(TriggerKeys, SensingKeys):
    """The keys of one fleet run (each field's description is the docs/scenarios.md table)."""

    label: Text = Field("", description="the run's name (default: its mode)", json_schema_extra={"values": "string"})
    mode: Mode = Field("ca", description="each follower's trigger (6.22), or a command every dt")
    T: Number = Field(30.0, gt=0, description="run length [s]", json_schema_extra={"values": "> 0, T ≥ dt"})
    dt: Number = Field(0.02, gt=0, description="sampling period [s]", json_schema_extra={"values": "> 0"})
    zeta: Number = Field(0.6, gt=0, lt=1, description="the trigger parameter (`--zeta` sweeps it)",
                         json_schema_extra={"values": "(0, 1)"})
    tau: Number = Field(0.0, ge=0, description="every follower's input delay [s]",
                        json_schema_extra={"values": "≥ 0, a whole number of dt"})
    compensation: Compensation = Field(
        "eta", description="(6.4)-(6.5), the predictor variant, or none (docs/consensus.md)")
    graph: Graph = Field(description="adjacency (6.1), one row per follower, and leader links (6.2); refused if not "
                         "N × N and N, 0/1, with a self-loop, or with a follower the leader cannot reach",
                         json_schema_extra={"values": "`{ A = [[...], ...], B = [...] }`", "shown": "(required)"})
    followers: list[Pose] = Field(description="initial poses [m, m, deg], at rest",
                                  json_schema_extra={"values": "N `{ x, y, heading_deg }`", "shown": "(required)"})
    formation: Formation = Field(Formation(), description="displacements (6.29) corrected, R [m]; 0 is consensus (6.7)",
                                 json_schema_extra={"values": "`{ radius = R }`", "shown": "`{ radius = 0 }`"})
    leader: Leader = Field(Leader(), description="the leader's circle through its start [m, rad/s]",
                           json_schema_extra={"values": "`{ radius, omega, start = { x, y, heading_deg } }`",
                                              "shown": "1, 0.5, origin"})
    plant: Plant = Field(Plant(), description="the followers' torque robot (identical agents)",
                         json_schema_extra={"values": "`m`, `r`, `b`, `d`, `I`, `u_max`",
                                            "shown": "section 4.5's robot"})
    gains: Gains = Field(Gains(), description="C_i1, C_i2, κ_i", json_schema_extra={
        "values": "`c1` (3), `c2` (2), `kappa1` (> 1/2)", "shown": "section 6.5's"})
    netem: Text = Field("", description='every link\'s impairments, e.g. `"loss 10%"` (docs/netem.md)',
                        json_schema_extra={"values": "netem words"})
    seed: Integer = Field(0, description="seed of the links' random streams and of every follower's sensor noise",
                          json_schema_extra={"values": "integer"})

    @field_validator("netem")
    @classmethod
    def _netem(cls, value):
        try:
            parse(value)
        except SpecError as exc:
            raise ValueError(str(exc)) from None
        return value

    @model_validator(mode="after")
    def _consistent(self) -> FleetKeys:
        if self.dt > self.T:
            raise ValueError(f"T={self.T!r} is shorter than one sample, dt={self.dt!r}")
        try:
            delay_steps(self.tau, self.dt)
        except ValueError:
            raise ValueError(f"tau={self.tau!r} must be a whole number of samples dt={self.dt!r}") from None
        graph = self.fleet_graph()
        if len(self.followers) != graph.size:
            raise ValueError(f"followers must list the {graph.size} followers' initial poses of the graph, "
                             f"got {len(self.followers)}")
        self.check_dynamic(self.dt)
        return self

    def fleet_graph(self) -> LeaderFollowerGraph:
        return LeaderFollowerGraph.from_config(self.graph.A, self.graph.B)

    def run(self, scenario: str) -> FleetRun:
        """The fleet run these keys describe."""
        graph = self.fleet_graph()
        leader = Circle.through(self.leader.start.radians(), float(self.leader.radius), float(self.leader.omega))
        return FleetRun(scenario, self.label or self.mode, self.mode, graph, TorqueRobot(**self.plant.model_dump()),
                        leader, tuple(p.radians() for p in self.followers),
                        formation(graph.size, self.formation.radius), tuple(self.gains.c1), tuple(self.gains.c2),
                        self.gains.kappa1, self.zeta, self.tau, self.compensation, self.T, self.dt, self.netem,
                        self.seed, self.sensing, tuple(self.sensor_noise), self.sip_period, tuple(self.odometry_drift),
                        self.trigger_at(self.dt))


def build(scenario: str, run: dict, where: str) -> FleetRun:
    """The FleetRun of a merged run table; ConfigError prefixed with ``where``."""
    return validate(FleetKeys, run, prefix=f"{where}: ").run(scenario)


def thesis(figures: Any, run: FleetRun, where: str) -> dict:
    """A fleet run's ``thesis = { agents = [...] }``, checked against the run's followers."""
    from hil.errors import ConfigError
    from hil.protocol.validation import suggest

    if not isinstance(figures, dict) or set(figures) - {"agents"}:
        raise ConfigError(f"{where}: thesis must be a table {{ agents = [...] }}, got {figures!r}")
    if not figures:
        return {}
    agents, n = figures.get("agents", []), run.graph.size
    if not isinstance(agents, list) or len(agents) != n or not all(isinstance(a, dict) for a in agents):
        raise ConfigError(f"{where}: thesis.agents must list {n} tables, one per follower")
    for a in agents:
        for key, value in a.items():
            if key not in AGENT_FIGURES:
                raise ConfigError(f"{where}: thesis.agents: unknown figure {key!r}{suggest(key, AGENT_FIGURES)}")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"{where}: thesis.agents.{key} must be a finite number, got {value!r}")
    return {"agents": agents}


def formation(n: int, radius: float) -> tuple[tuple[float, float, float], ...]:
    """Delta_i of (6.29), with ERRATA's correction: (R cos(2 pi (i - 1) / N), R sin(2 pi (i - 1) / N), 0);
    all zero for radius 0 (consensus)."""
    return tuple((radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n), 0.0)
                 for i in range(n))
