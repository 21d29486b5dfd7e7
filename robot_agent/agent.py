"""The robot agent's logic, independent of the transport and the clock.

Each step k (t = k dt) has two phases, so that a command computed from the sample at t and
delivered without delay acts over [t, t + dt], as in a sampled-data loop:

1. ``sample(k)``: read the robot, decide whether to send (every sample in ``tt``/``ca``, the
   smart sensor's events in ``sc``), publish the state message;
2. ``actuate(k)``: take the commands due by t (by sequence number), hold the newest valid one,
   clamp it to the robot's limits, apply it, and let the step's time pass. In real time the
   runner calls ``apply_commands`` as commands fall due and lets the robot's own time pass.

A malformed command (wrong type or schema version, non-finite or misshapen field, stale sequence
number) is dropped and counted by reason, and never reaches the robot.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from hil import keys, messages, metrics
from hil.control.backstepping import wrap
from hil.descriptor import RunDescriptor
from hil.messages import CommandMsg, StateMsg
from hil.references import make_reference
from hil.transport import Transport
from robot_agent.adapters.base import RobotAdapter
from robot_agent.smart_sensor import SmartSensor


@dataclass
class RobotTrace:
    """What the robot side saw, one entry per sample: time [s], pose, reference pose, applied input."""

    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    q_ref: list = field(default_factory=list)
    u: list = field(default_factory=list)
    sent: list = field(default_factory=list)  # step indices k of the state messages sent

    def errors(self) -> tuple[list, list, list]:
        """(e_x [m], e_y [m], e_theta [rad], wrapped) per sample."""
        ex = [q[0] - r[0] for q, r in zip(self.q, self.q_ref)]
        ey = [q[1] - r[1] for q, r in zip(self.q, self.q_ref)]
        eth = [wrap(q[2] - r[2]) for q, r in zip(self.q, self.q_ref)]
        return ex, ey, eth


class RobotAgent:
    """Robot-side logic: sampling, smart sensor, hold-last-command, clamping.

    Parameters
    ----------
    desc : the run descriptor received from the controller
    adapter : the robot (twin or hardware)
    transport : publishes states, polls commands
    robot_id : the namespace of this robot's keys
    """

    def __init__(self, desc: RunDescriptor, adapter: RobotAdapter, transport: Transport, robot_id: str = "r1"):
        self.desc = desc
        self.adapter = adapter
        self.transport = transport
        self.state_key, self.cmd_key = keys.state(robot_id), keys.cmd(robot_id)
        self.sensor = SmartSensor(desc) if desc.mode == "sc" else None
        self.reference = make_reference(desc.reference, desc.initial_pose)
        self.held: CommandMsg | None = None
        self.u: tuple[float, float] = (0.0, 0.0)  # the input held at the robot, clamped
        self.applied_at = 0.0  # when the held command was applied [s], robot clock
        # sc: the last event's (seq, time) until a command computed from it (or later) arrives; an
        # event unanswered after the round trip (plus 3 dt) was lost and is sent again
        self.awaiting: tuple[int, float] | None = None
        self.answer_within = desc.nominal_delay("sc") + desc.nominal_delay("ca") + 3 * desc.dt
        self.resent = 0
        self.seq = 0
        self.dropped: Counter = Counter()
        self.clamped = 0
        # the robot's limits, and the run's plant's where they are tighter
        self.limits = tuple(min(a, b) for a, b in zip(adapter.limits(), desc.model().limits()))
        self.trace = RobotTrace()

    def sample(self, k: int) -> None:
        """Phase 1 of step k: sample, and publish the state if this sample is to be sent."""
        t = k * self.desc.dt
        q, nu = self.adapter.read()
        self.trace.t.append(t)
        self.trace.q.append(q)
        ref = self.reference.sample(t)
        self.trace.q_ref.append(ref.q)
        if self.sensor is None or self.sensor.should_send(ref, q, nu, self.held, self._unanswered(t)):
            cmd_seq, hold = (self.held.seq, t - self.applied_at) if self.held else (-1, 0.0)
            self.transport.publish(self.state_key, StateMsg(self.seq, t, q, nu, cmd_seq, hold), t)
            if self.sensor:
                self.awaiting = (self.seq, t)
            self.seq += 1
            self.trace.sent.append(k)

    def actuate(self, k: int) -> None:
        """Phase 2 of step k in virtual time: apply the commands due by t, record, let dt pass."""
        self.apply_commands(k * self.desc.dt)
        self.record_input()
        self.adapter.advance(self.desc.dt)

    def apply_commands(self, now: float) -> None:
        """Hold the newest valid command due by ``now`` [s], clamped, and send it to the robot."""
        for msg in self.transport.poll(self.cmd_key, now):
            reason = messages.rejection(msg, CommandMsg, self.held.seq if self.held else None)
            if reason:
                self.dropped[reason] += 1
                continue
            self.held, self.applied_at = msg, now
            if self.awaiting and msg.state_seq >= self.awaiting[0]:
                self.awaiting = None
            self.u = self._clamp(msg.u)
            self.adapter.command(self.u)

    def record_input(self) -> None:
        """Record the input held over the step that ends now."""
        self.trace.u.append(self.u)

    def _unanswered(self, t: float) -> bool:
        if self.awaiting and t - self.awaiting[1] > self.answer_within + 1e-9:
            self.resent += 1
            return True
        return False

    def _clamp(self, u) -> tuple[float, float]:
        out = tuple(max(-m, min(m, float(x))) for x, m in zip(u, self.limits))
        if out != tuple(u):
            self.clamped += 1
        return out

    def summary(self) -> dict:
        """The robot side's figures of the run, as plain data (docs/metrics.md)."""
        T = self.desc.T
        ex, ey, eth = self.trace.errors()
        pos = [math.sqrt(x * x + y * y) for x, y in zip(ex, ey)]
        e1, e2 = metrics.max_by_half(self.trace.t, pos, T)
        h1, h2 = metrics.max_by_half(self.trace.t, eth, T)
        return {"tx_sensor": len(self.trace.sent), "sent": list(self.trace.sent),
                "ise": metrics.ise(ex, ey, self.desc.dt), "max_err_first_half": e1, "max_err_second_half": e2,
                "max_heading_err_first_half": h1, "max_heading_err_second_half": h2,
                "l2_u": metrics.l2_norm(self.trace.u), "clamped": self.clamped, "dropped": dict(self.dropped),
                "resent": self.resent}
