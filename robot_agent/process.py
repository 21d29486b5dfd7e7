"""The robot agent as a process: it serves runs over Zenoh (DESIGN.md sections 3, 5, 6 and 9).

It answers queries on ``hil/<id>/run`` carrying a run descriptor (and the key of the asking
controller's liveliness token), runs each on the descriptor's clock, publishes its figures on
``hil/<id>/telemetry/summary``, and waits for the next run; its own liveliness token,
``hil/<id>/alive/robot``, is declared last, once it can answer.

Its jobs, one module each: admission (here: the run queryable, one run at a time), the runs
themselves (robot_agent.runs: the two clocks' loops and the figures), the channel queryable
(robot_agent.channel: status for both agents, the live change's coordination) and the e-stop latch
(robot_agent.estop). The messages are hil.protocol.control's.

Safety: a controller whose token goes ends the run with zero velocity; in real time, silence for
the safety timeout or an invalid command halts the robot until a fresh valid command
(robot_agent.safety). The agent stays up and exits non-zero only if no controller is back within
the give-up timeout.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import zenoh

from hil.errors import ConfigError
from hil.protocol import keys
from hil.protocol.control import AgentStatus, RobotSummary, RunAccepted, RunEnded, RunRequest, pack, unpack
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.messages import CommandMsg
from hil.protocol.switching import ChannelSwitch, SwitchStalled
from hil.transport.clock import RealtimeClock
from hil.transport.zenoh_link import ZenohTransport
from hil.transport.zenoh_session import Presence, close_session, open_session
from robot_agent import runs
from robot_agent.adapters.arcos import ArcosAdapter, ArcosUrl, RobotLost
from robot_agent.adapters.base import RobotAdapter
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent
from robot_agent.channel import ChannelService
from robot_agent.estop import EStopLatch

log = logging.getLogger("hil.robot")
IDLE_POLL = 0.2  # [s]
BUSY_WAIT = 2.0  # [s] how long a run request waits for the robot to finish its current run
LAST_FIGURES = ("tx_sensor", "max_err_second_half", "l2_u", "clamped", "resent")


@dataclass
class Request:
    """A run request, between the queryable's thread and the serving thread."""

    run: int
    desc: RunDescriptor
    controller: str  # the key of the asking controller's liveliness token
    done: threading.Event = field(default_factory=threading.Event)
    error: str | None = None
    cancelled: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)


