"""State-to-command latency through both agents in real time, beside a bare Zenoh ping-pong.

Run: python bench/latency.py [--seconds 10] [--pairs 5] [--json]

Each pair runs, in an order that alternates from pair to pair:

1. a bare ping-pong between two processes on loopback, paced at the control rate (50 Hz, one
   ping per 20 ms, as a control loop sends): round trip from the scheduled send instant, p50 / p99;
2. ``hil demo --clock realtime`` on ch5-lemniscate, time-triggered: the age of each command at
   the robot, from the sampling instant of the step it answers to its arrival (both on the robot's
   clock): p50 / p99. This is sample, publish, controller wake-up, decode, control law, publish.

Both sides of a pair run for ``--seconds`` each, one after the other, with the same session
settings. The figure to quote is the agents/bare ratio within a pair, and its median over the
pairs: the bare round trip drifts by a third or more from one run to the next on these machines
(docs/performance.md, stop 29), more than a single pair resolves.
``--json``: one JSON object, last, on one line: ``p50_ratio`` and ``p99_ratio`` (the medians over
the pairs of the ratios within a pair, which is not the ratio of the medians below); ``p50_ms``,
``p99_ms``, ``bare_p50_ms``, ``bare_p99_ms`` (the medians over the pairs [ms]); ``pairs`` (per pair:
``bare`` and ``agents``, each p50, p99 [ms] and n, and the two ratios); and ``native``: whether the
hot modules ran compiled (hil/native.py's ``status()``).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys

from pingpong import PERIOD, bare_rtts

from hil import native
from hil.cli.common import count, positive_seconds
from hil.control.metrics import percentiles


def command_age(seconds: float, *options: str, env: dict[str, str] | None = None) -> dict:
    """The ``command_age_ms`` figures (p50, p99 [ms], n) of one real-time time-triggered demo run of
    ch5-lemniscate, with ``options`` added to its command line (and ``env`` as its environment)."""
    cmd = [sys.executable, "-m", "hil.cli", "demo", "--scenario", "ch5-lemniscate", "--mode", "tt",
           "--clock", "realtime", "--set", f"T={seconds:g}", "--json", *options]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout)["runs"][0]["command_age_ms"]


def bare(seconds: float) -> dict:
    """p50, p99 [ms] and n of the paced bare ping-pong's round trips over ``seconds``."""
    rtts = bare_rtts(seconds, paced=True)
    p50, p99 = (1e3 * v for v in percentiles(rtts))
    return {"p50": p50, "p99": p99, "n": len(rtts)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=positive_seconds, default=10.0, help="length of each side of a pair [s]")
    ap.add_argument("--pairs", type=count, default=5, help="bare/agents pairs, the order alternating")
    ap.add_argument("--json", action="store_true", help="also print one JSON object, last, on one line")
    args = ap.parse_args()
    pairs = []
    for pair in range(args.pairs):
        sides = ("bare", "agents") if pair % 2 == 0 else ("agents", "bare")
        got = {side: bare(args.seconds) if side == "bare" else command_age(args.seconds) for side in sides}
        b, a = got["bare"], got["agents"]
        pairs.append({"bare": b, "agents": a, "p50_ratio": a["p50"] / b["p50"], "p99_ratio": a["p99"] / b["p99"]})
        print(f"pair {pair + 1}: bare ping-pong at {1 / PERIOD:.0f} Hz p50 {b['p50']:.3f} ms p99 {b['p99']:.3f} ms "
              f"({b['n']} round trips); both agents p50 {a['p50']:.3f} ms p99 {a['p99']:.3f} ms ({a['n']} commands); "
              f"ratio p50 {pairs[-1]['p50_ratio']:.2f}, p99 {pairs[-1]['p99_ratio']:.2f}")

    def median(*path: str) -> float:
        return statistics.median(p[path[0]] if len(path) == 1 else p[path[0]][path[1]] for p in pairs)

    print(f"agents/bare, median over {args.pairs} pairs: p50 {median('p50_ratio'):.2f}, p99 {median('p99_ratio'):.2f}")
    if args.json:
        print(json.dumps({"p50_ratio": median("p50_ratio"), "p99_ratio": median("p99_ratio"),
                          "p50_ms": median("agents", "p50"), "p99_ms": median("agents", "p99"),
                          "bare_p50_ms": median("bare", "p50"), "bare_p99_ms": median("bare", "p99"),
                          "pairs": pairs, "native": native.status()}))


if __name__ == "__main__":
    main()
