"""Cost per message of the netem emulator, against no emulation, measured in one run.

Run: python bench/netem_cost.py [--messages N]

Offers N messages to a channel and takes them at step boundaries (every 20 ms of virtual time,
one message per ms), for: no emulation (a plain list), the channel with no impairment, a constant
delay, delay with jitter and a distribution, loss gemodel, and everything together with rate and
duplicate. Prints the microseconds per message and the ratio to no emulation.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

from netem import Channel

SPECS = ["", "delay 100ms", "delay 100ms 10ms 25% distribution normal", "loss gemodel 1% 10%",
         "delay 100ms 10ms loss gemodel 1% 10% duplicate 1% reorder 5% rate 10mbit"]


@dataclass
class M:
    seq: int


def cost(spec: str, n: int) -> float:
    ch = Channel(spec, 1)
    t0 = time.perf_counter()
    for i in range(n):
        ch.offer(M(i), i * 0.001, 80)
        if i % 20 == 19:
            ch.due(i * 0.001)
    ch.due(1e9)
    return (time.perf_counter() - t0) / n * 1e6


def no_emulation(n: int) -> float:
    """The same traffic through a plain list, as a transport without netem would hold it."""
    inbox: list = []
    t0 = time.perf_counter()
    for i in range(n):
        inbox.append(M(i))
        if i % 20 == 19:
            inbox.sort(key=lambda m: m.seq)
            inbox.clear()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=200_000)
    args = ap.parse_args()
    bare = no_emulation(args.messages)
    print(f"{'no emulation (a list, sorted by seq at each step)':70s} {bare:6.2f} us/message")
    for spec in SPECS:
        c = cost(spec, args.messages)
        print(f"{spec or 'netem channel, no impairment':70s} {c:6.2f} us/message  ({c / bare:4.1f}x)")


if __name__ == "__main__":
    main()
