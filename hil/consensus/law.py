"""The event-triggered consensus controller of one follower (thesis section 6.4).

Follower i's consensus error (6.7), or formation error with displacements Delta (6.8),

    Z_i1 = sum_j a_ij (q_i + Delta_i - q_j - Delta_j + eta_i1) + b_i (q_i + Delta_i - q_0 + eta_i1)
         = w_i (q_i + eta_i1 - r_i),   w_i = a-bar_i + b_i,
    r_i  = (sum_j a_ij (q_j + Delta_j) + b_i q_0) / w_i - Delta_i,

is w_i times the tracking error of chapter 4 against the virtual reference r_i (the heading
part taken as a sum of wrapped differences). The virtual control (6.11) and the law (6.15) are
then chapter 4's law (hil.control.backstepping, known parameters) against r_i:

    S alpha1 = -C1 Z_i1 / w_i + r_i-dot + kappa_i eta_i1      ((6.11); least squares, as 4.21)
    u = G^-1 (-C2 Z_i2 - phi Theta + alpha1-dot - w_i S^T Z_i1)  ((6.15) with ERRATA's S^T Z_i1)

with the compensation (6.4)-(6.5) (hil.control.compensator) and the trigger (6.22),

    J = |e|^2 - 2 zeta (Z_i1^T C1 Z_i1 + Z_i2^T C2 Z_i2) + |Z_i2^T G|^2,   e = u - u^ET.

Departures (docs/errata.md, chapter 6): (6.11) writes kappa_i eta_i1 / w_i where the
cancellation in (6.10) needs kappa_i eta_i1 (they agree for w_i = 1); (6.15)'s scalar
w_i Z_i1^T S Z_i2 is the vector w_i S^T Z_i1; S alpha1 = ... has no exact solution (S is 3 x 2).
alpha1-dot needs the neighbours' accelerations: each agent's message carries its q, q-dot and
q-ddot (``AgentState``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from hil.consensus.graph import LeaderFollowerGraph
from hil.control.backstepping import AdaptiveBackstepping, Gains, LawOutput, wrap
from hil.control.compensator import AuxiliaryCompensator
from hil.control.models import TorqueRobot
from hil.control.references import RefSample
from hil.control.regularisation import TriggerForm
from hil.control.triggers import LyapunovDecision, LyapunovTrigger

Vec = tuple[float, ...]


class AgentState(NamedTuple):
    """What an agent sends its listeners at a step: pose q = (x [m], y [m], theta [rad]), its
    rate q-dot [m/s, m/s, rad/s] and acceleration q-ddot [m/s^2, m/s^2, rad/s^2]."""

    q: Vec
    dq: Vec
    ddq: Vec


def agent_state(robot: TorqueRobot, x: Sequence[float], u: Sequence[float]) -> AgentState:
    """An agent's message from its state x = (x, y, theta, v, w) and the torques u it is applying."""
    c, s = math.cos(x[2]), math.sin(x[2])
    v, w = x[3], x[4]
    xd = robot.rhs(0.0, tuple(x), u)
    vd, wd = xd[3], xd[4]
    return AgentState((x[0], x[1], x[2]), (v * c, v * s, w), (vd * c - v * w * s, vd * s + v * w * c, wd))


def virtual_reference(graph: LeaderFollowerGraph, i: int, heading: float, states: Mapping[int, AgentState],
                      leader: AgentState | None, displacements: Sequence[Vec]) -> RefSample:
    """r_i, its rate and acceleration from the latest states of follower i's neighbours and, if
    b_i = 1, the leader's (follower i's own heading [rad] fixes the branch of the heading part)."""
    sources = [(states[j], displacements[j]) for j in graph.neighbours(i)]
    if graph.B[i]:
        assert leader is not None, "a follower that listens to the leader has its state"
        sources.append((leader, (0.0, 0.0, 0.0)))
    w = len(sources)
    di = displacements[i]
    x = sum([s.q[0] + d[0] for s, d in sources]) / w - di[0]
    y = sum([s.q[1] + d[1] for s, d in sources]) / w - di[1]
    th = heading - sum([wrap(heading + di[2] - s.q[2] - d[2]) for s, d in sources]) / w
    dq = tuple([sum([s.dq[k] for s, _ in sources]) / w for k in range(3)])
    ddq = tuple([sum([s.ddq[k] for s, _ in sources]) / w for k in range(3)])
    return RefSample((x, y, th), dq, ddq)


