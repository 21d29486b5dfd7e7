"""The controller agent's heartbeats during a real-time run (DESIGN.md section 9): not channel
traffic, never through netem, never counted as transmissions; sent only while the control loop
makes progress, so that the robot agent halts a robot whose controller is stuck, not only one
whose controller has gone."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import zenoh

from hil.protocol.messages import HeartbeatMsg, encode

PER_TIMEOUT = 5  # heartbeats per robot safety timeout


class Heartbeats:
    """The controller's heartbeats during a real-time run, on their own thread (not channel
    traffic), sent only while the control loop makes progress: they say the loop is running, not
    only that the process is."""

    def __init__(self, session: zenoh.Session, key: str, run: int):
        self.session, self.key, self.run = session, key, run
        self.sent = 0
        self._steps = self._beaten = 0  # steps begun by the control loop; at the last heartbeat
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def progress(self) -> None:
        """The control loop is going (it began a step, or woke within one): the next heartbeat may go."""
        self._steps += 1

    def start(self, period: float) -> None:
        self._thread = threading.Thread(target=self._beat, args=(period,), name="hil-heartbeat", daemon=True)
        self._thread.start()

    def beat(self, put: Callable[[bytes], Any]) -> bool:
        """One heartbeat through ``put`` if the loop made progress since the last; whether it went.
        A loop stuck (blocked, starved) beats no more."""
        if self._steps == self._beaten:
            return False
        self._beaten = self._steps
        put(encode(HeartbeatMsg(self.sent), self.run))
        self.sent += 1
        return True

    def _beat(self, period: float) -> None:
        publisher = self.session.declare_publisher(self.key)
        try:
            while not self._stop.is_set():
                self.beat(publisher.put)
                self._stop.wait(period)
        finally:
            publisher.undeclare()

    def stop(self) -> None:
        self._stop.set()
        if self._thread:
            self._thread.join()
