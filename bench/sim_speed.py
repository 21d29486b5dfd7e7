"""Real-time factor of the in-process simulator on ch5-lemniscate, and floats against numpy.

Run: python bench/sim_speed.py [--scenario ch5-lemniscate] [--repeat N] [--json]

Prints
- the real-time factor (simulated seconds per wall second) of one ch5-lemniscate run
  (controller-side ETAC, zeta 0.8, T = 60 s, dt = 0.02: 3000 steps), best and median of N;
- the wall time of a ten-run zeta sweep;
- how much faster plain Python floats evaluate the law's 2- and 3-vector algebra
  (tracking errors and alpha1-dot, eqs. 4.16-4.26) than the same algebra in numpy.
Ratios are from one run on this machine; absolute times vary with the machine's load.
``--json``: one JSON object, last, on one line: ``rtf`` (the median), ``rtf_best``, ``scenario``;
``native``: whether the hot modules ran compiled (hil/native.py's ``status()``).
The run is the scenario's controller-side run at zeta 0.8.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np

from hil import native, scenarios
from hil.control.backstepping import alpha1_dot, tracking_errors
from hil.control.references import Lemniscate
from hil.mobile import sim


def real_time_factor(repeat: int, scenario: str = "ch5-lemniscate") -> list[float]:
    desc = scenarios.load(scenario, mode="ca", zetas=[0.8]).runs[-1]
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        sim.run(desc)
        out.append(desc.T / (time.perf_counter() - t0))
    return out


def sweep_seconds() -> tuple[float, int]:
    zetas = [0.1 * i for i in range(1, 10)]
    specs = scenarios.load("ch5-lemniscate", mode="ca", zetas=zetas).runs
    t0 = time.perf_counter()
    for s in specs:
        sim.run(s)
    return time.perf_counter() - t0, len(specs)


def _numpy_law(q, nu, qr, dqr, ddqr, c1):
    s = np.array([[math.cos(q[2]), 0.0], [math.sin(q[2]), 0.0], [0.0, 1.0]])
    z1 = q - qr
    a = c1 * z1 - dqr
    alpha1 = -s.T @ a
    z2 = nu - alpha1
    s_dot = nu[1] * np.array([[-math.sin(q[2]), 0.0], [math.cos(q[2]), 0.0], [0.0, 0.0]])
    return z2, -s_dot.T @ a - s.T @ (c1 * (s @ nu - dqr) - ddqr)


def floats_over_numpy(n: int = 20000) -> float:
    ref = Lemniscate().sample(3.0)
    q, nu, c1 = (0.1, -0.05, 0.9), (0.12, 0.05), (0.8, 0.9, 1.2)
    t0 = time.perf_counter()
    for _ in range(n):
        err = tracking_errors(q, nu, ref, c1)
        alpha1_dot(q, nu, ref, err, c1)
    floats = time.perf_counter() - t0
    qa, nua, ca = np.array(q), np.array(nu), np.array(c1)
    qr, dqr, ddqr = (np.array(v) for v in (ref.q, ref.dq, ref.ddq))
    t0 = time.perf_counter()
    for _ in range(n):
        _numpy_law(qa, nua, qr, dqr, ddqr, ca)
    return (time.perf_counter() - t0) / floats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--scenario", default="ch5-lemniscate")
    parser.add_argument("--json", action="store_true", help="also print one JSON object, last, on one line")
    args = parser.parse_args()
    rtf = real_time_factor(args.repeat, args.scenario)
    print(f"{args.scenario}, its controller-side run: real-time factor best {max(rtf):.0f}, "
          f"median {statistics.median(rtf):.0f} (of {args.repeat})")
    secs, n = sweep_seconds()
    print(f"zeta sweep of {n} runs (60 s each): {secs:.2f} s wall")
    print(f"floats against numpy on the law's vector algebra: floats are {floats_over_numpy():.1f}x faster")
    if args.json:
        print(json.dumps({"scenario": args.scenario, "rtf": statistics.median(rtf), "rtf_best": max(rtf),
                          "native": native.status()}))


if __name__ == "__main__":
    main()
