"""The controller agent as a process: it runs a scenario's runs against a robot agent over Zenoh.

For each run it sends the run descriptor to the robot agent (a query on ``hil/<id>/run``), steps
the controller agent on the run's clock, collects the robot agent's figures, merges them with its
own and publishes the result on ``hil/<id>/telemetry/figures``. In lockstep the two agents advance
step by step with ticks. In real time the robot samples on its wall clock; the controller
places the robot's time axis on its own clock from the states' time stamps (no clock
synchronisation); step k lasts until robot time (k + 1) dt, and each state is taken as soon as it
falls due, in the step it belongs to; heartbeats tell the robot agent it is alive (DESIGN.md
section 9). Its channel queryable, ``hil/<id>/channel/controller/<session id>``, answers reads
and takes part in live channel changes (hil.protocol.switching), which the robot agent coordinates.
"""

from __future__ import annotations

import logging
import math
import os
import queue
import threading
import time
from collections import Counter
from dataclasses import dataclass, fields

import msgpack
import zenoh

from controller_agent.agent import ControllerAgent
from hil.protocol import keys
from hil.control import metrics
from hil.transport.clock import RealtimeClock
from hil.protocol.descriptor import CHANNEL_FIELDS, ConfigError, RunDescriptor
from hil.protocol.messages import HeartbeatMsg, StateMsg, TickMsg, encode
from hil.protocol.switching import ChannelSwitch, SwitchStalled
from hil.transport.zenoh_session import Presence, SessionUnavailable, answers, close_session, open_session
from hil.transport.zenoh_link import ZenohTransport

log = logging.getLogger("hil.controller")
OFFSET_WINDOW = 500  # states over which the real-time clock offset is the minimum
POLL = 0.2  # [s]
ROBOT_SUMMARY_KEYS = {"tx_sensor", "sent", "ise", "max_err_first_half", "max_err_second_half",
                      "max_heading_err_first_half", "max_heading_err_second_half", "l2_u", "clamped",
                      "dropped", "dropped_ticks", "netem", "wall_time_s", "resent", "phases", "netem_phases"}
HEARTBEATS_PER_TIMEOUT = 5  # heartbeats per robot safety timeout
LAST_FIGURES = ("label", "mode", "tx_sensor", "tx_actuator", "usage_actuator_pct", "max_err_second_half")


@dataclass
class ActiveRun:
    """The run being controlled, as the channel queryable sees it."""

    run: int
    switch: ChannelSwitch
    transport: ZenohTransport
    state_key: str


class RunFailed(Exception):
    """The robot did not appear, refused the run, or vanished; the message says which."""


