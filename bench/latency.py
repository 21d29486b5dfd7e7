"""State-to-command latency through both agents in real time, beside a bare Zenoh ping-pong.

Run: python bench/latency.py [--seconds 10] [--json]

1. A bare ping-pong between two processes on loopback, paced at the control rate (50 Hz, one
   ping per 20 ms, as a control loop sends): round trip from the scheduled send instant, p50 / p99.
2. ``hil demo --clock realtime`` on ch5-lemniscate, time-triggered: the age of each command at
   the robot, from the sampling instant of the step it answers to its arrival (both on the robot's
   clock): p50 / p99. This is sample, publish, controller wake-up, decode, control law, publish.
Both are measured in this run, with the same session settings; the figure to quote is the ratio.
``--json``: one JSON object, last, on one line: p50_ratio, p99_ratio, the four times [ms],
commands, and ``native``: whether the hot modules ran compiled (hil/native.py's ``status()``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

from pingpong import PERIOD, bare_rtts

from hil import native
from hil.control.metrics import percentiles


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--json", action="store_true", help="also print one JSON object, last, on one line")
    args = ap.parse_args()
    rtts = bare_rtts(args.seconds, paced=True)
    bare50, bare99 = (1e3 * v for v in percentiles(rtts))
    print(f"bare Zenoh ping-pong at {1 / PERIOD:.0f} Hz: p50 {bare50:.3f} ms, p99 {bare99:.3f} ms"
          f" ({len(rtts)} round trips)")
    demo = subprocess.run([sys.executable, "-m", "hil.cli", "demo", "--scenario", "ch5-lemniscate", "--mode", "tt",
                           "--clock", "realtime", "--set", f"T={args.seconds:g}", "--json"],
                          capture_output=True, text=True, check=True)
    age = json.loads(demo.stdout)["runs"][0]["command_age_ms"]
    print(f"state-to-command through both agents at {1 / PERIOD:.0f} Hz: p50 {age['p50']:.3f} ms, "
          f"p99 {age['p99']:.3f} ms ({age['n']} commands)")
    p50_ratio, p99_ratio = age["p50"] / bare50, age["p99"] / bare99
    print(f"ratio to the bare ping-pong: p50 {p50_ratio:.2f}, p99 {p99_ratio:.2f}")
    if args.json:
        print(json.dumps({"p50_ratio": p50_ratio, "p99_ratio": p99_ratio, "p50_ms": age["p50"], "p99_ms": age["p99"],
                          "bare_p50_ms": bare50, "bare_p99_ms": bare99, "commands": age["n"],
                          "native": native.status()}))


if __name__ == "__main__":
    main()
