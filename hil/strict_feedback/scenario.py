"""A run of the strict-feedback benchmarks (``kind = "strict-feedback"``, docs/scenarios.md): the
validated model the one scenario loader (hil.scenarios) builds from each ``[[runs]]`` table."""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from hil.control.regularisation import TriggerForm
from hil.control.sampling import delay_steps
from hil.protocol.descriptor import TriggerKeys
from hil.protocol.validation import Flag, Integer, Number, Text, suggest
from hil.strict_feedback.plants import CylindricalArm
from hil.strict_feedback.sensor_etac import Bound
from hil.strict_feedback.state_predictor import Correction

THESIS_KEYS = frozenset({"events", "stabilization_error", "iet_min", "iet_max", "iet_mean"})
# per plant: its schemes, compensations and gains (defaults from sections 2.4, 3.4 and Appendix A.1)
PLANTS: dict[str, dict[str, Any]] = {
    "manipulator": {
        "states": 2,
        "schemes": ("tt", "etac", "etsmc", "xing-fixed", "xing-relative", "xing-switching"),
        "compensations": ("none", "eta"),
        "gains": {"MgL": 10.0, "J": 1.0, "B": 2.0, "B_hat0": 1.5, "c1": 0.5, "c2": 1.0, "gamma": 1.0,
                  "kappa1": 2.0, "K": 1.0, "L": 6.0, "sigma": 0.8, "alpha": 0.8, "rho1": 8.0, "rho2": 1.0,
                  "delta": 0.2, "Omega": 30.0, "eps": 10.0},
    },
    "cylindrical-arm": {
        "states": 6,
        "schemes": ("tt", "etac"),
        "compensations": ("none", "predictor"),
        "gains": {"m1": 3.0, "m2": 1.0, "J": 5.0, "g": 9.81, "C1": [4.0, 4.0, 4.0], "C2": [1.0, 1.0, 1.0],
                  "K1": [2.0, 2.0, 2.0], "K2": [2.0, 2.0, 2.0], "L": 1.0, "theta0": [0.2, 4.905, 0.5],
                  "G0": [0.16, 0.2, 0.8], "gamma1": [0.1, 0.1, 0.1], "gamma2": [1e-4, 1e-4, 1e-4],
                  "theta_star": 12.0, "g_star": 1.5, "g_box": [0.25, 4.0]},
    },
}
# what each gain may be (the others are any finite number)
POSITIVE = {"J", "c1", "c2", "kappa1", "sigma", "alpha", "rho1", "rho2", "Omega", "eps", "m2", "C1", "C2"}
NON_NEGATIVE = {"MgL", "B", "gamma", "K", "L", "m1", "K1", "K2", "gamma1", "gamma2"}
Numbers = Any  # a list of finite numbers (checked in the validators, whose lengths depend on the plant)


