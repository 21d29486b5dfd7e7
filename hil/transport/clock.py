"""The real-time clock of a run, and when a real-time loop wakes on it."""

from __future__ import annotations

import time

EARLY = 0.5e-3  # [s] how long before an instant a real-time loop wakes to prepare it (wake_before)


class RealtimeClock:
    """Wall-clock time [s] since the run started (monotonic, local to this process)."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self.t0


def wake_before(now: float, until: float, instant: float, dt: float) -> float:
    """When a real-time loop's wait at ``now`` for ``until`` ends, all on the loop's clock [s]: at
    ``until``, or first ``EARLY`` (at most a twentieth of the step dt) before ``instant`` if it
    would sleep past that. The loop then does what it can ahead of the instant (the robot brings the
    twin up to then) and sleeps again, so that the instant's own wake-up has little left to do."""
    early = instant - min(EARLY, dt / 20)
    return until if now >= early else min(until, early)
