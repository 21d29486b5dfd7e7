"""One run of the controller agent over Zenoh: the two clocks' loops and the merge of both sides'
figures (DESIGN.md sections 6 and 9).

In lockstep the loop is hil.transport.lockstep's controller side against the robot's ticks. In
real time the robot samples on its wall clock; the controller places the robot's time axis on its
own clock from the states' time stamps (no clock synchronisation); step k lasts until robot time
(k + 1) dt (closed CLOSE_AHEAD before it), and each state is taken as soon as it falls due, in the
step it belongs to.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from controller_agent.agent import ControllerAgent
from controller_agent.channel import ActiveRun
from controller_agent.heartbeats import Heartbeats
from hil.control import metrics
from hil.protocol import keys
from hil.protocol.control import RobotFigures
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.switching import SwitchStalled
from hil.transport import lockstep
from hil.transport.clock import RealtimeClock

log = logging.getLogger("hil.controller")
OFFSET_WINDOW = 500  # states over which the real-time clock offset is the minimum
# [s] (at most a tenth of dt) how long before the earliest moment the next step's state can come in
# a real-time step is closed, so that the state finds the controller waiting for it
CLOSE_AHEAD = 1e-3


class RunFailed(Exception):
    """The robot did not appear, refused the run, or vanished; the message says which. ``completed``
    holds the figures of the runs that ended before it (``controller_agent.process.main``)."""

    def __init__(self, *args: object) -> None:
        super().__init__(*args)
        self.completed: list[dict] = []


@dataclass
class Robot:
    """The robot agent as a run's loop sees it."""

    id: str
    alive: Callable[[], bool]  # up, and has not ended the run
    lost: Callable[[str], RunFailed]  # the failure to report (the robot agent's own account, if any)
    ended: Callable[[], bool]  # the robot agent said it ended the run
    outcome: Callable[[str], bool | None]  # its decision on a change attempt
    timeout: float  # [s]


def begin(active: ActiveRun, agent: ControllerAgent, robot: Robot, beats: Heartbeats, k: int) -> None:
    """Step k's boundary: a change committed for k starts here; an undecided one is waited for
    (asking the robot agent for its decision)."""
    beats.progress()
    if not robot.alive():
        raise robot.lost("vanished")
    try:
        new = active.switch.boundary(k, alive=robot.alive, timeout=robot.timeout, ask=robot.outcome)
    except SwitchStalled as exc:
        if robot.ended():
            raise robot.lost("ended the run") from None
        raise RunFailed(f"robot {robot.id!r}: {exc}") from None
    if new:
        agent.reconfigure(new, k)
        active.transport.mark_phase()
        active.described(new, k)
        log.info("channel version %d from step %d", new.version, k)


class TickPeer:
    """The robot agent, as the controller's lockstep side sees it over Zenoh: ticks and states."""

    def __init__(self, active: ActiveRun, robot: Robot):
        self.active, self.robot = active, robot
        self.tick_out, self.tick_in = keys.tick(robot.id, "controller"), keys.tick(robot.id, "robot")

    def hand_over(self, event: lockstep.HandOver) -> None:
        self.active.transport.hand_over(self.tick_out, event.k, event.sent)

    def wait(self, event: lockstep.Await) -> None:
        transport = self.active.transport
        transport.wait_while(transport.wait_hand_over, self.tick_in, event.k, alive=self.robot.alive,
                             timeout=self.robot.timeout, lost=self.robot.lost)


def run_lockstep(active: ActiveRun, agent: ControllerAgent, robot: Robot, beats: Heartbeats) -> None:
    """The run in lockstep with the robot agent (hil.transport.lockstep)."""
    side = lockstep.controller_side(agent, agent.desc.steps, lambda k: begin(active, agent, robot, beats, k))
    lockstep.over(side, TickPeer(active, robot))


