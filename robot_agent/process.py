"""The robot agent as a process: it serves runs over Zenoh (DESIGN.md sections 3, 5, 6 and 9).

It answers queries on ``hil/<id>/run`` carrying a run descriptor (and the key of the asking
controller's liveliness token), runs each on the descriptor's clock, publishes its figures on
``hil/<id>/telemetry/summary``, and waits for the next run; its own liveliness token,
``hil/<id>/alive/robot``, is declared last, once it can answer.

It is the pair's point of contact: ``hil/<id>/channel/robot`` answers ``hil channel`` and
``hil status`` for both agents (it relays its controller's answer) and coordinates a live channel
change with the controller (hil.protocol.switching); ``hil/<id>/estop`` ends the run with the robot stopped.

Safety: a controller whose token goes ends the run with zero velocity; in real time, silence for
the safety timeout or an invalid command halts the robot until a fresh valid command
(robot_agent.safety). The agent stays up and exits non-zero only if no controller is back within
the give-up timeout.
"""

from __future__ import annotations

import logging
import math
import os
import queue
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Callable

import msgpack
import zenoh

from hil.protocol import keys
from hil.control import metrics
from hil.transport.clock import RealtimeClock
from hil.protocol.descriptor import ConfigError, RunDescriptor
from hil.protocol.messages import CommandMsg, TickMsg
from hil.protocol.switching import ChannelSwitch, SwitchStalled
from hil.transport.zenoh_session import Presence, answers, close_session, open_session
from hil.transport.zenoh_link import ZenohTransport
from robot_agent.adapters.arcos import ArcosAdapter, ArcosUrl, RobotLost
from robot_agent.adapters.base import RobotAdapter
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent
from robot_agent.safety import SafetyMonitor

log = logging.getLogger("hil.robot")
IDLE_POLL = 0.2  # [s]
BUSY_WAIT = 2.0  # [s] how long a run request waits for the robot to finish its current run
LEAD = 0.6  # [s] how far ahead of its current step the robot places a change, in real time
DECIDE_MARGIN = 0.2  # [s] in real time, the decision is taken at least this long before that step
PREPARE_TIMEOUT = 1.0  # [s] in lockstep, how long the controller has to prepare a change
RELAY_TIMEOUT = 0.5  # [s] how long the robot waits for its controllers' answers to a read
ESTOP_WAIT = 1.0  # [s] how long an e-stop waits for the run to confirm the stop
LAST_FIGURES = ("tx_sensor", "max_err_second_half", "l2_u", "clamped", "resent")


class ControllerLost(Exception):
    """The run's controller went away during the run."""


class EStopped(Exception):
    """``hil estop`` ended the run."""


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


@dataclass
class ActiveRun:
    """The run being served, as the channel and e-stop queryables see it."""

    run: int
    controller_channel: str  # the key of its controller's channel queryable
    switch: ChannelSwitch
    agent: RobotAgent
    transport: ZenohTransport
    clock: RealtimeClock | None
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


