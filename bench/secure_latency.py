"""State-to-command latency in real time, secured (mutual TLS and access control) against insecure.

Run: python bench/secure_latency.py [--seconds 10] [--pairs 3]

Each pair runs ``hil demo --clock realtime`` on ch5-lemniscate, time-triggered, once over tcp/
and once with ``--secure DIR`` (tls/ links, the robot agent enforcing the access control), the
order alternating from pair to pair. The figure is the age of each command at the robot, from the
sampling instant of the step it answers to its arrival (both on the robot's clock), p50 and p99;
the figure to quote is the secured/insecure ratio within a pair (and its median over the pairs).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from latency import command_age

from hil.cli.common import count, positive_seconds, progress


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=positive_seconds, default=10.0, help="length of each run [s]")
    ap.add_argument("--pairs", type=count, default=3, help="secured/insecure pairs, the order alternating")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        certs = str(Path(tmp) / "certs")  # hil demo makes it on first use
        ratios = []
        bar = progress(args.pairs, "pairs", False)
        for pair in range(args.pairs):
            order = (None, certs) if pair % 2 == 0 else (certs, None)
            ages = {("secured" if s else "insecure"): command_age(args.seconds, *(["--secure", s] if s else []))
                    for s in order}
            sec, ins = ages["secured"], ages["insecure"]
            ratios.append((sec["p50"] / ins["p50"], sec["p99"] / ins["p99"]))
            print(f"pair {pair + 1}: insecure p50 {ins['p50']:.3f} ms p99 {ins['p99']:.3f} ms ({ins['n']} commands); "
                  f"secured p50 {sec['p50']:.3f} ms p99 {sec['p99']:.3f} ms ({sec['n']} commands); "
                  f"ratio p50 {ratios[-1][0]:.2f}, p99 {ratios[-1][1]:.2f}")
            bar.update(1)
        bar.close()
    p50 = statistics.median(r[0] for r in ratios)
    p99 = statistics.median(r[1] for r in ratios)
    print(f"secured/insecure, median over {args.pairs} pairs: p50 {p50:.2f}, p99 {p99:.2f}")


if __name__ == "__main__":
    main()
