"""Lockstep real-time factor of ch5-lemniscate over Zenoh, beside the in-process simulator's.

Run: python bench/lockstep_speed.py

Starts ``hil demo --clock lockstep`` (two processes on loopback) for ch5-lemniscate's
time-triggered run and its controller-side run at zeta 0.8 (3000 steps each), and prints each
run's real-time factor (simulated seconds per wall second of stepping), then the same runs in
process (``hil sim``), and the ratio. The aim for the distributed run is 20 or more.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

from hil import scenarios
from hil.mobile import sim


def main() -> None:
    cmd = [sys.executable, "-m", "hil.cli", "demo", "--scenario", "ch5-lemniscate", "--mode", "ca",
           "--zeta", "0.8", "--clock", "lockstep", "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    runs = json.loads(out)["runs"]
    for spec, run in zip(scenarios.load("ch5-lemniscate", mode="ca", zetas=[0.8]).runs, runs):
        t0 = time.perf_counter()
        sim.run(spec)
        local = spec.T / (time.perf_counter() - t0)
        over_zenoh = run["T"] / run["wall_time_s"]
        print(f"{run['label']:22s} lockstep over Zenoh: real-time factor {over_zenoh:6.1f}; "
              f"in process: {local:6.1f}; ratio {local / over_zenoh:4.1f}")


if __name__ == "__main__":
    main()
