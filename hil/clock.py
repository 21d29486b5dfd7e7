"""Time on the loop's grid: sampling instants t_k = k dt, and the tolerance for comparing times."""

from __future__ import annotations

import time

TIME_EPS = 1e-9  # [s] a delivery or hold time within this of a sampling instant counts as at it


def at_or_before(t: float, now: float) -> bool:
    """True if time t [s] is at or before ``now`` [s], within TIME_EPS."""
    return t <= now + TIME_EPS


class RealtimeClock:
    """Wall-clock time [s] since the run started (monotonic, local to this process)."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self.t0
