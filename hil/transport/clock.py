"""The real-time clock of a run."""

from __future__ import annotations

import time


class RealtimeClock:
    """Wall-clock time [s] since the run started (monotonic, local to this process)."""

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self.t0
