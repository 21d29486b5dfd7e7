"""PNG figures of a scenario's runs, like the thesis's (Figures 4.2-4.6, 5.4-5.9, 5.11-5.15)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hil.control import metrics
from hil.mobile.sim import RunResult


def _name(r: RunResult) -> str:
    d = r.descriptor
    zeta = "" if d.mode == "tt" else f" zeta={d.zeta:g}"
    return f"{d.label or d.mode}{zeta}"


def _colour(i: int) -> str:
    """The same run has the same colour in every figure."""
    return f"C{i % 10}"


def write(results: list[RunResult], directory: str | Path, stem: str) -> list[Path]:
    """Write the five figures for ``results`` into ``directory``; return their paths."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = [_xy(results, out / f"{stem}-xy.png"), _errors(results, out / f"{stem}-errors.png"),
             _controls(results, out / f"{stem}-controls.png"), _triggers(results, out / f"{stem}-triggers.png"),
             _iet(results, out / f"{stem}-iet.png")]
    plt.close("all")
    return paths


def _xy(results, path):
    fig, ax = plt.subplots(figsize=(6, 6))
    references = []
    for r in results:
        if r.descriptor.reference not in references:
            references.append(r.descriptor.reference)
            ref = r.robot.q_ref
            ax.plot([q[0] for q in ref], [q[1] for q in ref], "k--", lw=1.5,
                    label="reference" if len(references) == 1 else None)
    for i, r in enumerate(results):
        ax.plot([q[0] for q in r.robot.q], [q[1] for q in r.robot.q], lw=1, color=_colour(i), label=_name(r))
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Trajectory in the X-Y plane", aspect="equal")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def _errors(results, path):
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for i, r in enumerate(results):
        for ax, e in zip(axes, r.robot.errors()):
            ax.plot(r.robot.t, e, lw=1, color=_colour(i), label=_name(r))
    return _time_axes(fig, axes, ("e_x [m]", "e_y [m]", "e_theta [rad]"), "Tracking errors", path)


def _controls(results, path):
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i, r in sorted(enumerate(results), key=lambda ir: ir[1].descriptor.mode == "tt"):
        tt = r.descriptor.mode == "tt"  # drawn last, dashed, so it stays visible over the steps
        style = dict(lw=1.2, ls="--", zorder=3) if tt else dict(lw=1, drawstyle="steps-post")
        for j, ax in enumerate(axes):
            ax.plot(r.robot.t, [u[j] for u in r.robot.u], color=_colour(i), label=_name(r), **style)
    velocity = results[0].descriptor.plant["model"] == "velocity"
    labels = ("v_in [m/s]", "w_in [rad/s]") if velocity else ("tau_r [N m]", "tau_l [N m]")
    return _time_axes(fig, axes, labels, "Applied control signals: event-triggered (steps) and time-triggered", path)


def _time_axes(fig, axes, labels, title, path):
    """Stacked axes over time: each its label and a grid, the legend and the title on the first; saved."""
    for ax, lab in zip(axes, labels):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7)
    axes[0].set_title(title)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def _triggers(results, path):
    fig, ax = plt.subplots(figsize=(8, 0.6 * len(results) + 1.5))
    for i, r in enumerate(results):
        dt, events = r.descriptor.dt, r.events()
        ax.plot([k * dt for k in events], [i] * len(events), "|", ms=8, color=_colour(i))
    ax.set_yticks(range(len(results)), [_name(r) for r in results], fontsize=7)
    ax.set(xlabel="t [s]", title="Triggering instants")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def _iet(results, path):
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, r in enumerate(results):
        if r.descriptor.mode == "tt":
            continue
        dt, ev = r.descriptor.dt, r.events()
        ax.plot([k * dt for k in ev[1:]], metrics.inter_event_times(ev, dt), ".", ms=3, color=_colour(i),
                label=_name(r))
    ax.set(xlabel="t [s]", ylabel="inter-event time [s]", title="Inter-event times")
    if ax.lines:
        ax.legend(fontsize=7, loc="upper right", framealpha=0.6)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def tradeoff(summary: list[dict], thesis: list[dict], directory: str | Path, stem: str) -> Path:
    """The usage-against-error trade-off of a sweep (``hil sweep --plots``): for each run of the
    scenario (mode, label and the swept values other than zeta and the seed), the triggered channel's
    usage [%] against the second-half maximum tracking error [m], one point per zeta (the mean over
    seeds, error bars one standard deviation), labelled by zeta; each time-triggered run as a star;
    the thesis's points (hollow squares) for the runs it printed."""
    from hil.mobile.sweep import usage_key

    fig, ax = plt.subplots(figsize=(7, 5))
    series: dict[tuple, list[dict]] = {}
    for g in summary:
        rest = {k: v for k, v in g["swept"].items() if k != "zeta"}
        series.setdefault((g["mode"], g["label"], repr(sorted(rest.items()))), []).append(g)
    for i, ((mode, label, _), groups) in enumerate(series.items()):
        key = usage_key(mode)
        others = " ".join(f"{k}={v}" for k, v in groups[0]["swept"].items() if k != "zeta")
        name = f"{label or mode}" + (f" ({others})" if others else "")
        x = [g[key]["mean"] for g in groups]
        y = [g["max_err_second_half"]["mean"] for g in groups]
        if mode == "tt":
            ax.plot(x, y, "*", ms=11, color=_colour(i), label=name)
            continue
        order = sorted(range(len(groups)), key=lambda j: groups[j]["swept"]["zeta"])
        ax.errorbar([x[j] for j in order], [y[j] for j in order], xerr=[groups[j][key]["std"] for j in order],
                    yerr=[groups[j]["max_err_second_half"]["std"] for j in order], fmt="o-", ms=4, lw=1,
                    color=_colour(i), label=name)
        for g, xi, yi in zip(groups, x, y):
            ax.annotate(f"{g['swept']['zeta']:g}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7)
        points = [t for t in thesis if t["mode"] == mode and t["label"] == label and key in t]
        if points:
            ax.plot([t[key] for t in points], [t["max_err_second_half"] for t in points], "s", mfc="none",
                    color=_colour(i), label=f"{name}, thesis")
    ax.set(xlabel="usage of the triggered channel [%]", ylabel="max tracking error, second half [m]",
           title=f"{stem}: usage against error (labels: zeta)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))  # beside the points, not over them
    path = Path(directory) / f"{stem}-tradeoff.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