class RobotNode:
    """One robot id on one Zenoh session: the run queryable, liveliness, runs one at a time, the
    channel and e-stop queryables."""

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
        self._active: ActiveRun | None = None
        self._ended: ActiveRun | None = None  # the last run, whose decisions its controller may still ask for
        self.estopped: str | None = None  # who e-stopped the robot: no run starts until released
        self._last: dict | None = None  # the last run's figures, for hil status
        self._channel_requests: queue.Queue = queue.Queue()
        self._closing = threading.Event()
        self._watch = Presence(session, keys.alive(robot_id, "controller/**"))
        self._summary = session.declare_publisher(keys.summary(robot_id),
                                                  congestion_control=zenoh.CongestionControl.BLOCK)
        self._queryable = session.declare_queryable(keys.run(robot_id), self._on_query)
        self._channel = session.declare_queryable(keys.channel(robot_id, "robot"), self._on_channel)
        self._estop = session.declare_queryable(keys.estop(robot_id), self._on_estop)
        self._worker = threading.Thread(target=self._serve_channel, name="hil-channel", daemon=True)
        self._worker.start()
        self._token = session.liveliness().declare_token(keys.alive(robot_id, "robot"))

    def controller_alive(self) -> bool:
        """The running run's controller is up (between runs: any controller is)."""
        up = self._watch.up
        return self._current in up if self._current else bool(up)

    def check(self, active: ActiveRun) -> None:
        """End the run if an e-stop was asked for or its controller's token has gone."""
        if active.estop or self.estopped:
            raise EStopped(active.estop or self.estopped)
        if not self.controller_alive():
            raise ControllerLost("vanished")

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
            query.reply(keys.run(self.id), msgpack.packb({"safety_timeout": self.safety_timeout}))
        else:
            query.reply_err(f"refused: {request.error or 'the robot agent did not get ready'}".encode())

    def _on_estop(self, query: zenoh.Query) -> None:
        """Stop the robot now and latch: the run ends with zero velocity, and no run starts until
        ``{"release": true}``."""
        by, release = "hil estop", False
        try:
            req = msgpack.unpackb(query.payload.to_bytes(), raw=False) if query.payload else {}
            if isinstance(req, dict):
                by, release = str(req.get("by", by))[:100], req.get("release") is True
        except Exception:  # a malformed e-stop request still stops the robot
            pass
        if release:
            log.warning("e-stop released by %s", by)
            was, self.estopped = self.estopped, None
            answer = {"ok": True, "message": "e-stop released: runs are served again" if was else "was not e-stopped"}
        else:
            self.estopped = self.estopped or by
            active = self._active
            if active:
                active.estop = active.estop or by
            log.warning("e-stop requested by %s%s", by, f" during run {active.run}" if active else "")
            stopped = active.stopped.wait(ESTOP_WAIT) if active else True
            answer = {"ok": stopped, "stopped": stopped,
                      "message": ("robot stopped (zero velocity commanded); the run ended" if active else
                                  "no run in progress: the robot is not being driven") if stopped
                      else f"the run did not confirm the stop within {ESTOP_WAIT:g} s"}
            answer["message"] += "; no run starts until hil estop --release"
        query.reply(keys.estop(self.id), msgpack.packb(answer))

    def _on_channel(self, query: zenoh.Query) -> None:
        """Answer the controller's question about a decision at once; queue the rest for the worker."""
        req = None
        if query.payload:
            try:
                req = msgpack.unpackb(query.payload.to_bytes(), raw=False)
            except Exception:
                req = ValueError("not msgpack")
        if isinstance(req, dict) and req.get("op") == "outcome":
            run = next((r for r in (self._active, self._ended) if r and r.run == req.get("run")), None)
            outcome = run.switch.outcome(str(req.get("attempt"))) if run else None
            query.reply(keys.channel(self.id, "robot"), msgpack.packb({"ok": True, "outcome": outcome}))
            return
        self._channel_requests.put((query, req))

    def _serve_channel(self) -> None:
        """Answer channel queries one at a time (a change in progress holds the next read)."""
        while not self._closing.is_set():
            try:
                query, req = self._channel_requests.get(timeout=IDLE_POLL)
            except queue.Empty:
                continue
            try:
                answer = self._channel_answer(req)
            except Exception as exc:  # never let a request kill the worker
                log.exception("channel request failed")
                answer = {"ok": False, "error": f"internal error: {exc}"}
            try:
                query.reply(keys.channel(self.id, "robot"), msgpack.packb(answer))
            except Exception as exc:  # the asker has gone
                log.debug("channel reply not sent: %s", exc)
            del query

    def _channel_answer(self, req) -> dict:
        if req is None:
            return {"ok": True, "agents": [self.info(), *self._controllers()]}
        if not isinstance(req, dict) or req.get("op") != "set":
            return {"ok": False, "error": "a channel request is {'op': 'set', ...}"}
        return self._change(req)

    def info(self) -> dict:
        """This agent's state for hil channel show and hil status."""
        base = {"role": "robot", "id": self.id, "zid": str(self.session.info.zid()), "robot": self.robot,
                "now": time.monotonic(), "safety_timeout": self.safety_timeout, "last": self._last,
                "estopped": self.estopped}
        active = self._active
        if active is None:
            return {**base, "state": "e-stopped" if self.estopped else "idle"}
        agent, halted, switch = active.agent, active.agent.halted, active.switch.info()
        desc = switch["descriptor"]
        return {**base, "state": "halted" if halted else "running",
                "halted": halted[0] if halted else None, "run": active.run, "clock": desc["clock"],
                "scenario": desc["scenario"], "label": desc["label"], "u": list(agent.u), **switch}

    def _controllers(self) -> list[dict]:
        """The answers of this robot's controller agents (the asker may not reach them itself)."""
        return answers(self.session, keys.channel(self.id, "controller/**"), timeout=RELAY_TIMEOUT)

    def _ask(self, key: str, request: dict, timeout: float) -> str | None:
        """Send a request to the controller; None if it agreed, else why not."""
        if timeout <= 0:
            return "no time was left to ask it"
        for reply in self.session.get(key, payload=msgpack.packb(request), timeout=timeout):
            if reply.ok is None:  # Zenoh's own error reply, e.g. a timeout
                return f"did not answer within {timeout:.2f} s ({reply.err.payload.to_bytes().decode(errors='replace')})"
            try:
                answer = msgpack.unpackb(reply.ok.payload.to_bytes(), raw=False)
            except Exception:
                return "gave a malformed answer"
            if not isinstance(answer, dict):
                return "gave a malformed answer"
            return None if answer.get("ok") else f"refused: {answer.get('error')}"
        return f"did not answer within {timeout:.2f} s"

    def _change(self, req: dict) -> dict:
        """Coordinate a live channel change (hil.protocol.switching): prepare here and at the controller,
        then commit if the controller agreed in time, else abort."""
        active, now = self._active, time.monotonic()
        expires, changes = req.get("expires"), req.get("changes")
        if active is None:
            return {"ok": False, "error": "no run in progress"}
        if not isinstance(expires, (int, float)) or not isinstance(changes, dict):
            return {"ok": False, "error": "a change request has 'expires' and 'changes'"}
        if now > expires:
            return {"ok": False, "error": "the request expired before the robot agent read it"}
        switch = active.switch
        old = switch.desc
        if req.get("from") != old.version:
            return {"ok": False, "error": f"version {old.version} is in force, not {req.get('from')}"}
        try:
            new = old.changed(changes)
        except ConfigError as exc:
            return {"ok": False, "error": str(exc)}
        attempt = os.urandom(6).hex()
        floor, lead = active.schedule()
        step, problem = switch.place(new, lead, floor, attempt, hold=active.clock is None)
        if problem:
            return {"ok": False, "error": problem}
        if step >= old.steps:
            switch.decide(attempt, False)
            return {"ok": False, "error": f"the run ends before step {step}, where the change would start"}
        deadline = min(active.deadline(step), expires - 0.1)
        commands = active.transport.channels[keys.cmd(self.id)][1]
        commands.add(new.version, new.channel("ca"))
        try:
            why = self._ask(active.controller_channel, {"op": "prepare", "run": active.run, "step": step,
                                                        "attempt": attempt, "descriptor": new.to_dict()},
                            deadline - time.monotonic())
            if why is None and time.monotonic() >= deadline:
                why = "agreed too late"
        except Exception as exc:  # whatever happens, the attempt is decided here and now
            why = f"could not be asked ({exc})"
        switch.decide(attempt, why is None)
        commit = switch.outcome(attempt) is True
        if not commit:
            commands.discard(new.version)
        try:  # the controller asks for the decision if this does not reach it before step K
            told = self._ask(active.controller_channel, {"op": "commit" if commit else "abort", "run": active.run,
                                                         "attempt": attempt}, 1.0)
        except Exception as exc:
            told = f"could not be told ({exc})"
        if not commit:
            log.warning("channel change to version %d aborted: the controller agent %s", new.version, why)
            return {"ok": False, "error": f"the controller agent {why}; nothing changed (version {old.version} "
                                          "is in force on both agents)"}
        if told:
            log.warning("the controller agent %s the commit of version %d (it will ask at step %d)",
                        told, new.version, step)
        log.info("channel version %d from step %d (t = %.3f s): %s", new.version, step, step * old.dt, changes)
        return {"ok": True, "version": new.version, "step": step, "t": step * old.dt}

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
                if self._run(request, give_up):
                    done += 1
            except (ControllerLost, SwitchStalled) as exc:
                self._summary.put(msgpack.packb({"run": request.run, "error": f"the robot agent ended the run: "
                                                 f"the controller {exc}"}))
                log.warning("the controller %s during run %d: robot stopped (commanded zero velocity); "
                            "waiting %.1f s for a controller", exc, request.run, give_up)
                lost_since = time.monotonic()
            except EStopped as exc:
                log.warning("run %d ended by an e-stop (%s): robot stopped", request.run, exc)
                self._summary.put(msgpack.packb({"run": request.run, "error": f"e-stopped by {exc}"}))
            except RobotLost as exc:
                log.error("lost the robot during run %d: %s", request.run, exc)
                self._summary.put(msgpack.packb({"run": request.run, "error": f"lost the robot: {exc}"}))
                return 1
            finally:
                self._current = None
                self._busy.release()
        return 0

    def _run(self, request: Request, give_up: float) -> bool:
        """Run one request; False if it was refused or withdrawn before it started."""
        desc, rid = request.desc, self.id
        if self.estopped:
            request.error = f"e-stopped by {self.estopped}: release with hil estop --release"
            request.done.set()
            return False
        if desc.clock == "realtime" and self.safety_timeout < 3 * desc.dt:
            request.error = (f"the robot agent's safety timeout {self.safety_timeout:g} s is under 3 dt = "
                             f"{3 * desc.dt:g} s: the heartbeats could not keep up (--safety-timeout)")
            request.done.set()
            return False
        try:
            clock = RealtimeClock() if desc.clock == "realtime" else None
            ticks = [] if clock else [keys.tick(rid, "controller")]
            transport = ZenohTransport(
                self.session, request.run, [keys.state(rid), keys.tick(rid, "robot")],
                {keys.cmd(rid): (CommandMsg, desc.channel("ca"))}, ticks,
                clock=clock.now if clock else None, timed=[keys.cmd(rid)] if clock else [],
                beats=[keys.heartbeat(rid)] if clock else [])
            adapter = self.adapter_for(desc)
            agent = RobotAgent(desc, adapter, transport, rid)
        except Exception as exc:  # the descriptor was valid, but the robot side cannot run it
            request.error = f"cannot start the run: {exc}"
            request.done.set()
            if isinstance(exc, RobotLost):
                raise
            return False
        zid = request.controller.rsplit("/", 1)[-1]
        active = ActiveRun(request.run, keys.channel(rid, f"controller/{zid}"), ChannelSwitch(desc), agent,
                           transport, clock)
        with request.lock:
            if request.cancelled:
                transport.close()
                return False
            self._current = request.controller
            self._active = active
            request.done.set()
        try:
            started = time.monotonic()
            if clock:
                clock.t0 = started
                lateness = _realtime(active, self, give_up)
            else:
                lateness = None
                _lockstep(active, self)
            wall = time.monotonic() - started
        finally:
            _stop(adapter)
            log.info("run %d: zero velocity commanded at epoch %.3f", request.run, time.time())
            active.stopped.set()
            self._active, self._ended = None, active
            transport.close()
        self._publish_summary(active, wall, lateness)
        return True

    def _publish_summary(self, active: ActiveRun, wall: float, lateness: list[float] | None) -> None:
        agent, transport = active.agent, active.transport
        cmd, beat = keys.cmd(self.id), keys.heartbeat(self.id)
        summary = agent.summary()
        drops = transport.drops()
        summary["dropped"] = dict(Counter(summary["dropped"]) + Counter(drops[cmd]))
        for phase, dropped in zip(summary["phases"], transport.phase_drops(cmd)):
            phase["dropped"] = dict(Counter(phase["dropped"]) + dropped)
        summary["dropped_ticks"] = drops.get(keys.tick(self.id, "controller"), {})
        channel, versions = transport.channels[cmd][1], [p.version for p in active.switch.phases]
        summary["netem"] = channel.stats(versions)
        summary["netem_phases"] = {str(v): channel.stats([v]) for v in versions}
        summary["wall_time_s"] = wall
        summary["robot_link"] = agent.adapter.status()
        if lateness is not None:
            summary["command_age_ms"] = _ms(transport.ages[cmd])
            summary["sample_lateness_ms"] = _ms(lateness)
            summary["safety_stops"] = agent.halts
            summary["heartbeats"] = {"received": transport.beats[beat], "dropped": drops[beat]}
        self._last = {"run": active.run, **{k: summary[k] for k in LAST_FIGURES}}
        self._summary.put(msgpack.packb({"run": active.run, "robot": summary}))

    def close(self) -> None:
        self._closing.set()
        self._worker.join(timeout=2 * IDLE_POLL + RELAY_TIMEOUT + PREPARE_TIMEOUT)
        for entity in (self._token, self._queryable, self._channel, self._estop, self._watch, self._summary):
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


