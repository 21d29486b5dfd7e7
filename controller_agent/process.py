"""The controller agent as a process: it runs a scenario's runs against a robot agent over Zenoh.

For each run it sends the run descriptor to the robot agent (a query on ``hil/<id>/run``), steps
the controller agent on the run's clock, collects the robot agent's figures, merges them with its
own and publishes the result on ``hil/<id>/telemetry/figures``. In lockstep the two agents advance step by step with ticks; in real time the robot samples
on its wall clock and the controller takes step k as soon as a state falls due within half a period
of k dt (on its own clock, started when the robot accepted the run), or at k dt + dt/2 if none does.
"""

from __future__ import annotations

import logging
import os
import queue
import time
from collections import Counter

import msgpack
import zenoh

from controller_agent.agent import ControllerAgent
from hil import keys, metrics
from hil.clock import RealtimeClock
from hil.descriptor import RunDescriptor
from hil.messages import StateMsg, TickMsg
from hil.zenoh_transport import ZenohTransport
from netem import Channel

log = logging.getLogger("hil.controller")
POLL = 0.2  # [s] how often a wait looks at the robot's liveliness


class RunFailed(Exception):
    """The robot did not appear, refused the run, or vanished; the message says which."""


class ControllerNode:
    """The controller's side of one robot id on one Zenoh session."""

    def __init__(self, session: zenoh.Session, robot_id: str, timeout: float):
        self.session, self.id, self.timeout = session, robot_id, timeout
        self._robots: set[str] = set()
        self._summaries: queue.Queue = queue.Queue()
        self._token = session.liveliness().declare_token(keys.alive(robot_id, "controller"))
        self._watch = session.liveliness().declare_subscriber(keys.alive(robot_id, "robot"),
                                                              self._on_liveliness, history=True)
        self._summary_sub = session.declare_subscriber(
            keys.summary(robot_id), lambda s: self._summaries.put(s.payload.to_bytes()))
        self._figures = session.declare_publisher(keys.figures(robot_id))
        self._run_base = int.from_bytes(os.urandom(3), "big") << 8

    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._robots.add(str(sample.key_expr))
        else:
            self._robots.discard(str(sample.key_expr))

    def robot_alive(self) -> bool:
        return bool(self._robots)

    def wait_for_robot(self) -> None:
        deadline = time.monotonic() + self.timeout
        while not self.robot_alive():
            if time.monotonic() > deadline:
                raise RunFailed(f"robot {self.id!r} did not appear within {self.timeout:g} s")
            time.sleep(0.02)

    def run(self, index: int, desc: RunDescriptor) -> dict:
        """Run one descriptor with the robot agent; the run's figures."""
        run_id = self._run_base + index
        clock = RealtimeClock() if desc.clock == "realtime" else None
        transport = ZenohTransport(
            self.session, run_id, [keys.cmd(self.id), keys.tick(self.id, "controller")],
            {keys.state(self.id): (StateMsg, Channel(desc.delay_sc))},
            [keys.tick(self.id, "robot")], clock=clock.now if clock else None)
        agent = ControllerAgent(desc, transport, self.id)
        try:
            self._start(run_id, desc)
            started = time.monotonic()
            if clock:
                clock.t0 = time.monotonic()
                self._realtime(agent, transport, clock)
            else:
                self._lockstep(agent, transport)
            wall = time.monotonic() - started
            robot = self._robot_summary(run_id)
        finally:
            transport.close()
        controller = agent.summary()
        drops = transport.drops()
        controller["dropped"] = dict(Counter(controller["dropped"]) + Counter(drops[keys.state(self.id)]))
        netem = {"sc": transport.channels[keys.state(self.id)][1].stats(), "ca": robot["netem"]}
        figures = metrics.run_figures(desc, robot, controller, netem)
        figures["dropped_ticks"] = {"robot": robot["dropped_ticks"], "controller": drops[keys.tick(self.id, "robot")]}
        figures["wall_time_s"] = wall
        if clock:
            figures["command_age_ms"] = robot["command_age_ms"]
        self._figures.put(msgpack.packb({"run": run_id, "figures": figures}))
        return figures

    def _start(self, run_id: int, desc: RunDescriptor) -> None:
        request = msgpack.packb({"run": run_id, "descriptor": desc.to_dict()})
        replies = list(self.session.get(keys.run(self.id), payload=request, timeout=self.timeout))
        if not replies:
            raise RunFailed(f"robot {self.id!r} did not answer the run request within {self.timeout:g} s")
        reply = replies[0]
        if reply.err is not None:
            raise RunFailed(f"robot {self.id!r}: {reply.err.payload.to_bytes().decode(errors='replace')}")

    def _await(self, wait, *args):
        deadline = time.monotonic() + self.timeout
        while True:
            result = wait(*args, POLL)
            if result:
                return result
            if not self.robot_alive():
                raise RunFailed(f"robot {self.id!r} vanished during the run")
            if time.monotonic() > deadline:
                raise RunFailed(f"robot {self.id!r} stopped answering for {self.timeout:g} s")

    def _lockstep(self, agent: ControllerAgent, transport: ZenohTransport) -> None:
        rid = self.id
        for k in range(agent.desc.steps):
            tick = self._await(transport.wait_tick, keys.tick(rid, "robot"), k)
            self._await(transport.wait_received, keys.state(rid), tick.sent)
            agent.step(k)
            transport.publish(keys.tick(rid, "controller"), TickMsg(k, k, agent.seq), k * agent.desc.dt)

    def _realtime(self, agent: ControllerAgent, transport: ZenohTransport, clock: RealtimeClock) -> None:
        """Step k as soon as a state falls due within half a period of k dt, or at k dt + dt/2."""
        dt, state = agent.desc.dt, keys.state(self.id)
        for k in range(agent.desc.steps):
            clock.sleep_until((k - 0.5) * dt)
            deadline = (k + 0.5) * dt
            while (now := clock.now()) < deadline:
                due = transport.next_delivery(state)
                if due is not None and due <= now:
                    break
                transport.wait(min(deadline, due if due is not None else deadline) - now)
            agent.step(k, now=clock.now())
            if not self.robot_alive():
                raise RunFailed(f"robot {self.id!r} vanished during the run")

    def _robot_summary(self, run_id: int) -> dict:
        deadline = time.monotonic() + self.timeout
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                data = self._summaries.get(timeout=remaining)
            except queue.Empty:
                break
            try:
                msg = msgpack.unpackb(data, raw=False)
            except Exception:
                continue
            if isinstance(msg, dict) and msg.get("run") == run_id:
                return msg["robot"]
        raise RunFailed(f"robot {self.id!r} sent no figures for the run within {self.timeout:g} s")

    def close(self) -> None:
        for entity in (self._figures, self._summary_sub, self._watch, self._token):
            entity.undeclare()


def main(conf: zenoh.Config, robot_id: str, descriptors: list[RunDescriptor], timeout: float = 10.0) -> list[dict]:
    """Run every descriptor in turn against robot ``robot_id``; their figures. Raises RunFailed."""
    from hil.zenoh_session import open_session

    with open_session(conf) as session:
        node = ControllerNode(session, robot_id, timeout)
        try:
            node.wait_for_robot()
            return [node.run(i, desc) for i, desc in enumerate(descriptors)]
        finally:
            node.close()
