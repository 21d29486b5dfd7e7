"""Tables of a scenario's runs in the thesis's layout, with the thesis's figures beside ours."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil.tables import cell, grid

if TYPE_CHECKING:
    from hil.scenarios import Scenario

# (our key, the thesis's column label); each column is labelled by what it counts (DESIGN.md section 5)
LAYOUTS: dict[str, list[tuple[str, str]]] = {
    "4.1": [("control_updates", "#Control updates"), ("tx_sensor", "Robot-to-controller"),
            ("tx_actuator", "Controller-to-robot"), ("ise", ""), ("max_err_second_half", "")],
    "5.1": [("tx_actuator", "#Control update"), ("usage_actuator_pct", "%Channel usage"),
            ("saving_actuator_pct", "%Saving"), ("ise", "ISE"), ("max_err_first_half", "Max Abs Err [0-T/2]"),
            ("max_err_second_half", "Max Abs Err [T/2-T]"), ("l2_u", "L2 norm (u)")],
    "5.3": [("control_updates", "#Control update"), ("usage_sensor_pct", "Robot-to-controller"),
            ("usage_actuator_pct", "Controller-to-robot"), ("saving_total_pct", "Saving"),
            ("max_err_second_half", "")],
}
GENERIC = [("control_updates", ""), ("tx_sensor", ""), ("tx_actuator", ""), ("usage_sensor_pct", ""),
           ("usage_actuator_pct", ""), ("ise", ""), ("max_err_first_half", ""), ("max_err_second_half", ""),
           ("l2_u", "")]
PHASES = [("version", ""), ("start_s", ""), ("end_s", ""), ("mode", ""), ("zeta", ""), ("compensation", ""),
          ("delay_sc", ""), ("delay_ca", ""), ("tx_sensor", ""), ("tx_actuator", ""), ("usage_sensor_pct", ""),
          ("usage_actuator_pct", ""), ("max_err_second_half", "")]
EVENTS = [("trigger_form", ""), ("iet_min", ""), ("iet_mean", ""), ("iet_max", ""), ("consecutive_events", ""),
          ("j_positive_steps", ""), ("projection_steps", ""), ("clamped_commands", ""), ("netem_lost", "")]


def _value(fig: dict, key: str):
    if key == "netem_lost":  # messages netem dropped, robot-to-controller / controller-to-robot
        return "/".join(str(sum(fig["netem"][d]["dropped"].values())) for d in ("sc", "ca"))
    return fig[key]


def table(scenario: Scenario, figures: list[dict]) -> str:
    """The scenario's table (Table 4.1, 5.1 or 5.3 layout), then the event statistics."""
    cols = LAYOUTS.get(scenario.table, GENERIC)
    head = [["run", "mode", "zeta"] + [k for k, _ in cols],
            ["", "", ""] + [f"T{scenario.table}: {label}" if label else "" for _, label in cols]]
    if not any(head[1]):
        head = head[:1]
    rows = []
    for thesis, fig in zip(scenario.thesis, figures):
        rows.append([fig["label"] or fig["mode"], fig["mode"], cell(fig["zeta"])] + [cell(fig[k]) for k, _ in cols])
        if thesis:
            rows.append(["  thesis", "", ""] + [cell(thesis.get(k)) for k, _ in cols])
    events = [[fig["label"] or fig["mode"]] + [cell(_value(fig, k)) for k, _ in EVENTS] for fig in figures]
    title = f"{scenario.name}: {scenario.title}"
    source = f"({scenario.source})" if scenario.source else ""
    note = ("Delays and losses are emulated per message (netem at the receiver), not per packet. "
            "iet: inter-event times [s]; consecutive_events: events one sample after the previous one; "
            "j_positive_steps: control updates at which the error-free part "
            "of J was already > 0; projection_steps: updates at which the projection kept G-hat in its box; "
            "netem_lost: messages netem dropped, robot-to-controller/controller-to-robot.")
    parts = [title, source, "", grid(head, rows), "", grid([["run"] + [k for k, _ in EVENTS]], events)]
    phased = [(fig["label"] or fig["mode"], p) for fig in figures if len(fig.get("phases", [])) > 1
              for p in fig["phases"]]
    if phased:  # runs whose channel was switched while they ran: each phase's figures
        parts += ["", grid([["run"] + [k for k, _ in PHASES]],
                            [[run] + [cell(p[k]) for k, _ in PHASES] for run, p in phased])]
    return "\n".join([*parts, "", note])
