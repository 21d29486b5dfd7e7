"""The robot agent as a process: it serves runs over Zenoh (DESIGN.md sections 3, 6 and 9).

It announces itself with a liveliness token, answers a query on ``hil/<id>/run`` carrying a run
descriptor, runs it on the descriptor's clock, publishes its figures on
``hil/<id>/telemetry/summary``, and waits for the next run. A controller that vanishes during a run
(its liveliness token goes) gets the robot stopped at once; the agent then waits for a controller
to come back and exits non-zero if none does within the give-up timeout.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import Counter

import msgpack
import zenoh

from hil import keys
from hil.clock import RealtimeClock
from hil.descriptor import ConfigError, RunDescriptor
from hil.messages import CommandMsg, TickMsg
from hil.zenoh_transport import ZenohTransport
from netem import Channel
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent

log = logging.getLogger("hil.robot")
POLL = 0.2  # [s] how often a wait looks at the controller's liveliness


class ControllerLost(Exception):
    """The controller's liveliness token went away during a run."""


class RobotNode:
    """One robot id on one Zenoh session: liveliness, the run queryable, runs one at a time."""

    def __init__(self, session: zenoh.Session, robot_id: str, robot: str = "twin"):
        if robot != "twin":
            raise ConfigError(f"--robot {robot!r}: only the in-process twin is available so far")
        self.session, self.id = session, robot_id
        self._pending: queue.Queue = queue.Queue()
        self._busy = threading.Lock()
        self._controllers: set[str] = set()
        self._token = session.liveliness().declare_token(keys.alive(robot_id, "robot"))
        self._watch = session.liveliness().declare_subscriber(keys.alive(robot_id, "controller"),
                                                              self._on_liveliness, history=True)
        self._queryable = session.declare_queryable(keys.run(robot_id), self._on_query)
        self._summary = session.declare_publisher(keys.summary(robot_id),
                                                  congestion_control=zenoh.CongestionControl.BLOCK)

    def controller_alive(self) -> bool:
        return bool(self._controllers)

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._controllers.add(str(sample.key_expr))
        else:
            self._controllers.discard(str(sample.key_expr))

    def _on_query(self, query: zenoh.Query) -> None:
        try:
            request = msgpack.unpackb(query.payload.to_bytes(), raw=False) if query.payload else None
            if not isinstance(request, dict) or not isinstance(request.get("run"), int):
                raise ConfigError("a run request is a map with 'run' and 'descriptor'")
            desc = RunDescriptor.from_dict(request.get("descriptor"))
        except (ConfigError, ValueError, TypeError, msgpack.UnpackException) as exc:
            query.reply_err(f"refused: {exc}".encode())
            return
        if not self._busy.acquire(blocking=False):
            query.reply_err(b"refused: busy with another run")
            return
        ready = threading.Event()
        self._pending.put((request["run"], desc, ready))
        if ready.wait(5.0):
            query.reply(keys.run(self.id), b"ready")
        else:
            query.reply_err(b"refused: the robot agent did not get ready")

    def serve(self, give_up: float, runs: int | None = None) -> int:
        """Serve runs until ``runs`` are done (None: for ever); 1 if the controller was lost for good."""
        lost_since = None
        done = 0
        while runs is None or done < runs:
            if lost_since is not None:
                if self.controller_alive():
                    lost_since = None
                elif time.monotonic() - lost_since > give_up:
                    log.error("no controller came back within %.1f s: giving up", give_up)
                    return 1
            try:
                run_id, desc, ready = self._pending.get(timeout=POLL)
            except queue.Empty:
                continue
            try:
                self._run(run_id, desc, ready)
                done += 1
            except ControllerLost:
                log.warning("the controller vanished during run %d: robot stopped; waiting %.1f s for it",
                            run_id, give_up)
                lost_since = time.monotonic()
            finally:
                self._busy.release()
        return 0

    def _run(self, run_id: int, desc: RunDescriptor, ready: threading.Event) -> None:
        clock = RealtimeClock() if desc.clock == "realtime" else None
        transport = ZenohTransport(
            self.session, run_id, [keys.state(self.id), keys.tick(self.id, "robot")],
            {keys.cmd(self.id): (CommandMsg, Channel(desc.delay_ca))},
            [keys.tick(self.id, "controller")], clock=clock.now if clock else None)
        adapter = TwinAdapter.for_run(desc)
        agent = RobotAgent(desc, adapter, transport, self.id)
        try:
            ready.set()
            if clock:
                clock.t0 = time.monotonic()
                _realtime(agent, transport, clock, self)
            else:
                _lockstep(agent, transport, self)
        except ControllerLost:
            adapter.command((0.0, 0.0))
            raise
        finally:
            transport.close()
        summary = agent.summary()
        drops = transport.drops()
        summary["dropped"] = dict(Counter(summary["dropped"]) + Counter(drops[keys.cmd(self.id)]))
        summary["dropped_ticks"] = drops[keys.tick(self.id, "controller")]
        summary["netem"] = transport.channels[keys.cmd(self.id)][1].stats()
        if clock:
            summary["command_age_ms"] = _percentiles(transport.ages[keys.cmd(self.id)])
        self._summary.put(msgpack.packb({"run": run_id, "robot": summary}))

    def close(self) -> None:
        for entity in (self._queryable, self._watch, self._summary, self._token):
            entity.undeclare()


def _percentiles(ages: list[float]) -> dict:
    """p50 and p99 [ms] of command ages: arrival on the robot's clock minus the sampling instant
    of the step the command answers (both on the robot's time axis: no clock synchronisation)."""
    if not ages:
        return {"p50": None, "p99": None, "n": 0}
    s = sorted(ages)
    return {"p50": 1e3 * s[len(s) // 2], "p99": 1e3 * s[min(len(s) - 1, int(0.99 * len(s)))], "n": len(s)}


def _await(node: RobotNode, wait, *args):
    """Call a lockstep wait in slices until it succeeds; ControllerLost if the controller goes."""
    while True:
        result = wait(*args, POLL)
        if result:
            return result
        if not node.controller_alive():
            raise ControllerLost()


def _lockstep(agent: RobotAgent, transport: ZenohTransport, node: RobotNode) -> None:
    rid = node.id
    for k in range(agent.desc.steps):
        agent.sample(k)
        transport.publish(keys.tick(rid, "robot"), TickMsg(k, k, agent.seq), k * agent.desc.dt)
        tick = _await(node, transport.wait_tick, keys.tick(rid, "controller"), k)
        _await(node, transport.wait_received, keys.cmd(rid), tick.sent)
        agent.actuate(k)


def _realtime(agent: RobotAgent, transport: ZenohTransport, clock: RealtimeClock, node: RobotNode) -> None:
    """Sample on the wall clock at dt; apply each command when it falls due; the twin keeps time."""
    dt, cmd = agent.desc.dt, keys.cmd(node.id)
    twin_t = 0.0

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
            raise ControllerLost()
        agent.sample(k)
    run_until(agent.desc.steps * dt)
    agent.record_input()


def main(conf: zenoh.Config, robot_id: str, robot: str = "twin", give_up: float = 30.0,
         runs: int | None = None) -> int:
    """Run the robot agent until stopped (or ``runs`` runs are done); the exit code."""
    from hil.zenoh_session import open_session

    with open_session(conf) as session:
        node = RobotNode(session, robot_id, robot)
        try:
            log.info("robot %s up; waiting for runs", robot_id)
            return node.serve(give_up, runs)
        finally:
            node.close()