class RobotNode:
    """One robot id on one Zenoh session: admission of runs, one at a time, with the channel
    queryable, the e-stop latch and the liveliness token."""

    def __init__(self, session: zenoh.Session, robot_id: str, timeout: float = 10.0,
                 adapter_for: Callable[[RunDescriptor], RobotAdapter] = TwinAdapter.for_run,
                 robot_fault: Callable[[], str | None] = lambda: None, safety_timeout: float = 0.5,
                 robot: str = "twin"):
        self.session, self.id, self.timeout = session, robot_id, timeout
        self.safety_timeout, self.robot = safety_timeout, robot
        self.adapter_for = adapter_for  # the robot a run drives, or ConfigError if it cannot
        self.robot_fault = robot_fault  # why the robot is out of reach between runs, or None
        self._pending: queue.Queue = queue.Queue()
        self._busy = threading.Lock()
        self._current: str | None = None  # the running run's controller token
        self._active: runs.ActiveRun | None = None
        self._ended: runs.ActiveRun | None = None  # the last run, whose decisions its controller may still ask for
        self._last: dict | None = None  # the last run's figures, for hil status
        self.estop = EStopLatch(lambda: self._active)
        self.watch = runs.Watch(self.controller_alive, lambda: self.estop.by, timeout)
        self._watch = Presence(session, keys.alive(robot_id, "controller/**"))
        self._summary = session.declare_publisher(keys.summary(robot_id),
                                                  congestion_control=zenoh.CongestionControl.BLOCK)
        self._trace = session.declare_publisher(keys.trace(robot_id), congestion_control=zenoh.CongestionControl.BLOCK)
        self._queryable = session.declare_queryable(keys.run(robot_id), self._on_query)
        self._estop = session.declare_queryable(
            keys.estop(robot_id), lambda q: q.reply(keys.estop(robot_id), pack(self.estop.answer(_payload(q)))))
        self.channel = ChannelService(session, robot_id, self.info, lambda: (self._active, self._ended))
        self._token = session.liveliness().declare_token(keys.alive(robot_id, "robot"))

    def controller_alive(self) -> bool:
        """The running run's controller is up (between runs: any controller is)."""
        up = self._watch.up
        return self._current in up if self._current else bool(up)

    def _on_query(self, query: zenoh.Query) -> None:
        request, why = unpack(_payload(query), RunRequest)
        try:
            if request is None:
                raise ConfigError(why)
            pending = Request(request.run, RunDescriptor.from_dict(request.descriptor), request.controller)
        except ConfigError as exc:
            query.reply_err(f"refused: {exc}".encode())
            return
        # a run that is ending (or being dropped because its controller vanished) frees the robot soon
        if not self._busy.acquire(timeout=BUSY_WAIT):
            query.reply_err(b"refused: busy with another run")
            return
        self._pending.put(pending)
        ready = pending.done.wait(self.timeout)
        with pending.lock:
            if not pending.done.is_set():
                pending.cancelled = True
        if ready and pending.error is None:
            query.reply(keys.run(self.id), pack(RunAccepted(safety_timeout=self.safety_timeout)))
        else:
            query.reply_err(f"refused: {pending.error or 'the robot agent did not get ready'}".encode())

    def info(self) -> AgentStatus:
        """This agent's state for hil channel show and hil status."""
        base = {"role": "robot", "id": self.id, "zid": str(self.session.info.zid()), "robot": self.robot,
                "now": time.monotonic(), "safety_timeout": self.safety_timeout, "last": self._last,
                "estopped": self.estop.by}
        active = self._active
        if active is None:
            return AgentStatus(**base, state="e-stopped" if self.estop.by else "idle")
        agent, halted, switch = active.agent, active.agent.halted, active.switch.info()
        desc = switch["descriptor"]
        return AgentStatus(**base, state="halted" if halted else "running",
                           halted=halted[0] if halted else None, run=active.run, clock=desc["clock"],
                           scenario=desc["scenario"], label=desc["label"], u=list(agent.u), **switch)

    def serve(self, give_up: float, count: int | None = None) -> int:
        """Serve runs until ``count`` are done (None: for ever); 1 if a lost controller stays away."""
        lost_since = None
        done = 0
        while count is None or done < count:
            if lost_since is not None:
                if self._watch.up:
                    lost_since = None
                elif time.monotonic() - lost_since > give_up:
                    log.error("no controller came back within %.1f s: giving up", give_up)
                    return 1
            try:
                request = self._pending.get(timeout=IDLE_POLL)
            except queue.Empty:
                if fault := self.robot_fault():
                    log.error("lost the robot between runs: %s", fault)
                    return 1
                continue
            try:
                if self._run(request, give_up):
                    done += 1
            except (runs.ControllerLost, SwitchStalled) as exc:
                self._ended_by(request, f"the robot agent ended the run: the controller {exc}")
                log.warning("the controller %s during run %d: robot stopped (commanded zero velocity); "
                            "waiting %.1f s for a controller", exc, request.run, give_up)
                lost_since = time.monotonic()
            except runs.EStopped as exc:
                log.warning("run %d ended by an e-stop (%s): robot stopped", request.run, exc)
                self._ended_by(request, f"e-stopped by {exc}")
            except RobotLost as exc:
                log.error("lost the robot during run %d: %s", request.run, exc)
                self._ended_by(request, f"lost the robot: {exc}")
                return 1
            finally:
                self._current = None
                self._busy.release()
        return 0

    def _ended_by(self, request: Request, why: str) -> None:
        self._summary.put(pack(RunEnded(run=request.run, error=why[:500])))

    def _refuse(self, request: Request, why: str) -> bool:
        request.error = why
        request.done.set()
        return False

    def _run(self, request: Request, give_up: float) -> bool:
        """Run one request; False if it was refused or withdrawn before it started."""
        desc, rid = request.desc, self.id
        if self.estop.by:
            return self._refuse(request, f"e-stopped by {self.estop.by}: release with hil estop --release")
        if desc.clock == "realtime" and self.safety_timeout < 3 * desc.dt:
            return self._refuse(request, f"the robot agent's safety timeout {self.safety_timeout:g} s is under "
                                         f"3 dt = {3 * desc.dt:g} s: the heartbeats could not keep up"
                                         f" (--safety-timeout)")
        transport = None
        try:
            clock = RealtimeClock() if desc.clock == "realtime" else None
            ticks = {} if clock else {keys.tick(rid, "controller"): keys.cmd(rid)}
            transport = ZenohTransport(
                self.session, request.run, [keys.state(rid), keys.tick(rid, "robot")],
                {keys.cmd(rid): (CommandMsg, desc.channel("ca"))}, ticks,
                clock=clock.now if clock else None, timed=[keys.cmd(rid)] if clock else [],
                beats=[keys.heartbeat(rid)] if clock else [], fifo=None if clock else keys.cmd(rid))
            adapter = self.adapter_for(desc)
            agent = RobotAgent(desc, adapter, transport, rid)
        except Exception as exc:  # the descriptor was valid, but the robot side cannot run it
            if transport is not None:
                transport.close()
            self._refuse(request, f"cannot start the run: {exc}")
            if isinstance(exc, RobotLost):
                raise
            return False
        zid = request.controller.rsplit("/", 1)[-1]
        active = runs.ActiveRun(request.run, keys.channel(rid, f"controller/{zid}"), ChannelSwitch(desc), agent,
                                transport, clock, runs.TraceStream(self._trace.put, request.run, agent))
        # its query can overtake its token: a run starts once the controller is seen up, or it would end at once
        if not self._watch.wait(self.timeout, request.controller):
            transport.close()
            self._refuse(request, "the controller's liveliness token did not arrive")
            return False
        with request.lock:
            if request.cancelled:
                transport.close()
                return False
            self._current = request.controller
            self._active = active
            request.done.set()
        try:
            started = time.monotonic()
            lateness = None
            if clock:
                clock.t0 = started
                lateness = runs.run_realtime(active, self.watch, rid, self.safety_timeout, give_up)
            else:
                runs.run_lockstep(active, self.watch, rid)
            wall = time.monotonic() - started
        finally:
            _stop(adapter)
            active.stream.flush(last=True)
            log.info("run %d: zero velocity commanded at epoch %.3f", request.run, time.time())
            active.stopped.set()
            self._active, self._ended = None, active
            transport.close()
        figures = runs.summary(active, rid, wall, lateness)
        self._last = {"run": active.run, **{k: getattr(figures, k) for k in LAST_FIGURES}}
        self._summary.put(pack(RobotSummary(run=active.run, robot=figures)))
        return True

    def close(self) -> None:
        self.channel.close()
        for entity in (self._token, self._queryable, self._estop, self._watch, self._summary, self._trace):
            entity.undeclare()


