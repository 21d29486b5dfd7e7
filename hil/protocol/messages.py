"""Messages between the agents, and their msgpack wire form (DESIGN.md section 4).

Every message carries the schema version and a per-sender sequence number; on the wire each is
a msgpack map with ``v`` (schema version), ``type``, ``run`` (the run it belongs to) and its
fields. ``decode`` validates type, shape, finiteness and version and says why it refuses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import msgpack
import numpy as np

from hil.protocol import exact

SCHEMA_VERSION = 1

Vec = tuple[float, ...]


# The two channel messages are not frozen: a frozen dataclass's __init__ sets each field through
# object.__setattr__, five times as long as a plain one (bench/object_cost.py), and one of them is
# built at every step. Nothing writes to a message once it is built.
@dataclass(slots=True)
class StateMsg:
    """A sample of the robot: sent on the sensor channel.

    seq : sequence number; t : sample time on the robot's clock [s];
    q : (x [m], y [m], theta [rad]); nu : (v [m/s], w [rad/s]);
    cmd_seq : sequence number of the command the robot held at the sample (-1: none yet);
    hold : how long it had held it [s], on the robot's clock. With the time the controller sent
    that command, on its own clock, these give the sample's place on the controller's time axis
    without synchronised clocks (the predictor's measured age).
    """

    seq: int
    t: float
    q: Vec
    nu: Vec
    cmd_seq: int = -1
    hold: float = 0.0
    cfg: int = 1
    version: int = SCHEMA_VERSION


@dataclass(slots=True)
class CommandMsg:
    """A command: sent on the actuator channel.

    seq : sequence number; t : time the controller computed it [s]; u : the robot's input
    (torques [N m] or velocities [m/s, rad/s]); theta_norm, g_norm, alpha1 : |Theta-hat|, |G-hat|
    and the virtual control alpha1 [m/s, rad/s], which only the controller knows and the smart
    sensor's trigger needs (DESIGN.md section 3); state_seq : the state it was computed from
    (-1: none), which tells the smart sensor its event arrived; cfg : the channel configuration
    version in force when it was computed.
    """

    seq: int
    t: float
    u: Vec
    theta_norm: float
    g_norm: float
    alpha1: Vec = (0.0, 0.0)
    state_seq: int = -1
    cfg: int = 1
    version: int = SCHEMA_VERSION


@dataclass(frozen=True, slots=True)
class TickMsg:
    """A lockstep clock tick: its sender finished its phase of step ``seq`` (= k) after sending
    channel messages 0 .. ``sent`` - 1.

    The robot agent ticks after sampling step k, the controller agent after stepping k; the other
    side waits for the tick and for those channel messages before it goes on.
    """

    seq: int
    sent: int
    version: int = SCHEMA_VERSION


@dataclass(frozen=True, slots=True)
class HeartbeatMsg:
    """The controller agent's control loop is making progress (real time, every safety timeout / 5).

    Not a channel message: never counted as a transmission, never through netem (DESIGN.md
    section 9); ``seq`` counts the heartbeats of the run.
    """

    seq: int
    version: int = SCHEMA_VERSION


@dataclass(frozen=True, slots=True)
class AgentStatesMsg:
    """The states at step ``seq`` of a group of fleet agents, those one host runs (chapter 6), sent
    to the followers that listen to them: for each agent in the group's order (the key names the
    group, hil.protocol.keys.fleet_group), 9 little-endian float64: q = (x [m], y [m], theta [rad]),
    its rate q-dot [m/s, m/s, rad/s] and acceleration q-ddot [m/s^2, m/s^2, rad/s^2]
    (hil.consensus.law.AgentState)."""

    seq: int
    states: bytes
    version: int = SCHEMA_VERSION


AGENT_STATE_BYTES = 9 * 8  # one agent's state in AgentStatesMsg.states


Message = StateMsg | CommandMsg | TickMsg | HeartbeatMsg | AgentStatesMsg
WIRE_TYPES = {StateMsg: "state", CommandMsg: "cmd", TickMsg: "tick", HeartbeatMsg: "heartbeat",
              AgentStatesMsg: "agent-states"}
CONTENT_REASONS = frozenset({"missing or extra field", "sequence number", "misshapen field", "non-finite number"})


_BODY = {kind: tuple(f.name for f in fields(kind) if f.name != "version") for kind in WIRE_TYPES}
_ENVELOPE = frozenset({"v", "type", "run"})
_KEYS = {kind: _ENVELOPE.union(names) for kind, names in _BODY.items()}  # a kind's wire map's keys, bar tick
FOLDS_TICK = (StateMsg, CommandMsg)  # the channel messages that may carry their sender's hand-over


def encode(msg, run: int, tick: int | None = None) -> bytes:
    """The msgpack wire form of a message (a type of WIRE_TYPES) of run ``run``.

    ``tick`` (channel messages only): the sender's lockstep phase of step ``tick`` ends with this
    message, whose sequence number is the phase's last: the hand-over a TickMsg(tick, seq + 1) would
    make, folded into the message it follows (an envelope field ``tick``, hil.transport.lockstep).
    """
    wire = {"v": msg.version, "type": WIRE_TYPES[type(msg)], "run": run}
    if tick is not None:
        wire["tick"] = tick
    for name in _BODY[type(msg)]:
        wire[name] = getattr(msg, name)
    return msgpack.packb(wire)


def decode(data: bytes, kind: type[Message], run: int):
    """(message, None) if ``data`` is a valid ``kind`` of run ``run``, else (None, reason)."""
    msg, reason, _ = decode_folded(data, kind, run)
    return msg, reason


def decode_folded(data: bytes, kind: type[Message], run: int):
    """``decode``, and the step of the hand-over folded into the message (``encode``'s ``tick``):
    (message, None, step or None), or (None, reason, None)."""
    try:
        obj = msgpack.unpackb(data, raw=False)
    except Exception:  # msgpack raises several unrelated types on garbage
        return None, "not msgpack", None
    if not isinstance(obj, dict):
        return None, "not a map", None
    if type(obj.get("v")) is not int or obj["v"] != SCHEMA_VERSION:
        return None, "schema version", None
    if obj.get("type") != WIRE_TYPES[kind]:
        return None, "wrong type", None
    if obj.get("run") != run:
        return None, "other run", None
    names, folded = _BODY[kind], "tick" in obj
    tick = obj.pop("tick", None)
    if len(obj) != len(names) + 3 or not _KEYS[kind].issuperset(obj) or (folded and kind not in FOLDS_TICK):
        return None, "missing or extra field", None
    if folded and not _whole(tick, 0):
        return None, "misshapen field", None
    if (msg := _exact_wire(obj, kind)) is not None:
        return msg, None, tick
    values: dict[str, Any] = {n: tuple(obj[n]) if isinstance(obj[n], list) else obj[n] for n in names}
    msg = kind(**values)
    reason = problem(msg, kind)
    return (None, reason, None) if reason else (msg, None, tick)


# The fast paths of ``decode`` and ``problem`` (hil.protocol.exact): a channel message whose every
# field has exactly the type and shape a sender of ours gives it is valid.

def _exact_wire(o: dict, kind: type[Message]):
    """The message of a decoded map with ``kind``'s fields if it takes a fast path, else None."""
    if kind is StateMsg and exact.state(o["seq"], o["t"], o["q"], o["nu"], o["cmd_seq"], o["hold"], o["cfg"], list):
        return StateMsg(o["seq"], o["t"], tuple(o["q"]), tuple(o["nu"]), o["cmd_seq"], o["hold"], o["cfg"])
    if kind is CommandMsg and exact.command(o["seq"], o["t"], o["u"], o["theta_norm"], o["g_norm"], o["alpha1"],
                                            o["state_seq"], o["cfg"], list):
        return CommandMsg(o["seq"], o["t"], tuple(o["u"]), o["theta_norm"], o["g_norm"], tuple(o["alpha1"]),
                          o["state_seq"], o["cfg"])
    return None


def _exact_message(m) -> bool:
    """A message of ours, built by our agents, takes ``problem``'s fast path."""
    kind = type(m)
    if kind is StateMsg:
        return m.version == SCHEMA_VERSION and exact.state(m.seq, m.t, m.q, m.nu, m.cmd_seq, m.hold, m.cfg, tuple)
    if kind is CommandMsg:
        return m.version == SCHEMA_VERSION and exact.command(m.seq, m.t, m.u, m.theta_norm, m.g_norm, m.alpha1,
                                                             m.state_seq, m.cfg, tuple)
    return False


_REAL_TYPES = frozenset({int, float})


def _flat(vectors) -> list | None:
    """The numbers of ``vectors`` ((value, length) pairs) in one list, or None if one is misshapen."""
    out: list = []
    for v, n in vectors:
        if not isinstance(v, (tuple, list)) or len(v) != n:
            return None
        out.extend(v)
    return out


def _reals(values: list) -> bool:
    """Every value an int or a float, not a bool (exact types first: the common case, in C)."""
    return all(map(_REAL_TYPES.__contains__, map(type, values))) or all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in values)