class ControllerNode:
    """The controller's side of one robot id on one Zenoh session."""

    def __init__(self, session: zenoh.Session, robot_id: str, timeout: float):
        self.session, self.id, self.timeout = session, robot_id, timeout
        self._summaries: queue.Queue = queue.Queue()
        self._watch = Presence(session, keys.alive(robot_id, "robot"))
        self._errors: dict[int, str] = {}  # the robot agent's account of a run it ended, by run id
        self._summary_sub = session.declare_subscriber(keys.summary(robot_id), self._on_summary)
        self._figures = session.declare_publisher(keys.figures(robot_id))
        zid = session.info.zid()
        self.token_key = keys.alive(robot_id, f"controller/{zid}")
        self._active: ActiveRun | None = None
        self._last: dict | None = None
        self._channel_key = keys.channel(robot_id, f"controller/{zid}")
        self._channel = session.declare_queryable(self._channel_key, self._on_channel)
        self._token = session.liveliness().declare_token(self.token_key)
        self._run_base = int.from_bytes(os.urandom(3), "big") << 8
        self._run_id = None

    def _on_summary(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        try:
            msg = msgpack.unpackb(data, raw=False)
        except Exception:
            return
        if isinstance(msg, dict) and isinstance(msg.get("run"), int) and isinstance(msg.get("error"), str):
            self._errors[msg["run"]] = msg["error"][:500]
        else:
            self._summaries.put(msg)

    def robot_alive(self) -> bool:
        """The robot agent is up and has not ended the run."""
        return bool(self._watch.up) and self._run_id not in self._errors

    def _lost(self, why: str) -> RunFailed:
        """The failure to report: the robot agent's own account of it if it sent one."""
        deadline = time.monotonic() + 0.5
        while self._run_id not in self._errors and time.monotonic() < deadline:
            time.sleep(0.02)
        if error := self._errors.get(self._run_id):
            return RunFailed(f"robot {self.id!r}: {error}")
        return RunFailed(f"robot {self.id!r} {why} during the run")

    def wait_for_robot(self) -> None:
        deadline = time.monotonic() + self.timeout
        while not self.robot_alive():
            if time.monotonic() > deadline:
                raise RunFailed(f"robot {self.id!r} did not appear within {self.timeout:g} s")
            time.sleep(0.02)

    def run(self, index: int, desc: RunDescriptor) -> dict:
        """Run one descriptor with the robot agent; the run's figures."""
        run_id = self._run_id = self._run_base + index
        clock = RealtimeClock() if desc.clock == "realtime" else None
        state = keys.state(self.id)
        transport = ZenohTransport(
            self.session, run_id, [keys.cmd(self.id), keys.tick(self.id, "controller")],
            {state: (StateMsg, desc.channel("sc"))}, [] if clock else [keys.tick(self.id, "robot")],
            clock=clock.now if clock else None, timed=[state] if clock else [])
        agent = ControllerAgent(desc, transport, self.id)
        switch = ChannelSwitch(desc)
        beats = self._beats = Heartbeats(self.session, keys.heartbeat(self.id), run_id)
        try:
            ready = self._start(run_id, desc)
            self._active = ActiveRun(run_id, switch, transport, state)
            if clock:
                clock.t0 = time.monotonic()
                beats.start(_safety_timeout(ready) / HEARTBEATS_PER_TIMEOUT)
                self._realtime(agent, transport, clock, switch)
            else:
                self._lockstep(agent, transport, switch)
            beats.stop()
            robot = self._robot_summary(run_id)
        finally:
            beats.stop()
            self._active = None
            transport.close()
        figures = self._merge(desc, agent, transport, switch, robot)
        if clock:
            figures["command_age_ms"] = robot.get("command_age_ms")
            figures["sample_lateness_ms"] = robot.get("sample_lateness_ms")
            figures["safety_stops"] = robot.get("safety_stops")
            figures["heartbeats"] = {"sent": beats.sent, **(robot.get("heartbeats") or {})}
        self._last = {"run": run_id, **{k: figures[k] for k in LAST_FIGURES}}
        self._figures.put(msgpack.packb({"run": run_id, "figures": figures}))
        return figures

    def _merge(self, desc: RunDescriptor, agent: ControllerAgent, transport: ZenohTransport,
               switch: ChannelSwitch, robot: dict) -> dict:
        """The run's figures from both sides' summaries, with each phase's."""
        state = keys.state(self.id)
        controller = agent.summary()
        drops = transport.drops()
        controller["dropped"] = dict(Counter(controller["dropped"]) + Counter(drops[state]))
        for phase, dropped in zip(controller["phases"], transport.phase_drops(state)):
            phase["dropped"] = dict(Counter(phase["dropped"]) + dropped)
        sc = transport.channels[state][1]
        netem = {"sc": sc.stats([p.version for p in switch.phases]), "ca": robot["netem"]}
        try:
            phases = {p.version: (p.desc, {"sc": sc.stats([p.version]), "ca": robot["netem_phases"][str(p.version)]})
                      for p in switch.phases}
            figures = metrics.run_figures(desc, robot, controller, netem, phases)
        except (KeyError, ValueError) as exc:
            raise RunFailed(f"robot {self.id!r}: the agents disagree on the run's phases ({exc})") from None
        figures["dropped_ticks"] = {"robot": robot["dropped_ticks"], "controller": drops.get(keys.tick(self.id, "robot"), {})}
        figures["wall_time_s"] = robot["wall_time_s"]
        if robot.get("robot_link"):
            figures["robot_link"] = robot["robot_link"]
        return figures

    def _begin(self, k: int, switch: ChannelSwitch, agent: ControllerAgent, transport: ZenohTransport) -> None:
        """Step k's boundary: a change committed for k starts here; an undecided one is waited for
        (asking the robot agent for its decision)."""
        self._beats.progress()
        if not self.robot_alive():
            raise self._lost("vanished")
        try:
            new = switch.boundary(k, alive=self.robot_alive, timeout=self.timeout, ask=self._outcome)
        except SwitchStalled as exc:
            if self._run_id in self._errors:
                raise self._lost("ended the run") from None
            raise RunFailed(f"robot {self.id!r}: {exc}") from None
        if new:
            agent.reconfigure(new, k)
            transport.mark_phase()
            log.info("channel version %d from step %d", new.version, k)

    def _outcome(self, attempt: str) -> bool | None:
        """The robot agent's decision on a change ``attempt`` (None: not decided, or no answer)."""
        request = {"op": "outcome", "run": self._run_id, "attempt": attempt}
        for answer in answers(self.session, keys.channel(self.id, "robot"), request, timeout=0.5):
            outcome = answer.get("outcome")
            return outcome if isinstance(outcome, bool) else None
        return None

    def info(self) -> dict:
        """This agent's state for hil channel show and hil status."""
        base = {"role": "controller", "id": self.id, "zid": str(self.session.info.zid()), "last": self._last}
        active = self._active
        if active is None:
            return {**base, "state": "idle"}
        desc = active.switch.desc
        return {**base, "state": "running", "run": active.run, "clock": desc.clock, "scenario": desc.scenario,
                "label": desc.label, **active.switch.info()}

    def _on_channel(self, query: zenoh.Query) -> None:
        """Reads; and the robot agent's prepare, commit and abort of a change (hil.protocol.switching)."""
        try:
            answer = self._channel_answer(query)
        except Exception as exc:  # never let a request reach Zenoh's thread as an exception
            log.exception("channel request failed")
            answer = {"ok": False, "error": f"internal error: {exc}"}
        query.reply(self._channel_key, msgpack.packb(answer))

    def _channel_answer(self, query: zenoh.Query) -> dict:
        if not query.payload:
            return self.info()
        try:
            req = msgpack.unpackb(query.payload.to_bytes(), raw=False)
        except Exception:
            return {"ok": False, "error": "a channel request is a msgpack map"}
        active = self._active
        if not isinstance(req, dict) or active is None or req.get("run") != active.run:
            return {"ok": False, "error": "not running that run"}
        sc = active.transport.channels[active.state_key][1]
        if req.get("op") == "prepare":
            try:
                new = RunDescriptor.from_dict(req.get("descriptor"))
            except (ConfigError, TypeError, AttributeError) as exc:
                return {"ok": False, "error": f"bad descriptor: {exc}"}
            old = active.switch.desc
            other = [f.name for f in fields(old) if f.name not in CHANNEL_FIELDS + ("version",)
                     and getattr(new, f.name) != getattr(old, f.name)]
            if other or not isinstance(req.get("step"), int):
                return {"ok": False, "error": f"not a channel change of this run ({', '.join(other) or 'step'})"}
            if problem := active.switch.prepare(new, req["step"], str(req.get("attempt"))):
                return {"ok": False, "error": problem}
            sc.add(new.version, new.channel("sc"))
            return {"ok": True}
        if req.get("op") in ("commit", "abort") and isinstance(req.get("attempt"), str):
            commit = req["op"] == "commit"
            pending = active.switch.pending
            if active.switch.decide(req["attempt"], commit) and not commit:
                sc.discard(pending.desc.version)
            return {"ok": True}
        return {"ok": False, "error": "unknown channel request"}

    def _start(self, run_id: int, desc: RunDescriptor) -> dict:
        """Send the descriptor; retry while nobody answers (the robot may just be coming up).
        Returns the robot agent's answer (its safety timeout)."""
        request = msgpack.packb({"run": run_id, "controller": self.token_key, "descriptor": desc.to_dict()})
        deadline = time.monotonic() + self.timeout
        while True:
            remaining = deadline - time.monotonic()
            replies = list(self.session.get(keys.run(self.id), payload=request, timeout=max(0.1, remaining)))
            if replies:
                break
            if remaining <= 0:
                raise RunFailed(f"robot {self.id!r} did not answer the run request within {self.timeout:g} s")
            time.sleep(0.05)
        if replies[0].err is not None:
            raise RunFailed(f"robot {self.id!r}: {replies[0].err.payload.to_bytes().decode(errors='replace')}")
        try:
            ready = msgpack.unpackb(replies[0].ok.payload.to_bytes(), raw=False)
        except Exception:
            ready = None
        return ready if isinstance(ready, dict) else {}

    def _lockstep(self, agent: ControllerAgent, transport: ZenohTransport, switch: ChannelSwitch) -> None:
        rid = self.id

        def wait(fn, *args):
            return transport.wait_while(fn, *args, alive=self.robot_alive, timeout=self.timeout, lost=self._lost)

        for k in range(agent.desc.steps):
            self._begin(k, switch, agent, transport)
            tick = wait(transport.wait_tick, keys.tick(rid, "robot"), k)
            wait(transport.wait_received, keys.state(rid), tick.sent)
            agent.step(k)
            transport.publish(keys.tick(rid, "controller"), TickMsg(k, agent.seq), k * agent.desc.dt)

    def _realtime(self, agent: ControllerAgent, transport: ZenohTransport, clock: RealtimeClock,
                  switch: ChannelSwitch) -> None:
        """Steps on the robot's time axis: step k lasts until robot time (k + 1) dt; a state is taken
        as soon as it falls due, in the step it belongs to (the step in which it would fall due in
        lockstep: sample time plus its emulated delay), or in the current step if that one has
        passed. A late state thus never shifts the steps that follow.

        Robot time is this clock minus ``offset``, the smallest (arrival - sample time) of the
        recent states: the clocks' offset plus the smallest one-way latency, estimated from the
        states themselves, so nothing depends on when either clock started, and slow drift is
        followed.
        """
        dt, state, n = agent.desc.dt, keys.state(self.id), agent.desc.steps
        ages = transport.ages[state]
        # the robot always sends its first sample: it places the robot's time axis before any step
        first = time.monotonic() + self.timeout
        while transport.next_delivery(state) is None:
            if time.monotonic() > first or not self.robot_alive():
                raise self._lost(f"sent no state for {self.timeout:g} s")
            self._beats.progress()
            transport.wait(agent.desc.dt)
        offset, last_state = min(ages), clock.now()
        for k in range(n):
            self._begin(k, switch, agent, transport)
            end = (k + 1) * dt + offset
            while (now := clock.now()) < end:
                head = transport.peek(state)
                if head is not None and head[0] <= now:
                    send, msg, arrival = head
                    if math.ceil((msg.t + send - arrival) / dt - 1e-9) > k:
                        break  # it belongs to a later step: end this one first
                    offset, last_state = min(ages[-OFFSET_WINDOW:]), now
                    agent.receive(k, now)
                    continue
                self._beats.progress()
                transport.wait(min(end, head[0] if head else end) - now)
            agent.advance(k)
            if not self.robot_alive():
                raise self._lost("vanished")
            if clock.now() - last_state > self.timeout:
                raise self._lost(f"sent no state for {self.timeout:g} s")

    def _robot_summary(self, run_id: int) -> dict:
        deadline = time.monotonic() + self.timeout
        while (remaining := deadline - time.monotonic()) > 0:
            if run_id in self._errors:
                raise self._lost("ended the run")
            try:
                msg = self._summaries.get(timeout=min(remaining, POLL))
            except queue.Empty:
                continue
            if (isinstance(msg, dict) and msg.get("run") == run_id and isinstance(msg.get("robot"), dict)
                    and ROBOT_SUMMARY_KEYS <= set(msg["robot"])):
                return msg["robot"]
        raise RunFailed(f"robot {self.id!r} sent no figures for the run within {self.timeout:g} s")

    def close(self) -> None:
        for entity in (self._token, self._channel, self._figures, self._summary_sub, self._watch):
            entity.undeclare()


def _safety_timeout(ready: dict) -> float:
    """The robot agent's safety timeout [s] from its answer to the run request (0.5 s if absent)."""
    value = ready.get("safety_timeout")
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    return float(value) if ok else 0.5


class Heartbeats:
    """The controller's heartbeats during a real-time run, on their own thread (not channel
    traffic), sent only while the control loop makes progress: they say the loop is running, not
    only that the process is."""

    def __init__(self, session: zenoh.Session, key: str, run: int):
        self.session, self.key, self.run = session, key, run
        self.sent = 0
        self._steps = self._beaten = 0  # steps begun by the control loop; at the last heartbeat
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def progress(self) -> None:
        """The control loop is going (it began a step, or woke within one): the next heartbeat may go."""
        self._steps += 1

    def start(self, period: float) -> None:
        self._thread = threading.Thread(target=self._beat, args=(period,), name="hil-heartbeat", daemon=True)
        self._thread.start()

    def _beat(self, period: float) -> None:
        publisher = self.session.declare_publisher(self.key)
        try:
            while not self._stop.is_set():
                if self._steps != self._beaten:  # a loop stuck (blocked, starved) beats no more
                    self._beaten = self._steps
                    publisher.put(encode(HeartbeatMsg(self.sent), self.run))
                    self.sent += 1
                self._stop.wait(period)
        finally:
            publisher.undeclare()

    def stop(self) -> None:
        self._stop.set()
        if self._thread:
            self._thread.join()


def main(conf: zenoh.Config, robot_id: str, descriptors: list[RunDescriptor], timeout: float = 10.0) -> list[dict]:
    """Run every descriptor in turn against robot ``robot_id``; their figures. Raises RunFailed."""
    try:
        session = open_session(conf, timeout)
    except SessionUnavailable as exc:
        raise RunFailed(str(exc)) from None
    try:
        node = ControllerNode(session, robot_id, timeout)
        try:
            node.wait_for_robot()
            return [node.run(i, desc) for i, desc in enumerate(descriptors)]
        finally:
            node.close()
    finally:
        close_session(session)
