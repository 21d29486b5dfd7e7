"""The strict-feedback benchmarks of chapters 2 and 3 as scenarios: load, run, figures.

A benchmark scenario is a TOML file like the robot's (docs/scenarios.md) with ``kind =
"strict-feedback"``: a header, ``[defaults]`` and ``[[runs]]``, each run naming a ``scheme``
run in-process against a ``plant`` by ``hil.strict_feedback.loop.simulate``. Its figures carry
the robot runs' JSON keys (those without meaning here are null) and ``scheme``, ``tau``,
``events``, ``stabilization_error`` and ``diverged`` (definitions: docs/strict-feedback.md).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from hil.control import metrics
from hil.protocol.descriptor import ConfigError, _suggest, trigger_form
from hil.control.regularisation import KEYS as TRIGGER_KEYS, TriggerForm
from hil.scenarios import parts, thesis_figures
from hil.strict_feedback.etac import BacksteppingETAC
from hil.strict_feedback.etsmc import SlidingModeScheme
from hil.control.sampling import delay_steps
from hil.strict_feedback.loop import LoopResult, simulate
from hil.strict_feedback.plants import CylindricalArm, SingleLinkManipulator
from hil.strict_feedback.sensor_etac import BOUNDS, SensorSideETAC, SensorTrigger
from hil.strict_feedback.state_predictor import CORRECTIONS, PredictorETAC
from hil.strict_feedback.xing import XingScheme

KIND = "strict-feedback"
HEADER_KEYS = {"name", "title", "source", "table", "kind", "defaults", "runs"}
RUN_KEYS = {"label", "plant", "scheme", "T", "dt", "x0", "tau", "zeta", "compensation", "uncertainty",
            "sensor_trigger", "correction", "gains", "thesis", "sensor_noise", "seed", *TRIGGER_KEYS}
THESIS_KEYS = {"events", "stabilization_error", "iet_min", "iet_max", "iet_mean"}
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


@dataclass(frozen=True)
class BenchmarkRun:
    """One validated run of a benchmark scenario (fields as in the TOML; ``gains`` complete)."""

    scenario: str
    label: str
    plant: str
    scheme: str
    T: float
    dt: float
    x0: tuple
    tau: float
    zeta: float
    compensation: str
    uncertainty: bool
    sensor_trigger: str
    correction: str
    gains: dict = field(hash=False)
    trigger: TriggerForm = TriggerForm()
    sensor_noise: tuple = ()  # standard deviation of the measurement noise on each state (none: exact)
    seed: int = 0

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


@dataclass
class Benchmark:
    """A loaded benchmark scenario."""

    name: str
    title: str
    source: str
    table: str
    runs: list[BenchmarkRun]
    thesis: list[dict]


def is_benchmark(data: dict) -> bool:
    """Whether parsed scenario data is a strict-feedback benchmark."""
    return data.get("kind") == KIND


def load(origin: str, data: dict, overrides: Iterable[tuple[str, Any]] = (), zetas: list[float] | None = None) -> Benchmark:
    """Validate parsed scenario data; ``overrides`` (dotted key, value) apply to every run (a
    ``gains.NAME`` key to a gain), ``zetas`` replaces zeta in every run of the proposed scheme
    (``etac``, the only one with a zeta) with each value. The thesis's figures are dropped from runs that either changed."""
    defaults, raw, name = parts(origin, data, HEADER_KEYS)
    overrides = list(overrides)
    runs, thesis = [], []
    for i, run in enumerate(raw):
        if not isinstance(run, dict):
            raise ConfigError(f"{origin}: runs[{i}] must be a table")
        for table, what in ((defaults.get("gains", {}), "[defaults] gains"), (run.get("gains", {}), f"runs[{i}].gains")):
            if not isinstance(table, dict):
                raise ConfigError(f"{origin}: {what} must be a table, got {table!r}")
        merged = {**copy.deepcopy(defaults), **copy.deepcopy(run)}
        merged["gains"] = {**defaults.get("gains", {}), **run.get("gains", {})}
        figures = merged.pop("thesis", {})
        for key, value in overrides:
            head, _, rest = key.partition(".")
            if head == "gains" and rest:
                merged["gains"][rest] = value
            else:
                merged[key] = value
        for zeta in zetas if zetas is not None and merged.get("scheme") == "etac" else [None]:
            one = dict(merged, zeta=zeta) if zeta is not None else merged
            where = f"{origin}: run {i + 1} ({merged.get('label', merged.get('scheme'))})"
            runs.append(_run(name, one, where))
            changed = any(key != "seed" for key, _ in overrides) or zeta is not None
            thesis.append({} if changed else thesis_figures(figures, THESIS_KEYS, f"{where}: "))
    return Benchmark(name, str(data.get("title", name)), str(data.get("source", "")), str(data.get("table", "")),
                     runs, thesis)


