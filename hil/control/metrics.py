"""Resource and tracking figures of a run (definitions: docs/metrics.md, DESIGN.md section 5)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

from netem.channel import percentiles  # noqa: F401  (the quantiles every figure uses: netem's delays too)

# the figures a scenario may quote from the thesis (``thesis = {...}`` in a run)
THESIS_FIGURES = frozenset({
    "control_updates", "tx_sensor", "tx_actuator", "usage_sensor_pct", "usage_actuator_pct",
    "saving_sensor_pct", "saving_actuator_pct", "saving_total_pct", "ise", "max_err_first_half",
    "max_err_second_half", "l2_u",
})


def usage_pct(transmissions: int, dt: float, T: float) -> float:
    """Channel usage (5.38): transmissions x dt / T x 100 [%]."""
    return transmissions * dt / T * 100.0


def saving_total_pct(usage_updates: float, usage_sensor: float, usage_actuator: float) -> float:
    """Table 5.3's total saving: the mean of the savings in computation and on both channels [%]."""
    return 100.0 - (usage_updates + usage_sensor + usage_actuator) / 3.0


def ise(ex: Sequence[float], ey: Sequence[float], dt: float) -> float:
    """Integral of (e_x^2 + e_y^2) dt over the samples [m^2 s]."""
    return sum(x * x + y * y for x, y in zip(ex, ey)) * dt


def max_by_half(t: Sequence[float], values: Sequence[float], T: float) -> tuple[float, float]:
    """Maximum of |value| over samples with t < T/2 and over those with t >= T/2 (nan if empty)."""
    first = [abs(v) for s, v in zip(t, values) if s < T / 2.0]
    second = [abs(v) for s, v in zip(t, values) if s >= T / 2.0]
    return (max(first) if first else math.nan), (max(second) if second else math.nan)


def l2_norm(u: Sequence[Sequence[float]]) -> float:
    """L2 norm of the input over the samples: sqrt(sum_k |u_k|^2)."""
    return math.sqrt(sum(a * a for uk in u for a in uk))


def inter_event_times(steps: Sequence[int], dt: float) -> list[float]:
    """Times [s] between consecutive events given as step indices, multiples of dt [s]."""
    return [(b - a) * dt for a, b in itertools.pairwise(steps)]


def iet_stats(steps: Sequence[int], dt: float) -> tuple[float | None, float | None, float | None]:
    """(min, mean, max) of the inter-event times [s]; None where fewer than two events."""
    iet = inter_event_times(steps, dt)
    if not iet:
        return None, None, None
    return min(iet), sum(iet) / len(iet), max(iet)


def consecutive(steps: Sequence[int]) -> int:
    """Events one sample after the previous event (steps given as indices)."""
    return sum(1 for a, b in itertools.pairwise(steps) if b - a == 1)


def event_steps(mode: str, sensor_sent: Sequence[int], actuator_sent: Sequence[int]) -> Sequence[int]:
    """The events whose inter-event times a run reports: sensor transmissions in sc, actuator otherwise."""
    return sensor_sent if mode == "sc" else actuator_sent