def run_realtime(active: ActiveRun, agent: ControllerAgent, robot: Robot, beats: Heartbeats,
                 clock: RealtimeClock) -> None:
    """Steps on the robot's time axis: step k lasts until robot time (k + 1) dt; a state is taken
    as soon as it falls due, in the step it belongs to (the step in which it would fall due in
    lockstep: sample time plus its emulated delay), or in the current step if that one has
    passed. A late state thus never shifts the steps that follow.

    Robot time is this clock minus ``offset``, the smallest (arrival - sample time) of the
    recent states: the clocks' offset plus the smallest one-way latency, estimated from the
    states themselves, so nothing depends on when either clock started, and slow drift is
    followed.

    A step is closed (``advance``, then the next step's ``begin``) ``CLOSE_AHEAD`` before its
    end on that axis, the earliest moment the next step's first state can come in: the state then
    finds this thread waiting on the states' FIFO, and its command leaves with no step's
    bookkeeping in its way (docs/performance.md, stop 30). A state of step k is then taken late,
    in step k + 1, when its latency exceeds the smallest by dt - CLOSE_AHEAD or more (19 ms at
    50 Hz), where it took dt before. A state with an emulated delay waits for the waker's wake-up
    at its due time.
    """
    transport, state = active.transport, active.state_key
    dt, n = agent.desc.dt, agent.desc.steps
    ages = transport.ages[state]
    # the robot always sends its first sample: it places the robot's time axis before any step
    first = time.monotonic() + robot.timeout
    while transport.next_delivery(state) is None:
        if time.monotonic() > first or not robot.alive():
            raise robot.lost(f"sent no state for {robot.timeout:g} s")
        beats.progress()
        transport.wait(dt)
    offset, last_state = min(ages), clock.now()
    ahead = min(CLOSE_AHEAD, dt / 10)
    for k in range(n):
        begin(active, agent, robot, beats, k)
        end = (k + 1) * dt + offset - ahead
        while clock.now() < end:
            head = transport.peek(state)
            now = clock.now()  # after the peek: a state taken from the FIFO is stamped as it is taken
            if head is not None and head[0] <= now:
                send, msg, arrival = head
                if math.ceil((msg.t + send - arrival) / dt - 1e-9) > k:
                    break  # it belongs to a later step: end this one first
                agent.receive(k, now)  # first: the offset is for the steps that follow
                offset, last_state = min(ages[-OFFSET_WINDOW:]), now
                continue
            beats.progress()
            transport.wait(min(end, head[0] if head else end) - now)
        agent.advance(k)
        if not robot.alive():
            raise robot.lost("vanished")
        if clock.now() - last_state > robot.timeout:
            raise robot.lost(f"sent no state for {robot.timeout:g} s")


def controller_summary(agent: ControllerAgent, active: ActiveRun) -> dict:
    """The controller side's figures of the run (ControllerAgent.summary) with what its transport
    dropped, per phase."""
    transport, state = active.transport, active.state_key
    controller = agent.summary()
    drops = transport.drops()
    controller["dropped"] = dict(Counter(controller["dropped"]) + Counter(drops[state]))
    for phase, dropped in zip(controller["phases"], transport.phase_drops(state)):
        phase["dropped"] = dict(Counter(phase["dropped"]) + dropped)
    return controller


def merge(desc: RunDescriptor, controller: dict, active: ActiveRun, figures: RobotFigures, robot_id: str) -> dict:
    """The run's figures from both sides' summaries (``controller_summary``), with each phase's
    (hil.control.metrics)."""
    transport, switch, state = active.transport, active.switch, active.state_key
    robot = figures.model_dump()
    drops = transport.drops()
    sc = transport.channels[state]
    netem = {"sc": sc.stats([p.version for p in switch.phases]), "ca": robot["netem"]}
    try:
        phases = {p.version: (p.desc, {"sc": sc.stats([p.version]), "ca": robot["netem_phases"][str(p.version)]})
                  for p in switch.phases}
        out = metrics.run_figures(desc, robot, controller, netem, phases)
    except (KeyError, ValueError) as exc:
        raise RunFailed(f"robot {robot_id!r}: the agents disagree on the run's phases ({exc})") from None
    out["dropped_ticks"] = {"robot": robot["dropped_ticks"],
                            "controller": drops.get(keys.tick(robot_id, "robot"), {})}
    out["wall_time_s"] = robot["wall_time_s"]
    if robot.get("robot_link"):
        out["robot_link"] = robot["robot_link"]
    return out
