"""The robot agent's e-stop latch (DESIGN.md section 9).

``stop`` ends the run in progress with the robot stopped (zero velocity) and latches: no run
starts until ``release``. A release does not undo the stop of a run that was stopped. Every
request gets an answer that says what happened; a malformed request still stops the robot.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from hil.protocol.control import EStopAnswer, EStopRequest, unpack
from robot_agent.runs import ActiveRun

log = logging.getLogger("hil.robot")
ESTOP_WAIT = 1.0  # [s] how long an e-stop waits for the run to confirm the stop


class EStopLatch:
    """Who e-stopped the robot agent (``by``), and the answers to e-stop requests.

    Parameters
    ----------
    active : the run in progress, or None
    wait : how long [s] a stop waits for the run to confirm that the robot is stopped
    """

    def __init__(self, active: Callable[[], ActiveRun | None], wait: float = ESTOP_WAIT):
        self.active, self.wait = active, wait
        self.by: str | None = None

    def answer(self, payload: bytes | None) -> EStopAnswer:
        """The answer to an e-stop query's payload (none, or an EStopRequest)."""
        request, _ = unpack(payload, EStopRequest) if payload else (EStopRequest(), None)
        request = request or EStopRequest()  # a malformed e-stop request still stops the robot
        return self.release(request.by) if request.release else self.stop(request.by)

    def stop(self, by: str) -> EStopAnswer:
        """Latch, end the run in progress, and wait for it to confirm the robot is stopped."""
        self.by = self.by or by
        active = self.active()
        if active:
            active.estop = active.estop or by
        log.warning("e-stop requested by %s%s", by, f" during run {active.run}" if active else "")
        stopped = active.stopped.wait(self.wait) if active else True
        if not stopped:
            message = f"the run did not confirm the stop within {self.wait:g} s"
        elif active:
            message = "robot stopped (zero velocity commanded); the run ended"
        else:
            message = "no run in progress: the robot is not being driven"
        return EStopAnswer(ok=stopped, stopped=stopped, message=message + "; no run starts until hil estop --release")

    def release(self, by: str) -> EStopAnswer:
        """Serve runs again."""
        log.warning("e-stop released by %s", by)
        was, self.by = self.by, None
        return EStopAnswer(ok=True, message="e-stop released: runs are served again" if was else "was not e-stopped")
