"""Lockstep real-time factor of ch5-lemniscate over Zenoh, beside the in-process simulator's, and a
lockstep step against a bare Zenoh round trip.

Run: python bench/lockstep_speed.py [--json]

Starts ``hil demo --clock lockstep`` (two processes on loopback) for ch5-lemniscate's time-triggered run
and its controller-side run at zeta 0.8 (3000 steps each), and prints each run's real-time factor
(simulated seconds per wall second of stepping), then the same runs in process (``hil sim``), and the
ratio. Then a bare back-to-back Zenoh ping-pong between two processes (bench/pingpong.py), in this run:
a lockstep step waits for its peer at least once, so ``step_per_rtt`` (the mean wall time of a step
over Zenoh divided by the bare round trip's median) says how many round trips a step costs.
``--json``: one JSON object, last, on one line: rtf_zenoh and rtf_inprocess (over both runs),
step_ms, bare_rtt_ms, step_per_rtt; ``native``: whether the hot modules ran compiled
(hil/native.py's ``status()``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

from pingpong import bare_rtts

from hil import native, scenarios
from hil.mobile import sim


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="also print one JSON object, last, on one line")
    args = ap.parse_args()
    cmd = [sys.executable, "-m", "hil.cli", "demo", "--scenario", "ch5-lemniscate", "--mode", "ca",
           "--zeta", "0.8", "--clock", "lockstep", "--json"]
    runs = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)["runs"]
    simulated = wall_zenoh = wall_local = 0.0
    steps = 0
    for spec, run in zip(scenarios.load("ch5-lemniscate", mode="ca", zetas=[0.8]).runs, runs):
        t0 = time.perf_counter()
        sim.run(spec)
        local = time.perf_counter() - t0
        over_zenoh = run["T"] / run["wall_time_s"]
        print(f"{run['label']:22s} lockstep over Zenoh: real-time factor {over_zenoh:6.1f}; "
              f"in process: {spec.T / local:6.1f}; ratio {spec.T / local / over_zenoh:4.1f}")
        simulated, wall_zenoh, wall_local = simulated + spec.T, wall_zenoh + run["wall_time_s"], wall_local + local
        steps += spec.steps
    rtt_ms = 1e3 * statistics.median(bare_rtts(5.0, paced=False))
    step_ms = 1e3 * wall_zenoh / steps
    print(f"a lockstep step over Zenoh: {step_ms:.3f} ms (mean of {steps}); a bare back-to-back round trip: "
          f"{rtt_ms:.3f} ms (median); {step_ms / rtt_ms:.1f} round trips per step")
    if args.json:
        print(json.dumps({"rtf_zenoh": simulated / wall_zenoh, "rtf_inprocess": simulated / wall_local,
                          "step_ms": step_ms, "bare_rtt_ms": rtt_ms, "step_per_rtt": step_ms / rtt_ms,
                          "native": native.status()}))


if __name__ == "__main__":
    main()
