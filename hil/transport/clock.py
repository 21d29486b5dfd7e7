"""The real-time clock of a run, and how its loops wait on it."""

from __future__ import annotations

import math
import time

SPIN = 0.5e-3  # [s] how long a real-time loop polls rather than sleeps at either end of a step (spin_plan)


class RealtimeClock:
    """Wall-clock time [s] since the run started (monotonic, local to this process)."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self.t0


def spin_plan(now: float, until: float, end: float, dt: float, start: float = -math.inf) -> tuple[float, float]:
    """(timeout, spin) [s] of a real-time loop's wait at ``now`` for ``until`` within a step of
    length ``dt`` [s] that ends at ``end`` (and began at ``start``), all on the loop's clock.

    The wait spins (ZenohTransport.wait's ``spin``) in the step's last ``SPIN`` (at most a
    twentieth of dt), so that the step's end is met on time with warm caches, and in its first,
    where the controller's state is due; in between it sleeps, and a sleep that would cross into the
    last stretch ends where it begins. A loop thus polls for at most a tenth of its time.
    """
    window = min(SPIN, dt / 20)
    if now >= end - window:
        return until - now, until - now
    until = min(until, end - window)
    return until - now, max(0.0, start + window - now)