def _whole(x, lowest: int) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= lowest


def problem(msg, kind: type[Message]) -> str | None:
    """Why ``msg`` is not a valid message of ``kind``, or None if it is.

    Reasons: ``not a <kind>``, ``schema version``, ``sequence number``, ``misshapen field``
    (wrong type or length, or a configuration version below 1), ``non-finite number``. The last
    three, with ``decode``'s "missing or extra field", are CONTENT_REASONS: a message of the right
    type and run whose values are unusable.
    """
    if type(msg) is kind and _exact_message(msg):
        return None
    if not isinstance(msg, kind):
        return f"not a {kind.__name__}"
    if msg.version != SCHEMA_VERSION:
        return "schema version"
    if not _whole(msg.seq, 0):
        return "sequence number"
    if isinstance(msg, TickMsg):
        return None if _whole(msg.sent, 0) else "misshapen field"
    if isinstance(msg, HeartbeatMsg):
        return None
    if isinstance(msg, AgentStatesMsg):
        return states_problem(msg.states)
    vectors: tuple[tuple[Vec, int], ...]
    if not _whole(msg.cfg, 1):
        return "misshapen field"
    elif isinstance(msg, StateMsg):
        counter, vectors = msg.cmd_seq, (((msg.t, msg.hold), 2), (msg.q, 3), (msg.nu, 2))
    else:
        counter, vectors = msg.state_seq, (((msg.t, msg.theta_norm, msg.g_norm), 3), (msg.u, 2), (msg.alpha1, 2))
    values = _flat(vectors)
    if not _whole(counter, -1) or values is None or not _reals(values):
        return "misshapen field"
    return None if all(map(math.isfinite, values)) else "non-finite number"


def states_problem(states: object) -> str | None:
    """Why ``states`` is not AgentStatesMsg.states, whole agents' finite states, or None."""
    if not isinstance(states, bytes) or not states or len(states) % AGENT_STATE_BYTES:
        return "misshapen field"
    return None if np.isfinite(np.frombuffer(states, "<f8")).all() else "non-finite number"


def agent_states(states: bytes, count: int) -> np.ndarray | None:
    """Valid AgentStatesMsg.states as a ``(count, 9)`` array (a view); None if they are not ``count``
    agents' (the group its key names)."""
    if len(states) != count * AGENT_STATE_BYTES:
        return None
    return np.frombuffer(states, "<f8").reshape(count, 9)


def rejection(msg, kind: type[Message], last_seq: int | None) -> str | None:
    """``problem``, or "stale sequence number" if msg is not newer than the last one taken."""
    reason = problem(msg, kind)
    if reason is None and last_seq is not None and msg.seq <= last_seq:
        reason = "stale sequence number"
    return reason
