"""A leader and N followers, each follower a torque robot with its consensus controller (section 6.5).

The lockstep schedule of one step k, the same in-process and over Zenoh:

1. every agent publishes its ``AgentState`` at k on each of its links: its pose, rate and
   acceleration under the input the plant has at the start of the step (the leader's are
   its reference's);
2. every follower takes the latest state that reached it from each neighbour (a link's netem
   may drop or delay it: the follower then holds the last one it has);
3. every follower evaluates its law against its virtual reference and sends its command to its
   own actuator when its trigger fires (6.6); the command reaches the plant tau later;
4. every follower advances its compensation (6.4)-(6.5) and its plant over dt.

Every message a sender offers to a link is that link's transmission, counted before netem.
"""

from __future__ import annotations

import functools
import hashlib
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Generic, Literal, NamedTuple, TypeVar

import numpy as np

from hil.consensus.graph import LeaderFollowerGraph
from hil.consensus.law import AgentState, ConsensusController, agent_state, virtual_reference
from hil.control import metrics
from hil.control.models import TorqueRobot, rk4
from hil.control.patrolbot import Sensor
from hil.control.references import Circle, RefSample
from hil.control.regularisation import TriggerForm
from hil.control.sampling import delay_steps
from hil.protocol import keys
from netem.channel import Channel

Mode = Literal["ca", "tt"]
Compensation = Literal["eta", "predictor", "none"]

Vec = tuple[float, ...]
LEADER = keys.LEADER_ID
BOUND = 1e3  # a follower 1 km from the leader, or faster than 1 km/s (or 1000 rad/s), has diverged


S = TypeVar("S")


class LinkMsg(NamedTuple, Generic[S]):
    """An agent's state on a link at step ``seq`` (an ``AgentState``; in hil.consensus.array its
    column of the step's table of states)."""

    seq: int
    state: S


@dataclass(frozen=True)
class FleetRun:
    """One validated run of a fleet scenario (hil.consensus.scenario builds it).

    Parameters
    ----------
    scenario, label : names for tables
    mode : "ca" (each follower's trigger (6.22)) or "tt" (every dt)
    graph : the leader-follower graph
    robot : the followers' model (identical agents, known parameters)
    leader : the leader's path
    poses : the followers' initial poses (x [m], y [m], heading [rad]), at rest
    displacements : Delta_i of (6.8) [m, m, rad]; zeros for consensus (6.7)
    c1, c2, kappa1, zeta : gains of (6.4)-(6.22)
    tau : every follower's input delay [s], a whole number of dt
    compensation : "eta" ((6.4)-(6.5)), "predictor" (each follower's own state predicted tau
        ahead with the known model and the commands in flight, against its virtual reference
        extrapolated tau ahead; docs/consensus.md) or "none"
    T, dt : run length and sampling period [s]
    netem : impairments of every link, as tc netem writes them
    seed : seed of the links' random streams (and of each follower's sensor noise)
    sensing, sensor_noise, sip_period, odometry_drift : what each follower's sensors report of its
        state (hil.control.patrolbot.Sensor; ``arcos`` quantises and holds the measurements: the torque
        commands stay as they are)
    trigger : the form of every follower's trigger (6.22) (hil.control.regularisation)
    """

    scenario: str
    label: str
    mode: Mode
    graph: LeaderFollowerGraph
    robot: TorqueRobot
    leader: Circle
    poses: tuple[Vec, ...]
    displacements: tuple[Vec, ...]
    c1: Vec
    c2: Vec
    kappa1: float
    zeta: float
    tau: float
    compensation: Compensation
    T: float
    dt: float
    netem: str = ""
    seed: int = 0
    sensing: str = "ideal"
    sensor_noise: Vec = (0.0,) * 5
    sip_period: float = 0.1
    odometry_drift: Vec = (0.0, 0.0)
    trigger: TriggerForm = TriggerForm()

    @property
    def steps(self) -> int:
        return round(self.T / self.dt)

    def sensor(self, i: int) -> Sensor:
        """Follower i's sensors, seeded from the run's seed and the follower."""
        digest = hashlib.sha256(f"{self.seed}:sensor:{follower_id(i)}".encode()).digest()
        return Sensor(self.sensing, self.sensor_noise, int.from_bytes(digest[:8], "big"), self.sip_period,
                      self.odometry_drift)

    def link_channel(self, sender: str, receiver: str) -> Channel:
        """The emulation of the link sender -> receiver, seeded from the run's seed and the link."""
        digest = hashlib.sha256(f"{self.seed}:{sender}->{receiver}".encode()).digest()
        return Channel(self.netem, int.from_bytes(digest[:8], "big"), f"{sender}->{receiver}")