@dataclass
class ConsensusController:
    """Follower i's controller: (6.4)-(6.22) with known parameters, evaluated every dt.

    Parameters
    ----------
    graph : the leader-follower graph
    index : i, this follower (0-based)
    robot : the follower's model (its true parameters: chapter 6 assumes them known)
    c1, c2 : diagonals of C_i1 (3) and C_i2 (2) [1/s]
    kappa1 : kappa_i of (6.4) [1/s]; with ``compensate`` False eta = 0
    zeta : the trigger parameter of (6.22), in (0, 1)
    displacements : Delta_j of (6.8) for every follower [m, m, rad]; zeros for consensus (6.7)
    time_triggered : send every dt (the time-triggered baseline)
    form : the trigger's form (hil.control.regularisation; default: (6.22) as printed)
    """

    graph: LeaderFollowerGraph
    index: int
    robot: TorqueRobot
    c1: Vec
    c2: Vec
    kappa1: float
    zeta: float
    displacements: Sequence[Vec]
    compensate: bool = True
    time_triggered: bool = False
    form: TriggerForm = TriggerForm()
    u_et: Vec = (0.0, 0.0)
    sent: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        theta, p = self.robot.parameters(0.0)
        self._law = AdaptiveBackstepping(self.robot, Gains(self.c1, self.c2, self.kappa1), theta, p, adaptive=False)
        w = self.graph.weight(self.index)
        self._coupling = float(w * w)
        # Z_i1 = w Z1_tracking, so Z_i1^T C1 Z_i1 is the tracking form with w^2 C1
        self._trigger = LyapunovTrigger(self.zeta, tuple(w * w * c for c in self.c1), self.c2, self.form)
        self.compensator = AuxiliaryCompensator(self.kappa1) if self.compensate else None

    def decide(self, x: Sequence[float], ref: RefSample,
               fresh: bool = True) -> tuple[LawOutput, LyapunovDecision, bool]:
        """Evaluate the law at the follower's state x against r_i; whether to send (J > 0, or
        the first command, or every step when time-triggered). The sent command is ``u_et``;
        ``fresh``: x comes from a measurement the previous step did not have."""
        q, nu = x[:3], x[3:]
        c = self.compensator
        if c is None:
            out = self._law.control(q, nu, ref, coupling=self._coupling)
        else:
            out = self._law.control(q, nu, ref, c.eta1, c.eta2, c.eta1_dot(q[2]), coupling=self._coupling)
        decision = self._trigger.evaluate((out.u[0] - self.u_et[0], out.u[1] - self.u_et[1]), out, fresh)
        send = decision.fire or not self.sent or self.time_triggered
        if send:
            self.u_et, self.sent = out.u, True
            self._trigger.sent()
        return out, decision, send

    def advance(self, dt: float, heading: float, u_delayed: Sequence[float], u_now: Sequence[float]) -> None:
        """Let dt pass for the compensation (6.4)-(6.5): u^ET(t) = u_now, u^ET(t - tau) = u_delayed."""
        if self.compensator is not None:
            self.compensator.step(dt, heading, self._law.g_hat(), u_now, u_delayed)

    def consensus_error(self, out: LawOutput) -> Vec:
        """Z_i1 of (6.7) / (6.8): w_i times the tracking error."""
        w = self.graph.weight(self.index)
        return tuple(w * z for z in out.err.z1)
