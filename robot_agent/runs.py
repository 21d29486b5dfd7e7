"""One run of the robot agent over Zenoh: its state as the queryables see it, the two clocks' loops
and the figures it publishes (DESIGN.md sections 6 and 9).

In lockstep the loop is hil.transport.lockstep's robot side against the controller's ticks; in real
time the robot samples on its wall clock at dt, applies each command when it falls due, and halts
the robot when the safety monitor says so. Either way each step begins at a boundary where an
e-stop or a lost controller ends the run and a committed channel change starts.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

from hil.control import metrics
from hil.protocol import keys
from hil.protocol.control import RobotFigures, TraceBatch, pack
from hil.protocol.switching import ChannelSwitch, SwitchStalled
from hil.transport import lockstep
from hil.transport.clock import RealtimeClock, wake_before
from hil.transport.zenoh_link import ZenohTransport
from robot_agent.agent import RobotAgent
from robot_agent.safety import SafetyMonitor

log = logging.getLogger("hil.robot")
LEAD = 0.6  # [s] how far ahead of its current step the robot places a change, in real time
DECIDE_MARGIN = 0.2  # [s] in real time, the decision is taken at least this long before that step
PREPARE_TIMEOUT = 1.0  # [s] in lockstep, how long the controller has to prepare a change
TRACE_PERIOD = 0.05  # [s] of wall time between two batches of the trace (recordings and live views)


class ControllerLost(Exception):
    """The run's controller went away during the run."""


class EStopped(Exception):
    """``hil estop`` ended the run."""


class TraceStream:
    """The run's trace as it grows, published as ``TraceBatch`` messages (keys.trace): the steps
    completed since the last batch, at most once every TRACE_PERIOD of wall time, the rest at the
    end (``flush(..., last=True)``)."""

    def __init__(self, put: Callable[[bytes], None], run: int, agent: RobotAgent):
        self.put, self.run, self.agent = put, run, agent
        self.published = 0  # steps 0 .. published - 1 are out
        self.last = time.monotonic()

    def flush(self, last: bool = False) -> None:
        """Publish the steps completed (sampled and actuated) that are not out yet."""
        tr, a = self.agent.trace, self.published
        b = min(len(tr.t), len(tr.u))
        if b <= a or (not last and time.monotonic() - self.last < TRACE_PERIOD):
            return
        self.put(pack(TraceBatch(run=self.run, k0=a, t=tr.t[a:b], q=tr.q[a:b], q_ref=tr.q_ref[a:b], u=tr.u[a:b])))
        self.published, self.last = b, time.monotonic()


@dataclass
class ActiveRun:
    """The run being served, as the channel and e-stop queryables see it."""

    run: int
    controller_channel: str  # the key of its controller's channel queryable
    switch: ChannelSwitch
    agent: RobotAgent
    transport: ZenohTransport
    clock: RealtimeClock | None
    stream: TraceStream
    estop: str | None = None  # who e-stopped this run (a release does not undo it)
    stopped: threading.Event = field(default_factory=threading.Event)

    def schedule(self) -> tuple[int, int]:
        """(floor, lead) of a change's step: K = max(floor, the step begun) + lead. In real time
        LEAD ahead of the robot's clock; in lockstep two steps ahead (the loop holds still)."""
        if self.clock is None:
            return 0, 2
        dt = self.switch.desc.dt
        return int(self.clock.now() / dt), math.ceil(LEAD / dt) + 1

    def deadline(self, step: int) -> float:
        """The monotonic time by which the controller must have prepared a change for ``step``."""
        if self.clock is None:
            return time.monotonic() + PREPARE_TIMEOUT
        return self.clock.t0 + step * self.switch.desc.dt - DECIDE_MARGIN


@dataclass
class Watch:
    """What a run's loop checks at every boundary and while it waits: the controller, the e-stop."""

    controller_alive: Callable[[], bool]
    estopped: Callable[[], str | None]  # who e-stopped the robot agent, or None
    timeout: float  # [s] a silent controller is lost after this long (lockstep)

    def check(self, active: ActiveRun) -> None:
        """End the run if an e-stop was asked for or its controller's token has gone."""
        if who := active.estop or self.estopped():
            raise EStopped(who)
        if not self.controller_alive():
            raise ControllerLost("vanished")


def begin(active: ActiveRun, watch: Watch, k: int) -> None:
    """Step k's boundary: an e-stop or a lost controller ends the run; a committed change starts."""
    watch.check(active)
    try:
        new = active.switch.boundary(k, alive=lambda: not (active.estop or watch.estopped()),
                                     timeout=PREPARE_TIMEOUT + LEAD + watch.timeout)
    except SwitchStalled:
        watch.check(active)  # an e-stop says so itself
        raise
    if new:
        active.agent.reconfigure(new, k)
        active.transport.mark_phase()