def limited(u: Sequence[float], limits: Sequence[float]) -> Vec:
    """u clipped to +-limits, a NaN replaced by 0."""
    return tuple([0.0 if math.isnan(x) else max(-m, min(m, x)) for x, m in zip(u, limits)])


def follower_id(i: int) -> str:
    """The id of follower i (0-based) in keys and tables: f1, f2, ..."""
    return f"f{i + 1}"


@dataclass
class Follower:
    """Follower i: its plant (the twin), its input delay line and its consensus controller."""

    run: FleetRun
    index: int
    x: Vec = ()
    controller: ConsensusController = field(init=False)

    def __post_init__(self) -> None:
        run = self.run
        self.x = (*run.poses[self.index], 0.0, 0.0)
        self.controller = ConsensusController(run.graph, self.index, run.robot, run.c1, run.c2, run.kappa1, run.zeta,
                                              run.displacements, run.compensation == "eta", run.mode == "tt",
                                              run.trigger)
        self.sensor = run.sensor(self.index)
        self.seen: Vec = self.x  # the state as the follower's sensors report it at this step
        self._delay = delay_steps(run.tau, run.dt)
        self._line: deque = deque()  # (step at which it reaches the plant, command)
        self._applied: Vec = (0.0, 0.0)  # u^ET(t - tau): what the plant has
        self.held: dict[str, LinkMsg[AgentState]] = {}  # the latest state from each neighbour (and the leader)
        me = follower_id(self.index)
        senders = [LEADER] * run.graph.B[self.index] + [follower_id(j) for j in run.graph.neighbours(self.index)]
        self.links = {s: run.link_channel(s, me) for s in senders}  # in-links, in graph.links()' order
        self.trace = FollowerTrace()
        self.diverged_at: int | None = None  # the step after which the state left BOUND

    def take(self, k: int, states: dict[str, AgentState]) -> None:
        """Step 2 of the schedule: the senders' states of step k go through this follower's links."""
        t = k * self.run.dt
        for sender, channel in self.links.items():
            channel.offer(LinkMsg(k, states[sender]), t)
            for msg in channel.due(t):
                self.receive(sender, msg)

    def state(self, k: int) -> AgentState:
        """What this follower publishes at step k, from its measured state: its acceleration under
        the input its plant has over the step (the command landing at k included, when it was sent
        before step k). Called once per step, first: it takes the step's measurement."""
        self._land(k)
        q, nu = self.sensor.read(self.x)
        self.seen = (*q, *nu)
        return agent_state(self.run.robot, self.seen, self._applied)

    def _land(self, k: int) -> None:
        """The commands due at the plant by step k reach it (clipped to its limits)."""
        while self._line and self._line[0][0] <= k:
            self._applied = self._clamp(self._line.popleft()[1])

    def _clamp(self, u: Vec) -> Vec:
        """The robot's limits on a command reaching it (a NaN becomes 0); counted."""
        out = limited(u, self.run.robot.limits())
        if out != tuple(u):
            self.trace.clamped += 1
        return out

    def predicted(self, k: int) -> Vec:
        """The state the plant will have when a command sent now reaches it, tau later: the known
        model run forward from the measured state with the commands already on their way."""
        x, u = self.seen, self._applied
        line = iter(self._line)
        landing = next(line, None)
        for m in range(self._delay):
            while landing is not None and landing[0] <= k + m:
                u, landing = limited(landing[1], self.run.robot.limits()), next(line, None)
            x = rk4(self.run.robot.rhs, 0.0, x, u, self.run.dt)
        return x

    def receive(self, sender: str, msg: LinkMsg[AgentState]) -> None:
        """A neighbour's state reached this follower: keep the newest."""
        held = self.held.get(sender)
        if held is None or msg.seq > held.seq:
            self.held[sender] = msg

    def step(self, k: int) -> None:
        """Steps 3 and 4 of the schedule for this follower. A follower whose state left BOUND
        around the leader, or whose arithmetic overflowed, has diverged and stays where it stopped."""
        if self.diverged_at is not None:
            return
        try:
            self._step(k)
        except (OverflowError, ValueError, ZeroDivisionError):
            self.diverged_at = k
            return
        if diverged(self.x, leader_state(self.run, k + 1).q):
            self.diverged_at = k + 1

    def _step(self, k: int) -> None:
        run, c = self.run, self.controller
        states = {j: self.held[follower_id(j)].state for j in run.graph.neighbours(self.index)
                  if follower_id(j) in self.held}
        leader = self.held.get(LEADER)
        ready = len(states) == len(run.graph.neighbours(self.index)) and (leader or not run.graph.B[self.index])
        if ready:
            x = self.predicted(k) if run.compensation == "predictor" else self.seen
            ref = virtual_reference(run.graph, self.index, x[2], states, leader.state if leader else None,
                                    run.displacements)
            if run.compensation == "predictor":
                ref = extrapolated(ref, run.tau)
            out, decision, send = c.decide(x, ref, self.sensor.fresh)
            if send:
                self._line.append((k + self._delay, c.u_et))
                self.trace.events.append(k)
            if decision.j0 > 0.0:
                self.trace.j_positive += 1
            self.trace.z1.append((k * run.dt, c.consensus_error(out)))
        self._land(k)
        # (6.5) with what reaches the plant: the command sent now and the one of tau ago, both clipped
        c.advance(run.dt, self.seen[2], self._applied, limited(c.u_et, run.robot.limits()))
        self.trace.record(k * run.dt, self.x, self._applied)
        self._integrate(k * run.dt)

    def _integrate(self, t0: float) -> None:
        """The plant over [t0, t0 + dt] under the applied input (the sensors take their SIPs within)."""
        rhs, u = self.run.robot.rhs, self._applied
        self.x = self.sensor.integrate(t0, self.run.dt, self.x, lambda t, x, h: rk4(rhs, t, x, u, h))

    def figures(self, leader: Sequence[Vec]) -> tuple[dict, list[dict]]:
        """This follower's figures (an entry of ``agents``) and its in-links' (of ``links``), given
        the leader's path over the run."""
        run, i, tr = self.run, self.index, self.trace
        _, second = metrics.max_by_half(tr.t, [place_error(run, i, x, q0) for x, q0 in zip(tr.x, leader)], run.T)
        links = [(sender, c.offered, c.delivered, sum(c.dropped.values())) for sender, c in self.links.items()]
        return agent_figures(run, i, tr.events, second, metrics.l2_norm(tr.u), tr.clamped, tr.j_positive, self.x,
                             self.diverged_at, links)


