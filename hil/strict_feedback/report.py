"""Tables of the strict-feedback benchmarks, in Table 2.1's layout (figures: hil.strict_feedback.plots)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hil.tables import cell, grid

if TYPE_CHECKING:
    from hil.scenarios import Scenario

# Table 2.1's rows (our key, the thesis's label), then rows of ours that it does not have
ROWS = [("events", "#Events/transmissions"), ("stabilization_error", "Stabilization error"),
        ("iet_min", "Inter-event time (min)"), ("iet_max", "Inter-event time (max)"),
        ("iet_mean", "Inter-event time (mean)")]
OURS = [("usage_sensor_pct", "usage, sensor-to-controller [%]"),
        ("usage_actuator_pct", "usage, controller-to-actuator [%]"),
        ("max_err_second_half", "max |y|, second half"), ("l2_u", "L2 norm (u)"),
        ("projection_steps", "projection active [steps]"), ("diverged_at_s", "diverged at [s]")]


def table(bench: Scenario, figures: list[dict]) -> str:
    """The runs as columns and the figures as rows, as Table 2.1 is laid out; the thesis's
    figure under ours where it has one."""
    head = [["", *(f["label"] for f in figures)], ["", *(f"{f['scheme']}, {f['mode']}" for f in figures)]]
    rows = []
    for key, label in ROWS:
        rows.append([label, *(cell(f[key]) for f in figures)])
        if any(key in t for t in bench.thesis):
            rows.append(["  thesis", *(cell(t.get(key)) for t in bench.thesis)])
    for key, label in OURS:
        if any(f[key] is not None for f in figures):
            rows.append([label, *(cell(f[key]) for f in figures)])
    note = ("stabilization_error: |y(T)|, the norm of the outputs at the end of the run (where the run diverged,"
            " there); inter-event times in s. Definitions: docs/strict-feedback.md.")
    return "\n".join([f"{bench.name}: {bench.title}", f"({bench.source})" if bench.source else "", "",
                      grid(head, rows), "", note])
