"""The run descriptor: everything both agents need to run one experiment (DESIGN.md section 3).

The controller agent sends it to the robot agent before step 0, so the robot agent needs no
scenario of its own. It is a validated model (hil.protocol.validation): ``RunDescriptor.from_dict``
and the constructor check every field and raise ``ConfigError`` naming the offending key and value;
its fields' descriptions are the run-key table of docs/scenarios.md.
"""

from __future__ import annotations

import hashlib
import math
from typing import Any, Literal, get_args

from pydantic import Field, field_validator, model_validator

from hil.control.models import RobotModel, make_model
from hil.control.patrolbot import ACCELERATIONS, SIP_PERIODS, Sensor
from hil.control.references import KINDS as REFERENCE_KINDS
from hil.control.regularisation import SIGMA_MODIFICATION, Form, TriggerForm
from hil.errors import ConfigError
from hil.protocol.validation import (
    Flag,
    Integer,
    Model,
    Number,
    Text,
    Vector2,
    Vector3,
    Vector4,
    Vector5,
    suggest,
    validate,
)
from netem import Channel, Spec, SpecError, parse

Mode = Literal["tt", "ca", "sc"]
Compensation = Literal["none", "eta", "predictor"]
Clock = Literal["lockstep", "realtime"]
Sensing = Literal["ideal", "arcos"]
MODES: tuple[str, ...] = get_args(Mode)
COMPENSATIONS: tuple[str, ...] = get_args(Compensation)
CLOCKS: tuple[str, ...] = get_args(Clock)
SENSINGS: tuple[str, ...] = get_args(Sensing)
# what a live channel change may set (``hil channel set``, DESIGN.md section 5)
CHANNEL_FIELDS = ("mode", "zeta", "trigger_form", "trigger_margin", "compensation", "netem_sc", "netem_ca",
                  "delay_sc", "delay_ca")


def _values(words: str):
    return {"values": words}


def _auto_or_non_negative(value, info):
    """``"auto"`` or a number >= 0 (the value as given, before any conversion)."""
    if value == "auto":
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{info.field_name} must be "auto" or a number, got {value!r}')
    if value < 0:
        raise ValueError(f"{info.field_name}={value!r} must be >= 0")
    return value


def _each_at_least_zero(value, info):
    """Every entry >= 0 (> 0 for the accelerations), where the entries are numbers at all."""
    if isinstance(value, (list, tuple)):
        strict = info.field_name == "accel"
        for i, x in enumerate(value):
            if isinstance(x, (int, float)) and not isinstance(x, bool) and (x < 0 or (strict and x == 0)):
                raise ValueError(f"{info.field_name}[{i}]={x!r} must be {'>' if strict else '>='} 0")
    return value


class TriggerKeys(Model):
    """The run keys of the triggers' form (robot runs, fleets and benchmarks alike)."""

    trigger_form: Form = Field(
        "thesis", description="every trigger's form: as printed, space-regularised, or dynamic "
        "(docs/robust-triggering.md); `dynamic` is the recommended one on real sensors")
    trigger_margin: Literal["auto"] | Number = Field(
        "auto", description="the robust forms' margin: estimated from the noise each agent observes, or fixed "
        "in the trigger error's units (0: the printed decisions, with `space`)",
        json_schema_extra=_values('`"auto"` or a number ≥ 0'))
    dynamic_theta: Number = Field(2.0, gt=0, description="θ [s] of the dynamic form",
                                  json_schema_extra=_values("> 0, dt (rate + 1/theta) ≤ 1"))
    dynamic_rate: Number = Field(2.0, ge=0, description="λ [1/s] of the dynamic form", json_schema_extra=_values("≥ 0"))

    _margin = field_validator("trigger_margin", mode="before")(_auto_or_non_negative)

    def trigger_at(self, dt: float) -> TriggerForm:
        """The form of the run's triggers at sampling period dt [s] (hil.control.regularisation)."""
        return TriggerForm(self.trigger_form, self.trigger_margin, dt, self.dynamic_theta, self.dynamic_rate)

    def check_dynamic(self, dt: float) -> None:
        """Girard's condition in discrete time: the dynamic variable stays >= 0 between samples."""
        if dt * (self.dynamic_rate + 1.0 / self.dynamic_theta) > 1.0:
            raise ValueError(f"dynamic_rate={self.dynamic_rate!r}, dynamic_theta={self.dynamic_theta!r}: dt (rate +"
                             f" 1/theta) must be at most 1 (dt={dt!r}), or the dynamic variable could turn"
                             f" negative between samples")


