"""When the robot must stand still during a real-time run (DESIGN.md section 9).

Event-triggered commands may be seconds apart, so silence is judged on everything valid that comes
from the controller agent: commands and its low-rate heartbeats (``HeartbeatMsg``, every safety
timeout / 5). The robot agent halts the robot (zero velocity, ``RobotAgent.halt``) when

- nothing valid has come from the controller for the safety timeout (a frozen controller, a cut
  link, before the controller's liveliness lease expires), or
- a command of the run arrives with unusable values (non-finite, misshapen, a bad sequence number).

Silence is judged only over time the robot agent itself was running: after a stall of its own
(longer than ``STALL``, or 3 dt; the agent was frozen or starved), the messages that queued up
meanwhile have not been read yet, so the silence is counted from the end of the stall.

The controller's liveliness token going, and ``hil estop``, end the run instead (robot_agent.process).
"""

from __future__ import annotations

from hil.protocol.messages import CONTENT_REASONS
from hil.transport.zenoh_link import ZenohTransport

STALL = 0.25  # [s] a gap between two checks longer than this (or 3 dt) is a stall of the agent itself


class SafetyMonitor:
    """Watches one run's transport.

    Parameters
    ----------
    timeout : the safety timeout [s]
    transport : the robot agent's transport of the run (real time)
    cmd_key, beat_key : the run's command and heartbeat keys
    dt : the sampling period [s] (the agent checks at least once per period)
    """

    def __init__(self, timeout: float, transport: ZenohTransport, cmd_key: str, beat_key: str, dt: float):
        self.timeout, self.transport = timeout, transport
        self.cmd_key, self.beat_key = cmd_key, beat_key
        self.stall = max(STALL, 3 * dt)
        self._invalid = 0
        self._checked = self._awake_since = 0.0  # [s, run clock]

    def heard(self) -> float:
        """When [s, run clock] something valid last came from the controller (the run's start at first)."""
        last = self.transport.last_valid
        return max(last.get(self.cmd_key, 0.0), last.get(self.beat_key, 0.0), 0.0)

    def reason(self, now: float) -> str | None:
        """Why the robot must halt at ``now`` [s, run clock], or None."""
        self.transport.take_all()
        drops = self.transport.dropped[self.cmd_key]
        invalid = {r: n for r, n in drops.items() if r in CONTENT_REASONS}
        if (count := sum(invalid.values())) > self._invalid:
            self._invalid = count
            return f"an invalid command ({', '.join(sorted(invalid))})"
        if now - self._checked > self.stall:
            self._awake_since = now
        self._checked = now
        silent = now - max(self.heard(), self._awake_since)
        if silent > self.timeout:
            return f"nothing from the controller for {silent:.2f} s (safety timeout {self.timeout:g} s)"
        return None
