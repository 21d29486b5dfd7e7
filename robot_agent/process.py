"""The robot agent as a process: it serves runs over Zenoh (DESIGN.md sections 3, 6 and 9).

It answers queries on ``hil/<id>/run`` carrying a run descriptor (and the key of the asking
controller's liveliness token), runs each on the descriptor's clock, publishes its figures on
``hil/<id>/telemetry/summary``, and waits for the next run; its own liveliness token,
``hil/<id>/alive/robot``, is declared last, once it can answer. A controller that vanishes during
a run (its token goes, or in lockstep it stops answering for the timeout), or any failure, gets
the robot commanded to zero velocity at once; the agent then waits for a controller and exits
non-zero if none comes back within the give-up timeout.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

import msgpack
import zenoh

from hil import keys, metrics
from hil.clock import RealtimeClock
from hil.descriptor import ConfigError, RunDescriptor
from hil.messages import CommandMsg, TickMsg
from hil.zenoh_session import Presence, close_session, open_session
from hil.zenoh_transport import ZenohTransport
from robot_agent.adapters.arcos import ArcosAdapter, ArcosUrl, RobotLost
from robot_agent.adapters.base import RobotAdapter
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent

log = logging.getLogger("hil.robot")
IDLE_POLL = 0.2  # [s]
BUSY_WAIT = 2.0  # [s] how long a run request waits for the robot to finish its current run


class ControllerLost(Exception):
    """The run's controller went away during the run."""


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
    """One robot id on one Zenoh session: the run queryable, liveliness, runs one at a time."""

    def __init__(self, session: zenoh.Session, robot_id: str, timeout: float = 10.0,
                 adapter_for: Callable[[RunDescriptor], RobotAdapter] = TwinAdapter.for_run,
                 robot_fault: Callable[[], str | None] = lambda: None):
        self.session, self.id, self.timeout = session, robot_id, timeout
        self.adapter_for = adapter_for  # the robot a run drives, or ConfigError if it cannot
        self.robot_fault = robot_fault  # why the robot is out of reach between runs, or None
        self._pending: queue.Queue = queue.Queue()
        self._busy = threading.Lock()
        self._current: str | None = None  # the running run's controller token
        self._watch = Presence(session, keys.alive(robot_id, "controller/**"))
        self._summary = session.declare_publisher(keys.summary(robot_id),
                                                  congestion_control=zenoh.CongestionControl.BLOCK)
        self._queryable = session.declare_queryable(keys.run(robot_id), self._on_query)
        self._token = session.liveliness().declare_token(keys.alive(robot_id, "robot"))

    def controller_alive(self) -> bool:
        """The running run's controller is up (between runs: any controller is)."""
        up = self._watch.up
        return self._current in up if self._current else bool(up)

    def _on_query(self, query: zenoh.Query) -> None:
        try:
            req = msgpack.unpackb(query.payload.to_bytes(), raw=False) if query.payload else None
            if not (isinstance(req, dict) and isinstance(req.get("run"), int) and isinstance(req.get("controller"), str)
                    and isinstance(req.get("descriptor"), dict)):
                raise ConfigError("a run request is a map with 'run', 'controller' and 'descriptor'")
            request = Request(req["run"], RunDescriptor.from_dict(req["descriptor"]), req["controller"])
        except (ConfigError, ValueError, TypeError, msgpack.UnpackException) as exc:
            query.reply_err(f"refused: {exc}".encode())
            return
        # a run that is ending (or being dropped because its controller vanished) frees the robot soon
        if not self._busy.acquire(timeout=BUSY_WAIT):
            query.reply_err(b"refused: busy with another run")
            return
        self._pending.put(request)
        ready = request.done.wait(self.timeout)
        with request.lock:
            if not request.done.is_set():
                request.cancelled = True
        if ready and request.error is None:
            query.reply(keys.run(self.id), b"ready")
        else:
            query.reply_err(f"refused: {request.error or 'the robot agent did not get ready'}".encode())

    def serve(self, give_up: float, runs: int | None = None) -> int:
        """Serve runs until ``runs`` are done (None: for ever); 1 if a lost controller stays away."""
        lost_since = None
        done = 0
        while runs is None or done < runs:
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
                if self._run(request):
                    done += 1
            except ControllerLost as exc:
                log.warning("the controller %s during run %d: robot stopped (commanded zero velocity); "
                            "waiting %.1f s for a controller", exc, request.run, give_up)
                lost_since = time.monotonic()
            except RobotLost as exc:
                log.error("lost the robot during run %d: %s", request.run, exc)
                self._summary.put(msgpack.packb({"run": request.run, "error": f"lost the robot: {exc}"}))
                return 1
            finally:
                self._current = None
                self._busy.release()
        return 0

    def _run(self, request: Request) -> bool:
        """Run one request; False if it was refused or withdrawn before it started."""
        desc, rid = request.desc, self.id
        try:
            clock = RealtimeClock() if desc.clock == "realtime" else None
            ticks = [] if clock else [keys.tick(rid, "controller")]
            transport = ZenohTransport(
                self.session, request.run, [keys.state(rid), keys.tick(rid, "robot")],
                {keys.cmd(rid): (CommandMsg, desc.channel("ca"))}, ticks,
                clock=clock.now if clock else None, timed=[keys.cmd(rid)] if clock else [])
            adapter = self.adapter_for(desc)
            agent = RobotAgent(desc, adapter, transport, rid)
        except Exception as exc:  # the descriptor was valid, but the robot side cannot run it
            request.error = f"cannot start the run: {exc}"
            request.done.set()
            if isinstance(exc, RobotLost):
                raise
            return False
        with request.lock:
            if request.cancelled:
                transport.close()
                return False
            self._current = request.controller
            request.done.set()
        try:
            started = time.monotonic()
            if clock:
                clock.t0 = started
                lateness = _realtime(agent, transport, clock, self)
            else:
                lateness = None
                _lockstep(agent, transport, self)
            wall = time.monotonic() - started
        finally:
            _stop(adapter)
            transport.close()
        self._publish_summary(request.run, agent, transport, wall, lateness)
        return True

    def _publish_summary(self, run: int, agent: RobotAgent, transport: ZenohTransport, wall: float,
                         lateness: list[float] | None) -> None:
        cmd = keys.cmd(self.id)
        summary = agent.summary()
        drops = transport.drops()
        summary["dropped"] = dict(Counter(summary["dropped"]) + Counter(drops[cmd]))
        summary["dropped_ticks"] = drops.get(keys.tick(self.id, "controller"), {})
        summary["netem"] = transport.channels[cmd][1].stats()
        summary["wall_time_s"] = wall
        summary["robot_link"] = agent.adapter.status()
        if lateness is not None:
            summary["command_age_ms"] = _ms(transport.ages[cmd])
            summary["sample_lateness_ms"] = _ms(lateness)
        self._summary.put(msgpack.packb({"run": run, "robot": summary}))

    def close(self) -> None:
        for entity in (self._token, self._queryable, self._watch, self._summary):
            entity.undeclare()