class BenchmarkRun(TriggerKeys):
    """One run of a benchmark scenario: a ``scheme`` run in-process against a ``plant`` by
    hil.strict_feedback.loop.simulate (fields as in the TOML; ``gains`` completed with the plant's)."""

    scenario: Text = Field("custom", description="the scenario's name (for tables)",
                           json_schema_extra={"values": "string"})
    label: Text = Field("", description="the run's column in the table (default: the scheme)",
                        json_schema_extra={"values": "string"})
    plant: Literal["manipulator", "cylindrical-arm"] = Field(
        description="(2.62) or (3.64)", json_schema_extra={"values": "`manipulator`, `cylindrical-arm`",
                                                           "shown": "(required)"})
    scheme: Text = Field(description="`etac` is the proposed scheme of the plant's chapter; `tt` is that law sent at"
                         " every sample", json_schema_extra={"values": "manipulator: `tt`, `etac`, `etsmc`, "
                         "`xing-fixed`, `xing-relative`, `xing-switching`; arm: `tt`, `etac`", "shown": "(required)"})
    T: Number = Field(gt=0, description="run length [s]", json_schema_extra={"values": "> 0", "shown": "(required)"})
    dt: Number = Field(gt=0, description="sampling period [s]",
                       json_schema_extra={"values": "> 0", "shown": "(required)"})
    x0: Numbers = Field(description="initial state [rad, rad/s] / [rad, m, m, rad/s, m/s, m/s]",
                        json_schema_extra={"values": "2 (manipulator) or 6 (arm) numbers", "shown": "(required)"})
    tau: Number = Field(0.0, ge=0, description="the input delay (chapter 2) or the round trip τ_pc + τ_ca, split in "
                        "halves (chapter 3) [s]", json_schema_extra={"values": "≥ 0, a whole number of dt"})
    zeta: Number = Field(0.5, gt=0, lt=1, description="the proposed scheme's trigger parameter (`--zeta` sweeps it)",
                         json_schema_extra={"values": "(0, 1)"})
    compensation: Text = Field("none", description="delay compensation of the proposed scheme", json_schema_extra={
        "values": "manipulator: `none`, `eta` (2.35-2.36); arm: `none`, `predictor` (3.36-3.37)"})
    # its default is the plant's (_plant_defaults)
    uncertainty: Flag = Field(False, description="arm: unknown Θ, G (section 3.2's adaptive scheme, τ = 0 only); "
                              "manipulator: B unknown to the adaptive schemes (always)",
                              json_schema_extra={"values": "bool", "shown": "manipulator: true; arm: false"})
    sensor_trigger: Bound = Field(
        "product", description="the chapter-3 trigger: the bound of (3.18)/(3.61), or (3.23)/(3.62) as printed "
        "(docs/errata.md)")
    correction: Correction = Field("exponential", description="the predictor's correction (docs/errata.md)")
    gains: dict = Field(default_factory=dict, description="manipulator: `MgL`, `J`, `B`, `B_hat0`, `c1`, `c2`, "
                        "`gamma`, `kappa1`, `K`, `L`, `sigma`, `alpha`, `rho1`, `rho2`, `delta`, `Omega`, `eps`; "
                        "arm: `m1`, `m2`, `J`, `g`, `C1`, `C2`, `K1`, `K2` (3 each), `L`, `theta0`, `G0`, `gamma1`, "
                        "`gamma2` (3 each), `theta_star`, `g_star`, `g_box`", json_schema_extra={
                            "values": "table", "shown": "section 2.4, A.1, 3.4 values"})
    sensor_noise: Numbers = Field(None, description="standard deviations of the white noise on what the scheme "
                                  "measures (the figures stay on the true state)",
                                  json_schema_extra={"values": "one number ≥ 0 per state", "shown": "zeros"})
    seed: Integer = Field(0, description="seed of that noise (`--seed`)", json_schema_extra={"values": "integer"})

    @model_validator(mode="before")
    @classmethod
    def _plant_defaults(cls, data: Any) -> Any:
        """The defaults that depend on the plant: uncertainty, the gains, no noise."""
        if not isinstance(data, dict) or data.get("plant") not in PLANTS:
            return data
        spec = PLANTS[data["plant"]]
        gains = data.get("gains", {})
        if not isinstance(gains, dict):
            raise ValueError(f"gains must be a table, got {gains!r}")
        for key in gains:
            if key not in spec["gains"]:
                raise ValueError(f"unknown gain {key!r}{suggest(key, spec['gains'])}")
        return {"uncertainty": data["plant"] == "manipulator", "sensor_noise": [0.0] * spec["states"], **data,
                "gains": {**spec["gains"], **gains}}

    @field_validator("scheme", "compensation")
    @classmethod
    def _known(cls, value, info):
        known = {name for spec in PLANTS.values() for name in spec[info.field_name + "s"]}
        if value not in known:
            raise ValueError(f"{info.field_name}={value!r} is not one of {', '.join(sorted(known))}"
                             f"{suggest(value, known)}")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> BenchmarkRun:
        spec = PLANTS[self.plant]
        for key, known in (("scheme", spec["schemes"]), ("compensation", spec["compensations"])):
            if getattr(self, key) not in known:
                raise ValueError(f"{key}={getattr(self, key)!r} is not one of {', '.join(known)} (the {self.plant})")
        if self.dt > self.T:
            raise ValueError(f"T={self.T!r} is shorter than one sample, dt={self.dt!r}")
        delay_steps(self.tau, self.dt)
        for name, values in (("x0", self.x0), ("sensor_noise", self.sensor_noise)):
            if not isinstance(values, (list, tuple)) or len(values) != spec["states"]:
                raise ValueError(f"{name} must list the {spec['states']} states of the {self.plant}, got {values!r}")
            for v in values:
                _finite(name, v, low=0.0 if name == "sensor_noise" else None)
        self._check_gains()
        self.check_dynamic(self.dt)
        if self.plant == "cylindrical-arm" and self.uncertainty and (self.tau or self.compensation != "none"):
            raise ValueError("section 3.2's adaptive scheme (uncertainty = true) has no delay handling; section "
                             "3.3's (tau, compensation) needs known parameters (uncertainty = false)")
        if self.plant == "manipulator" and not self.uncertainty:
            raise ValueError("the manipulator's damping B is unknown to the adaptive schemes of chapter 2"
                             " (uncertainty = true; ETSMC uses the true B)")
        if self.plant == "manipulator" and self.scheme.startswith("xing") and self.compensation != "none":
            raise ValueError("Xing et al.'s controller has no delay compensation (compensation = 'none')")
        return self

    def _check_gains(self) -> None:
        """Each gain's type and sign, then the checks that involve several, or the plant's true parameters."""
        defaults, g = PLANTS[self.plant]["gains"], self.gains
        for key, value in g.items():
            want = defaults[key]
            if isinstance(want, list):
                if not isinstance(value, (list, tuple)) or len(value) != len(want):
                    raise ValueError(f"gains.{key} must be a list of {len(want)} numbers, got {value!r}")
                for v in value:
                    _finite(f"gains.{key}", v)
            else:
                _finite(f"gains.{key}", value)
            values = value if isinstance(value, (list, tuple)) else [value]
            if (key in POSITIVE and min(values) <= 0.0) or (key in NON_NEGATIVE and min(values) < 0.0):
                raise ValueError(f"gains.{key}={value!r} must be {'> 0' if key in POSITIVE else '>= 0'}")
        if self.plant == "manipulator":
            if not 0.0 < g["delta"] < 1.0:
                raise ValueError(f"gains.delta={g['delta']!r} must be in (0, 1)")
            return
        lo, hi = g["g_box"]
        if not 0.0 < lo <= 1.0 <= hi:
            raise ValueError(f"gains.g_box={g['g_box']!r} must be [lo, hi] with 0 < lo <= 1 <= hi"
                             f" (a sign-preserving box around G-hat(0))")
        if 0.0 in g["G0"]:
            raise ValueError(f"gains.G0={g['G0']!r}: every diagonal entry of G-hat(0) must be nonzero")
        model = CylindricalArm(m1=g["m1"], m2=g["m2"], J=g["J"], g=g["g"]).model()
        theta, G = float(np.linalg.norm(model.theta)), float(np.linalg.norm(model.G))
        if g["theta_star"] <= theta or g["g_star"] <= G:
            raise ValueError(f"gains.theta_star={g['theta_star']!r} and gains.g_star={g['g_star']!r} must exceed"
                             f" |Theta| = {theta:.4g} and |G| = {G:.4g} of this arm (Assumption 3)")

    # -- what the run is ------------------------------------------------------------------------
    @property
    def mode(self) -> str:
        """Which channel is event-triggered: ``ca`` (the command), ``sc`` (the state) or ``tt``."""
        if self.scheme == "tt":
            return "tt"
        return "ca" if self.plant == "manipulator" and self.scheme != "etsmc" else "sc"

    @property
    def delays(self) -> tuple[float, float]:
        """(sensor-to-controller, controller-to-actuator) delays [s]: chapter 2's delay is at the
        input; chapter 3's round trip is split in halves."""
        if self.plant == "manipulator":
            return 0.0, self.tau
        n = delay_steps(self.tau, self.dt)
        return (n // 2) * self.dt, (n - n // 2) * self.dt

    @property
    def trigger(self) -> TriggerForm:
        """The proposed scheme's trigger form (hil.control.regularisation)."""
        return self.trigger_at(self.dt)

    def replaced(self, **changes: Any) -> BenchmarkRun:
        """This run with ``changes``, validated."""
        return BenchmarkRun.model_validate({**self.model_dump(), **changes})


def _finite(where: str, value: Any, low: float | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where} must be a finite number, got {value!r}")
    if low is not None and value < low:
        raise ValueError(f"{where}={value!r} must be >= {low:g}")
