"""The derived channels (hil.recording.channels.DERIVED) from a robot id's raw messages, as they come.

``Derivation.feed(record)`` takes one raw message and gives the Foxglove messages it implies, each
with its time on the wall clock [ns]: a run's step k is placed at its epoch + k dt, the epoch being
when its descriptor came in (or, for a run joined late, its first trace batch's receipt less its
time), never before the previous run's end, so that a lockstep run, much faster than real time,
plays back at the pace of its own clock. Anything undecodable derives nothing (the raw channel
still has it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeGuard

import msgpack
from foxglove import messages as fox

from hil.control.backstepping import wrap
from hil.control.metrics import usage_pct
from hil.protocol import keys, messages
from hil.protocol.control import FleetRecord, RunDescribed, TraceBatch, unpack
from hil.recording.channels import derived_topic, kind

Derived = tuple[str, bytes, int]  # (topic, encoded Foxglove message, time [ns])
MAX_TIME = 1e7  # [s] no run is longer


@dataclass(frozen=True)
class Record:
    """A raw message: its key, its payload as sent, when it came in [ns, wall clock]."""

    key: str
    payload: bytes
    received: int


@dataclass
class RunClock:
    """Where one run's steps sit on the wall clock, and its transmissions so far."""

    epoch: int  # [ns] the wall-clock time of t = 0
    dt: float | None  # [s] None until the descriptor is seen
    states: int = 0
    commands: int = 0


class Derivation:
    """Raw messages of robot ``robot_id`` in, Foxglove messages out."""

    def __init__(self, robot_id: str):
        self.id = robot_id
        self.runs: dict[int, RunClock] = {}
        self.end = 0  # [ns] the latest time given to a derived message

    def sample_time(self, record: Record) -> int | None:
        """The wall-clock time [ns] of the step a state, command or trace batch belongs to, if known."""
        body = unpacked_map(record.payload) or {}
        clock, t = _clock_of(self.runs, body), body.get("t")
        if isinstance(t, list):
            t = t[0] if t else None
        return self._at(clock, t) if clock and _plausible(t) else None

    def feed(self, record: Record) -> list[Derived]:
        what = kind(record.key)
        if what == "telemetry/descriptor":
            self._describe(record)
        elif what == "telemetry/trace":
            batch, _ = unpack(record.payload, TraceBatch)
            return self._trace(batch, record.received) if batch else []
        elif what in ("state", "cmd"):
            return self._event(what, unpacked_map(record.payload) or {})
        return []

    def _describe(self, record: Record) -> None:
        described, _ = unpack(record.payload, RunDescribed)
        if described is None or described.start_step != 0:
            return
        dt = described.descriptor.get("dt")
        self.runs[described.run] = RunClock(max(record.received, self.end),
                                            float(dt) if isinstance(dt, (int, float)) and dt > 0 else None)

    def _at(self, clock: RunClock, t: float) -> int:
        return clock.epoch + round(t * 1e9)

    def _trace(self, batch: TraceBatch, received: int) -> list[Derived]:
        if not batch.t or not all(_plausible(t) for t in batch.t):
            return []
        clock = self.runs.get(batch.run)
        if clock is None:  # joined during the run: its descriptor went by before
            clock = self.runs[batch.run] = RunClock(max(self.end, received - round(batch.t[-1] * 1e9)), None)
        out = []
        for t, q, r, u in zip(batch.t, batch.q, batch.q_ref, batch.u):
            at = self._at(clock, t)
            stamp = _stamp(at)
            out += [(self._topic("pose"), _pose(stamp, q), at), (self._topic("reference"), _pose(stamp, r), at),
                    (self._topic("tracking_error"),
                     fox.Vector3(x=q[0] - r[0], y=q[1] - r[1], z=wrap(q[2] - r[2])).encode(), at),
                    (self._topic("input"), fox.Vector2(x=u[0], y=u[1]).encode(), at)]
        if clock.dt:
            span = batch.t[-1] + clock.dt
            usage = fox.Vector2(x=usage_pct(clock.states, clock.dt, span), y=usage_pct(clock.commands, clock.dt, span))
            out.append((self._topic("usage"), usage.encode(), out[-1][2]))
        self.end = max(self.end, out[-1][2])
        return out

    def _event(self, what: str, body: dict) -> list[Derived]:
        clock, t = _clock_of(self.runs, body), body.get("t")
        if clock is None or not _plausible(t):
            return []
        if what == "state":
            clock.states += 1
            line = f"sensor channel: state {body.get('seq')} at t = {t:.3f} s"
        else:
            clock.commands += 1
            line = f"actuator channel: command {body.get('seq')} at t = {t:.3f} s (from state {body.get('state_seq')})"
        at = self._at(clock, t)
        log = fox.Log(timestamp=_stamp(at), level=fox.LogLevel.Info,
                      message=line, name=f"{self.id}/{what}")
        return [(self._topic("events"), log.encode(), at)]

    def _topic(self, name: str) -> str:
        return derived_topic(self.id, name)


