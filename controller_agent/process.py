"""The controller agent as a process: it runs a scenario's runs against a robot agent over Zenoh.

For each run it sends the run descriptor to the robot agent (a query on ``hil/<id>/run``), steps
the controller agent on the run's clock, collects the robot agent's figures, merges them with its
own and publishes the result on ``hil/<id>/telemetry/figures``. In lockstep the two agents advance
step by step with ticks. In real time the robot samples on its wall clock; the controller
places the robot's time axis on its own clock from the states' time stamps (no clock
synchronisation); step k lasts until robot time (k + 1) dt, and each state is taken as soon as it
falls due, in the step it belongs to; heartbeats tell the robot agent it is alive (DESIGN.md
section 9). Its jobs, one module each: the run's admission and figures (here), the runs' loops and the merge
of both sides' figures (controller_agent.runs), the channel queryable
``hil/<id>/channel/controller/<session id>`` (controller_agent.channel: reads, and its part in live
channel changes, which the robot agent coordinates) and the heartbeats
(controller_agent.heartbeats). The messages are hil.protocol.control's.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
from collections.abc import Callable

import zenoh

from controller_agent.agent import ControllerAgent
from controller_agent.channel import ActiveRun, ChannelParticipant
from controller_agent.heartbeats import PER_TIMEOUT, Heartbeats
from controller_agent.runs import Robot, RunFailed, controller_summary, merge, run_lockstep, run_realtime
from hil.protocol import keys
from hil.protocol.control import (
    AgentStatus,
    OutcomeAnswer,
    OutcomeQuery,
    RobotFigures,
    RobotSummary,
    RunAccepted,
    RunDescribed,
    RunEnded,
    RunFigures,
    RunRequest,
    pack,
    unpack,
)
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.messages import StateMsg
from hil.protocol.switching import ChannelSwitch
from hil.transport.clock import RealtimeClock
from hil.transport.zenoh_link import ZenohTransport
from hil.transport.zenoh_session import Presence, SessionUnavailable, close_session, matched, open_session

log = logging.getLogger("hil.controller")
LAST_FIGURES = ("label", "mode", "tx_sensor", "tx_actuator", "usage_actuator_pct", "max_err_second_half")
DEFAULT_SAFETY_TIMEOUT = 0.5  # [s] if the robot agent's answer does not say

__all__ = ["ControllerNode", "RunFailed", "main"]


class ControllerNode:
    """The controller's side of one robot id on one Zenoh session: it starts runs at the robot
    agent, runs them, and publishes their figures."""

    def __init__(self, session: zenoh.Session, robot_id: str, timeout: float):
        self.session, self.id, self.timeout = session, robot_id, timeout
        self._summaries: queue.Queue = queue.Queue()
        self._ended = threading.Condition()
        self._watch = Presence(session, keys.alive(robot_id, "robot"))
        self._errors: dict[int, str] = {}  # the robot agent's account of a run it ended, by run id
        self._summary_sub = session.declare_subscriber(keys.summary(robot_id), self._on_summary)
        self._figures = session.declare_publisher(keys.figures(robot_id),
                                                  congestion_control=zenoh.CongestionControl.BLOCK)
        self._descriptor = session.declare_publisher(keys.descriptor(robot_id),
                                                     congestion_control=zenoh.CongestionControl.BLOCK)
        zid = session.info.zid()
        self.token_key = keys.alive(robot_id, f"controller/{zid}")
        self._active: ActiveRun | None = None
        self._last: dict | None = None
        self.channel = ChannelParticipant(session, keys.channel(robot_id, f"controller/{zid}"), self.info,
                                          lambda: self._active)
        self._token = session.liveliness().declare_token(self.token_key)
        self._run_base = int.from_bytes(os.urandom(3), "big") << 8
        self._run_id: int | None = None

    def _on_summary(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        ended, _ = unpack(data, RunEnded)
        if ended is not None:
            with self._ended:
                self._errors[ended.run] = ended.error
                self._ended.notify_all()
            return
        summary, why = unpack(data, RobotSummary)
        if summary is None:
            log.warning("dropped a robot summary: %s", why)
        else:
            self._summaries.put(summary)

    def robot_alive(self) -> bool:
        """The robot agent is up and has not ended the run."""
        return bool(self._watch.up) and self._run_id not in self._errors

    def _lost(self, why: str) -> RunFailed:
        """The failure to report: the robot agent's own account of it if it sent one (it may be
        on its way: wait a moment for it)."""
        assert self._run_id is not None, "only a run is lost"
        with self._ended:
            self._ended.wait_for(lambda: self._run_id in self._errors, timeout=0.5)
        if error := self._errors.get(self._run_id):
            return RunFailed(f"robot {self.id!r}: {error}")
        return RunFailed(f"robot {self.id!r} {why} during the run")

    def wait_for_robot(self) -> None:
        if not self._watch.wait(self.timeout):
            raise RunFailed(f"robot {self.id!r} did not appear within {self.timeout:g} s")

    def wait_for_recorder(self) -> None:
        """Until a recorder listens to this robot's descriptors (it records the runs from their start)."""
        if not matched(self._descriptor, self.timeout):
            raise RunFailed(f"no recorder of robot {self.id!r} listened within {self.timeout:g} s")

    def _robot(self) -> Robot:
        return Robot(self.id, self.robot_alive, self._lost, lambda: self._run_id in self._errors, self._outcome,
                     self.timeout)

    def run(self, index: int, desc: RunDescriptor, scenario: dict | None = None) -> dict:
        """Run one descriptor with the robot agent; the run's figures. ``scenario`` (its name, title,
        source, table and this run's thesis figures) goes out with the descriptor, for recordings."""
        run_id = self._run_id = self._run_base + index
        clock = RealtimeClock() if desc.clock == "realtime" else None
        state = keys.state(self.id)
        transport = ZenohTransport(
            self.session, run_id, [keys.cmd(self.id), keys.tick(self.id, "controller")],
            {state: (StateMsg, desc.channel("sc"))}, {} if clock else {keys.tick(self.id, "robot"): state},
            clock=clock.now if clock else None, timed=[state] if clock else [], fifo=state)
        try:
            agent = ControllerAgent(desc, transport, self.id)
            active = ActiveRun(run_id, ChannelSwitch(desc), transport, state, lambda d, k: self._describe(run_id, d, k))
            beats = Heartbeats(self.session, keys.heartbeat(self.id), run_id)
        except BaseException:
            transport.close()
            raise
        try:
            self._describe(run_id, desc, 0, scenario or {})
            accepted = self._start(run_id, desc)
            self._active = active
            if clock:
                clock.t0 = time.monotonic()
                beats.start(accepted.safety_timeout / PER_TIMEOUT)
                run_realtime(active, agent, self._robot(), beats, clock)
            else:
                run_lockstep(active, agent, self._robot(), beats)
            beats.stop()
            robot = self._robot_summary(run_id)
        finally:
            beats.stop()
            self._active = None
            transport.close()
        controller = controller_summary(agent, active)
        figures = merge(desc, controller, active, robot, self.id)
        if clock:
            extra = robot.model_extra or {}
            figures["command_age_ms"] = extra.get("command_age_ms")
            figures["sample_lateness_ms"] = extra.get("sample_lateness_ms")
            figures["safety_stops"] = extra.get("safety_stops")
            figures["heartbeats"] = {"sent": beats.sent, **(extra.get("heartbeats") or {})}
        self._last = {"run": run_id, **{k: figures[k] for k in LAST_FIGURES}}
        self._figures.put(pack(RunFigures(run=run_id, figures=figures, controller=controller)))
        return figures

    def _describe(self, run_id: int, desc: RunDescriptor, k: int, scenario: dict | None = None) -> None:
        """Publish that run ``run_id`` is under ``desc`` from step k on (recordings read it)."""
        self._descriptor.put(pack(RunDescribed(run=run_id, start_step=k, descriptor=desc.to_dict(),
                                               scenario=scenario or {})))

    def _outcome(self, attempt: str) -> bool | None:
        """The robot agent's decision on a change ``attempt`` (None: not decided, or no answer)."""
        assert self._run_id is not None, "changes are attempted during a run"
        request = pack(OutcomeQuery(run=self._run_id, attempt=attempt))
        for reply in self.session.get(keys.channel(self.id, "robot"), payload=request, timeout=0.5):
            answer, _ = unpack(reply.ok.payload.to_bytes(), OutcomeAnswer) if reply.ok else (None, None)
            return answer.outcome if answer else None
        return None

    def info(self) -> AgentStatus:
        """This agent's state for hil channel show and hil status."""
        base = {"role": "controller", "id": self.id, "zid": str(self.session.info.zid()), "last": self._last}
        active = self._active
        if active is None:
            return AgentStatus(**base, state="idle")
        desc = active.switch.desc
        return AgentStatus(**base, state="running", run=active.run, clock=desc.clock, scenario=desc.scenario,
                           label=desc.label, **active.switch.info())

    def _start(self, run_id: int, desc: RunDescriptor) -> RunAccepted:
        """Send the descriptor; retry while nobody answers (the robot may just be coming up).
        Returns the robot agent's answer (its safety timeout)."""
        request = pack(RunRequest(run=run_id, controller=self.token_key, descriptor=desc.to_dict()))
        deadline = time.monotonic() + self.timeout
        while True:
            remaining = deadline - time.monotonic()
            replies = list(self.session.get(keys.run(self.id), payload=request, timeout=max(0.1, remaining)))
            if replies:
                break
            if remaining <= 0:
                raise RunFailed(f"robot {self.id!r} did not answer the run request within {self.timeout:g} s")
            time.sleep(0.05)  # its queryable is not up yet: ask again shortly
        reply = replies[0]
        if reply.err is not None:
            raise RunFailed(f"robot {self.id!r}: {reply.err.payload.to_bytes().decode(errors='replace')}")
        assert reply.ok is not None, "a reply is an answer or an error"
        accepted, _ = unpack(reply.ok.payload.to_bytes(), RunAccepted)
        return accepted or RunAccepted(safety_timeout=DEFAULT_SAFETY_TIMEOUT)

    def _robot_summary(self, run_id: int) -> RobotFigures:
        deadline = time.monotonic() + self.timeout
        while (remaining := deadline - time.monotonic()) > 0:
            if run_id in self._errors:
                raise self._lost("ended the run")
            try:
                summary = self._summaries.get(timeout=min(remaining, 0.2))
            except queue.Empty:
                continue
            if summary.run == run_id:
                return summary.robot
        raise RunFailed(f"robot {self.id!r} sent no figures for the run within {self.timeout:g} s")

    def close(self) -> None:
        self.channel.undeclare()
        for entity in (self._token, self._figures, self._descriptor, self._summary_sub, self._watch):
            entity.undeclare()


def main(conf: zenoh.Config, robot_id: str, descriptors: list[RunDescriptor], timeout: float = 10.0,
         done: Callable[[RunDescriptor], object] | None = None, scenarios: list[dict] | None = None,
         recorded: bool = False) -> list[dict]:
    """Run every descriptor in turn against robot ``robot_id``; their figures (``done`` is called
    with each descriptor as its run ends; ``scenarios[i]`` is published with run i's descriptor).
    ``recorded``: a recorder (hil record) is on its way; the first run waits until it listens.
    Raises RunFailed, with the figures of the runs done before it in ``completed``."""
    try:
        session = open_session(conf, timeout)
    except SessionUnavailable as exc:
        raise RunFailed(str(exc)) from None
    try:
        node = ControllerNode(session, robot_id, timeout)
        figures: list[dict] = []
        try:
            node.wait_for_robot()
            if recorded:
                node.wait_for_recorder()
            for i, desc in enumerate(descriptors):
                figures.append(node.run(i, desc, scenarios[i] if scenarios else None))
                if done:
                    done(desc)
            return figures
        except RunFailed as exc:
            exc.completed = figures
            raise
        finally:
            node.close()
    finally:
        close_session(session)