class SensingKeys(Model):
    """The run keys of what the robot's sensors report (robot runs and fleets)."""

    sensing: Sensing = Field(
        "ideal", description="what the twin's sensors report and how it takes commands: exactly (plus "
        "`sensor_noise`), or as a PatrolBot over ARCOS (SIPs, quantisation, noise, drift; VEL/RVEL units and the "
        "acceleration profile for the velocity robot) (docs/patrolbot.md)")
    sensor_noise: Vector5 = Field((0.0,) * 5, description="standard deviations of the twin's noise on (x, y, θ, v, w)"
                                   " [m, m, rad, m/s, rad/s]", json_schema_extra=_values("5 numbers ≥ 0"))
    sip_period: Number = Field(0.1, gt=0, description="[s] between SIPs with `arcos` sensing (samples between SIPs "
                               "get the last one)", json_schema_extra=_values("0.001-0.255, whole ms"))
    odometry_drift: Vector2 = Field((0.0, 0.0), description="with `arcos` sensing: position [m/√m] and heading "
                                    "[rad/√m] drift per distance travelled",
                                    json_schema_extra=_values("2 numbers ≥ 0"))

    _signs = field_validator("sensor_noise", "odometry_drift", mode="before")(_each_at_least_zero)

    @field_validator("sip_period")
    @classmethod
    def _whole_ms(cls, value):
        lo, hi = SIP_PERIODS
        if not lo <= value <= hi or abs(value * 1000 - round(value * 1000)) > 1e-6:
            raise ValueError(f"sip_period={value!r} must be a whole number of milliseconds from 1 to 255"
                             f" (ARCOS's SipCycle), in seconds")
        return value

    def sensor_seeded(self, seed: int) -> Sensor:
        """What the sensors report of the state (hil.control.patrolbot), drawing from ``seed``."""
        return Sensor(self.sensing, self.sensor_noise, seed, self.sip_period, self.odometry_drift)


def _tagged(name: str, tag: str, value: Any, models: dict, suffix: str) -> None:
    """Check a table that names its model by ``tag`` (``plant.model``, ``reference.kind``): the
    model is one of ``models`` and the other keys are its fields; ValueError names the key."""
    kind = value.get(tag) if isinstance(value, dict) else None
    if kind not in models:
        raise ValueError(f"{name}.{tag}={kind!r} is not one of {', '.join(models)}")
    validate(models[kind], {k: v for k, v in value.items() if k != tag}, unknown=name, path=f"{name}.",
             suffix=f" {suffix}{kind!r}")


