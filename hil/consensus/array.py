"""A host's followers stepped together on numpy arrays (the lockstep schedule of hil.consensus.fleet).

``FollowerArray`` runs followers ``indices`` of a ``FleetRun`` through the schedule's steps with
one numpy operation per term of the per-agent code (``Follower``, ``ConsensusController``, the
law of hil.control.backstepping, the compensator (6.4)-(6.5), the plant's RK4), each written in the
same order as there, so that every follower's figures are the per-agent code's
(tests/hil/consensus/test_array.py holds them to 1e-9) whatever the split of the fleet into arrays.
Arrays hold one column per follower: states ``(5, m)``, agents' messages ``(9, m)`` (q, q-dot,
q-ddot, as ``AgentState``).

What stays per follower, in Python, because it is per follower by nature:

- a link's netem, when the run has impairments (each link its own seeded ``Channel``); without,
  every state reaches its listeners at its step and each link counts it;
- sensor noise (each follower's own ``Sensor`` and its stream) and ARCOS sensing (each follower's
  ``Sensor`` integrates its plant between its SIPs);
- the noise-robust trigger forms (each follower's ``TriggerRule``); ``thesis`` is J > 0 on the array.

A follower that diverges (hil.consensus.fleet.diverged) stays where it stopped, as there, also
where the per-agent code raises in the middle of a step (``FollowerArray.step``); one whose state
is no longer finite goes on publishing its last finite state, where that code raised out of the run.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from hil.consensus.fleet import (
    BOUND,
    LEADER,
    FleetRun,
    FollowerRun,
    FollowerTrace,
    LinkMsg,
    agent_figures,
    extrapolated,
    follower_id,
    leader_state,
)
from hil.control.backstepping import wrap  # numpy's remainder on an array, Python's % on a float
from hil.control.models import rk4
from hil.control.references import RefSample
from hil.control.sampling import delay_steps
from netem.spec import parse


def leader_column(run: FleetRun, k: int) -> np.ndarray:
    """The leader's state at step k as a ``(9, 1)`` column of a step's table of states."""
    return np.reshape(leader_state(run, k), (9, 1))


class FollowerArray:
    """Followers ``indices`` of ``run``: their plants, delay lines, links and controllers as arrays.

    Per step k, as ``Follower``: ``states(k)`` (what they publish, first), ``take(k, table)``
    (every sender's state of step k through the links), ``step(k)``. ``table`` is a ``(9, N + 1)``
    array of the agents' states at k: column 0 the leader's, column j + 1 follower j's (only the
    columns of this array's senders are read).
    """

    def __init__(self, run: FleetRun, indices: Sequence[int]):
        self.run, self.indices = run, list(indices)
        m, g, robot = len(self.indices), run.graph, run.robot
        self.x = np.array([(*run.poses[i], 0.0, 0.0) for i in self.indices], dtype=float).T.reshape(5, m)
        self.seen = self.x.copy()
        self.sensors = [run.sensor(i) for i in self.indices]
        self._noisy = run.sensing != "ideal" or any(run.sensor_noise)
        self._delay = delay_steps(run.tau, run.dt)
        slots = self._delay + 1  # a command sent at k lands at k + delay: one slot per step in flight
        self._line = np.zeros((2, slots, m))
        self._pending = np.zeros((slots, m), dtype=bool)
        self.applied = np.zeros((2, m))
        self.u_et = np.zeros((2, m))
        self.sent = np.zeros(m, dtype=bool)
        self.alive = np.ones(m, dtype=bool)
        self.diverged_at: list[int | None] = [None] * m
        self._limits = np.array(robot.limits(), dtype=float).reshape(2, 1)
        theta, p = robot.parameters(0.0)
        self._theta, self._g = theta, p  # known parameters (chapter 6): Theta-hat, G-hat constant
        self._eta1, self._eta2 = np.zeros((3, m)), np.zeros((2, m))
        self._sources(g)
        w = np.array([g.weight(i) for i in self.indices], dtype=float)
        self._w, self._ww = w, w * w
        self._c1w = np.array([self._ww * c for c in run.c1])  # the trigger's C1: w_i^2 C_i1 (law.py)
        self._rules = None if run.trigger.name == "thesis" else [run.trigger.rule(2) for _ in self.indices]
        self._trace = _Trace(run.steps, m)
        self._published = np.zeros((9, m))  # the last finite state each follower published

    # ---- set-up -------------------------------------------------------------------------------
    def _sources(self, g) -> None:
        """Each follower's sources in virtual_reference's order (neighbours, then the leader), padded;
        its in-links in Follower's order (the leader's first), each with its slot and its netem."""
        run, m = self.run, len(self.indices)
        lists = [[j + 1 for j in g.neighbours(i)] + ([0] if g.B[i] else []) for i in self.indices]
        width = max(map(len, lists))
        self._src = np.zeros((m, width), dtype=int)
        self._valid = np.zeros((m, width), dtype=bool)
        for n, cols in enumerate(lists):
            self._src[n, :len(cols)], self._valid[n, :len(cols)] = cols, True
        d = np.array([(0.0, 0.0, 0.0)] + [tuple(v) for v in run.displacements], dtype=float).T
        self._dsrc = np.where(self._valid, d[:, self._src], 0.0)  # (3, m, width): each source's Delta_j
        self._di = d[:, [i + 1 for i in self.indices]]  # (3, m): each follower's own Delta_i
        self._held = np.zeros((9, m, width))
        self._have = ~self._valid  # a padding slot counts as held
        self._held_seq = np.full((m, width), -1)
        self.links: list[tuple[int, int, str, int]] = []  # (follower's column, slot, sender id, sender's column)
        self._links_of: list[range] = []  # each follower column's in-links, as positions in ``links``
        for n, (i, cols) in enumerate(zip(self.indices, lists)):
            self._links_of.append(range(len(self.links), len(self.links) + len(cols)))
            order = ([len(cols) - 1] if g.B[i] else []) + list(range(len(cols) - (1 if g.B[i] else 0)))
            for c in order:
                col = int(cols[c])
                self.links.append((n, c, LEADER if col == 0 else follower_id(col - 1), col))
        impaired = parse(run.netem) != parse("")
        self._channels = [run.link_channel(s, follower_id(self.indices[n])) for n, _, s, _ in self.links] \
            if impaired else None
        self._offered = 0  # per link, when unimpaired: every state offered is delivered at its step

    def senders(self) -> set[str]:
        """The agents whose states this array listens to."""
        return {s for _, _, s, _ in self.links}

    # ---- the schedule -------------------------------------------------------------------------
    def states(self, k: int) -> np.ndarray:
        """Step 1: the followers' ``AgentState`` at k, ``(9, m)``, from their measured states under
        the input their plants have over the step (``Follower.state``). Called once per step, first."""
        self._land(k)
        if self._noisy:
            for n, sensor in enumerate(self.sensors):
                q, nu = sensor.read(tuple(self.x[:, n].tolist()))
                self.seen[:, n] = (*q, *nu)
        else:
            self.seen[:] = self.x
        with np.errstate(all="ignore"):
            out = self._agent_state(self.seen, self.applied)
        self._published = np.where(np.isfinite(out).all(axis=0), out, self._published)  # a new array every step
        return self._published

    def _agent_state(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """hil.consensus.law.agent_state on columns."""
        c, s = np.cos(x[2]), np.sin(x[2])
        v, w = x[3], x[4]
        xd = self._rhs(0.0, x, u)
        vd, wd = xd[3], xd[4]
        return np.stack([x[0], x[1], x[2], v * c, v * s, w, vd * c - v * w * s, vd * s + v * w * c, wd])

    def take(self, k: int, table: np.ndarray) -> None:
        """Step 2: every sender's state of step k goes through this array's links."""
        if self._channels is None:
            self._held = np.where(self._valid, table[:, self._src], 0.0)
            self._have[:] = True
            self._offered += 1
            return
        t = k * self.run.dt
        for (n, c, _, col), channel in zip(self.links, self._channels):
            channel.offer(LinkMsg(k, table[:, col]), t)
            for msg in channel.due(t):
                if msg.seq > self._held_seq[n, c]:
                    self._held[:, n, c], self._held_seq[n, c], self._have[n, c] = msg.state, msg.seq, True

    def step(self, k: int) -> None:
        """Steps 3 and 4 (``Follower.step``) for every follower that has not diverged. Where the
        per-agent code raises (``math.cos`` of an infinite angle, a square that overflows) its
        follower diverges at k and stops there, in the middle of the step: so do these columns."""
        run, alive = self.run, self.alive.copy()
        with np.errstate(all="ignore"):  # a diverging follower's numbers; it is stopped below
            ready = alive & self._have.all(axis=1)
            if ready.any():
                alive &= ~self._decide(k, ready)
            self._land(k)
            if run.compensation == "eta":
                self._advance(alive)
            self._trace.record(k, self.x, self.applied, alive)
            alive &= ~self._integrate(k, alive)
            out = self._check(k, alive)
        for n in np.flatnonzero(self.alive & ~alive):
            self.diverged_at[n] = k  # raised within step k
        self.alive = alive & ~out

    # ---- the law (6.4)-(6.22) -----------------------------------------------------------------
    def _reference(self, heading: np.ndarray) -> tuple[Sequence, Sequence, Sequence]:
        """virtual_reference on columns: r_i, its rate and acceleration (lists of 3 arrays)."""
        h, d, valid, di = self._held, self._dsrc, self._valid, self._di
        sums = None
        for c in range(valid.shape[1]):
            terms = [h[0, :, c] + d[0, :, c], h[1, :, c] + d[1, :, c],
                     wrap(heading + di[2] - h[2, :, c] - d[2, :, c]), *h[3:, :, c]]
            if sums is None:
                sums = terms
            else:
                sums = [s + np.where(valid[:, c], t, 0.0) for s, t in zip(sums, terms)]
        assert sums is not None, "every follower listens to someone (the graph is validated)"
        w = self._w
        q = [sums[0] / w - di[0], sums[1] / w - di[1], heading - sums[2] / w]
        return q, [s / w for s in sums[3:6]], [s / w for s in sums[6:9]]

    def _decide(self, k: int, ready: np.ndarray) -> np.ndarray:
        """ConsensusController.decide and the Follower's bookkeeping, for the ``ready`` columns; the
        columns where the per-agent code would have raised (they decide nothing)."""
        run = self.run
        raised = np.zeros(len(self.indices), dtype=bool)
        if run.compensation == "predictor":
            x, raised = self._predicted(k)
        else:
            x = self.seen
        raised |= np.isinf(x[2])  # math.cos of the heading in the law
        rq, rdq, rddq = self._reference(x[2])
        if run.compensation == "predictor":
            ahead = extrapolated(RefSample(tuple(rq), tuple(rdq), tuple(rddq)), run.tau)
            rq, rdq = ahead.q, ahead.dq
        u, z1, z2, z2g = self._law(x, rq, rdq, rddq)
        e0, e1 = u[0] - self.u_et[0], u[1] - self.u_et[1]
        c1w, c2 = self._c1w, run.c2
        form = c1w[0] * z1[0] * z1[0] + c1w[1] * z1[1] * z1[1] + c1w[2] * z1[2] * z1[2] + (
            c2[0] * z2[0] * z2[0] + c2[1] * z2[1] * z2[1])
        j0 = z2g[0] ** 2 + z2g[1] ** 2 - 2.0 * run.zeta * form
        j = e0 ** 2 + e1 ** 2 + j0
        if not np.isfinite(j).all():  # where Python's float ** 2 raised (a square beyond the largest float)
            raised |= _overflows(z2g[0]) | _overflows(z2g[1]) | _overflows(e0) | _overflows(e1)
        ready = ready & ~raised
        fire, failed = self._fires(ready, u, j, j0, e0, e1)
        raised |= failed
        ready &= ~failed
        send = ready & (fire | ~self.sent | (run.mode == "tt"))
        self.u_et[:, send] = u[:, send]
        self.sent |= send
        if self._rules is not None:
            for n in np.flatnonzero(send):
                self._rules[n].sent()
        slot = (k + self._delay) % self._pending.shape[0]
        self._line[:, slot, send], self._pending[slot, send] = u[:, send], True
        self._trace.decided(k, ready, send, ready & (j0 > 0.0), [self._w * z for z in z1])
        return raised

    def _fires(self, ready, u, j, j0, e0, e1) -> tuple[np.ndarray, np.ndarray]:
        """The trigger's form on J (LyapunovTrigger.evaluate): J > 0, or each follower's rule;
        and where a rule raised (an overflow in its noise band)."""
        m = len(self.indices)
        if self._rules is None:
            return j > 0.0, np.zeros(m, dtype=bool)
        fire, failed = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
        for n in np.flatnonzero(ready):
            rule = self._rules[n]
            try:
                rule.take((float(u[0, n]), float(u[1, n])), self.sensors[n].fresh)
                fire[n] = rule.fires(float(j[n]), float(j0[n]), (float(e0[n]), float(e1[n])))
            except ARITHMETIC:
                failed[n] = True
        return fire, failed

    def _law(self, x: np.ndarray, rq: Sequence, rdq: Sequence, rddq: Sequence):
        """AdaptiveBackstepping.control (known parameters, the feed-forward on) against r_i, with
        the compensation's eta and the coupling w_i^2 of law.py: (u, Z1, Z2, Z2^T G)."""
        run, (e1, e2) = self.run, (self._eta1, self._eta2)
        c1, c2, kappa = run.c1, run.c2, run.kappa1
        q0, q1, q2, v, w = x
        z1 = [q0 - rq[0] + e1[0], q1 - rq[1] + e1[1], wrap(q2 - rq[2]) + e1[2]]
        a = [c1[0] * z1[0] - rdq[0] - kappa * e1[0], c1[1] * z1[1] - rdq[1] - kappa * e1[1],
             c1[2] * z1[2] - rdq[2] - kappa * e1[2]]
        c, s = np.cos(q2), np.sin(q2)
        alpha1 = (-(c * a[0] + s * a[1]), -a[2])
        z2 = [v - alpha1[0] + e2[0], w - alpha1[1] + e2[1]]
        ed = self._eta1_dot(q2) if run.compensation == "eta" else (0.0, 0.0, 0.0)
        qdot = (v * c, v * s, w)
        a_dot = [c1[n] * (qdot[n] - rdq[n] + ed[n]) - rddq[n] - kappa * ed[n] for n in range(3)]
        ad = (-(w * (-s * a[0] + c * a[1])) - (c * a_dot[0] + s * a_dot[1]), -a_dot[2])
        (th1, th2), (g11, g12, g21, g22) = self._theta, self._g
        b0 = c2[0] * z2[0] - ad[0] + self._ww * (c * z1[0] + s * z1[1]) + (w * w) * th1
        b1 = c2[1] * z2[1] - ad[1] + self._ww * z1[2] + (-v * w) * th2
        det = g11 * g22 - g12 * g21
        u = np.empty((2, len(v)))
        u[0], u[1] = -(g22 * b0 - g12 * b1) / det, -(-g21 * b0 + g11 * b1) / det
        z2g = (z2[0] * g11 + z2[1] * g21, z2[0] * g12 + z2[1] * g22)
        return u, z1, z2, z2g

    def _eta1_dot(self, heading: np.ndarray) -> tuple:
        """AuxiliaryCompensator.eta1_dot: S(heading) eta2 - kappa1 eta1."""
        e1, e2, k = self._eta1, self._eta2, self.run.kappa1
        return np.cos(heading) * e2[0] - k * e1[0], np.sin(heading) * e2[0] - k * e1[1], e2[1] - k * e1[2]

    def _advance(self, alive: np.ndarray) -> None:
        """AuxiliaryCompensator.step over dt with u^ET(t) = the sent command (clipped) and
        u^ET(t - tau) = what the plant has, for the followers that have not diverged."""
        dt, (g11, g12, g21, g22) = self.run.dt, self._g
        d1 = self._eta1_dot(self.seen[2])
        now = self._limited(self.u_et)
        du0, du1 = now[0] - self.applied[0], now[1] - self.applied[1]
        e1, e2 = self._eta1, self._eta2
        for n in range(3):
            e1[n] = np.where(alive, e1[n] + dt * d1[n], e1[n])
        e2[0], e2[1] = (np.where(alive, e2[0] + dt * (g11 * du0 + g12 * du1), e2[0]),
                        np.where(alive, e2[1] + dt * (g21 * du0 + g22 * du1), e2[1]))

    # ---- the plant and its delay line ---------------------------------------------------------
    def _limited(self, u: np.ndarray) -> np.ndarray:
        """hil.consensus.fleet.limited on columns."""
        return np.where(np.isnan(u), 0.0, np.clip(u, -self._limits, self._limits))

    def _land(self, k: int) -> None:
        """The commands due at the plants at step k reach them, clipped; each clipped one counted."""
        slot = k % self._pending.shape[0]
        lands = self._pending[slot]
        if lands.any():
            u = self._line[:, slot, lands]
            out = self._limited(u)
            self._trace.clamped[lands] += (out != u).any(axis=0)
            self.applied[:, lands] = out
            self._pending[slot] = False

    def _predicted(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Follower.predicted on columns: the known model run tau ahead with the commands in flight;
        and where it would have raised."""
        x, u = self.seen, self.applied
        raised = np.zeros(len(self.indices), dtype=bool)
        for m in range(self._delay):
            slot = (k + m) % self._pending.shape[0]
            lands = self._pending[slot]
            if lands.any():
                u = np.where(lands, self._limited(self._line[:, slot]), u)
            x, bad = self._rk4(0.0, x, u, self.run.dt)
            raised |= bad
        return x, raised

    def _rhs(self, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """TorqueRobot.rhs on columns."""
        robot = self.run.robot
        (th1, th2), (g11, g12, g21, g22) = robot.parameters(t) if robot.uncertain else (self._theta, self._g)
        v, w = x[3], x[4]
        out = np.empty_like(x)
        out[0], out[1], out[2] = v * np.cos(x[2]), v * np.sin(x[2]), w
        out[3], out[4] = th1 * w * w + g11 * u[0] + g12 * u[1], -th2 * v * w + g21 * u[0] + g22 * u[1]
        return out

    def _rk4(self, t: float, x: np.ndarray, u: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """hil.control.models.rk4 (one step) on columns; and where a stage's heading is infinite
        (its ``math.cos`` raises)."""
        h2, h6 = 0.5 * h, h / 6.0
        a = self._rhs(t, x, u)
        xb = x + h2 * a
        b = self._rhs(t + h2, xb, u)
        xc = x + h2 * b
        c = self._rhs(t + h2, xc, u)
        xd = x + h * c
        d = self._rhs(t + h, xd, u)
        out = x + h6 * (a + 2.0 * b + 2.0 * c + d)
        if np.isfinite(out).all():  # an infinite heading at a stage leaves a NaN in the result
            return out, np.zeros(x.shape[1], dtype=bool)
        return out, np.isinf(x[2]) | np.isinf(xb[2]) | np.isinf(xc[2]) | np.isinf(xd[2])

    def _integrate(self, k: int, alive: np.ndarray) -> np.ndarray:
        """The plants over [k dt, (k + 1) dt] under the applied inputs (ARCOS sensing: each follower's
        Sensor takes its SIPs within); where the integration raised (the state stays)."""
        run, t0 = self.run, k * self.run.dt
        if run.sensing == "ideal":
            x, raised = self._rk4(t0, self.x, self.applied, run.dt)
            raised &= alive
            self.x = np.where(alive & ~raised, x, self.x)
            return raised
        raised = np.zeros(len(self.indices), dtype=bool)
        for n in np.flatnonzero(alive):
            step = functools.partial(_plant_step, run.robot.rhs, tuple(self.applied[:, n].tolist()))
            try:
                self.x[:, n] = self.sensors[n].integrate(t0, run.dt, tuple(self.x[:, n].tolist()), step)
            except ARITHMETIC:
                raised[n] = True
        return raised

    def _check(self, k: int, alive: np.ndarray) -> np.ndarray:
        """hil.consensus.fleet.diverged for the followers stepped through k: those out of BOUND, which
        stop at k + 1."""
        q0 = leader_state(self.run, k + 1).q
        x = self.x
        ok = np.isfinite(x).all(axis=0) & (np.hypot(x[0] - q0[0], x[1] - q0[1]) < BOUND) & (
            np.abs(x[3]) < BOUND) & (np.abs(x[4]) < BOUND)
        out = alive & ~ok
        for n in np.flatnonzero(out):
            self.diverged_at[n] = k + 1
        return out

    # ---- the results --------------------------------------------------------------------------
    def finished(self) -> list[FollowerRun]:
        """Every follower's trace, as Follower keeps it (for the plots)."""
        return [FollowerRun(i, self._trace.follower(n, self.run.dt)) for n, i in enumerate(self.indices)]

    def figures(self, leader: Sequence) -> list[tuple[dict, list[dict]]]:
        """Each follower's figures and its in-links' (Follower.figures), given the leader's path:
        the errors and L2(u) from the trace's columns, each summed in the per-agent code's order."""
        run, tr = self.run, self._trace
        ends = tr.length  # the steps each column recorded
        steps = np.arange(run.steps)
        lq = np.array([q[:2] for q in leader], dtype=float).reshape(run.steps, 2, 1)
        with np.errstate(all="ignore"):  # a diverged follower's samples
            err = np.hypot(tr.x[:, 0] + self._di[0] - lq[:, 0], tr.x[:, 1] + self._di[1] - lq[:, 1])  # (steps, m)
            second = np.array([k * run.dt >= run.T / 2.0 for k in steps])[:, None] & (steps[:, None] < ends)
            worst = np.where(second, err, -np.inf).max(axis=0, initial=-np.inf)
            squares = (tr.u * tr.u).transpose(2, 0, 1).reshape(len(self.indices), -1)  # (m, steps * 2), as l2_norm
            energy = np.cumsum(squares, axis=1)
        out = []
        for n, i in enumerate(self.indices):
            end = int(ends[n])
            events = np.flatnonzero(tr.send[:end, n]).tolist()
            l2 = float(np.sqrt(energy[n, 2 * end - 1])) if end else 0.0
            out.append(agent_figures(run, i, events, float(worst[n]) if worst[n] > -np.inf else float("nan"), l2,
                                     int(tr.clamped[n]), int(tr.j_positive[n]), tuple(self.x[:, n].tolist()),
                                     self.diverged_at[n], self._link_counts(n)))
        return out

    def _link_counts(self, n: int) -> list[tuple[str, int, int, int]]:
        """(sender, transmissions, delivered, dropped) of follower column n's in-links, in Follower's order."""
        rows = self._links_of[n]
        if self._channels is None:
            return [(self.links[k][2], self._offered, self._offered, 0) for k in rows]
        return [(self.links[k][2], c.offered, c.delivered, sum(c.dropped.values()))
                for k in rows for c in (self._channels[k],)]


ARITHMETIC = (OverflowError, ValueError, ZeroDivisionError)  # what Follower.step takes for divergence


def _overflows(v: np.ndarray) -> np.ndarray:
    """Where Python's ``v ** 2`` raises OverflowError: v finite, its square not."""
    return np.isfinite(v) & np.isinf(v * v)


def _plant_step(rhs, u: tuple, t: float, x: tuple, h: float) -> tuple:
    """One RK4 step of a follower's plant under u (Sensor.integrate's ``step``)."""
    return rk4(rhs, t, x, u, h)


class _Trace:
    """The array's samples per step: states, applied torques, decisions and consensus errors."""

    def __init__(self, steps: int, m: int):
        self.x = np.zeros((steps, 5, m))
        self.u = np.zeros((steps, 2, m))
        self.ready = np.zeros((steps, m), dtype=bool)
        self.send = np.zeros((steps, m), dtype=bool)
        self.z1 = np.zeros((steps, 3, m))
        self.j_positive = np.zeros(m, dtype=int)
        self.clamped = np.zeros(m, dtype=int)
        self.length = np.zeros(m, dtype=int)

    def record(self, k: int, x: np.ndarray, u: np.ndarray, stepped: np.ndarray) -> None:
        """The samples of step k; ``stepped``: the columns that take it (each column's samples are
        then its first ``length``)."""
        self.x[k], self.u[k] = x, u
        self.length += stepped

    def decided(self, k: int, ready, send, j_positive, z1: list) -> None:
        self.ready[k], self.send[k] = ready, send
        self.j_positive += j_positive
        self.z1[k] = z1

    def follower(self, n: int, dt: float) -> FollowerTrace:
        """Column n's samples as a FollowerTrace."""
        end = int(self.length[n])
        updates = np.flatnonzero(self.ready[:end, n])
        return FollowerTrace(
            t=[k * dt for k in range(end)], x=list(map(tuple, self.x[:end, :, n].tolist())),
            u=list(map(tuple, self.u[:end, :, n].tolist())), events=np.flatnonzero(self.send[:end, n]).tolist(),
            z1=[(k * dt, tuple(z)) for k, z in zip(updates.tolist(), self.z1[updates, :, n].tolist())],
            clamped=int(self.clamped[n]), j_positive=int(self.j_positive[n]))