class FleetDerivation:
    """Raw messages of fleet ``fleet`` in, each agent's pose (``/<fleet>-<agent>/pose``) out, from
    its host's states (``AgentStatesMsg``): state k of a run at the run's epoch + k dt, the epoch
    being when the launcher's ``FleetRecord`` came in (each run after the previous one's end)."""

    def __init__(self, fleet: str):
        self.fleet = fleet
        self.runs: dict[int, RunClock] = {}  # by the runs' message tags

    def sample_time(self, record: Record) -> int | None:
        return self._time(unpacked_map(record.payload) or {})

    def _time(self, body: dict) -> int | None:
        """The wall-clock time [ns] of the step an agent's state (as a map) belongs to, if known."""
        clock, k = _clock_of(self.runs, body), body.get("seq")
        return clock.epoch + round(k * (clock.dt or 0.0) * 1e9) if clock and _plausible(k) else None

    def feed(self, record: Record) -> list[Derived]:
        what = kind(record.key)
        if what == "telemetry/fleet":
            described, _ = unpack(record.payload, FleetRecord)
            if described is not None and described.figures is None:
                epoch = record.received
                for tag, dt, steps in zip(described.tags, described.dt, described.steps):
                    self.runs[tag] = RunClock(epoch, dt)
                    epoch += round(steps * dt * 1e9)
            return []
        body = unpacked_map(record.payload) or {}
        at, states = self._time(body), body.get("states")
        agents = keys.group_agents(self.fleet, record.key.split("/")[1]) if what == "states" else None
        if at is None or agents is None or not isinstance(states, bytes) or messages.states_problem(states) or (
                table := messages.agent_states(states, len(agents))) is None:
            return []  # garbled, or states of agents the key does not name
        stamp = _stamp(at)
        return [(f"/{self.fleet}-{a}/pose", _pose(stamp, q), at) for a, q in zip(agents, table[:, :3].tolist())]


def _clock_of(runs: dict[int, RunClock], body: dict) -> RunClock | None:
    """The clock of the run a message's ``run`` field names, if it is one of ``runs``."""
    run = body.get("run")
    return runs.get(run) if isinstance(run, int) else None


def _stamp(at: int) -> fox.Timestamp:
    """A wall-clock time [ns] as a Foxglove timestamp."""
    return fox.Timestamp(sec=at // 10**9, nsec=at % 10**9)


def _finite(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _plausible(t: object) -> TypeGuard[float]:
    """t is a sample time [s] a run can have (a garbled one derives nothing)."""
    return isinstance(t, (int, float)) and not isinstance(t, bool) and 0.0 <= t < MAX_TIME


def unpacked_map(payload: bytes) -> dict | None:
    """A msgpack map's contents, or None if the payload is not one."""
    try:
        body = msgpack.unpackb(payload, raw=False)
    except Exception:  # msgpack raises several unrelated types on garbage
        return None
    return body if isinstance(body, dict) else None


def _pose(stamp, q) -> bytes:
    """A planar pose (x [m], y [m], theta [rad]) as a PoseInFrame in frame ``world``."""
    half = q[2] / 2.0
    pose = fox.Pose(position=fox.Vector3(x=q[0], y=q[1], z=0.0),
                    orientation=fox.Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half)))
    return fox.PoseInFrame(timestamp=stamp, frame_id="world", pose=pose).encode()