class RunDescriptor(TriggerKeys, SensingKeys):
    """One run. Units: seconds, metres, radians; gains as diagonals (each field's description)."""

    scenario: Text = Field("custom", description="the scenario's name (for tables)",
                           json_schema_extra=_values("string"))
    label: Text = Field("", description="the run's name in tables and plots", json_schema_extra=_values("string"))
    mode: Mode = Field("tt", description="channel mode (above)")
    zeta: Number = Field(0.8, description="trigger parameter of (4.32)/(5.35) in `ca`, of the smart sensor in `sc`",
                         json_schema_extra=_values("(0, 1)"))
    T: Number = Field(30.0, gt=0, description="run length [s], a whole number of dt",
                      json_schema_extra=_values("> 0, T ≥ dt"))
    dt: Number = Field(0.02, gt=0, description="sampling period [s]", json_schema_extra=_values("> 0"))
    seed: Integer = Field(0, description="seed of every random source (the twin's sensor noise, netem)",
                          json_schema_extra=_values("integer"))
    clock: Clock = Field("lockstep", description="the distributed runtime's clock; `hil sim` always runs in "
                         "virtual time")
    scheme: Literal["etac"] = Field("etac", description="the robot's scheme (the baselines of chapters 2 and 3 are"
                                    " in the benchmarks below)")
    plant: dict = Field(default_factory=lambda: {"model": "velocity"},
                        description="plant model and parameters (below, docs/patrolbot.md)",
                        json_schema_extra={"values": "table", "shown": '`{model = "velocity"}`'})
    uncertainty: Flag = Field(False, description="time-varying parameters of section 4.5 (torque) or 5.3.3 "
                              "(velocity) in the plant", json_schema_extra=_values("bool"))
    initial_pose: Vector3 = Field((0.0, 0.0, 0.0), description="start pose [m, m, rad]; a scenario file writes "
                                   "`{x, y, heading_deg}` or `{x, y, heading}`", json_schema_extra=_values(
                                       "`{x, y, heading_deg}` or `{x, y, heading}`"))
    reference: dict = Field(default_factory=lambda: {"kind": "circle", "through_start": True},
                            description="`kind` and its parameters (below)",
                            json_schema_extra={"values": "table", "shown": "circle through the start"})
    gains: dict = Field(default_factory=dict, description="`c1` (3), `c2` (2), `kappa1` (5.14), `gamma1` (n_Θ: 2 "
                        "torque, 4 velocity), `gamma2` (n_P: 4 torque, 3 velocity), `lipschitz` (L of 4.52/5.80), "
                        "`predictor` (K of 5.42, 5 entries)", json_schema_extra={
                            "values": "table", "shown": "section 4.5 (torque) / 5.3.3 (velocity) values"})
    adaptation: Flag = Field(True, description="integrate the adaptive laws; false keeps the nominal parameters "
                             "(section 5.4)", json_schema_extra=_values("bool"))
    compensation: Compensation = Field("none", description="auxiliary system (5.14) or state predictor (5.42)")
    predictor_reference: Literal["shifted", "unshifted"] = Field(
        "shifted", description="compare the prediction with q_r(t + τ_ca) or, as printed, q_r(t) (docs/errata.md)")
    predictor_age: Literal["measured", "constant"] = Field(
        "measured", description="how the predictor matches a measurement with its prediction: echoed command "
        "sequence numbers, or the nominal delays (docs/netem.md)")
    sensor_trigger: Literal["hold", "literal"] = Field(
        "hold", description="the smart sensor's trigger (docs/errata.md)")
    sigma_modification: Literal["auto"] | Number = Field(
        "auto", description="σ of the adaptive laws' leak toward the nominal parameters (rate Γ_i σ [1/s]); "
        "`auto`: 0.01 with a robust form and a margin in `ca`/`sc`, 0 otherwise",
        json_schema_extra=_values('`"auto"` or a number ≥ 0'))
    delay_sc: Number = Field(0.0, ge=0, description="constant one-way delay robot-to-controller [s], emulated by "
                             "netem at the receiver (shorthand for `delay`)", json_schema_extra=_values("≥ 0"))
    delay_ca: Number = Field(0.0, ge=0, description="the same, controller-to-robot [s]",
                             json_schema_extra=_values("≥ 0"))
    netem_sc: Text = Field("", description="robot-to-controller impairments as tc netem writes them, e.g. "
                           '`"delay 100ms 10ms loss 1%"` (docs/netem.md)', json_schema_extra=_values("netem words"))
    netem_ca: Text = Field("", description="controller-to-robot impairments", json_schema_extra=_values("netem words"))
    projection: Vector2 = Field((0.5, 2.0), description="box of Ĝ around its nominal value",
                                 json_schema_extra=_values("`[lo, hi]`, 0 < lo ≤ 1 ≤ hi"))
    accel: Vector4 = Field(ACCELERATIONS, description="with `arcos` sensing: v's acceleration and deceleration "
                            "[m/s²], w's [rad/s²] (the PatrolBot's 300 mm/s², 100 deg/s²)",
                            json_schema_extra={"values": "4 numbers > 0", "shown": "`[0.3, 0.3, 1.745, 1.745]`"})
    plant_step: Number = Field(0.005, gt=0, description="largest RK4 step of the plant [s]",
                               json_schema_extra=_values("> 0"))
    version: Integer = Field(1, ge=1, description="the channel configuration version: 1 at the start of a run, one "
                             "more per live change", json_schema_extra=_values("≥ 1"))

    # -- validation -----------------------------------------------------------------------------
    _sigma = field_validator("sigma_modification", mode="before")(_auto_or_non_negative)
    _accel = field_validator("accel", mode="before")(_each_at_least_zero)

    @field_validator("projection")
    @classmethod
    def _box(cls, value):
        lo, hi = value
        if lo <= 0:
            raise ValueError(f"projection[0]={lo!r} must be > 0")
        if lo > 1.0:
            raise ValueError(f"projection[0]={lo!r} must be at most 1 (the box must hold the nominal value)")
        if hi < 1.0:
            raise ValueError(f"projection[1]={hi!r} must be >= 1")
        return value

    @field_validator("plant")
    @classmethod
    def _plant(cls, value):
        _tagged("plant", "model", value, PLANT_MODELS, "for model ")
        return dict(value)

    @field_validator("reference")
    @classmethod
    def _reference(cls, value):
        _tagged("reference", "kind", value, REFERENCE_MODELS, "for ")
        if value.get("through_start") and {"centre", "phase"} & set(value):
            raise ValueError("reference.through_start = true places the circle itself: drop centre and phase")
        return dict(value)

    @model_validator(mode="after")
    def _together(self) -> RunDescriptor:
        if self.mode != "tt" and not 0.0 < self.zeta < 1.0:
            raise ValueError(f"zeta={self.zeta!r} must be in (0, 1)")
        if self.dt > self.T or abs(self.T / self.dt - round(self.T / self.dt)) > 1e-9:
            raise ValueError(f"T={self.T!r} must be a whole number of sampling periods dt={self.dt!r}")
        self.check_dynamic(self.dt)
        for direction in ("sc", "ca"):
            self.netem(direction)
        self._check_gains()
        model = self.model(nominal=True)
        g11, g12, g21, g22 = model.g_matrix(model.parameters(0.0)[1])
        if abs(g11 * g22 - g12 * g21) < 1e-12:
            raise ValueError(f"plant parameters {self.plant!r} give a singular input matrix G")
        return self

    def _check_gains(self) -> None:
        model = self.model(nominal=True)
        allowed = default_gains(self.plant["model"])
        for key in self.gains:
            if key not in allowed:
                raise ValueError(f"unknown gain 'gains.{key}'{suggest(key, allowed)}")
        sizes = {"c1": 3, "c2": 2, "gamma1": model.n_theta, "gamma2": model.n_p, "predictor": 5}
        for name, size in sizes.items():
            value = self.gain(name)
            if not isinstance(value, (list, tuple)) or len(value) != size:
                raise ValueError(f"gains.{name} must be a list of {size} numbers, got {value!r}")
            for i, x in enumerate(value):
                _number(f"gains.{name}[{i}]", x, closed=name.startswith("gamma"))
        for name in ("kappa1", "lipschitz"):
            _number(f"gains.{name}", self.gain(name), closed=True)

    # -- what the run is ------------------------------------------------------------------------
    @property
    def steps(self) -> int:
        """Number of samples, T / dt."""
        return round(self.T / self.dt)

    def model(self, nominal: bool = False) -> RobotModel:
        """The plant model; ``nominal`` drops the time-varying uncertainty (the controller's view)."""
        params = {k: v for k, v in self.plant.items() if k != "model"}
        return make_model(self.plant["model"], {**params, "uncertain": self.uncertainty and not nominal})

    def sensor(self) -> Sensor:
        """What the twin's sensors report of its state (hil.control.patrolbot), seeded with the run's seed."""
        return self.sensor_seeded(self.seed)

    def trigger(self) -> TriggerForm:
        """The form of this run's triggers (hil.control.regularisation)."""
        return self.trigger_at(self.dt)

    @property
    def arcos_actuation(self) -> bool:
        """Commands go to the robot as ARCOS takes them: VEL/RVEL units, acceleration profile."""
        return self.sensing == "arcos" and self.plant["model"] == "velocity"

    @property
    def leakage(self) -> float:
        """sigma of the adaptive laws' leakage in force (``sigma_modification``): ``auto`` is
        SIGMA_MODIFICATION with a robust trigger form that has a margin, in an event-triggered mode;
        0 otherwise (the printed laws: the time-triggered baseline, the thesis's form, a zero margin)."""
        if self.sigma_modification == "auto":
            robust = self.trigger_form != "thesis" and self.trigger_margin != 0 and self.mode != "tt"
            return SIGMA_MODIFICATION if robust else 0.0
        return float(self.sigma_modification)

    def netem(self, direction: str) -> Spec:
        """The effective netem spec of direction ``sc`` or ``ca``: netem_x, with delay_x as its delay."""
        text, shorthand = getattr(self, f"netem_{direction}"), getattr(self, f"delay_{direction}")
        if shorthand:
            if "delay" in text.split():
                raise ConfigError(f"delay_{direction}={shorthand!r} and netem_{direction} both set a delay:"
                                  f" give it once")
            text = f"delay {shorthand * 1e3!r}ms {text}"
        try:
            return parse(text, f"netem_{direction}")
        except SpecError as exc:
            raise ConfigError(str(exc)) from None

    def nominal_delay(self, direction: str) -> float:
        """The direction's nominal one-way delay [s]: what the compensator and predictor assume."""
        return self.netem(direction).delay

    def channel(self, direction: str) -> Channel:
        """A fresh emulated channel for ``direction``, seeded from the run's seed (and, after a
        live change, the version, so that each phase draws its own streams)."""
        tag = f"{self.seed}:{direction}" + (f":{self.version}" if self.version > 1 else "")
        digest = hashlib.sha256(tag.encode()).digest()
        return Channel(self.netem(direction), int.from_bytes(digest[:8], "big"), direction)

    def gain(self, name: str):
        """A gain with its default for this plant."""
        return self.gains.get(name, default_gains(self.plant["model"])[name])

    def channel_config(self) -> dict:
        """The live-changeable fields and the version, as plain data."""
        return {"version": self.version, **{k: getattr(self, k) for k in CHANNEL_FIELDS}}

    # -- changing and sending it ----------------------------------------------------------------
    def changed(self, changes: dict[str, Any]) -> RunDescriptor:
        """The next version with ``changes`` (channel fields only), validated; ConfigError names
        an offending key or value. A direction's netem spec replaces its delay shorthand unless the
        change gives that too (``netem_replaces_delay``)."""
        for key in changes:
            if key not in CHANNEL_FIELDS:
                raise ConfigError(f"{key!r} cannot change during a run (only {', '.join(CHANNEL_FIELDS)})")
        return RunDescriptor.from_dict({**self.to_dict(), **netem_replaces_delay(changes), "version": self.version + 1})

    def replaced(self, **changes: Any) -> RunDescriptor:
        """This descriptor with ``changes`` (any fields), validated."""
        return RunDescriptor.from_dict({**self.to_dict(), **changes})

    def to_dict(self) -> dict:
        """Plain data (lists, dicts, numbers, strings) for JSON and messages."""
        data = self.model_dump()
        return {k: list(v) if isinstance(v, tuple) else v for k, v in data.items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunDescriptor:
        """Validate and build; raises ConfigError naming the offending key and value."""
        if not isinstance(data, dict):
            raise ConfigError(f"a run descriptor must be a table, got {data!r}")
        return validate(cls, data)


def netem_replaces_delay(changes: dict[str, Any]) -> dict[str, Any]:
    """``changes`` where a direction's netem spec given without its delay shorthand sets that
    shorthand to 0: the spec given replaces the scenario's delay (hil sim, hil controller and
    hil channel set alike)."""
    out = dict(changes)
    for d in ("sc", "ca"):
        if f"netem_{d}" in changes and f"delay_{d}" not in changes:
            out[f"delay_{d}"] = 0.0
    return out


def _number(where: str, value: Any, closed: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where} must be a finite number, got {value!r}")
    if value < 0 or (value == 0 and not closed):
        raise ValueError(f"{where}={value!r} must be {'>=' if closed else '>'} 0")


def _key(default: Any, description: str, values: str, **bounds: Any) -> Any:
    return Field(default, description=description, json_schema_extra=_values(values), **bounds)


class _TorquePlant(Model):
    """``plant = {model = "torque", ...}``: the torque robot (4.12)-(4.13) of section 4.5."""

    m: Number = _key(10.0, "mass [kg]", "> 0", gt=0)
    r: Number = _key(0.1, "wheel radius [m]", "> 0", gt=0)
    b: Number = _key(0.5, "half the wheel track [m]", "> 0", gt=0)
    d: Number = _key(0.5, "wheel axle to centre of mass [m]", "≥ 0", ge=0)
    I: Number = _key(2.5, "moment of inertia [kg m²]", "> 0", gt=0)
    literal_g: Flag = _key(False, "G's second row as printed in (4.13), without the 1/r of (4.7) (docs/errata.md)",
                           "bool")
    u_max: Number = _key(100.0, "torque limit per wheel [N m]", "> 0", gt=0)


class _VelocityPlant(Model):
    """``plant = {model = "velocity", ...}``: the PatrolBot's velocity-input model (5.10)-(5.11)."""

    theta: Vector4 = _key((2.5, 0.05, 0.05, 2.5), "Θ1-Θ4 [1/s, m, 1/m, 1/s] (docs/patrolbot.md)", "4 numbers")
    p: Vector3 = _key((2.5, 2.5, 0.0), "p1, p2 [1/s] (G's diagonal) and the drift p3 [m/s²]", "3 numbers")
    v_max: Number = _key(2.2, "linear velocity limit [m/s]", "> 0", gt=0)
    w_max: Number = _key(math.radians(150.0), "angular velocity limit [rad/s] (150 deg/s)", "> 0", gt=0)


class _Periodic(Model):
    omega: Number = 0.5

    @field_validator("omega")
    @classmethod
    def _moving(cls, value):
        if value == 0:
            raise ValueError("reference.omega=0 gives a standing reference; it must be non-zero")
        return value


class _Circle(_Periodic):
    """``reference = {kind = "circle", ...}``."""

    radius: Number = _key(1.0, "radius [m]", "> 0", gt=0)
    omega: Number = _key(0.5, "angular rate [rad/s]", "≠ 0")
    centre: Vector2 = _key((0.0, 0.0), "centre [m]", "2 numbers")
    phase: Number = _key(0.0, "angle of the start point seen from the centre [rad]", "number")
    through_start: Flag = _key(False, "place the circle so that it starts at the start pose, tangent "
                               "to its heading (the default when no reference is given)", "bool")


class _Lemniscate(_Periodic):
    """``reference = {kind = "lemniscate", ...}``: Bernoulli's lemniscate (5.37)."""

    a: Number = _key(1.2, "a_ref [m]", "> 0", gt=0)
    omega: Number = _key(0.1, "angular rate [rad/s]", "≠ 0")
    origin: Vector2 = _key((0.0, 0.0), "centre [m]", "2 numbers")


class _FigureEight(_Lemniscate):
    """``reference = {kind = "figure-eight", ...}``: Gerono's lemniscate."""

    a: Number = _key(1.0, "half-width [m]", "> 0", gt=0)
    omega: Number = _key(0.2, "angular rate [rad/s]", "≠ 0")


class _Line(Model):
    """``reference = {kind = "line", ...}``."""

    start: Vector2 = _key((0.0, 0.0), "start [m]", "2 numbers")
    heading: Number = _key(0.0, "direction [rad]", "number")
    speed: Number = _key(0.2, "speed along the line [m/s]", "> 0", gt=0)


PLANT_MODELS: dict[str, type[Model]] = {"torque": _TorquePlant, "velocity": _VelocityPlant}
REFERENCE_MODELS: dict[str, type[Model]] = {"circle": _Circle, "lemniscate": _Lemniscate, "figure-eight": _FigureEight,
                                             "line": _Line}
assert set(REFERENCE_MODELS) == set(REFERENCE_KINDS)


def default_gains(plant: str) -> dict:
    """Gains used where a scenario gives none: the section 4.5 / 5.3.3 values."""
    if plant == "torque":
        return {"c1": [0.4, 0.4, 4.0], "c2": [2.0, 2.0], "kappa1": 0.0, "gamma1": [10.0, 10.0],
                "gamma2": [10.0, 10.0, 10.0, 10.0], "lipschitz": 1.0, "predictor": [2.0] * 5}
    return {"c1": [0.8, 0.9, 1.2], "c2": [4.0, 4.0], "kappa1": 6.0, "gamma1": [1.0] * 4,
            "gamma2": [1.0] * 3, "lipschitz": 1.0, "predictor": [2.0] * 5}