def _begin(active: ActiveRun, node: RobotNode, k: int) -> None:
    """Step k's boundary: an e-stop or a lost controller ends the run; a committed change starts."""
    node.check(active)
    try:
        new = active.switch.boundary(k, alive=lambda: not (active.estop or node.estopped),
                                     timeout=PREPARE_TIMEOUT + LEAD + node.timeout)
    except SwitchStalled:
        node.check(active)  # an e-stop says so itself
        raise
    if new:
        active.agent.reconfigure(new, k)
        active.transport.mark_phase()


def _lockstep(active: ActiveRun, node: RobotNode) -> None:
    agent, transport, rid = active.agent, active.transport, node.id

    def lost(why: str) -> Exception:
        node.check(active)  # an e-stop or a vanished controller raises its own reason
        return ControllerLost(why)

    def wait(fn, *args):  # an e-stop also ends a wait for a silent controller
        return transport.wait_while(fn, *args, alive=lambda: node.controller_alive() and not node.estopped,
                                    timeout=node.timeout, lost=lost)

    for k in range(agent.desc.steps):
        _begin(active, node, k)
        agent.sample(k)
        transport.publish(keys.tick(rid, "robot"), TickMsg(k, agent.seq), k * agent.desc.dt)
        tick = wait(transport.wait_tick, keys.tick(rid, "controller"), k)
        wait(transport.wait_received, keys.cmd(rid), tick.sent)
        agent.actuate(k)


def _realtime(active: ActiveRun, node: RobotNode, give_up: float) -> list[float]:
    """Sample on the wall clock at dt; apply each command when it falls due; the twin keeps time;
    halt the robot when the safety monitor says so. Returns how late each sample was taken [s]."""
    agent, transport, clock = active.agent, active.transport, active.clock
    dt, cmd = agent.desc.dt, keys.cmd(node.id)
    safety = SafetyMonitor(node.safety_timeout, transport, cmd, keys.heartbeat(node.id), dt)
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
        while (now := clock.now()) < t_end:
            due = transport.next_delivery(cmd)
            transport.wait(min(t_end, due if due is not None else t_end) - now)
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
        _begin(active, node, k)
        guard(clock.now())
        lateness.append(clock.now() - k * dt)
        agent.sample(k)
    run_until(agent.desc.steps * dt)
    agent.record_input()
    return lateness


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
            hooks = {"adapter_for": arcos.for_run, "robot_fault": arcos.fault} if arcos else {}
            node = RobotNode(session, robot_id, timeout, safety_timeout=safety_timeout, robot=robot, **hooks)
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
