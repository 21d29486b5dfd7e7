"""PNG figures of the strict-feedback benchmarks, like the thesis's Figures 2.1-2.5 and 3.2-3.5."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import itertools

import matplotlib.pyplot as plt

from hil.strict_feedback.benchmark import BenchmarkResult, outputs


def write(results: list[BenchmarkResult], directory: str | Path, stem: str) -> list[Path]:
    """The chapter's figures for ``results`` in ``directory``: outputs against time (Figures 2.1,
    2.2, 3.2, 3.3), control signals (2.3, 3.4), inter-event times (2.4) and triggering instants
    (2.5, 3.5). Returns their paths."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, draw in (("outputs", _outputs), ("controls", _controls), ("iet", _iet), ("triggers", _triggers)):
        fig = draw(results)
        path = out / f"{stem}-{name}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        paths.append(path)
    plt.close("all")
    return paths


def _outputs(results):
    n = len(outputs(results[0].run, results[0].run.x0))
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.4 * n + 0.6), sharex=True, squeeze=False)
    names = ["q [rad]"] if n == 1 else ["x1 [rad]", "x2 [m]", "x3 [m]"]
    for j, ax in enumerate(axes[:, 0]):
        kept = []  # the runs that did not diverge set the scale; diverged ones are dashed and leave it
        for r in results:
            y = [outputs(r.run, x)[j] for x in r.loop.x]
            ax.plot(r.loop.t, y, "--" if r.loop.diverged else "-", lw=1,
                    label=r.run.label + (" (diverged)" if r.loop.diverged else ""))
            if not r.loop.diverged:
                kept += y
        if kept:
            lo, hi = min(kept), max(kept)
            pad = 0.1 * (hi - lo or 1.0)
            ax.set_ylim(lo - pad, hi + pad)
        ax.set(ylabel=names[j])
    axes[0, 0].set(title="Outputs")
    axes[-1, 0].set(xlabel="t [s]")
    axes[0, 0].legend(fontsize=6)
    return fig


def _controls(results):
    fig, axes = plt.subplots(len(results), 1, figsize=(8, 1.6 * len(results) + 0.6), sharex=True, squeeze=False)
    for ax, r in zip(axes[:, 0], results):
        for j in range(len(r.loop.u[0]) if r.loop.u else 0):
            ax.step(r.loop.t, [u[j] for u in r.loop.u], where="post", lw=0.8, label=f"u{j + 1}")
        ax.set_title(r.run.label, fontsize=8)
    axes[-1, 0].set(xlabel="t [s]")
    fig.suptitle("Control signals at the plant")
    return fig


def _iet(results):
    fig, ax = plt.subplots(figsize=(8, 4))
    for r in results:
        ev = r.loop.events
        if len(ev) > 1 and r.run.mode != "tt":
            ax.plot([k * r.run.dt for k in ev[1:]], [(b - a) * r.run.dt for a, b in itertools.pairwise(ev)], ".", ms=3,
                    label=r.run.label)
    ax.set(xlabel="t [s]", ylabel="inter-event time [s]", title="Inter-event times")
    ax.legend(fontsize=6)
    return fig


def _triggers(results):
    shown = [r for r in results if r.run.mode != "tt"]
    fig, ax = plt.subplots(figsize=(8, 0.4 * len(shown) + 1.5))
    for i, r in enumerate(shown):
        ax.plot([k * r.run.dt for k in r.loop.events], [i + 1] * len(r.loop.events), "|", ms=6)
    ax.set(yticks=range(1, len(shown) + 1), xlabel="t [s]", title="Triggering instants")
    ax.set_yticklabels([r.run.label for r in shown], fontsize=7)
    return fig