@dataclass
class FollowerTrace:
    """A follower's samples: times [s], states, applied torques [N m], events, consensus errors."""

    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    u: list = field(default_factory=list)
    events: list = field(default_factory=list)
    z1: list = field(default_factory=list)  # (t [s], Z_i1 of (6.7)/(6.8)) at each control update
    clamped: int = 0  # commands the robot's limits clipped
    j_positive: int = 0  # updates at which J without its error term was already > 0 (ERRATA)

    def record(self, t: float, x: Vec, u: Vec) -> None:
        self.t.append(t)
        self.x.append(x)
        self.u.append(u)


@dataclass(frozen=True)
class FollowerRun:
    """A finished follower: its index (0-based) and its samples."""

    index: int
    trace: FollowerTrace


def agent_figures(run: FleetRun, i: int, events: list[int], max_err_second_half: float, l2_u: float, clamped: int,
                  j_positive: int, x: Sequence[float], diverged_at: int | None,
                  links: Sequence[tuple[str, int, int, int]]) -> tuple[dict, list[dict]]:
    """Follower i's figures (an entry of ``agents``) and its in-links' (of ``links``), from its
    trace's figures (its events' steps, its largest error [m] over the run's second half, L2(u)
    [N m]), its counts, its final state x, the step after which it diverged (None) and its
    in-links' (sender, transmissions, delivered, dropped)."""
    _, iet_mean, iet_max = metrics.iet_stats(events, run.dt)
    end = run.steps if diverged_at is None else diverged_at
    agent = {
        "id": follower_id(i), "leader_linked": bool(run.graph.B[i]),
        "neighbours": [follower_id(j) for j in run.graph.neighbours(i)], "events": len(events),
        "bandwidth_usage_pct": metrics.usage_pct(len(events), run.dt, run.T),
        "iet_mean": iet_mean, "iet_max": iet_max, "consecutive_events": metrics.consecutive(events),
        "final_error": place_error(run, i, x, run.leader.sample(end * run.dt).q),
        "max_err_second_half": max_err_second_half, "l2_u": l2_u, "clamped_commands": clamped,
        "j_positive_steps": j_positive,
        "diverged_at_s": None if diverged_at is None else diverged_at * run.dt,
    }
    return agent, [{"from": s, "to": follower_id(i), "transmissions": offered, "delivered": delivered,
                    "dropped": dropped} for s, offered, delivered, dropped in links]