def _payload(query: zenoh.Query) -> bytes | None:
    return query.payload.to_bytes() if query.payload else None


def _stop(adapter: RobotAdapter) -> None:
    """Command zero velocity, unless the robot is already out of reach."""
    with contextlib.suppress(RobotLost):
        adapter.command((0.0, 0.0))


def main(conf: zenoh.Config, robot_id: str, robot: str = "twin", give_up: float = 30.0,
         runs: int | None = None, timeout: float = 10.0, safety_timeout: float = 0.5) -> int:
    """Run the robot agent until stopped, or until ``runs`` runs are done; the exit code.

    ``robot`` is ``twin`` (the in-process twin, built for each run) or an ARCOS robot's URL
    (``arcos+tcp://...``, ``arcos+serial://...``), connected once, before anything else, and
    closed (VEL 0, RVEL 0, ENABLE 0, CLOSE) on the way out. Raises ArcosError if it cannot connect.
    """
    arcos = None if robot == "twin" else ArcosAdapter.connect(ArcosUrl.parse(robot))
    try:
        session = open_session(conf, give_up)
        try:
            if arcos:
                node = RobotNode(session, robot_id, timeout, adapter_for=arcos.for_run, robot_fault=arcos.fault,
                                 safety_timeout=safety_timeout, robot=robot)
            else:
                node = RobotNode(session, robot_id, timeout, safety_timeout=safety_timeout, robot=robot)
            try:
                log.info("robot %s up (%s); waiting for runs", robot_id, robot)
                return node.serve(give_up, runs)
            finally:
                node.close()
        finally:
            close_session(session)
    finally:
        if arcos:
            arcos.close()
