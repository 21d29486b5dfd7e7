"""The run descriptor: everything both agents need to run one experiment (DESIGN.md section 3).

The controller agent sends it to the robot agent before step 0, so the robot agent needs no
scenario of its own. ``RunDescriptor.from_dict`` validates every field and raises
``ConfigError`` naming the offending key and value.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field
from typing import Any

from hil.errors import ConfigError
from hil.control.models import RobotModel, make_model
from hil.control.patrolbot import ACCELERATIONS, SENSINGS, SIP_PERIODS, Sensor
from hil.control.references import KINDS as REFERENCE_KINDS
from hil.control.regularisation import FORMS as TRIGGER_FORMS, SIGMA_MODIFICATION, TriggerForm
from netem import Channel, Spec, SpecError, parse

MODES = ("tt", "ca", "sc")
COMPENSATIONS = ("none", "eta", "predictor")
SENSOR_TRIGGERS = ("hold", "literal")
PREDICTOR_REFERENCES = ("shifted", "unshifted")
PLANTS = ("torque", "velocity")
CLOCKS = ("lockstep", "realtime")
SCHEMES = ("etac",)
# what a live channel change may set (``hil channel set``, DESIGN.md section 5)
CHANNEL_FIELDS = ("mode", "zeta", "trigger_form", "trigger_margin", "compensation", "netem_sc", "netem_ca",
                  "delay_sc", "delay_ca")


@dataclass(frozen=True)
class RunDescriptor:
    """One run. Units: seconds, metres, radians; gains as diagonals.

    Attributes
    ----------
    mode : channel mode, ``tt``, ``ca`` or ``sc``
    zeta : trigger parameter in (0, 1) (unused in ``tt``)
    T, dt : run length and sampling period [s]
    plant : ``{"model": "torque" | "velocity", ...model parameters}`` (hil.control.models)
    uncertainty : time-varying parameters of section 4.5 / 5.3.3 in the plant
    initial_pose : (x [m], y [m], heading [rad]); the robot starts at rest
    reference : ``{"kind": ..., ...}`` (hil.control.references)
    gains : c1 (3), c2 (2), kappa1, gamma1 (n_theta), gamma2 (n_p), lipschitz, predictor (5)
    adaptation : integrate the adaptive laws (false: known parameters, section 5.4)
    compensation : ``none``, ``eta`` (5.14) or ``predictor`` (5.42)
    predictor_reference : compare the prediction with q_r(t + tau_ca) (``shifted``) or q_r(t)
    predictor_age : match measurements with predictions by their ``measured`` age (echoed
        command sequence numbers) or by the ``constant`` nominal delays
    sensor_trigger : ``hold`` (tracking-error hold, default) or ``literal`` (printed triggers)
    trigger_form : every trigger's form: ``thesis`` (as printed), ``space`` (space-regularised: an
        event also needs its error outside the noise margin) or ``dynamic`` (Girard's dynamic
        threshold, with the margin) (hil.control.regularisation, docs/robust-triggering.md)
    trigger_margin : the margin, ``"auto"`` (from the noise each agent observes) or a number >= 0
        in the units of the trigger's error (0: the thesis's decisions)
    dynamic_theta, dynamic_rate : theta [s] and lambda [1/s] of the dynamic form
    sigma_modification : sigma of the adaptive laws' leakage toward the nominal parameters (each
        estimate decays at Gamma_i sigma [1/s]); ``"auto"``: SIGMA_MODIFICATION under a robust form
        with a margin in ``ca`` or ``sc``, none otherwise
    delay_sc, delay_ca : constant one-way delays robot-to-controller and back [s] (shorthands)
    netem_sc, netem_ca : each direction's netem spec (netem.spec), emulated at its receiver
    projection : box factors (lo, hi) that keep G-hat within lo..hi times nominal
    sensor_noise : standard deviations of the twin's measurement noise (x, y, theta, v, w)
    sensing : ``ideal`` (the exact state plus sensor_noise at every sample) or ``arcos`` (SIPs every
        sip_period, quantised as ARCOS reports them, noise and drift; a velocity robot then also
        takes VEL/RVEL in their units, along the accel profile) (hil.control.patrolbot)
    sip_period : [s] between SIPs with ``arcos`` sensing: 0.001 to 0.255, whole ms (ARCOS's SipCycle)
    accel : with ``arcos`` sensing, the velocity robot's (accel, decel) of v [m/s^2] and of w [rad/s^2]
    odometry_drift : with ``arcos`` sensing, (position [m/sqrt(m)], heading [rad/sqrt(m)]) drift
    plant_step : largest RK4 step of the plant integration [s]
    version : the channel configuration version, 1 at the start of a run, one more per live
        change (``changed``)
    """

    scenario: str = "custom"
    label: str = ""
    mode: str = "tt"
    zeta: float = 0.8
    T: float = 30.0
    dt: float = 0.02
    seed: int = 0
    clock: str = "lockstep"
    scheme: str = "etac"
    plant: dict = field(default_factory=lambda: {"model": "velocity"})
    uncertainty: bool = False
    initial_pose: tuple = (0.0, 0.0, 0.0)
    reference: dict = field(default_factory=lambda: {"kind": "circle", "through_start": True})
    gains: dict = field(default_factory=dict)
    adaptation: bool = True
    compensation: str = "none"
    predictor_reference: str = "shifted"
    predictor_age: str = "measured"
    sensor_trigger: str = "hold"
    trigger_form: str = "thesis"
    trigger_margin: Any = "auto"
    dynamic_theta: float = 2.0
    dynamic_rate: float = 2.0
    sigma_modification: Any = "auto"
    delay_sc: float = 0.0
    delay_ca: float = 0.0
    netem_sc: str = ""
    netem_ca: str = ""
    projection: tuple = (0.5, 2.0)
    sensor_noise: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)
    sensing: str = "ideal"
    sip_period: float = 0.1
    accel: tuple = ACCELERATIONS
    odometry_drift: tuple = (0.0, 0.0)
    plant_step: float = 0.005
    version: int = 1

    @property
    def steps(self) -> int:
        """Number of samples, T / dt."""
        return int(round(self.T / self.dt))

    def model(self, nominal: bool = False) -> RobotModel:
        """The plant model; ``nominal`` drops the time-varying uncertainty (the controller's view)."""
        params = {k: v for k, v in self.plant.items() if k != "model"}
        return make_model(self.plant["model"], {**params, "uncertain": self.uncertainty and not nominal})

    def sensor(self) -> Sensor:
        """What the twin's sensors report of its state (hil.control.patrolbot), seeded with the run's seed."""
        return Sensor(self.sensing, self.sensor_noise, self.seed, self.sip_period, self.odometry_drift)

    def trigger(self) -> TriggerForm:
        """The form of this run's triggers (hil.control.regularisation)."""
        return TriggerForm.of(self.to_dict(), self.dt)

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
                raise ConfigError(f"delay_{direction}={shorthand!r} and netem_{direction} both set a delay: give it once")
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

    def changed(self, changes: dict[str, Any]) -> "RunDescriptor":
        """The next version with ``changes`` (channel fields only), validated; ConfigError names
        an offending key or value."""
        for key in changes:
            if key not in CHANNEL_FIELDS:
                raise ConfigError(f"{key!r} cannot change during a run (only {', '.join(CHANNEL_FIELDS)})")
        data = {**self.to_dict(), **changes, "version": self.version + 1}
        return RunDescriptor.from_dict(data)

    def to_dict(self) -> dict:
        """Plain data (lists, dicts, numbers, strings) for JSON and messages."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "RunDescriptor":
        """Validate and build; raises ConfigError naming the offending key and value."""
        names = {f.name for f in dataclasses.fields(cls)}
        for key in data:
            if key not in names:
                raise ConfigError(f"unknown run key {key!r}{_suggest(key, names)}")
        kw = {k: (tuple(v) if isinstance(v, list) and k in _TUPLES else v) for k, v in data.items()}
        try:
            desc = cls(**kw)
        except TypeError as exc:
            raise ConfigError(str(exc)) from None
        desc.validate()
        return desc

    def validate(self) -> None:
        """Check every field; raise ConfigError with the key and value at the first bad one."""
        for f in dataclasses.fields(self):
            if f.name not in _AUTO:
                _like(f.name, getattr(self, f.name), _field_default(f))
        if self.sigma_modification != "auto":
            _number("sigma_modification", self.sigma_modification, lo=0.0, closed=True, what='"auto" or a number')
        _choice("mode", self.mode, MODES)
        _choice("compensation", self.compensation, COMPENSATIONS)
        _choice("sensor_trigger", self.sensor_trigger, SENSOR_TRIGGERS)
        _choice("predictor_reference", self.predictor_reference, PREDICTOR_REFERENCES)
        _choice("predictor_age", self.predictor_age, ("measured", "constant"))
        _choice("clock", self.clock, CLOCKS)
        _choice("scheme", self.scheme, SCHEMES)
        _number("dt", self.dt, lo=0.0)
        _number("T", self.T, lo=0.0)
        if self.T < self.dt or abs(self.T / self.dt - round(self.T / self.dt)) > 1e-9:
            raise ConfigError(f"T={self.T!r} must be a whole number of sampling periods dt={self.dt!r}")
        _number("plant_step", self.plant_step, lo=0.0)
        validate_sensing(self.sensing, self.sensor_noise, self.sip_period, self.odometry_drift)
        trigger_form(self.to_dict(), self.dt)
        if self.version < 1:
            raise ConfigError(f"version={self.version!r} must be at least 1")
        if self.mode != "tt":
            _number("zeta", self.zeta, lo=0.0, hi=1.0)
        for name in ("delay_sc", "delay_ca"):
            _number(name, getattr(self, name), lo=0.0, closed=True)
        for direction in ("sc", "ca"):
            self.netem(direction)
        self._validate_plant()
        self._validate_vectors()
        self._validate_reference()

    def _validate_plant(self) -> None:
        kind = self.plant.get("model")
        _choice("plant.model", kind, PLANTS)
        defaults = {f.name: f.default for f in dataclasses.fields(type(make_model(kind, {})))}
        defaults.pop("uncertain")
        for key, value in self.plant.items():
            if key == "model":
                continue
            if key not in defaults:
                raise ConfigError(f"unknown plant key 'plant.{key}' for model {kind!r}{_suggest(key, defaults)}")
            _like(f"plant.{key}", value, defaults[key])
            if key in _POSITIVE:
                _number(f"plant.{key}", value, lo=0.0)
            elif key == "d":
                _number("plant.d", value, lo=0.0, closed=True)
        model = self.model(nominal=True)
        _, p = model.parameters(0.0)
        g11, g12, g21, g22 = model.g_matrix(p)
        if abs(g11 * g22 - g12 * g21) < 1e-12:
            raise ConfigError(f"plant parameters {self.plant!r} give a singular input matrix G")

    def _validate_vectors(self) -> None:
        model = self.model(nominal=True)
        sizes = {"c1": 3, "c2": 2, "gamma1": model.n_theta, "gamma2": model.n_p, "predictor": 5}
        allowed = set(default_gains(self.plant["model"]))
        for key in self.gains:
            if key not in allowed:
                raise ConfigError(f"unknown gain 'gains.{key}'{_suggest(key, allowed)}")
        for name, size in sizes.items():
            value = self.gain(name)
            if not isinstance(value, (list, tuple)) or len(value) != size:
                raise ConfigError(f"gains.{name} must be a list of {size} numbers, got {value!r}")
            for i, x in enumerate(value):
                _number(f"gains.{name}", x, lo=0.0, closed=name.startswith("gamma"), index=i)
        _number("gains.kappa1", self.gain("kappa1"), lo=0.0, closed=True)
        _number("gains.lipschitz", self.gain("lipschitz"), lo=0.0, closed=True)
        for i, x in enumerate(self.accel):
            _number("accel", x, lo=0.0, index=i)
        lo, hi = self.projection
        _number("projection", lo, lo=0.0, index=0)
        _number("projection", hi, lo=1.0, closed=True, index=1)
        if lo > 1.0:
            raise ConfigError(f"projection[0]={lo!r} must be at most 1 (the box must hold the nominal value)")

    def _validate_reference(self) -> None:
        kind = self.reference.get("kind")
        _choice("reference.kind", kind, tuple(REFERENCE_KINDS))
        cls = REFERENCE_KINDS[kind]
        allowed = {f.name for f in dataclasses.fields(cls)} | ({"through_start"} if kind == "circle" else set())
        for key, value in self.reference.items():
            if key == "kind":
                continue
            if key not in allowed:
                raise ConfigError(f"unknown reference key 'reference.{key}' for {kind!r}{_suggest(key, allowed)}")
            _like(f"reference.{key}", value, True if key == "through_start" else getattr(cls, key))
            if key in _POSITIVE:
                _number(f"reference.{key}", value, lo=0.0)
            if key == "omega" and value == 0:
                raise ConfigError("reference.omega=0 gives a standing reference; it must be non-zero")
        if self.reference.get("through_start") and {"centre", "phase"} & set(self.reference):
            raise ConfigError("reference.through_start = true places the circle itself: drop centre and phase")


_POSITIVE = {"m", "r", "b", "I", "u_max", "v_max", "w_max", "radius", "a", "speed"}
_TUPLES = {"initial_pose", "projection", "sensor_noise", "accel", "odometry_drift"}
_AUTO = ("trigger_margin", "sigma_modification")  # "auto" or a number


def validate_sensing(sensing: Any, noise: Any, sip_period: Any, drift: Any) -> None:
    """The sensing keys of a run (robot or fleet); ConfigError names the offending one."""
    _choice("sensing", sensing, SENSINGS)
    for name, value, size in (("sensor_noise", noise, 5), ("odometry_drift", drift, 2)):
        if not isinstance(value, (list, tuple)) or len(value) != size:
            raise ConfigError(f"{name} must be a list of {size} numbers, got {value!r}")
        for i, x in enumerate(value):
            _number(name, x, lo=0.0, closed=True, index=i)
    _number("sip_period", sip_period, lo=0.0)
    lo, hi = SIP_PERIODS
    if not lo <= sip_period <= hi or abs(sip_period * 1000 - round(sip_period * 1000)) > 1e-6:
        raise ConfigError(f"sip_period={sip_period!r} must be a whole number of milliseconds from 1 to 255"
                          f" (ARCOS's SipCycle), in seconds")


def trigger_form(run: dict, dt: float) -> TriggerForm:
    """The trigger form a run's keys give (robot, fleet or benchmark run), validated; ConfigError
    names the offending key."""
    form = TriggerForm.of(run, dt)
    _choice("trigger_form", form.name, TRIGGER_FORMS)
    if form.margin != "auto":
        _number("trigger_margin", form.margin, lo=0.0, closed=True, what='"auto" or a number')
    _number("dynamic_theta", form.theta, lo=0.0)
    _number("dynamic_rate", form.rate, lo=0.0, closed=True)
    if dt * (form.rate + 1.0 / form.theta) > 1.0:
        raise ConfigError(f"dynamic_rate={form.rate!r}, dynamic_theta={form.theta!r}: dt (rate + 1/theta) must be at"
                          f" most 1 (dt={dt!r}), or the dynamic variable could turn negative between samples")
    return form


def default_gains(plant: str) -> dict:
    """Gains used where a scenario gives none: the section 4.5 / 5.3.3 values."""
    if plant == "torque":
        return {"c1": [0.4, 0.4, 4.0], "c2": [2.0, 2.0], "kappa1": 0.0, "gamma1": [10.0, 10.0],
                "gamma2": [10.0, 10.0, 10.0, 10.0], "lipschitz": 1.0, "predictor": [2.0] * 5}
    return {"c1": [0.8, 0.9, 1.2], "c2": [4.0, 4.0], "kappa1": 6.0, "gamma1": [1.0] * 4,
            "gamma2": [1.0] * 3, "lipschitz": 1.0, "predictor": [2.0] * 5}


def _choice(name: str, value: Any, allowed: tuple) -> None:
    if value not in allowed:
        raise ConfigError(f"{name}={value!r} is not one of {', '.join(allowed)}")


def _number(name: str, value: Any, lo: float | None = None, hi: float | None = None, closed: bool = False,
            finite_only: bool = False, index: int | None = None, what: str = "a finite number") -> None:
    where = f"{name}[{index}]" if index is not None else name
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where} must be {what}, got {value!r}")
    if finite_only:
        return
    if hi is not None and not lo < value < hi:
        raise ConfigError(f"{where}={value!r} must be in ({lo:g}, {hi:g})")
    if lo is not None and (value < lo or (value == lo and not closed)):
        raise ConfigError(f"{where}={value!r} must be {'>=' if closed else '>'} {lo:g}")


def _field_default(f: dataclasses.Field) -> Any:
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()


def _like(name: str, value: Any, default: Any) -> None:
    """Check that value has the shape of the default: bool, str, int, table, n numbers, or a number."""
    kinds = ((bool, "true or false"), (str, "a string"), (dict, "a table"))
    for kind, words in kinds:
        if isinstance(default, kind):
            if not isinstance(value, kind):
                raise ConfigError(f"{name} must be {words}, got {value!r}")
            return
    if isinstance(default, int):
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{name} must be an integer, got {value!r}")
    elif isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(default):
            raise ConfigError(f"{name} must be a list of {len(default)} numbers, got {value!r}")
        for i, x in enumerate(value):
            _number(name, x, finite_only=True, index=i)
    else:
        _number(name, value, finite_only=True)


def _suggest(key: str, known) -> str:
    import difflib

    close = difflib.get_close_matches(key, sorted(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
