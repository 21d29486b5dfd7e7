"""The robot agent's logic, independent of the transport and the clock.

Each step k (t = k dt) has two phases, so that a command computed from the sample at t and
delivered without delay acts over [t, t + dt], as in a sampled-data loop:

1. ``sample(k)``: ``sense(k)`` reads the robot, decides whether to send (every sample in
   ``tt``/``ca``, the smart sensor's events in ``sc``) and publishes the state message; then
   ``record(k)`` writes the sample to the trace (in lockstep the robot hands over between the two);
2. ``actuate(k)``: take the commands due by t (by sequence number), hold the newest valid one,
   clamp it to the robot's limits, apply it, and let the step's time pass. In real time the
   runner calls ``apply_commands`` as commands fall due and lets the robot's own time pass.

A malformed command (wrong type or schema version, non-finite or misshapen field, stale sequence
number) is dropped and counted by reason, and never reaches the robot.

A live channel change (``reconfigure``) starts a new phase at a step boundary; ``summary`` gives
the run's figures and each phase's. ``halt`` holds the robot at zero velocity (safety stop,
DESIGN.md section 9) until a valid command computed from a sample taken after the halt arrives.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from dataclasses import dataclass, field

from hil.control import metrics
from hil.control.backstepping import wrap
from hil.control.references import RefSample, Vec, make_reference
from hil.protocol import keys, messages
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.messages import CommandMsg, StateMsg
from hil.transport import Transport
from robot_agent.adapters.base import RobotAdapter
from robot_agent.smart_sensor import SmartSensor


@dataclass
class RobotTrace:
    """What the robot side saw, one entry per sample: time [s], the robot's true pose (its
    measurement where the robot does not know it), reference pose, applied input."""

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

    def figures(self, dt: float, a: int, b: int, errors: tuple[list, list, list]) -> dict:
        """The tracking, input and sensor-channel figures of steps a .. b - 1 (dt [s]):
        tx_sensor, sent, ise, the maximum position and heading errors of each half, l2_u.
        ``errors``: the whole trace's ``errors()``, computed once for all the ranges asked for."""
        ex, ey, eth = (e[a:b] for e in errors)
        t = [x - a * dt for x in self.t[a:b]]
        pos = [math.sqrt(x * x + y * y) for x, y in zip(ex, ey)]
        e1, e2 = metrics.max_by_half(t, pos, (b - a) * dt)
        h1, h2 = metrics.max_by_half(t, eth, (b - a) * dt)
        sent = [k for k in self.sent if a <= k < b]
        return {"tx_sensor": len(sent), "sent": sent,
                "ise": metrics.ise(ex, ey, dt), "max_err_first_half": e1, "max_err_second_half": e2,
                "max_heading_err_first_half": h1, "max_heading_err_second_half": h2,
                "l2_u": metrics.l2_norm(self.u[a:b])}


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
        self._held_back = 0.0  # the largest error the margins of earlier versions' sensors held back
        self.reference = make_reference(desc.reference, desc.initial_pose)
        self.held: CommandMsg | None = None
        self.u: tuple[float, ...] = (0.0, 0.0)  # the input held at the robot, clamped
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
        self.halted: tuple[str, float] | None = None  # (why, since when [s]) while held at zero
        self.halts: list[dict] = []  # every safety stop: reason, t, resumed (t or None)
        self.trace = RobotTrace()
        self._sensed: tuple[int, Vec, RefSample | None] = (-1, (), None)  # the last sense: step, pose, reference
        self._phases: list[tuple[int, int, dict]] = [(desc.version, 0, self._counters())]

    def reconfigure(self, desc: RunDescriptor, k: int) -> None:
        """Take version ``desc.version`` of the channel configuration from step k on (a new phase)."""
        self._held_back = max(self._held_back, self._sensor_held_back())
        self.desc = desc
        self.sensor = SmartSensor(desc) if desc.mode == "sc" else None
        self.awaiting = None
        self.answer_within = desc.nominal_delay("sc") + desc.nominal_delay("ca") + 3 * desc.dt
        self._phases.append((desc.version, k, self._counters()))

    def halt(self, reason: str, t: float) -> None:
        """Command zero velocity now and hold it until a fresh valid command (``apply_commands``)."""
        if self.halted is None:
            self.halted = (reason, t)
            self.halts.append({"reason": reason, "t": t, "resumed": None})
        self.u = (0.0, 0.0)
        self.adapter.command(self.u)

    def _counters(self) -> dict:
        return {"clamped": self.clamped, "resent": self.resent, "dropped": Counter(self.dropped)}

    def sample(self, k: int) -> None:
        """Phase 1 of step k: sense, then record (the state goes out before the trace is written)."""
        self.sense(k)
        self.record(k)

    def sense(self, k: int) -> None:
        """Sample, and publish the state if this sample is to be sent."""
        t = k * self.desc.dt
        q, nu = self.adapter.read()
        ref = self.reference.sample(t) if self.sensor else None  # only the smart sensor needs it here
        self._sensed = (k, q, ref)
        if ref is None or self._sensor_sends(t, ref, q, nu):
            # while halted no command is held: the controller must not take the halt for its input
            cmd_seq, hold = (self.held.seq, t - self.applied_at) if self.held and not self.halted else (-1, 0.0)
            msg = StateMsg(self.seq, t, q, nu, cmd_seq, hold, self.desc.version)
            self.transport.publish(self.state_key, msg, t)
            if self.sensor:
                self.awaiting = (self.seq, t)
            self.seq += 1
            self.trace.sent.append(k)

    def record(self, k: int) -> None:
        """Write the sample of step k's ``sense`` to the trace: the pose (the twin's true one where
        it has one) and the reference's."""
        t = k * self.desc.dt
        step, q, ref = self._sensed
        assert step == k, "a step's record follows its sense"
        truth = self.adapter.truth()
        self.trace.t.append(t)
        self.trace.q.append(truth[0] if truth else q)
        self.trace.q_ref.append((self.reference.sample(t) if ref is None else ref).q)

    def _sensor_sends(self, t: float, ref: RefSample, q: Vec, nu: Vec) -> bool:
        """The smart sensor's decision on this sample (its trigger, or a state left unanswered)."""
        assert self.sensor is not None
        # while halted the robot's input is zero, whatever the last command said
        held = dataclasses.replace(self.held, u=self.u) if self.held and self.halted else self.held
        return self.sensor.should_send(ref, q, nu, held, self._unanswered(t))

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
            if self.awaiting and msg.state_seq >= self.awaiting[0]:
                self.awaiting = None
            if self.halted and not self._fresh(msg, self.halted[1]):
                continue  # computed before the halt: not applied, not held
            if self.halted:
                self.halts[-1]["resumed"] = now
                self.halted = None
            self.held, self.applied_at = msg, now
            self.u = self._clamp(msg.u)
            self.adapter.command(self.u)

    def _fresh(self, msg: CommandMsg, halted_at: float) -> bool:
        """msg was computed from a state sampled at or after the halt, at ``halted_at`` [s]."""
        sent = self.trace.sent
        return 0 <= msg.state_seq < len(sent) and sent[msg.state_seq] * self.desc.dt >= halted_at - 1e-9

    def record_input(self) -> None:
        """Record the input held over the step that ends now."""
        self.trace.u.append(self.u)

    def _unanswered(self, t: float) -> bool:
        if self.awaiting and t - self.awaiting[1] > self.answer_within + 1e-9:
            self.resent += 1
            return True
        return False

    def _clamp(self, u) -> tuple[float, ...]:
        out = tuple(max(-m, min(m, float(x))) for x, m in zip(u, self.limits))
        if out != tuple(u):
            self.clamped += 1
        return out

    def summary(self) -> dict:
        """The robot side's figures of the run and of each phase, as plain data (docs/metrics.md)."""
        ends = [start for _, start, _ in self._phases[1:]] + [self.desc.steps]
        last = self._counters()
        spans = list(zip(self._phases, ends, [p[2] for p in self._phases[1:]] + [last]))
        errors = self.trace.errors()
        each = [self._figures(a, b, {k: _minus(later[k], c[k]) for k in c}, errors) for (_, a, c), b, later in spans]
        # a run of one phase is that phase (its counters start at zero); the two share their lists,
        # which nothing writes to once summed up
        whole = each[0] if len(each) == 1 else self._figures(0, self.desc.steps, last, errors)
        phases = [{"version": v, "start_step": a, "end_step": b, **f} for ((v, a, _), b, _), f in zip(spans, each)]
        return {**whole, "phases": phases, "margin_held_back": max(self._held_back, self._sensor_held_back())}

    def _figures(self, a: int, b: int, counters: dict, errors: tuple[list, list, list]) -> dict:
        """Figures over steps a .. b - 1, with the given counters and the trace's ``errors()``."""
        return {**self.trace.figures(self.desc.dt, a, b, errors), "clamped": counters["clamped"],
                "dropped": dict(counters["dropped"]), "resent": counters["resent"]}

    def _sensor_held_back(self) -> float:
        return max((r.held_back for r in self.sensor.trigger.rules), default=0.0) if self.sensor else 0.0


def _minus(later, earlier):
    """A counter's growth: numbers, or Counters by key."""
    return later - earlier if not isinstance(later, Counter) else +(later - earlier)
