"""One emulated channel direction (receiving side).

A message offered at its arrival time t_a (its virtual send time in lockstep) is delivered at
t_a + delay; the control loop sees it at the first sampling instant at or after that time. At
a step boundary the due messages come out ordered by sequence number, never in the order
callbacks happened to run.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import Any

from hil.clock import at_or_before



@dataclass
class Channel:
    """Constant-delay stage of one direction.

    Parameters
    ----------
    delay : one-way delay added at the receiver [s], >= 0
    """

    delay: float = 0.0
    offered: int = 0
    delivered: int = 0
    _queue: list = field(default_factory=list, repr=False)
    _order: int = 0

    def __post_init__(self) -> None:
        if not self.delay >= 0.0:
            raise ValueError(f"delay must be >= 0 s, got {self.delay!r}")

    def offer(self, msg: Any, arrival: float) -> None:
        """Accept a message that arrived at time ``arrival`` [s]; it must have a ``seq``."""
        self.offered += 1
        self._order += 1
        heapq.heappush(self._queue, (arrival + self.delay, self._order, msg))

    def due(self, now: float) -> list:
        """Messages whose delivery time is at or before ``now`` [s], by sequence number."""
        out = []
        while self._queue and at_or_before(self._queue[0][0], now):
            out.append(heapq.heappop(self._queue)[2])
        self.delivered += len(out)
        out.sort(key=lambda m: m.seq)
        return out

    def next_delivery(self) -> float | None:
        """The earliest pending delivery time [s], or None."""
        return self._queue[0][0] if self._queue else None

    def stats(self) -> dict:
        """What the stage did, for the run's figures."""
        return {"offered": self.offered, "delivered": self.delivered, "delay_s": self.delay,
                "in_flight": len(self._queue)}