def _stop(adapter: RobotAdapter) -> None:
    """Command zero velocity, unless the robot is already out of reach."""
    try:
        adapter.command((0.0, 0.0))
    except RobotLost:
        pass


def _ms(values: list[float]) -> dict:
    """p50, p99 and max [ms] of values in seconds, and their count."""
    p50, p99 = metrics.percentiles(values)
    return {"p50": None if p50 is None else 1e3 * p50, "p99": None if p99 is None else 1e3 * p99,
            "max": 1e3 * max(values) if values else None, "n": len(values)}


def _lockstep(agent: RobotAgent, transport: ZenohTransport, node: RobotNode) -> None:
    rid = node.id

    def wait(fn, *args):
        return transport.wait_while(fn, *args, alive=node.controller_alive, timeout=node.timeout,
                                    lost=ControllerLost)

    for k in range(agent.desc.steps):
        agent.sample(k)
        transport.publish(keys.tick(rid, "robot"), TickMsg(k, agent.seq), k * agent.desc.dt)
        tick = wait(transport.wait_tick, keys.tick(rid, "controller"), k)
        wait(transport.wait_received, keys.cmd(rid), tick.sent)
        agent.actuate(k)


def _realtime(agent: RobotAgent, transport: ZenohTransport, clock: RealtimeClock, node: RobotNode) -> list[float]:
    """Sample on the wall clock at dt; apply each command when it falls due; the twin keeps time.
    Returns how late each sample was taken [s]."""
    dt, cmd = agent.desc.dt, keys.cmd(node.id)
    twin_t = 0.0
    lateness = []

    def advance_to(t: float) -> None:
        nonlocal twin_t
        if t > twin_t:
            agent.adapter.advance(t - twin_t)
            twin_t = t

    def run_until(t_end: float) -> None:
        while (now := clock.now()) < t_end:
            due = transport.next_delivery(cmd)
            transport.wait(min(t_end, due if due is not None else t_end) - now)
            now = min(clock.now(), t_end)
            advance_to(now)
            agent.apply_commands(now)
        advance_to(t_end)

    for k in range(agent.desc.steps):
        run_until(k * dt)
        if k:
            agent.record_input()
        if not node.controller_alive():
            raise ControllerLost("vanished")
        lateness.append(clock.now() - k * dt)
        agent.sample(k)
    run_until(agent.desc.steps * dt)
    agent.record_input()
    return lateness


def main(conf: zenoh.Config, robot_id: str, robot: str = "twin", give_up: float = 30.0,
         runs: int | None = None, timeout: float = 10.0) -> int:
    """Run the robot agent until stopped, or until ``runs`` runs are done; the exit code.

    ``robot`` is ``twin`` (the in-process twin, built for each run) or an ARCOS robot's URL
    (``arcos+tcp://...``, ``arcos+serial://...``), connected once, before anything else, and
    closed (VEL 0, RVEL 0, ENABLE 0, CLOSE) on the way out. Raises ArcosError if it cannot connect.
    """
    arcos = None if robot == "twin" else ArcosAdapter.connect(ArcosUrl.parse(robot))
    try:
        session = open_session(conf, give_up)
        try:
            node = (RobotNode(session, robot_id, timeout, arcos.for_run, arcos.fault) if arcos
                    else RobotNode(session, robot_id, timeout))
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
