"""The cylindrical arm of section 3.4 under the chapter-3 schemes: the figures of docs/strict-feedback.md.

Run: python bench/cylindrical_sweep.py

From ch3-cylindrical's runs (25 s at 1 ms from X1 = (1, -4, 4)): events and |y(T)| against zeta for
the adaptive scheme (3.2) and the predictor-based one (3.3) at tau = 0.1 s; the predictor's
exponential against its literal correction at several delays; the adaptive gain Gamma2 against
how far G-hat falls and how often the projection acts; and V2's jumps at the events. The
parameters the thesis does not give are chosen by these figures.
"""

from __future__ import annotations

import numpy as np

from hil import scenarios
from hil.strict_feedback import benchmark
from hil.strict_feedback.loop import simulate
from hil.strict_feedback.scenario import BenchmarkRun


def runs() -> dict[str, BenchmarkRun]:
    return {r.label: r for r in scenarios.load("ch3-cylindrical").runs}


def cell(run: BenchmarkRun) -> str:
    f = benchmark.simulate_run(run).figures
    tail = f"diverged at {f['diverged_at_s']:.2f} s" if f["diverged"] else f"|y(T)| = {f['stabilization_error']:.2g}"
    return f"{f['events']:>6} events, {tail}"


def main() -> None:
    base = runs()
    adaptive, predicted = base["3.2, unknown parameters, tau = 0"], base["3.3, tau = 0.1, predictor"]
    print("zeta            3.2 (unknown parameters, tau = 0)        3.3 (tau = 0.1 s, predictor)")
    for zeta in (0.001, 0.1, 0.5, 0.8, 0.95):
        print(f"  {zeta:<12g}  {cell(adaptive.replaced(zeta=zeta)):<38}  "
              f"{cell(predicted.replaced(zeta=zeta))}")
    print(f"  printed (3.23), zeta = 0.8: {cell(adaptive.replaced(sensor_trigger='printed', T=2.0))}"
          " (2 s)")
    print("\nthe predictor's correction (3.36)-(3.37), zeta = 0.8")
    for tau in (0.05, 0.1, 0.2):
        run = predicted.replaced(tau=tau)
        print(f"  tau = {tau:<5g} exponential: {cell(run):<36} literal: "
              f"{cell(run.replaced(correction='literal'))}")
    print("\nGamma2 (3.2, zeta = 0.8): the smallest G-hat_ii / G-hat_ii(0) without a box, then with [0.25, 4]")
    for g2 in (1e-4, 1e-3, 1e-2):
        run = adaptive.replaced(gains={**adaptive.gains, "gamma2": [g2] * 3, "g_box": [1e-3, 1e3]})
        f, scheme = benchmark.scheme_for(run)
        scheme.trace = []
        simulate(f, scheme, run.x0, run.T, run.dt)
        g0 = np.diag(scheme.trace[0].G_hat)
        low = min(float(np.min(np.diag(st.G_hat) / g0)) for st in scheme.trace)
        boxed = run.replaced(gains={**run.gains, "g_box": [0.25, 4.0]})
        result = benchmark.simulate_run(boxed).figures
        print(f"  Gamma2 = {g2:<7g} smallest ratio {low:.2f};  boxed: {cell(boxed)}, "
              f"projection active on {result['projection_steps']} samples")

    jumps(adaptive)


def jumps(run: BenchmarkRun) -> None:
    """V2 of (3.12) jumps at events: alpha1 = -C1 X1^ET is re-sampled, so Z2 = X2 + C1 X1^ET moves
    by C1 (X1 - X1^ET); the other terms of V2 are continuous."""
    f, scheme = benchmark.scheme_for(run)
    scheme.trace = []
    r = simulate(f, scheme, run.x0, run.T, run.dt)
    c1 = scheme.trigger.C1
    rises = []
    for k, st in enumerate(scheme.trace):
        if st.event and st.x_et is not None:
            x = np.asarray(r.x[k])
            before, after = x[3:] + c1 @ st.x_et[:3], x[3:] + c1 @ x[:3]
            rises.append(0.5 * (after @ after - before @ before))
    up = [d for d in rises if d > 0]
    print(f"\nV2's jumps at the events of {run.label!r}: {len(up)} of {len(rises)} raise it, by {sum(up):.4g} in all;"
          f" {len(rises) - len(up)} lower it, by {-sum(d for d in rises if d <= 0):.4g}")


if __name__ == "__main__":
    main()