def run_figures(desc, robot: dict, controller: dict, netem: dict, phases: dict | None = None) -> dict:
    """Merge the two sides' summaries (RobotAgent.summary, ControllerAgent.summary) into the
    run's figures, keyed as in the JSON output, with ``phases``: the figures of each phase (a
    configuration version in force over a range of steps), computed the same way over its
    steps. ``phases`` maps each version to (its descriptor, its netem figures per direction).

    A switched run's own configuration keys (mode, zeta, ...) are those it started with; its
    inter-event times are over each phase's scheme's events, and ``j_positive_steps`` adds up
    the phases' (None if every phase was ``sc``)."""
    figures = _figures(desc, desc.T, robot, controller, netem)
    phases = phases or {desc.version: (desc, netem)}
    out = []
    for rp, cp in zip(robot["phases"], controller["phases"]):
        if (rp["version"], rp["start_step"]) != (cp["version"], cp["start_step"]):
            raise ValueError(f"the agents' phases differ: robot {rp['version']} from step {rp['start_step']}, "
                             f"controller {cp['version']} from step {cp['start_step']}")
        phase_desc, phase_netem = phases[rp["version"]]
        span = (rp["end_step"] - rp["start_step"]) * desc.dt
        out.append({"version": rp["version"], "start_step": rp["start_step"], "end_step": rp["end_step"],
                    "start_s": rp["start_step"] * desc.dt, "end_s": rp["end_step"] * desc.dt,
                    **_figures(phase_desc, span, rp, cp, phase_netem)})
    if len(robot["phases"]) != len(controller["phases"]):
        raise ValueError(f"the agents report {len(robot['phases'])} and {len(controller['phases'])} phases")
    figures["phases"] = out
    # the margin of the side whose trigger makes the events, and the controller's estimates
    figures["margin_held_back"] = (robot if desc.mode == "sc" else controller).get("margin_held_back")
    figures["estimates"] = controller.get("estimates", [])
    if len(out) > 1:  # the run's events are each phase's scheme's events
        events = [k for rp, cp, p in zip(robot["phases"], controller["phases"], out)
                  for k in event_steps(p["mode"], rp["sent"], cp["sent"])]
        figures["iet_min"], figures["iet_mean"], figures["iet_max"] = iet_stats(events, desc.dt)
        figures["consecutive_events"] = consecutive(events)
        counts = [p["j_positive_steps"] for p in out if p["j_positive_steps"] is not None]
        figures["j_positive_steps"] = sum(counts) if counts else None
    return figures


def _figures(desc, T: float, robot: dict, controller: dict, netem: dict) -> dict:
    """The figures of T seconds of a run under configuration ``desc``."""
    dt = desc.dt
    events = event_steps(desc.mode, robot["sent"], controller["sent"])
    iet_min, iet_mean, iet_max = iet_stats(events, dt)
    usage_s = usage_pct(robot["tx_sensor"], dt, T)
    usage_a = usage_pct(controller["tx_actuator"], dt, T)
    usage_c = usage_pct(controller["control_updates"], dt, T)
    return {
        "scenario": desc.scenario, "label": desc.label, "mode": desc.mode,
        "zeta": None if desc.mode == "tt" else desc.zeta, "uncertainty": desc.uncertainty,
        "compensation": desc.compensation, "sensor_trigger": desc.sensor_trigger, "clock": desc.clock,
        "sensing": desc.sensing, "trigger_form": desc.trigger_form, "trigger_margin": desc.trigger_margin,
        "sigma_modification": desc.leakage,
        "T": T, "dt": dt, "seed": desc.seed,
        "delay_sc": desc.nominal_delay("sc"), "delay_ca": desc.nominal_delay("ca"),
        "control_updates": controller["control_updates"], "tx_sensor": robot["tx_sensor"],
        "tx_actuator": controller["tx_actuator"],
        "usage_sensor_pct": usage_s, "usage_actuator_pct": usage_a,
        "saving_sensor_pct": 100.0 - usage_s, "saving_actuator_pct": 100.0 - usage_a,
        "saving_total_pct": saving_total_pct(usage_c, usage_s, usage_a),
        **{k: robot[k] for k in ("ise", "max_err_first_half", "max_err_second_half",
                                 "max_heading_err_first_half", "max_heading_err_second_half", "l2_u")},
        "iet_min": iet_min, "iet_mean": iet_mean, "iet_max": iet_max, "consecutive_events": consecutive(events),
        "j_positive_steps": controller["j_positive_steps"] if desc.mode != "sc" else None,
        "projection_steps": controller["projection_steps"],
        "clamped_commands": robot["clamped"], "resent_states": robot["resent"], "dropped_commands": robot["dropped"],
        "dropped_states": controller["dropped"], "netem": netem,
    }


