"""PNG figures of fleet runs, like the thesis's Figures 6.2-6.10."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import itertools

import matplotlib.pyplot as plt

from hil.consensus.fleet import FleetResult, place_error


def write(results: list[FleetResult], directory: str | Path, stem: str) -> list[Path]:
    """Per run: trajectories (Figures 6.2, 6.7), errors (6.3, 6.8), control signals (6.4),
    triggering instants (6.5, 6.9) and inter-event times (6.6, 6.10). Returns the paths."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for n, r in enumerate(results, 1):
        for name, draw in (("xy", _xy), ("errors", _errors), ("controls", _controls), ("triggers", _triggers),
                           ("iet", _iet)):
            fig = draw(r)
            fig.suptitle(r.run.label, fontsize=9)
            path = out / f"{stem}-run{n}-{name}.png"
            fig.savefig(path, dpi=110, bbox_inches="tight")
            paths.append(path)
        plt.close("all")
    return paths


def _xy(r: FleetResult):
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot([q[0] for q in r.leader], [q[1] for q in r.leader], "k--", lw=1.5, label="leader")
    for f in r.followers:
        ax.plot([x[0] for x in f.trace.x], [x[1] for x in f.trace.x], lw=1, label=f"agent {f.index + 1}")
        ax.plot(f.trace.x[0][0], f.trace.x[0][1], "o", ms=3, color=ax.lines[-1].get_color())
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title="Trajectories in the X-Y plane")
    ax.legend(fontsize=7)
    return fig


def _errors(r: FleetResult):
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for f in r.followers:
        err = [place_error(r.run, f.index, x, q0) for x, q0 in zip(f.trace.x, r.leader)]
        axes[0].plot(f.trace.t, err, lw=1, label=f"agent {f.index + 1}")
        for j, ax in enumerate(axes[1:]):
            ax.plot([t for t, _ in f.trace.z1], [z[j] for _, z in f.trace.z1], lw=1)
    axes[0].set(ylabel="from its place [m]", title="Consensus / formation errors")
    for ax, name in zip(axes[1:], ("Z1 x [m]", "Z1 y [m]", "Z1 theta [rad]")):
        ax.set(ylabel=name)
    axes[-1].set(xlabel="t [s]")
    axes[0].legend(fontsize=7)
    return fig


def _controls(r: FleetResult):
    fig, axes = plt.subplots(len(r.followers), 1, figsize=(8, 1.4 * len(r.followers) + 0.6), sharex=True,
                             squeeze=False)
    for ax, f in zip(axes[:, 0], r.followers):
        ax.step(f.trace.t, [u[0] for u in f.trace.u], where="post", lw=0.8, label="tau_r")
        ax.step(f.trace.t, [u[1] for u in f.trace.u], where="post", lw=0.8, label="tau_l")
        ax.set_ylabel(f"agent {f.index + 1} [N m]", fontsize=7)
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set(xlabel="t [s]")
    return fig


def _triggers(r: FleetResult):
    fig, ax = plt.subplots(figsize=(8, 0.4 * len(r.followers) + 1.5))
    for f in r.followers:
        ax.plot([k * r.run.dt for k in f.trace.events], [f.index + 1] * len(f.trace.events), "|", ms=6)
    ax.set(xlabel="t [s]", ylabel="agent", yticks=range(1, len(r.followers) + 1), title="Triggering instants")
    return fig


def _iet(r: FleetResult):
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for f in r.followers:
        ev = f.trace.events
        ax.plot([k * r.run.dt for k in ev[1:]], [(b - a) * r.run.dt for a, b in itertools.pairwise(ev)], ".", ms=3,
                label=f"agent {f.index + 1}")
    ax.set(xlabel="t [s]", ylabel="inter-event time [s]", title="Inter-event times")
    ax.legend(fontsize=7)
    return fig
