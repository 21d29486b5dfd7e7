"""The controller agent's logic, independent of the transport and the clock.

Each step k (t = k dt), between the robot agent's two phases:

- take the state messages due by t (by sequence number); with a predictor, feed each to it;
- on a new sample, evaluate the control law (a control update) and send the command: always in
  ``tt`` and ``sc``, on the Lyapunov trigger J > 0 (4.32 / 5.35) in ``ca``;
- advance, on its own clock, the auxiliary compensation system (5.14) or the predictor (5.42),
  and sample the reference of the next step's update (after the hand-over, in lockstep).

The adaptive laws are integrated at each control update over the interval since the previous
one, with that update's error variables and the command the plant received meanwhile: forward
Euler at dt in ``tt``/``ca``, the exact integral of the held signals (4.50) in ``sc``.

A live channel change (``reconfigure``) starts a new phase at a step boundary: the trigger, the
law's feedforward term (absent in the held-state form of ``sc``) and the compensation follow the
new version; the adaptive estimates, the command history and the sequence numbers carry on.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass, field

from hil.control.backstepping import AdaptiveBackstepping, Gains, LawOutput
from hil.control.compensator import AuxiliaryCompensator
from hil.control.patrolbot import quantised_command
from hil.control.predictor import StatePredictor
from hil.control.references import RefSample, make_reference
from hil.control.sampling import at_or_before
from hil.control.triggers import LyapunovTrigger, norm
from hil.protocol import keys, messages
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.messages import CommandMsg, StateMsg
from hil.transport import Transport

SENT_KEPT = 1000  # commands whose send times are kept for matching echoed sequence numbers
ESTIMATES_EVERY = 10.0  # [s] of run time between the records of |Theta-hat| and |G-hat|

@dataclass
class ControllerTrace:
    """Times of the control updates [s], the steps in which commands were sent, and the step of
    every command (a step may send more than one in real time)."""

    t: list = field(default_factory=list)
    sent: list = field(default_factory=list)
    commands: list = field(default_factory=list)
    j_positive: list = field(default_factory=list)  # steps whose update had J0 > 0
    estimates: list = field(default_factory=list)  # [t [s], |Theta-hat|, |G-hat|] every ESTIMATES_EVERY


class ControllerAgent:
    """Controller-side logic.

    Parameters
    ----------
    desc : the run descriptor (the controller's scenario run)
    transport : polls states, publishes commands
    robot_id : the namespace of the robot's keys
    """

    def __init__(self, desc: RunDescriptor, transport: Transport, robot_id: str = "r1"):
        self.desc = desc
        self.transport = transport
        self.state_key, self.cmd_key = keys.state(robot_id), keys.cmd(robot_id)
        self.reference = make_reference(desc.reference, desc.initial_pose)
        model = desc.model(nominal=True)
        theta0, p0 = model.parameters(0.0)
        self.gains = Gains(tuple(desc.gain("c1")), tuple(desc.gain("c2")), desc.gain("kappa1"),
                           tuple(desc.gain("gamma1")), tuple(desc.gain("gamma2")))
        self.law = AdaptiveBackstepping(model, self.gains, theta0, p0, feedforward=desc.mode != "sc",
                                        adaptive=desc.adaptation, box=desc.projection,
                                        leakage=desc.leakage)
        self.compensator: AuxiliaryCompensator | None = None
        self.predictor: StatePredictor | None = None
        self._held_back = 0.0  # the largest error the margins of earlier versions' triggers held back
        self.trigger: LyapunovTrigger
        self._configure(desc)
        self.latest: StateMsg | None = None
        self.u_et: tuple[float, ...] = (0.0, 0.0)
        self.history: deque = deque([(-math.inf, (0.0, 0.0))])  # (send time, u^ET)
        self.seq = 0
        self.sent_at: dict[int, float] = {}  # send time [s] of the last SENT_KEPT commands, by seq
        self.dropped: Counter = Counter()
        self.control_updates = 0
        self._previous: tuple | None = None  # (output, nu, u at the plant, t) of the last update
        self._ahead: tuple[float, RefSample] | None = None  # (t, the reference at t), sampled by advance
        self.trace = ControllerTrace()
        self._phases: list[tuple[int, int, dict]] = [(desc.version, 0, self._counters())]

    def _configure(self, desc: RunDescriptor) -> None:
        """Trigger, feedforward and compensation of ``desc``; a compensator or predictor already
        running for the same delay carries on."""
        self.desc = desc
        self.law.feedforward = desc.mode != "sc"
        self.law.leakage = desc.leakage
        self.trigger = LyapunovTrigger(desc.zeta, self.gains.c1, self.gains.c2, desc.trigger())
        tau_ca = desc.nominal_delay("ca")
        if desc.compensation != "eta":
            self.compensator = None
        elif self.compensator is None:
            self.compensator = AuxiliaryCompensator(self.gains.kappa1)
        if desc.compensation != "predictor":
            self.predictor = None
        elif self.predictor is None or self.predictor.tau_ca != tau_ca:
            self.predictor = StatePredictor(self.law.model, tuple(desc.gain("predictor")), tau_ca)
        # the actuator delay the controller models: the plant receives u^ET(t - modelled_delay)
        self.modelled_delay = tau_ca if desc.compensation != "none" else 0.0

    def reconfigure(self, desc: RunDescriptor, k: int) -> None:
        """Take version ``desc.version`` of the channel configuration from step k on (a new phase)."""
        # the new version's trigger starts afresh
        self._held_back = max(self._held_back, self.trigger.rule.held_back)
        self._configure(desc)
        self._phases.append((desc.version, k, self._counters()))

    def _counters(self) -> dict:
        return {"projection_steps": self.law.projection_steps, "dropped": Counter(self.dropped)}

    def step(self, k: int) -> None:
        """Step k in virtual time (t = k dt): receive what is due by t, maybe compute and send,
        then advance the compensator or predictor over dt (``advance``)."""
        self.receive(k)
        self.advance(k)

    def receive(self, k: int, now: float | None = None) -> None:
        """Within step k (t = k dt): take the states due by ``now`` (default t) and, on a new one,
        compute and maybe send. In real time it may run more than once in a step (a late state)."""
        t = k * self.desc.dt
        fresh = []
        for m in self.transport.poll(self.state_key, t if now is None else now):
            reason = messages.rejection(m, StateMsg, self.latest.seq if self.latest else None)
            if reason:
                self.dropped[reason] += 1
            else:
                fresh.append(m)
        if fresh:
            if self.predictor:
                for m in fresh:
                    self.predictor.measure(t, self._prediction_time(m), m.q + m.nu)
            last, self.latest = self.latest, fresh[-1]
            self._update(k, t, last is None or (last.q, last.nu) != (self.latest.q, self.latest.nu))

    def advance(self, k: int) -> None:
        """End of step k: advance the auxiliary system (5.14) or the predictor (5.42) over dt, and
        sample the reference the next step's update will track."""
        t = k * self.desc.dt
        if k % max(1, round(ESTIMATES_EVERY / self.desc.dt)) == 0:
            self.trace.estimates.append([t, norm(self.law.theta_hat), norm(self.law.g_hat())])
        if self.compensator and self.latest:
            self.compensator.step(self.desc.dt, self.latest.q[2], self.law.g_hat(), self.u_et,
                                  self.held_at(t - self.modelled_delay))
        if self.predictor:
            self.predictor.step(t, self.desc.dt, self.u_et)
        if self.desc.mode != "sc":  # in sc the updates come on the sensor's events, mostly not the next step
            at = self._reference_time((k + 1) * self.desc.dt)
            self._ahead = (at, self.reference.sample(at))

    def _prediction_time(self, m: StateMsg) -> float:
        """When, on this controller's time axis, the prediction matching sample m was made.

        ``measured``: the sample was taken ``m.hold`` after command ``m.cmd_seq`` took effect at the
        robot, and x-hat at that command's send time predicted the moment it would take effect, so
        the match is send time + hold: no clock synchronisation, and each delay as it was.
        ``constant``: sample time minus the nominal actuator delay (exact for constant delays).
        """
        sent = self.sent_at.get(m.cmd_seq) if self.desc.predictor_age == "measured" else None
        return sent + m.hold if sent is not None else m.t - self.modelled_delay

    def held_at(self, when: float) -> tuple[float, float]:
        """The command u^ET held at time ``when`` [s] (zero before the first).

        Queries come at non-decreasing times (t - modelled_delay, step after step); entries older
        than the one held at ``when`` are discarded.
        """
        while len(self.history) > 1 and at_or_before(self.history[1][0], when):
            self.history.popleft()
        return self.history[0][1]

    def _state(self) -> tuple:
        if self.predictor:
            x = self.predictor.x_hat
            assert x is not None, "an update follows a measurement"
            return x[:3], x[3:]
        assert self.latest is not None, "an update follows a state"
        return self.latest.q, self.latest.nu

    def _update(self, k: int, t: float, measured: bool = True) -> None:
        """A control update at step k on the latest state; ``measured``: that state brought a new
        measurement (a held SIP repeats the last one)."""
        q, nu = self._state()
        ref = self._reference(t)
        if self._previous:
            out, nu_prev, u_plant, t_prev = self._previous
            self.law.adapt(out, nu_prev, u_plant, t - t_prev)
        out = self._evaluate(q, nu, ref)
        self.control_updates += 1
        send = True
        if self.desc.mode != "sc":
            decision = self.trigger.evaluate((out.u[0] - self.u_et[0], out.u[1] - self.u_et[1]), out, measured)
            if decision.j0 > 0.0:
                self.trace.j_positive.append(k)
            if self.desc.mode == "ca":
                send = decision.fire or self.seq == 0
            if send:
                self.trigger.sent()
        if send:
            self._send(k, t, out)
        self.trace.t.append(t)
        self._previous = (out, nu, self.held_at(t - self.modelled_delay), t)

    def _reference_time(self, t: float) -> float:
        """When the reference an update at ``t`` [s] tracks is taken: ahead by the modelled delay
        with the shifted predictor."""
        shift = self.predictor is not None and self.desc.predictor_reference == "shifted"
        return t + self.modelled_delay if shift else t

    def _reference(self, t: float) -> RefSample:
        """The reference an update at ``t`` [s] tracks: the sample ``advance`` took for this step
        (off the path a lockstep step waits on) if it was taken at the same time, else a new one."""
        at, ahead = self._reference_time(t), self._ahead
        return ahead[1] if ahead is not None and ahead[0] == at else self.reference.sample(at)

    def _evaluate(self, q, nu, ref) -> LawOutput:
        c = self.compensator
        if c is None:
            return self.law.control(q, nu, ref)
        return self.law.control(q, nu, ref, c.eta1, c.eta2, c.eta1_dot(q[2]))

    def _send(self, k: int, t: float, out: LawOutput) -> None:
        """Send u, in the robot's command units where it takes ARCOS's (so that the compensator and
        the predictor work with the command the robot obeys)."""
        assert self.latest is not None, "a command answers a state"
        u = self.u_et = quantised_command(out.u) if self.desc.arcos_actuation else out.u
        self.history.append((t, u))
        self.sent_at[self.seq] = t
        self.sent_at.pop(self.seq - SENT_KEPT, None)
        msg = CommandMsg(self.seq, t, u, norm(self.law.theta_hat), norm(self.law.g_hat()), out.err.alpha1,
                         self.latest.seq, self.desc.version)
        self.transport.publish(self.cmd_key, msg, t)
        self.seq += 1
        self.trace.commands.append(k)
        if not self.trace.sent or self.trace.sent[-1] != k:  # steps with a transmission
            self.trace.sent.append(k)

    def summary(self) -> dict:
        """The controller side's figures of the run and of each phase, as plain data (docs/metrics.md)."""
        steps = self.desc.steps
        ends = [start for _, start, _ in self._phases[1:]] + [steps]
        counters = [c for _, _, c in self._phases[1:]] + [self._counters()]
        spans = list(zip(self._phases, ends, counters))
        each = [self._figures(a, b, c, later) for (_, a, c), b, later in spans]
        # a run of one phase is that phase (the two share their lists, which nothing writes to)
        whole = each[0] if len(each) == 1 else self._figures(0, steps, self._phases[0][2], counters[-1])
        phases = [{"version": v, "start_step": a, "end_step": b, **f} for ((v, a, _), b, _), f in zip(spans, each)]
        return {**whole, "phases": phases, "estimates": self.trace.estimates,
                "margin_held_back": max(self._held_back, self.trigger.rule.held_back)}

    def _figures(self, a: int, b: int, start: dict, end: dict) -> dict:
        """Figures over steps a .. b - 1; counters as their growth from ``start`` to ``end``."""
        def inside(steps: Iterable[int]) -> list[int]:
            return [k for k in steps if a <= k < b]

        updates = inside(round(t / self.desc.dt) for t in self.trace.t)
        return {"control_updates": len(updates), "tx_actuator": len(inside(self.trace.commands)),
                "sent": inside(self.trace.sent), "j_positive_steps": len(inside(self.trace.j_positive)),
                "projection_steps": end["projection_steps"] - start["projection_steps"],
                "dropped": dict(+(end["dropped"] - start["dropped"]))}