def _number(where: str, key: str, value: Any, low: float = -math.inf, high: float = math.inf,
            open_low: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{where}: {key} must be a finite number, got {value!r}")
    if value < low or (open_low and value == low) or value > high:
        raise ConfigError(f"{where}: {key}={value!r} is out of range")
    return float(value)


def _choice(where: str, key: str, value: Any, known: Iterable[str]) -> str:
    known = tuple(known)
    if value not in known:
        raise ConfigError(f"{where}: {key}={value!r} is not one of {', '.join(known)}"
                          f"{_suggest(str(value), known)}")
    return value


def _run(name: str, run: dict, where: str) -> BenchmarkRun:
    for key in run:
        if key not in RUN_KEYS:
            raise ConfigError(f"{where}: unknown run key {key!r}{_suggest(key, RUN_KEYS)}")
    plant = _choice(where, "plant", run.get("plant"), PLANTS)
    spec = PLANTS[plant]
    scheme = _choice(where, "scheme", run.get("scheme"), spec["schemes"])
    T = _number(where, "T", run.get("T"), 0.0, open_low=True)
    dt = _number(where, "dt", run.get("dt"), 0.0, open_low=True)
    if T < dt:
        raise ConfigError(f"{where}: T={T!r} is shorter than one sample, dt={dt!r}")
    tau = _number(where, "tau", run.get("tau", 0.0), 0.0)
    try:
        delay_steps(tau, dt)
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    x0 = run.get("x0")
    if not isinstance(x0, list) or len(x0) != spec["states"]:
        raise ConfigError(f"{where}: x0 must list the {spec['states']} initial states of the {plant}, got {x0!r}")
    x0 = tuple(_number(where, "x0", v) for v in x0)
    zeta = _number(where, "zeta", run.get("zeta", 0.5), 0.0, 1.0, open_low=True)
    if zeta == 1.0:
        raise ConfigError(f"{where}: zeta=1.0 is out of range (0, 1)")
    compensation = _choice(where, "compensation", run.get("compensation", "none"), spec["compensations"])
    uncertainty = run.get("uncertainty", plant == "manipulator")
    if not isinstance(uncertainty, bool):
        raise ConfigError(f"{where}: uncertainty must be true or false, got {uncertainty!r}")
    form = _choice(where, "sensor_trigger", run.get("sensor_trigger", "product"), BOUNDS)
    correction = _choice(where, "correction", run.get("correction", "exponential"), CORRECTIONS)
    gains = _gains(where, spec["gains"], run.get("gains", {}))
    _physical(where, plant, gains)
    try:
        trigger = trigger_form(run, dt)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    noise = run.get("sensor_noise", [0.0] * spec["states"])
    if not isinstance(noise, list) or len(noise) != spec["states"]:
        raise ConfigError(f"{where}: sensor_noise must list {spec['states']} standard deviations, got {noise!r}")
    noise = tuple(_number(where, "sensor_noise", v, 0.0) for v in noise)
    seed = run.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(f"{where}: seed must be an integer, got {seed!r}")
    if plant == "cylindrical-arm" and uncertainty and (tau or compensation != "none"):
        raise ConfigError(f"{where}: section 3.2's adaptive scheme (uncertainty = true) has no delay handling; "
                          f"section 3.3's (tau, compensation) needs known parameters (uncertainty = false)")
    if plant == "manipulator" and not uncertainty:
        raise ConfigError(f"{where}: the manipulator's damping B is unknown to the adaptive schemes of chapter 2"
                          f" (uncertainty = true; ETSMC uses the true B)")
    if plant == "manipulator" and scheme.startswith("xing") and compensation != "none":
        raise ConfigError(f"{where}: Xing et al.'s controller has no delay compensation (compensation = 'none')")
    return BenchmarkRun(name, str(run.get("label", scheme)), plant, scheme, T, dt, x0, tau, zeta, compensation,
                        uncertainty, form, correction, gains, trigger, noise, seed)


def _gains(where: str, defaults: dict, given: Any) -> dict:
    if not isinstance(given, dict):
        raise ConfigError(f"{where}: gains must be a table, got {given!r}")
    out = dict(defaults)
    for key, value in given.items():
        if key not in defaults:
            raise ConfigError(f"{where}: unknown gain {key!r}{_suggest(key, defaults)}")
        want = defaults[key]
        if isinstance(want, list):
            if not isinstance(value, list) or len(value) != len(want):
                raise ConfigError(f"{where}: gains.{key} must be a list of {len(want)} numbers, got {value!r}")
            out[key] = [_number(where, f"gains.{key}", v) for v in value]
        else:
            out[key] = _number(where, f"gains.{key}", value)
    for key, value in out.items():
        values = value if isinstance(value, list) else [value]
        if key in POSITIVE and min(values) <= 0.0 or key in NON_NEGATIVE and min(values) < 0.0:
            raise ConfigError(f"{where}: gains.{key}={value!r} must be {'> 0' if key in POSITIVE else '>= 0'}")
    return out


def _physical(where: str, plant: str, g: dict) -> None:
    """The checks that involve several gains, or the plant's true parameters."""
    if plant == "manipulator":
        if not 0.0 < g["delta"] < 1.0:
            raise ConfigError(f"{where}: gains.delta={g['delta']!r} must be in (0, 1)")
        return
    lo, hi = g["g_box"]
    if not 0.0 < lo <= 1.0 <= hi:
        raise ConfigError(f"{where}: gains.g_box={g['g_box']!r} must be [lo, hi] with 0 < lo <= 1 <= hi"
                          f" (a sign-preserving box around G-hat(0))")
    if 0.0 in g["G0"]:
        raise ConfigError(f"{where}: gains.G0={g['G0']!r}: every diagonal entry of G-hat(0) must be nonzero")
    model = CylindricalArm(m1=g["m1"], m2=g["m2"], J=g["J"], g=g["g"]).model()
    theta, G = float(np.linalg.norm(model.theta)), float(np.linalg.norm(model.G))
    if g["theta_star"] <= theta or g["g_star"] <= G:
        raise ConfigError(f"{where}: gains.theta_star={g['theta_star']!r} and gains.g_star={g['g_star']!r} must exceed"
                          f" |Theta| = {theta:.4g} and |G| = {G:.4g} of this arm (Assumption 3)")


@dataclass
class BenchmarkResult:
    """A finished run: the run, its figures (the JSON keys) and the loop's samples."""

    run: BenchmarkRun
    figures: dict
    loop: LoopResult


def scheme_for(run: BenchmarkRun):
    """(the plant's update function f(t, x, u), the scheme) of a run."""
    g = run.gains
    if run.plant == "manipulator":
        plant = SingleLinkManipulator(J=g["J"], B=g["B"], MgL=g["MgL"])
        if run.scheme == "etsmc":
            return plant.f, SlidingModeScheme(plant, g["c1"], g["K"], g["L"], g["sigma"], g["alpha"])
        law = BacksteppingETAC(delta2=lambda x: -plant.MgL / plant.J * math.sin(x[0]),
                               phi2=lambda x: (-x[1] / plant.J,), theta0=(g["B_hat0"],), c1=g["c1"], c2=g["c2"],
                               gamma=(g["gamma"],), zeta=run.zeta, kappa1=g["kappa1"], tau=run.tau, dt=run.dt,
                               compensate=run.compensation == "eta", time_triggered=run.scheme == "tt",
                               form=run.trigger)
        if run.scheme.startswith("xing"):
            return plant.f, XingScheme(law, run.scheme[5:], g["rho1"], g["rho2"], g["delta"], g["Omega"], g["eps"])
        return plant.f, law
    arm = CylindricalArm(m1=g["m1"], m2=g["m2"], J=g["J"], g=g["g"])
    model = arm.model()
    C1, C2 = np.diag(g["C1"]), np.diag(g["C2"])
    tt = run.scheme == "tt"
    if run.uncertainty:
        trigger = SensorTrigger(C1, C2, run.zeta, g["theta_star"], g["g_star"], run.sensor_trigger, g["L"], run.trigger)
        return arm.f, SensorSideETAC(model.phi, g["theta0"], np.diag(g["G0"]), trigger, g["gamma1"], g["gamma2"],
                                     run.dt, tuple(g["g_box"]), time_triggered=tt)
    trigger = SensorTrigger(C1, C2, run.zeta, float(np.linalg.norm(model.theta)), bound=run.sensor_trigger, L=g["L"],
                            form=run.trigger)
    tau_sc, tau_ca = run.delays
    return arm.f, PredictorETAC(model, trigger, tau_sc, tau_ca, run.dt, run.compensation == "predictor",
                                g["K1"], g["K2"], run.correction, time_triggered=tt)


def simulate_run(run: BenchmarkRun) -> BenchmarkResult:
    """Run one benchmark run in-process and compute its figures."""
    f, scheme = scheme_for(run)
    result = simulate(f, scheme, run.x0, run.T, run.dt, tau=run.delays[1], noise=run.sensor_noise, seed=run.seed)
    return BenchmarkResult(run, figures(run, result, scheme), result)


def outputs(run: BenchmarkRun, x) -> tuple:
    """The plant's outputs y in a state x: q for the manipulator, (x1, x2, x3) for the arm."""
    return tuple(x[:1]) if run.plant == "manipulator" else tuple(x[:3])


def figures(run: BenchmarkRun, r: LoopResult, scheme) -> dict:
    """The figures of a run (the JSON keys; definitions in docs/strict-feedback.md)."""
    steps = int(round(run.T / run.dt))
    err = [math.sqrt(sum(v * v for v in outputs(run, x))) for x in r.x]
    first, second = metrics.max_by_half(r.t, err, run.T)
    tx_sensor = len(r.events) if run.mode == "sc" else steps
    tx_actuator = len(r.sent)
    updates = steps if run.mode == "ca" else len(r.sent)
    usage_s, usage_a, usage_c = (metrics.usage_pct(n, run.dt, run.T) for n in (tx_sensor, tx_actuator, updates))
    iet_min, iet_mean, iet_max = r.iet()
    final = math.sqrt(sum(v * v for v in outputs(run, r.final)))
    delay_sc, delay_ca = run.delays
    return {
        "scenario": run.scenario, "label": run.label, "scheme": run.scheme, "plant": run.plant, "mode": run.mode,
        "zeta": run.zeta if run.scheme == "etac" else None,
        "uncertainty": run.uncertainty, "compensation": run.compensation,
        "sensor_trigger": run.sensor_trigger if run.plant == "cylindrical-arm" else None, "clock": None,
        "T": run.T, "dt": run.dt, "seed": run.seed, "tau": run.tau, "delay_sc": delay_sc, "delay_ca": delay_ca,
        "events": len(r.events), "control_updates": updates, "tx_sensor": tx_sensor, "tx_actuator": tx_actuator,
        "usage_sensor_pct": usage_s, "usage_actuator_pct": usage_a,
        "saving_sensor_pct": 100.0 - usage_s, "saving_actuator_pct": 100.0 - usage_a,
        "saving_total_pct": metrics.saving_total_pct(usage_c, usage_s, usage_a),
        "ise": sum(e * e for e in err) * run.dt, "max_err_first_half": first, "max_err_second_half": second,
        "max_heading_err_first_half": None, "max_heading_err_second_half": None, "l2_u": metrics.l2_norm(r.u),
        "iet_min": iet_min, "iet_mean": iet_mean, "iet_max": iet_max, "consecutive_events": metrics.consecutive(r.events),
        "sensing": "ideal", "trigger_form": run.trigger.name if run.scheme == "etac" else None,
        "trigger_margin": run.trigger.margin if run.scheme == "etac" else None,
        "sigma_modification": None, "estimates": None, "margin_held_back": None,
        "j_positive_steps": getattr(scheme, "j_positive_steps", None),
        "projection_steps": getattr(scheme, "projection_steps", None),
        "clamped_commands": None, "resent_states": None, "dropped_commands": None, "dropped_states": None,
        "netem": None, "phases": None,
        "stabilization_error": final, "diverged": r.diverged,
        "diverged_at_s": len(r.t) * run.dt if r.diverged else None,
    }