class TickPeer:
    """The controller agent, as the robot's lockstep side sees it over Zenoh: ticks and commands."""

    def __init__(self, active: ActiveRun, watch: Watch, robot_id: str):
        self.active, self.watch = active, watch
        self.tick_out, self.tick_in = keys.tick(robot_id, "robot"), keys.tick(robot_id, "controller")

    def hand_over(self, event: lockstep.HandOver) -> None:
        """Hand over, then let the trace so far go out while the controller steps (off the path a
        step waits on)."""
        self.active.transport.hand_over(self.tick_out, event.k, event.sent)
        self.active.stream.flush()

    def wait(self, event: lockstep.Await) -> None:
        transport = self.active.transport  # an e-stop also ends a wait for a silent controller
        transport.wait_while(transport.wait_hand_over, self.tick_in, event.k,
                             alive=lambda: self.watch.controller_alive() and not self.watch.estopped(),
                             timeout=self.watch.timeout, lost=self._lost)

    def _lost(self, why: str) -> Exception:
        self.watch.check(self.active)  # an e-stop or a vanished controller raises its own reason
        return ControllerLost(why)


def run_lockstep(active: ActiveRun, watch: Watch, robot_id: str) -> None:
    """The run in lockstep with its controller (hil.transport.lockstep)."""
    side = lockstep.robot_side(active.agent, active.agent.desc.steps, lambda k: begin(active, watch, k))
    lockstep.over(side, TickPeer(active, watch, robot_id))


def run_realtime(active: ActiveRun, watch: Watch, robot_id: str, safety_timeout: float,
                 give_up: float) -> list[float]:
    """Sample on the wall clock at dt; apply each command when it falls due; the twin keeps time;
    halt the robot when the safety monitor says so. Returns how late each sample was taken [s]."""
    agent, transport, clock = active.agent, active.transport, active.clock
    assert clock is not None
    dt, cmd = agent.desc.dt, keys.cmd(robot_id)
    safety = SafetyMonitor(safety_timeout, transport, cmd, keys.heartbeat(robot_id), dt)
    twin_t = 0.0
    lateness = []

    def advance_to(t: float) -> None:
        nonlocal twin_t
        if t > twin_t:
            agent.adapter.advance(t - twin_t)
            twin_t = t

    def guard(now: float) -> None:
        if reason := safety.reason(now):
            if agent.halted is None:
                log.warning("safety stop at t = %.3f s (epoch %.3f): %s; zero velocity commanded", now,
                            time.time(), reason)
            agent.halt(reason, now)
        if agent.halted and now - agent.halted[1] > give_up:
            raise ControllerLost(f"left the robot halted for {give_up:g} s ({agent.halted[0]})")

    def run_until(t_end: float) -> None:
        # the twin is brought up to shortly before t_end, and only that stretch is left for after it
        while (now := clock.now()) < t_end:
            due = transport.next_delivery(cmd)
            transport.wait(wake_before(now, min(t_end, due if due is not None else t_end), t_end, dt) - now)
            now = min(clock.now(), t_end)
            advance_to(now)
            guard(now)
            was_halted = agent.halted
            agent.apply_commands(now)
            if was_halted and not agent.halted:
                log.info("resumed at t = %.3f s on a fresh command", now)
        advance_to(t_end)

    for k in range(agent.desc.steps):
        run_until(k * dt)
        if k:
            agent.record_input()
        begin(active, watch, k)
        guard(clock.now())
        lateness.append(clock.now() - k * dt)
        agent.sample(k)
        active.stream.flush()  # after the state: a batch of the trace does not hold up its put
    run_until(agent.desc.steps * dt)
    agent.record_input()
    return lateness


def summary(active: ActiveRun, robot_id: str, wall: float, lateness: list[float] | None) -> RobotFigures:
    """The robot side's figures of a finished run: the agent's, with what the transport dropped
    and netem did, per phase; in real time the ages, lateness, safety stops and heartbeats."""
    agent, transport = active.agent, active.transport
    cmd, beat = keys.cmd(robot_id), keys.heartbeat(robot_id)
    out = agent.summary()
    drops = transport.drops()
    out["dropped"] = dict(Counter(out["dropped"]) + Counter(drops[cmd]))
    for phase, dropped in zip(out["phases"], transport.phase_drops(cmd)):
        phase["dropped"] = dict(Counter(phase["dropped"]) + dropped)
    out["dropped_ticks"] = drops.get(keys.tick(robot_id, "controller"), {})
    channel, versions = transport.channels[cmd], [p.version for p in active.switch.phases]
    out["netem"] = channel.stats(versions)
    out["netem_phases"] = {str(v): channel.stats([v]) for v in versions}
    out["wall_time_s"] = wall
    out["robot_link"] = agent.adapter.status()
    if lateness is not None:
        out["command_age_ms"] = milliseconds(transport.ages[cmd])
        out["sample_lateness_ms"] = milliseconds(lateness)
        out["safety_stops"] = agent.halts
        out["heartbeats"] = {"received": transport.beats[beat], "dropped": drops[beat]}
    return RobotFigures.model_validate(out)


def milliseconds(values: list[float]) -> dict:
    """p50, p99 and max [ms] of values in seconds, and their count."""
    p50, p99 = metrics.percentiles(values)
    return {"p50": None if p50 is None else 1e3 * p50, "p99": None if p99 is None else 1e3 * p99,
            "max": 1e3 * max(values) if values else None, "n": len(values)}