def extrapolated(ref: RefSample, tau: float) -> RefSample:
    """The virtual reference tau [s] ahead, to second order from its rate and acceleration."""
    q = tuple(a + tau * b + 0.5 * tau * tau * c for a, b, c in zip(ref.q, ref.dq, ref.ddq))
    return RefSample(q, tuple(b + tau * c for b, c in zip(ref.dq, ref.ddq)), ref.ddq)


def leader_state(run: FleetRun, k: int) -> AgentState:
    """The leader's message at step k: its reference pose and derivatives."""
    ref = run.leader.sample(k * run.dt)
    return AgentState(ref.q, ref.dq, ref.ddq)


@dataclass
class FleetResult:
    """A finished fleet run: its figures (the JSON keys), the leader's path and, built when asked
    for (the plots), its followers' traces."""

    run: FleetRun
    figures: dict
    leader: list[Vec]
    finished: Callable[[], list[FollowerRun]] = field(repr=False)

    @functools.cached_property
    def followers(self) -> list[FollowerRun]:
        return self.finished()


def simulate(run: FleetRun) -> FleetResult:
    """Run the fleet in-process over per-link netem channels, in the lockstep schedule, its
    followers stepped together (hil.consensus.array)."""
    from hil.consensus.array import FollowerArray, leader_column  # built on this module's definitions

    followers = FollowerArray(run, range(run.graph.size))
    for k in range(run.steps):
        table = np.concatenate([leader_column(run, k), followers.states(k)], axis=1)
        followers.take(k, table)
        followers.step(k)
    path = leader_path(run)
    parts = followers.figures(path)
    return FleetResult(run, figures(run, [a for a, _ in parts], [x for _, links in parts for x in links]), path,
                       followers.finished)


def simulate_agents(run: FleetRun) -> FleetResult:
    """``simulate`` with one ``Follower`` object per follower: the per-agent reference the arrays
    must match (tests/hil/consensus/test_array.py)."""
    followers = [Follower(run, i) for i in range(run.graph.size)]
    for k in range(run.steps):
        states = {LEADER: leader_state(run, k), **{follower_id(i): f.state(k) for i, f in enumerate(followers)}}
        for f in followers:
            f.take(k, states)
        for f in followers:
            f.step(k)
    path = leader_path(run)
    parts = [f.figures(path) for f in followers]
    return FleetResult(run, figures(run, [a for a, _ in parts], [x for _, links in parts for x in links]), path,
                       lambda: [FollowerRun(f.index, f.trace) for f in followers])


def leader_path(run: FleetRun) -> list[Vec]:
    """The leader's pose at every step."""
    return [leader_state(run, k).q for k in range(run.steps)]


def diverged(x: Sequence[float], leader_q: Sequence[float], bound: float = BOUND) -> bool:
    """A follower's state is not finite, is farther than ``bound`` [m] from the leader, or moves
    faster than ``bound`` [m/s, rad/s]."""
    return not (all(math.isfinite(v) for v in x) and math.hypot(x[0] - leader_q[0], x[1] - leader_q[1]) < bound
                and abs(x[3]) < bound and abs(x[4]) < bound)


def place_error(run: FleetRun, i: int, x: Sequence[float], leader_q: Sequence[float]) -> float:
    """Follower i's distance [m] from its place: the leader's position minus Delta_i."""
    d = run.displacements[i]
    return math.hypot(x[0] + d[0] - leader_q[0], x[1] + d[1] - leader_q[1])


def figures(run: FleetRun, agents: list[dict], links: list[dict]) -> dict:
    """The run's figures from its followers' (``agents``, in follower order) and links' figures."""
    stops = [a["diverged_at_s"] for a in agents if a["diverged_at_s"] is not None]
    return {"scenario": run.scenario, "label": run.label, "mode": run.mode,
            "zeta": run.zeta if run.mode != "tt" else None, "compensation": run.compensation, "tau": run.tau,
            "T": run.T, "dt": run.dt, "seed": run.seed, "netem": run.netem, "followers": run.graph.size,
            "sensing": run.sensing, "sensor_noise": list(run.sensor_noise), "trigger_form": run.trigger.name,
            "trigger_margin": run.trigger.margin,
            "diverged": bool(stops), "diverged_at_s": min(stops) if stops else None,
            "agents": agents, "links": links,
            "dropped_messages": {}}  # malformed or foreign states, by reason (over Zenoh: hil.consensus.process)
