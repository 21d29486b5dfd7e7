"""The strict-feedback benchmarks of chapters 2 and 3: run a ``BenchmarkRun`` (its scheme against
its plant, by ``hil.strict_feedback.loop.simulate``) and compute its figures: the robot runs' JSON
keys (those without meaning here are null) and ``scheme``, ``tau``, ``events``,
``stabilization_error`` and ``diverged`` (definitions: docs/strict-feedback.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hil.control import metrics
from hil.strict_feedback.etac import BacksteppingETAC
from hil.strict_feedback.etsmc import SlidingModeScheme
from hil.strict_feedback.loop import LoopResult, simulate
from hil.strict_feedback.plants import CylindricalArm, SingleLinkManipulator
from hil.strict_feedback.scenario import BenchmarkRun
from hil.strict_feedback.sensor_etac import SensorSideETAC, SensorTrigger
from hil.strict_feedback.state_predictor import PredictorETAC
from hil.strict_feedback.xing import XingScheme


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
    steps = round(run.T / run.dt)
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
        "iet_min": iet_min, "iet_mean": iet_mean, "iet_max": iet_max,
        "consecutive_events": metrics.consecutive(r.events),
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
