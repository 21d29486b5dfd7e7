"""The fuzzing of every decoder of bytes or text from outside (tests/test_fuzz.py, bench/fuzz.py): per decoder,
a hypothesis strategy of inputs and ``attempt``, which feeds it one.

The inputs mix random bytes or text with near-valid ones: valid msgpack messages and control-plane requests with
fields mutated (types, lengths, NaN, extremes, missing and extra keys), valid ARCOS frames (correct checksums,
random payloads) among garbage, cut into random chunks, netem specs from a grammar of its words with junk, the
shipped scenarios with keys and values mutated (as data, and as TOML text).

``attempt(case)`` returns None when the decoder accepted the input, after checking what it gave (``Violation``,
an AssertionError, if an invariant fails: a non-finite number taken, a packet yielded that is not in the stream,
a valid input refused or not decoded to what was encoded), else the reason of a documented rejection, bucketed
(``bucket``). Any other exception is a crash.
"""

from __future__ import annotations

import copy
import dataclasses
import datetime
import math
import re
import signal
import struct
import tomllib
import traceback
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, get_args

import msgpack
from hypothesis import strategies as st

from hil import scenarios
from hil.consensus.fleet import FleetRun
from hil.consensus.scenario import FleetKeys
from hil.control.metrics import THESIS_FIGURES
from hil.control.models import VelocityRobot
from hil.control.regularisation import Form
from hil.errors import ConfigError
from hil.protocol import control
from hil.protocol import messages as M
from hil.protocol.descriptor import (
    CLOCKS,
    COMPENSATIONS,
    MODES,
    PLANT_MODELS,
    REFERENCE_MODELS,
    SENSINGS,
    RunDescriptor,
    default_gains,
)
from hil.strict_feedback.scenario import PLANTS, THESIS_KEYS, BenchmarkRun
from netem import spec as netem_spec
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.arcos import packets as P
from robot_agent.arcos.packets import Packet, PacketError, Receiver, Sip
from robot_agent.arcos.server import ArcosTwin, SessionEnded


class Violation(AssertionError):
    """A decoder accepted an input and gave something it must not (or refused a valid one); ``tag`` names the
    check where one check has several causes (KNOWN_FAULTS)."""

    def __init__(self, why: str, tag: str = ""):
        super().__init__(why)
        self.tag = tag


class Hang(Exception):
    """An input the decoder did not finish within the time limit."""


def check(ok: bool, why: str, tag: str = "") -> None:
    if not ok:
        raise Violation(why, tag)


# Faults this fuzzing found that the decoders still have, each pinned by a minimal input in test_fuzz.py
# (test_known_faults, a strict xfail: drop both when it is fixed); the fuzz tests skip the inputs that hit them
KNOWN_FAULTS = {
    ("Violation", "netem: text() does not parse"),  # Spec.text of delay 1000s, rate 0.4bit, delay 100ms 0ms 25%
}


def fault(exc: BaseException) -> tuple[str, str]:
    """(exception type, file:function that raised it) of a crash, ("Violation", tag) of a violation."""
    if isinstance(exc, Violation):
        return "Violation", exc.tag
    tb = traceback.extract_tb(exc.__traceback__)
    return type(exc).__name__, f"{Path(tb[-1].filename).name}:{tb[-1].name}" if tb else ""


@contextmanager
def time_limit(seconds: float):
    """Raise Hang in this (the main) thread if the block runs longer than ``seconds``."""
    def expired(*_):
        raise Hang(f"no answer within {seconds:g} s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def bucket(reason: str) -> str:
    """A rejection's reason without its values: quoted words and numbers elided, the value after ``, got`` and
    ``=`` dropped, at most 8 words (``T must be a finite number``, ``'…' needs a PERCENT``)."""
    reason = reason.split(", got ")[0]
    reason = re.sub(r"'[^']*'|\"[^\"]*\"", "'…'", reason)
    reason = re.sub(r"=.*?(?= (?:is|must|needs|and|gives)\b|:|$)", "=…", reason)
    reason = re.sub(r"\b0x[0-9a-fA-F]+\b|-?\b\d+(\.\d+)?(e[-+]?\d+)?\b", "N", reason)
    return " ".join(reason.split()[:8])


@dataclass(frozen=True)
class Decoder:
    """A decoder under fuzzing: its ``inputs`` and ``attempt`` (the module docstring), and what counts as a
    documented rejection (for the report)."""

    name: str
    inputs: st.SearchStrategy
    attempt: Callable[[Any], str | None]
    rejects: str


# ---------------------------------------------------------------------------------------------------------------
# values and mutations, shared

WIRE_INT = st.integers(-(2**63), 2**64 - 1)  # what msgpack packs
EXTREME_NUMBERS = [0, -1, 1, 2**31 - 1, -(2**31), 2**63 - 1, -(2**63), 0.0, -0.0, 5e-324, 1e-300, 1e300, -1e308,
                   math.inf, -math.inf, math.nan]
SPECIAL = [*EXTREME_NUMBERS, True, False, "", "0", "nan", [], {}, [0.0], [math.nan, 0.0]]
FINITE = st.floats(allow_nan=False, allow_infinity=False)
SMALL = st.sampled_from([0, 1, 2, -1, 0.5, 0.02, 0.1, 0.8, 1.5, 2.0, 10.0, 30.0, 1e-9])
KEYS = st.text(max_size=8)


def wire_values(keys=KEYS) -> st.SearchStrategy:
    """Anything msgpack packs: None, bools, 64-bit ints, floats (NaN, infinities), str, bytes, lists, maps."""
    # SPECIAL's lists and tables copied: mutated() changes its tree in place, and a shared one would
    # change the strategy itself (hypothesis: "Inconsistent data generation")
    scalars = st.one_of(st.none(), st.booleans(), WIRE_INT, st.floats(), SMALL, st.text(max_size=10),
                        st.binary(max_size=10), st.sampled_from(SPECIAL).map(copy.deepcopy))
    return st.recursive(scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4),
                        max_leaves=10)


def _nodes(tree: Any, path: tuple = ()) -> list[tuple]:
    """Paths to every node of a tree of dicts and lists (the root is ())."""
    out = [path]
    if isinstance(tree, dict):
        for k, v in tree.items():
            out += _nodes(v, (*path, k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += _nodes(v, (*path, i))
    return out


def _at(tree: Any, path: tuple) -> Any:
    for p in path:
        tree = tree[p]
    return tree


def _retyped(value: Any) -> Any:
    """The value in a near type: a number as text or its negation, text as a number, a list cut or grown, a
    table as a list of its values, anything else in a list."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (int, float)):
        return str(value) if value == value else -value
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return [value]
    if isinstance(value, list):
        return value[:-1] if len(value) > 1 else [*value, *value, 0]
    if isinstance(value, dict):
        return list(value.values())
    return [value]


@st.composite
def mutated(draw, tree: Any, values: st.SearchStrategy, keys: st.SearchStrategy = KEYS, most: int = 3,
            special: list = SPECIAL) -> tuple[Any, int]:
    """``tree`` (a copy) after up to ``most`` mutations, and how many: a node replaced (by one of ``values``, a
    special value, NaN or an infinity, or itself in a near type), deleted, renamed, a key or an element added."""
    tree = copy.deepcopy(tree)
    n = draw(st.integers(0, most))
    for _ in range(n):
        path = draw(st.sampled_from(_nodes(tree)))
        node = _at(tree, path)
        op = draw(st.sampled_from(["replace", "special", "non-finite", "retype", "delete", "rename", "add"]))
        if not path and op != "add":
            op = "add"
        if op == "add":
            if isinstance(node, dict):
                node[draw(keys)] = draw(values)
            elif isinstance(node, list):
                node.insert(draw(st.integers(0, len(node))), draw(values))
            else:
                op = "replace"
        if not path:
            continue
        parent, last = _at(tree, path[:-1]), path[-1]
        if op == "replace":
            parent[last] = draw(values)
        elif op == "special":
            parent[last] = copy.deepcopy(draw(st.sampled_from(special)))
        elif op == "non-finite":
            parent[last] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        elif op == "retype":
            parent[last] = _retyped(node)
        elif op == "delete":
            del parent[last]
        elif op == "rename" and isinstance(parent, dict):
            parent[draw(keys)] = parent.pop(last)
    return tree, n


@st.composite
def damaged(draw, data: bytes) -> bytes:
    """``data`` cut short, with a byte flipped, bytes inserted or deleted."""
    op = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "append"]))
    i = draw(st.integers(0, len(data)))
    if op == "truncate":
        return data[:i]
    if op == "flip" and data:
        i = min(i, len(data) - 1)
        return data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1:]
    if op == "delete":
        return data[:i] + data[i + draw(st.integers(1, 4)):]
    return data[:i] + draw(st.binary(min_size=1, max_size=8)) + data[i:]


# ---------------------------------------------------------------------------------------------------------------
# hil.protocol.messages.decode

MESSAGE_KINDS = tuple(M.WIRE_TYPES)
_SEQ = st.integers(0, 2**63 - 1)
_COUNTER = st.integers(-1, 2**63 - 1)
_CFG = st.integers(1, 2**63 - 1)


def _vec(n: int) -> st.SearchStrategy:
    return st.tuples(*[FINITE] * n)


VALID_MESSAGES = {
    M.StateMsg: st.builds(M.StateMsg, seq=_SEQ, t=FINITE, q=_vec(3), nu=_vec(2), cmd_seq=_COUNTER, hold=FINITE,
                          cfg=_CFG),
    M.CommandMsg: st.builds(M.CommandMsg, seq=_SEQ, t=FINITE, u=_vec(2), theta_norm=FINITE, g_norm=FINITE,
                            alpha1=_vec(2), state_seq=_COUNTER, cfg=_CFG),
    M.TickMsg: st.builds(M.TickMsg, seq=_SEQ, sent=_SEQ),
    M.HeartbeatMsg: st.builds(M.HeartbeatMsg, seq=_SEQ),
    M.AgentStatesMsg: st.builds(M.AgentStatesMsg, seq=_SEQ, states=st.lists(_vec(9), min_size=1, max_size=3).map(
        lambda rows: struct.pack(f"<{9 * len(rows)}d", *(x for r in rows for x in r)))),
}
_MESSAGE_KEYS = st.one_of(st.sampled_from(sorted({f for k in MESSAGE_KINDS for f in k.__dataclass_fields__}
                                                 | {"v", "type", "run", "tick"})), KEYS)


@dataclass(frozen=True)
class MessageCase:
    data: bytes
    kind: type
    run: int
    expected: Any = None  # the message a pristine encoding must decode to


@st.composite
def _near_valid_message(draw) -> MessageCase:
    kind = draw(st.sampled_from(MESSAGE_KINDS))
    msg, run = draw(VALID_MESSAGES[kind]), draw(st.integers(0, 3))
    tick = draw(st.one_of(st.none(), _SEQ)) if kind in M.FOLDS_TICK else None  # a lockstep hand-over folded in
    obj = msgpack.unpackb(M.encode(msg, run, tick=tick))
    obj, n = draw(mutated(obj, wire_values(), _MESSAGE_KEYS))
    single = draw(st.booleans())
    try:
        data = msgpack.packb(obj, use_single_float=single)
    except OverflowError:  # a float beyond float32's range
        single, data = False, msgpack.packb(obj)
    if draw(st.integers(0, 4)) == 0:
        data, n = draw(damaged(data)), n + 1
    other_kind, other_run = draw(st.integers(0, 5)) == 0, draw(st.integers(0, 5)) == 0
    decode_kind = draw(st.sampled_from(MESSAGE_KINDS)) if other_kind else kind
    decode_run = draw(st.integers(0, 3)) if other_run else run
    pristine = n == 0 and not single and decode_kind is kind and decode_run == run
    return MessageCase(data, decode_kind, decode_run, msg if pristine else None)


MESSAGE_INPUTS = st.one_of(
    st.builds(MessageCase, st.binary(max_size=64), st.sampled_from(MESSAGE_KINDS), st.integers(0, 3)),
    st.builds(MessageCase, wire_values(_MESSAGE_KEYS).map(msgpack.packb), st.sampled_from(MESSAGE_KINDS),
              st.integers(0, 3)),
    _near_valid_message(), _near_valid_message())


def _finite_vectors(msg) -> list[float]:
    if isinstance(msg, M.StateMsg):
        return [msg.t, msg.hold, *msg.q, *msg.nu]
    if isinstance(msg, M.CommandMsg):
        return [msg.t, msg.theta_norm, msg.g_norm, *msg.u, *msg.alpha1]
    if isinstance(msg, M.AgentStatesMsg):
        return list(struct.unpack(f"<{len(msg.states) // 8}d", msg.states))
    return []


def attempt_message(case: MessageCase) -> str | None:
    msg, reason, tick = M.decode_folded(case.data, case.kind, case.run)
    check(M.decode(case.data, case.kind, case.run) == (msg, reason), "decode and decode_folded disagree")
    check(tick is None or (type(tick) is int and tick >= 0 and case.kind in M.FOLDS_TICK), f"hand-over {tick!r}")
    if msg is None:
        check(isinstance(reason, str) and bool(reason), f"no reason for a refusal: {reason!r}")
        check(case.expected is None, f"a valid {case.kind.__name__} refused: {reason}")
        return reason
    check(reason is None and type(msg) is case.kind, f"decoded {msg!r} as {case.kind.__name__}, reason {reason!r}")
    check(type(msg.seq) is int and msg.seq >= 0, f"sequence number {msg.seq!r}")
    lengths = {"q": 3, "nu": 2, "u": 2, "alpha1": 2, "dq": 3, "ddq": 3}
    for name, n in lengths.items():
        v = getattr(msg, name, None)
        check(v is None or (isinstance(v, tuple) and len(v) == n), f"{name}={v!r}")
    if isinstance(msg, M.AgentStatesMsg):
        states = msg.states
        check(type(states) is bytes and states and len(states) % M.AGENT_STATE_BYTES == 0, f"states={states!r}")
    values = _finite_vectors(msg)
    check(all(type(x) in (int, float) and math.isfinite(x) for x in values), f"non-finite or non-number in {msg!r}")
    for name, lowest in (("cmd_seq", -1), ("state_seq", -1), ("sent", 0), ("cfg", 1)):
        v = getattr(msg, name, lowest)
        check(type(v) is int and v >= lowest, f"{name}={v!r}")
    check(case.expected is None or msg == case.expected, f"decoded {msg!r}, encoded {case.expected!r}")
    check(M.decode(M.encode(msg, case.run), case.kind, case.run) == (msg, None), f"{msg!r} does not round-trip")
    return None


# ---------------------------------------------------------------------------------------------------------------
# hil.protocol.control.unpack (the requests)

REQUEST_KINDS: dict[str, Any] = {"RunRequest": control.RunRequest, "RobotChannelRequest": control.RobotChannelRequest,
                                 "ControllerChannelRequest": control.ControllerChannelRequest,
                                 "EStopRequest": control.EStopRequest}
REQUEST_MODELS = {"RunRequest": (control.RunRequest,), "RobotChannelRequest": (control.ChangeRequest,
                                                                               control.OutcomeQuery),
                  "ControllerChannelRequest": (control.Prepare, control.Decision),
                  "EStopRequest": (control.EStopRequest,)}
_TEXT = st.text(max_size=20)
_TABLE = st.dictionaries(_TEXT, wire_values(), max_size=4)
_RUN = st.integers(-(2**63), 2**63 - 1)
VALID_REQUESTS = {
    "RunRequest": st.fixed_dictionaries({"run": _SEQ, "controller": _TEXT,
                                         "descriptor": st.one_of(_TABLE, st.just(RunDescriptor().to_dict()))}),
    "RobotChannelRequest": st.one_of(
        st.fixed_dictionaries({"op": st.just("set"), "from": _CFG, "changes": _TABLE, "expires": FINITE}),
        st.fixed_dictionaries({"op": st.just("outcome"), "run": _RUN, "attempt": _TEXT})),
    "ControllerChannelRequest": st.one_of(
        st.fixed_dictionaries({"op": st.just("prepare"), "run": _RUN, "step": _SEQ, "attempt": _TEXT,
                               "descriptor": _TABLE}),
        st.fixed_dictionaries({"op": st.sampled_from(["commit", "abort"]), "run": _RUN, "attempt": _TEXT})),
    "EStopRequest": st.fixed_dictionaries({}, optional={"by": st.text(max_size=100), "release": st.booleans()}),
}
_REQUEST_KEYS = st.one_of(st.sampled_from(["run", "controller", "descriptor", "op", "from", "from_version",
                                           "changes", "expires", "attempt", "step", "by", "release"]), KEYS)


@dataclass(frozen=True)
class RequestCase:
    data: bytes | None
    kind: str  # of REQUEST_KINDS
    valid: bool = False  # a pristine valid request, which must be accepted


@st.composite
def _near_valid_request(draw) -> RequestCase:
    kind = draw(st.sampled_from(sorted(REQUEST_KINDS)))
    obj, n = draw(mutated(draw(VALID_REQUESTS[kind]), wire_values(), _REQUEST_KEYS))
    data = msgpack.packb(obj)
    if draw(st.integers(0, 4)) == 0:
        data, n = draw(damaged(data)), n + 1
    other = draw(st.integers(0, 5)) == 0
    decode_kind = draw(st.sampled_from(sorted(REQUEST_KINDS))) if other else kind
    return RequestCase(data, decode_kind, n == 0 and decode_kind == kind)


REQUEST_INPUTS = st.one_of(
    st.builds(RequestCase, st.one_of(st.none(), st.binary(max_size=64)), st.sampled_from(sorted(REQUEST_KINDS))),
    st.builds(RequestCase, wire_values(_REQUEST_KEYS).map(msgpack.packb), st.sampled_from(sorted(REQUEST_KINDS))),
    _near_valid_request(), _near_valid_request())


def _request_fields_ok(msg) -> bool:
    def whole(x, lowest=None):
        return type(x) is int and (lowest is None or x >= lowest)

    if isinstance(msg, control.RunRequest):
        return whole(msg.run, 0) and type(msg.controller) is str and type(msg.descriptor) is dict
    if isinstance(msg, control.ChangeRequest):
        return (msg.op == "set" and whole(msg.from_version, 1) and type(msg.changes) is dict
                and type(msg.expires) in (int, float) and math.isfinite(msg.expires))
    if isinstance(msg, control.OutcomeQuery):
        return msg.op == "outcome" and whole(msg.run) and type(msg.attempt) is str
    if isinstance(msg, control.Prepare):
        return (msg.op == "prepare" and whole(msg.run) and whole(msg.step, 0) and type(msg.attempt) is str
                and type(msg.descriptor) is dict)
    if isinstance(msg, control.Decision):
        return msg.op in ("commit", "abort") and whole(msg.run) and type(msg.attempt) is str
    return type(msg.by) is str and len(msg.by) <= 100 and type(msg.release) is bool


def attempt_request(case: RequestCase) -> str | None:
    kind = REQUEST_KINDS[case.kind]
    msg, reason = control.unpack(case.data, kind)
    if msg is None:
        check(isinstance(reason, str) and bool(reason), f"no reason for a refusal: {reason!r}")
        check(not case.valid, f"a valid {case.kind} refused: {reason}")
        return bucket(reason)
    check(reason is None and type(msg) in REQUEST_MODELS[case.kind], f"{case.kind} decoded as {msg!r}")
    check(_request_fields_ok(msg), f"accepted a misshapen {msg!r}")
    if not any(isinstance(v, dict) for v in msg.__dict__.values()):  # free-form tables need not survive JSON mode
        check(control.unpack(control.pack(msg), kind) == (msg, None), f"{msg!r} does not round-trip")
    return None


# ---------------------------------------------------------------------------------------------------------------
# robot_agent.arcos.packets

def frame(pid: int, payload: bytes) -> bytes:
    """A packet's bytes with a correct checksum and any payload up to 252 bytes (N fits a byte)."""
    body = bytes([pid]) + payload
    c = P.checksum(body)
    return P.SYNC + bytes([len(body) + 2]) + body + bytes([c >> 8, c & 0xFF])


PACKET_IDS = st.one_of(st.sampled_from(sorted({*P.NAMES, P.SIP_STOPPED, P.SIP_MOVING, P.CONFIG_PACKET})),
                       st.integers(0, 255))
PAYLOADS = st.one_of(st.binary(max_size=24), st.binary(max_size=252))
RANDOM_PACKETS = st.builds(Packet, PACKET_IDS, PAYLOADS)
INT16 = st.integers(-32768, 32767)
COUNTS = ("garbage_bytes", "bad_length", "bad_checksum", "truncated")


@dataclass(frozen=True)
class StreamCase:
    chunks: tuple[bytes, ...]
    times: tuple[float, ...]  # when each chunk comes
    expire: tuple[bool, ...]  # whether the link then has nothing waiting (Receiver.expire)
    expected: tuple | None = None  # (id, payload) of every packet, in order, for a clean stream
    garbage: int = 0  # bytes of garbage in a clean stream

    @property
    def stream(self) -> bytes:
        return b"".join(self.chunks)


@st.composite
def streams(draw) -> StreamCase:
    """Frames with correct checksums, garbage, frames damaged or cut short, sync bytes with bad lengths, cut into
    chunks. A clean stream has only frames and garbage without 0xFA, no pauses: all its frames must come out."""
    clean = draw(st.booleans())
    segments, expected, garbage = [], [], 0
    kinds = ["frame", "garbage"] if clean else ["frame", "garbage", "damaged", "cut", "sync"]
    for _ in range(draw(st.integers(0, 8))):
        what = draw(st.sampled_from(kinds))
        if what == "frame":
            pid, payload = draw(PACKET_IDS), draw(PAYLOADS)
            segments.append(frame(pid, payload))
            expected.append((pid, payload))
        elif what == "garbage":
            junk = draw(st.binary(max_size=40))
            junk = junk.replace(b"\xfa", b"") if clean else junk
            segments.append(junk)
            garbage += len(junk)
        elif what == "damaged":
            data = frame(draw(PACKET_IDS), draw(PAYLOADS))
            i = draw(st.integers(2, len(data) - 1))
            segments.append(data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1:])
        elif what == "cut":
            data = frame(draw(PACKET_IDS), draw(PAYLOADS))
            segments.append(data[:draw(st.integers(0, len(data) - 1))])
        else:
            segments.append(P.SYNC + draw(st.binary(max_size=3)))
    stream = b"".join(segments)
    cuts = sorted(draw(st.lists(st.integers(0, len(stream)), max_size=6)))
    chunks = tuple(stream[a:b] for a, b in zip([0, *cuts], [*cuts, len(stream)]))
    gaps = st.just(0.01) if clean else st.one_of(st.floats(0.0, 0.3), st.sampled_from([0.0, P.STALE_PARTIAL]))
    times, t = [], 0.0
    for _ in chunks:
        t += draw(gaps)
        times.append(t)
    expire = tuple(False for _ in chunks) if clean else tuple(draw(st.lists(st.booleans(), min_size=len(chunks),
                                                                             max_size=len(chunks))))
    return StreamCase(chunks, tuple(times), expire, tuple(expected) if clean else None, garbage)


def attempt_stream(case: StreamCase) -> str | None:
    rx, out, stream = Receiver(), [], case.stream
    for chunk, now, idle in zip(case.chunks, case.times, case.expire):
        for p in rx.feed(chunk, now):
            check(isinstance(p, Packet) and 0 <= p.id <= 255, f"yielded {p!r}")
            check(frame(p.id, p.payload) in stream, f"yielded {p!r}, which is not in the stream (checksum?)")
            out.append((p.id, p.payload))
        check(len(rx.buf) <= 257, f"{len(rx.buf)} bytes held: more than a partial packet")
        if idle:
            rx.expire(now + 2 * P.STALE_PARTIAL)
    check(set(rx.counts) <= set(COUNTS) and all(v >= 0 for v in rx.counts.values()), f"counts {rx.counts}")
    if case.expected is not None:
        check(tuple(out) == case.expected, f"a clean stream gave {out!r}, sent {case.expected!r}")
        check(rx.counts["garbage_bytes"] == case.garbage and not any(rx.counts[k] for k in COUNTS[1:]),
              f"a clean stream counted {dict(rx.counts)} ({case.garbage} bytes of garbage)")
    dropped = sorted(k for k in COUNTS if rx.counts[k])
    return "dropped " + ", ".join(dropped) if dropped else None


SIPS = st.builds(Sip, x=st.integers(0, 0x7FFF), y=st.integers(0, 0x7FFF), th=INT16, left=INT16, right=INT16,
                 battery=st.integers(0, 255), stall_bumpers=st.integers(0, 0xFFFF), flags=st.integers(0, 0xFFFF),
                 rotvel=st.one_of(st.none(), INT16), moving=st.booleans(), control=INT16)


@dataclass(frozen=True)
class PacketCase:
    packet: Packet
    expected: Any = None  # what a pristine packet must decode to


@st.composite
def _sips(draw) -> PacketCase:
    sip = draw(SIPS)
    packet = sip.packet()
    if draw(st.booleans()):
        return PacketCase(packet, sip)
    return PacketCase(Packet(packet.id, draw(damaged(packet.payload))))


SIP_INPUTS = st.one_of(st.builds(PacketCase, RANDOM_PACKETS),
                       st.builds(PacketCase, st.builds(Packet, st.sampled_from([P.SIP_STOPPED, P.SIP_MOVING]),
                                                       PAYLOADS)),
                       _sips())


def attempt_sip(case: PacketCase) -> str | None:
    try:
        sip = Sip.decode(case.packet)
    except PacketError as exc:
        check(case.expected is None, f"a valid SIP refused: {exc}")
        return bucket(f"PacketError: {exc}")
    check(case.packet.id in (P.SIP_STOPPED, P.SIP_MOVING), f"packet {case.packet.id:#04x} decoded as a SIP")
    check(0 <= sip.x <= 0x7FFF and 0 <= sip.y <= 0x7FFF, f"x, y = {sip.x}, {sip.y} beyond 15 bits")
    check(all(-32768 <= v <= 32767 for v in (sip.th, sip.left, sip.right, sip.control)), f"int16 field of {sip}")
    check(0 <= sip.battery <= 255 and 0 <= sip.stall_bumpers <= 0xFFFF and 0 <= sip.flags <= 0xFFFF, f"{sip}")
    check(sip.rotvel is None or -32768 <= sip.rotvel <= 32767, f"rotvel {sip.rotvel}")
    check(sip.moving == (case.packet.id == P.SIP_MOVING), f"moving={sip.moving} from {case.packet.id:#04x}")
    check(case.expected is None or sip == case.expected, f"decoded {sip}, encoded {case.expected}")
    return None


_ASCII = st.text(st.characters(min_codepoint=1, max_codepoint=127), max_size=24)
_CONFIG_VALUES = {"s": _ASCII, "B": st.integers(0, 255), "H": st.integers(0, 0xFFFF), "h": INT16}
_RANGES = {"B": (0, 255), "H": (0, 0xFFFF), "h": (-32768, 32767)}


@st.composite
def _configs(draw) -> PacketCase:
    values = {name: draw(_CONFIG_VALUES[code]) for name, code in P.CONFIG_FIELDS}
    packet = P.config_packet(values)
    if draw(st.booleans()):
        return PacketCase(packet, values)
    return PacketCase(Packet(packet.id, draw(damaged(packet.payload))))


CONFIG_INPUTS = st.one_of(st.builds(PacketCase, RANDOM_PACKETS), _configs())


def attempt_config(case: PacketCase) -> str | None:
    config = P.decode_config(case.packet)  # no documented rejection: a short packet reads as zeros
    check(list(config) == [name for name, _ in P.CONFIG_FIELDS], f"fields {list(config)}")
    for name, code in P.CONFIG_FIELDS:
        v = config[name]
        if code == "s":
            check(type(v) is str and "\0" not in v, f"{name}={v!r}")
        else:
            lo, hi = _RANGES[code]
            check(type(v) is int and lo <= v <= hi, f"{name}={v!r}")
    check(case.expected is None or config == case.expected, f"decoded {config}, encoded {case.expected}")
    return None


@st.composite
def _identities(draw) -> PacketCase:
    names = (draw(_ASCII), draw(_ASCII), draw(_ASCII))
    packet = P.sync2_reply(*names)
    if draw(st.booleans()):
        return PacketCase(packet, tuple(s[:20] for s in names))
    return PacketCase(Packet(packet.id, draw(damaged(packet.payload))))


IDENTITY_INPUTS = st.one_of(st.builds(PacketCase, RANDOM_PACKETS), _identities())


def attempt_identity(case: PacketCase) -> str | None:
    names = P.identity(case.packet)  # no documented rejection: missing strings read as ""
    check(len(names) == 3 and all(type(s) is str and "\0" not in s for s in names), f"identity {names!r}")
    check(case.expected is None or names == case.expected, f"decoded {names!r}, encoded {case.expected!r}")
    return None


_ARGS = st.one_of(st.none(), st.integers(-P.INT_MAX, P.INT_MAX), st.sampled_from([0, 1, -1, P.INT_MAX, -P.INT_MAX]),
                  st.text(st.characters(max_codepoint=127), max_size=150))


@st.composite
def _commands(draw) -> PacketCase:
    number, arg = draw(PACKET_IDS), draw(_ARGS)
    [packet] = Receiver().feed(P.command(number, arg), 0.0)
    if draw(st.booleans()):
        return PacketCase(packet, arg)
    return PacketCase(Packet(packet.id, draw(damaged(packet.payload))))


COMMAND_INPUTS = st.one_of(st.builds(PacketCase, RANDOM_PACKETS), _commands())


def attempt_command(case: PacketCase) -> str | None:
    arg = P.command_argument(case.packet)  # no documented rejection: another form comes back as its bytes
    check(arg is None or type(arg) in (int, str, bytes), f"argument {arg!r}")
    check(type(arg) is not int or -0xFFFF <= arg <= 0xFFFF, f"argument {arg!r} beyond 16 bits")
    check(arg is not None or not case.packet.payload, "an argument lost")
    check(case.expected is None or arg == case.expected, f"decoded {arg!r}, encoded {case.expected!r}")
    return None


# ---------------------------------------------------------------------------------------------------------------
# robot_agent.arcos.server.ArcosTwin.handle, after ARIA's handshake

_INT32 = st.one_of(st.integers(-(2**31), 2**31 - 1), st.sampled_from([-(2**31), 2**31 - 1, 0]))
_TWIN_NUMBERS = st.one_of(st.sampled_from(sorted(ArcosTwin._COMMANDS)), PACKET_IDS)
_TWIN_PAYLOADS = st.one_of(
    st.just(b""),
    st.builds(lambda v: struct.pack("<BH", P.INTARG if v >= 0 else P.NINTARG, abs(v)),
              st.one_of(st.integers(-0xFFFF, 0xFFFF), st.sampled_from([0, 1, -1, 0xFFFF, -0xFFFF]))),
    st.builds(lambda s: bytes([P.STRARG, len(s) % 256]) + s, st.binary(max_size=40)),
    st.builds(lambda t, x, y, th: struct.pack("<Biii", t, x, y, th), st.integers(0, 255), _INT32, _INT32, _INT32),
    st.builds(lambda t, x, y, th: struct.pack("<Bhhh", t, x, y, th), st.integers(0, 255), INT16, INT16, INT16),
    st.binary(max_size=40))
_TWIN_STEPS = st.lists(st.tuples(st.builds(Packet, _TWIN_NUMBERS, _TWIN_PAYLOADS),
                                 st.one_of(st.floats(0.0, 0.1), st.sampled_from([0.0, 0.02, 2.5]))),
                       max_size=25)


def _connected() -> ArcosTwin:
    """A new twin after ARIA's sequence: SYNC0, SYNC1, SYNC2, OPEN(1), ENABLE(1)."""
    twin = ArcosTwin(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)), sip_cycle=0.02, watchdog=2.0, now=0.0)
    for number, arg in ((0, None), (1, None), (2, None), (P.OPEN, 1), (P.ENABLE, 1)):
        [packet] = Receiver().feed(P.command(number, arg), 0.0)
        twin.handle(packet, 0.0)
    check(twin.open and twin.enabled, "the handshake did not open a session")
    return twin


def _one_packet(data: bytes, what: str) -> Packet:
    rx = Receiver()
    got = rx.feed(data, 0.0)
    check(len(got) == 1 and not rx.buf and not rx.counts, f"{what} {data!r} is not one valid packet")
    return got[0]


def attempt_twin(steps: list[tuple[Packet, float]]) -> str | None:
    twin, now, closed = _connected(), 0.0, 0
    for packet, dt in steps:
        now += dt
        try:
            replies = twin.handle(packet, now)
        except SessionEnded:
            check(packet.id == P.CLOSE, f"SessionEnded on {packet!r}, not CLOSE")
            closed += 1
            continue
        for reply in replies:
            _one_packet(reply, f"reply to {packet!r}")
        twin.advance(now)
        for sip in twin.due(now):
            Sip.decode(_one_packet(sip, "SIP"))
        check(all(math.isfinite(v) for v in twin.odometry()), f"odometry {twin.odometry()} after {packet!r}")
    return "SessionEnded (CLOSE)" if closed else None


# ---------------------------------------------------------------------------------------------------------------
# netem.spec.parse

_UNITS = sorted(netem_spec._TIME)
_RATE_UNITS = sorted(netem_spec._RATE)
_WORDS = ["delay", "distribution", "loss", "random", "state", "gemodel", "duplicate", "reorder", "gap", "rate",
          "limit", "seed", "inorder", *netem_spec.DISTRIBUTIONS]
_NUMBER_TEXT = st.from_regex(r"-?[0-9]{0,4}\.?[0-9]{1,4}(e-?[0-9]{1,3})?", fullmatch=True)
_SPEC_TOKENS = st.one_of(
    st.sampled_from(_WORDS), _NUMBER_TEXT,
    st.builds("{}{}".format, _NUMBER_TEXT, st.sampled_from([*_UNITS, *_RATE_UNITS, "%", "MS", "Kbit", "%%", "", "m"])),
    st.sampled_from(["nan%", "inf%", "-0%", "100%", "100.0001%", "0%", "1e400%", "1e-400%", "1e999ms", "-5ms", "0s",
                     "9" * 320 + "bit", "0.4bit", "0bit", "1mbit", "-1", "0", "1", "2147483648", "1" * 30]),
    st.text(st.characters(exclude_categories=("Z", "Cc")), min_size=1, max_size=8))


def _pct(lo: float = 0.0, hi: float = 100.0) -> st.SearchStrategy:
    return st.floats(lo, hi).map(lambda x: f"{x:g}%")


def _time(positive: bool = False) -> st.SearchStrategy:
    return st.builds("{:g}{}".format, st.floats(1e-3 if positive else 0.0, 1000.0), st.sampled_from(_UNITS))


@st.composite
def valid_specs(draw) -> list[str]:
    """The words of a valid spec: each clause at most once, with what it needs (a delay for reorder, a delay and
    a jitter for a distribution, loss state's sums at most 100 %)."""
    clauses = []
    delay = draw(st.booleans())
    if delay:
        words = ["delay", draw(_time(positive=True))]
        jitter = draw(st.booleans())
        if jitter:
            words += [draw(_time(positive=True))] + ([draw(_pct())] if draw(st.booleans()) else [])
            if draw(st.booleans()):
                words += ["distribution", draw(st.sampled_from(netem_spec.DISTRIBUTIONS))]
        clauses.append(words)
    loss = draw(st.sampled_from(["", "plain", "random", "state", "gemodel"]))
    if loss in ("plain", "random"):
        clauses.append(["loss"] + ([loss] if loss == "random" else []) + [draw(_pct())]
                       + ([draw(_pct())] if draw(st.booleans()) else []))
    elif loss:
        n = draw(st.integers(1, 5 if loss == "state" else 4))
        clauses.append(["loss", loss, *(draw(_pct(0.0, 50.0)) for _ in range(n))])
    if draw(st.booleans()):
        clauses.append(["duplicate", draw(_pct())] + ([draw(_pct())] if draw(st.booleans()) else []))
    if delay and draw(st.booleans()):
        words = ["reorder", draw(_pct(1e-3))] + ([draw(_pct())] if draw(st.booleans()) else [])
        clauses.append(words + (["gap", str(draw(st.integers(1, 10**6)))] if draw(st.booleans()) else []))
    if draw(st.booleans()):
        rate = draw(st.builds("{}{}".format, st.integers(1, 10**6), st.sampled_from(_RATE_UNITS)))
        extra = draw(st.lists(st.integers(0, 1000), max_size=3))
        clauses.append(["rate", rate, *map(str, extra)])
    if draw(st.booleans()):
        clauses.append(["limit", str(draw(st.integers(1, 10**6)))])
    if draw(st.booleans()):
        clauses.append(["seed", str(draw(st.integers(-(2**63), 2**63)))])
    if draw(st.booleans()):
        clauses.append(["inorder"])
    return [w for clause in draw(st.permutations(clauses)) for w in clause]


@dataclass(frozen=True)
class SpecCase:
    text: str | None
    valid: bool = False


@st.composite
def _near_valid_spec(draw) -> SpecCase:
    words = draw(valid_specs())
    n = draw(st.integers(0, 3))
    for _ in range(n):
        op = draw(st.sampled_from(["insert", "delete", "replace", "duplicate"]))
        i = draw(st.integers(0, len(words)))
        if op == "insert" or not words:
            words.insert(i, draw(_SPEC_TOKENS))
            continue
        i = min(i, len(words) - 1)
        if op == "delete":
            del words[i]
        elif op == "replace":
            words[i] = draw(_SPEC_TOKENS)
        else:
            words.insert(i, words[i])
    space = draw(st.sampled_from([" ", "  ", "\t", "\n", " \u00a0 "]))
    return SpecCase(space.join(words), n == 0)


SPEC_INPUTS = st.one_of(
    st.builds(SpecCase, st.one_of(st.none(), st.text(max_size=40))),
    st.builds(SpecCase, st.lists(_SPEC_TOKENS, max_size=12).map(" ".join)),
    _near_valid_spec(), _near_valid_spec())


def _spec_ok(s: netem_spec.Spec) -> str | None:
    """What is wrong with a parsed spec, or None."""
    numbers = [s.delay, s.jitter, s.delay_corr, s.duplicate, s.duplicate_corr, s.reorder, s.reorder_corr, s.rate,
               *s.loss[1:]]
    if not all(type(x) is float or type(x) is int for x in numbers) or not all(math.isfinite(x) for x in numbers):
        return "a non-finite number"
    if min(s.delay, s.jitter, s.rate) < 0:
        return "a negative time or rate"
    probabilities = [s.delay_corr, s.duplicate, s.duplicate_corr, s.reorder, s.reorder_corr, *s.loss[1:]]
    if not all(0.0 <= p <= 1.0 for p in probabilities):
        return "a probability beyond [0, 1]"
    shapes = {"random": 3, "state": 6, "gemodel": 5}
    if s.loss and (s.loss[0] not in shapes or len(s.loss) != shapes[s.loss[0]]):
        return f"loss {s.loss!r}"
    if s.distribution not in netem_spec.DISTRIBUTIONS or s.limit < 1 or s.gap < 0 or s.cell_size < 0:
        return "a distribution, limit, gap or cell size out of range"
    if (s.reorder and not s.delay) or (s.distribution != "uniform" and not (s.delay and s.jitter)):
        return "reorder without delay, or a distribution without delay and jitter"
    return None


def attempt_spec(case: SpecCase) -> str | None:
    try:
        spec = netem_spec.parse(case.text)
    except netem_spec.SpecError as exc:
        check(not case.valid, f"a valid spec {case.text!r} refused: {exc}")
        return bucket("SpecError: " + str(exc).removeprefix("netem: "))
    wrong = _spec_ok(spec)
    check(wrong is None, f"{case.text!r} accepted as {spec!r}: {wrong}", f"netem: {wrong}")
    try:
        again = netem_spec.parse(spec.text())
    except netem_spec.SpecError as exc:
        raise Violation(f"{case.text!r} is written back as {spec.text()!r}, which does not parse: {exc}",
                        "netem: text() does not parse") from None
    check(_close(again, spec), f"{case.text!r} written back as {spec.text()!r} reads {again!r}, not {spec!r}")
    return None


def _meaning(s: netem_spec.Spec) -> netem_spec.Spec:
    """The spec without the correlations that change nothing (of a zero jitter or probability)."""
    return dataclasses.replace(s, delay_corr=s.delay_corr if s.jitter else 0.0,
                               duplicate_corr=s.duplicate_corr if s.duplicate else 0.0,
                               reorder_corr=s.reorder_corr if s.reorder else 0.0)


def _close(a: netem_spec.Spec, b: netem_spec.Spec) -> bool:
    """Specs that mean the same (``_meaning``) but for the 6 significant digits ``Spec.text`` writes."""
    a, b = _meaning(a), _meaning(b)

    def near(x, y):
        if isinstance(x, float) or isinstance(y, float):
            return math.isclose(x, y, rel_tol=1e-5, abs_tol=1e-12)
        return x == y

    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, tuple):
            if len(x) != len(y) or not all(near(p, q) for p, q in zip(x, y)):
                return False
        elif not near(x, y):
            return False
    return True


# ---------------------------------------------------------------------------------------------------------------
# hil.scenarios.parse

SHIPPED = {name: scenarios.read(name)[1] for name in scenarios.available()}
SHIPPED_TEXT = {name: resources.files(scenarios).joinpath(f"{name}.toml").read_text() for name in SHIPPED}
_MODEL_KEYS = {n for model in (RunDescriptor, FleetKeys, BenchmarkRun, *PLANT_MODELS.values(),
                               *REFERENCE_MODELS.values()) for n in model.model_fields}
_SCENARIO_KEYS = sorted(_MODEL_KEYS | set(default_gains("torque")) | set(default_gains("velocity"))
                        | {g for spec in PLANTS.values() for g in spec["gains"]} | THESIS_FIGURES | THESIS_KEYS
                        | {"name", "title", "source", "table", "kind", "defaults", "runs", "thesis", "model",
                           "heading_deg", "A", "B", "agents", "start", "from"})
_SCENARIO_WORDS = sorted({*MODES, *COMPENSATIONS, *CLOCKS, *SENSINGS, *get_args(Form), *PLANT_MODELS,
                          *REFERENCE_MODELS, *PLANTS, "robot", "strict-feedback", "consensus", "etac", "etsmc",
                          "auto", "hold", "literal", "shifted", "unshifted", "measured", "constant", "loss 10%",
                          "delay 100ms 10ms", "delay 1e999ms", "rate 0.4bit", "reorder 5%", "duplicate 1%"})
SCENARIO_KEYS = st.one_of(st.sampled_from(_SCENARIO_KEYS), KEYS)
# TOML's domain (64-bit integers, no null)
_TOML_SPECIAL = [v for v in SPECIAL if not isinstance(v, int) or -(2**63) <= v < 2**63]


def toml_values(wide: bool = False) -> st.SearchStrategy:
    """What tomllib gives: str, 64-bit ints, floats (NaN, infinities), bools, dates and times, lists, tables.
    ``wide`` adds what it gives beyond TOML's 64-bit integers (it does not check them) and None (no TOML)."""
    ints = st.integers(-(2**63), 2**63 - 1)
    scalars = [st.booleans(), ints, st.floats(), SMALL, SMALL, st.text(max_size=12), st.sampled_from(_SCENARIO_WORDS),
               st.dates(), st.times(), st.sampled_from(_TOML_SPECIAL).map(copy.deepcopy)]  # as in wire_values
    if wide:
        scalars += [st.integers(), st.sampled_from([10**400, -(10**400), 2**64, 2**1024]), st.none()]
    return st.recursive(st.one_of(scalars), lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.lists(st.one_of(FINITE, SMALL), min_size=1, max_size=6),
        st.dictionaries(SCENARIO_KEYS, inner, max_size=4)), max_leaves=10)


def toml_text(data: dict) -> str:
    """``data`` written as TOML (nested tables inline); NaN and infinities as TOML writes them."""
    return "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in data.items())


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml_string(key)


def _toml_string(s: str) -> str:
    return '"' + "".join(c if c.isprintable() and c not in '"\\' else f"\\U{ord(c):08x}" for c in s) + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (datetime.date, datetime.time)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return "null"  # None: not TOML


@dataclass(frozen=True)
class ScenarioCase:
    data: dict | None = None  # scenario data, or
    text: str | None = None  # TOML text
    overrides: tuple = ()
    mode: str | None = None
    zetas: tuple | None = None
    pristine: bool = False  # a shipped scenario as it is: it must load


_OVERRIDE_KEYS = st.one_of(st.sampled_from(["T", "dt", "zeta", "seed", "clock", "mode", "netem_sc", "netem_ca",
                                            "delay_sc", "gains.c2", "plant.m", "plant.v_max", "reference.radius",
                                            "initial_pose.x", "label.x", "graph.A", "leader.omega", "tau"]),
                           SCENARIO_KEYS)


@st.composite
def _scenario_options(draw, wide: bool) -> dict:
    if draw(st.integers(0, 3)):
        return {}
    values = toml_values(wide)
    return {"overrides": tuple(draw(st.lists(st.tuples(_OVERRIDE_KEYS, values), max_size=3))),
            "mode": draw(st.one_of(st.none(), st.sampled_from([*MODES, "x"]))),
            "zetas": draw(st.one_of(st.none(), st.lists(st.one_of(st.floats(), SMALL), max_size=3).map(tuple)))}


@st.composite
def _mutated_scenario(draw, wide: bool) -> ScenarioCase:
    name = draw(st.sampled_from(sorted(SHIPPED)))
    data, n = draw(mutated(SHIPPED[name], toml_values(wide), SCENARIO_KEYS, most=4,
                           special=SPECIAL if wide else _TOML_SPECIAL))
    options = draw(_scenario_options(wide))
    if draw(st.integers(0, 3)) == 0:
        return ScenarioCase(text=toml_text(data), **options)
    return ScenarioCase(data=data, pristine=n == 0 and not options, **options)


@st.composite
def _mutated_text(draw) -> ScenarioCase:
    """A shipped file's text with lines dropped, doubled or swapped, a value replaced, junk put in."""
    lines = SHIPPED_TEXT[draw(st.sampled_from(sorted(SHIPPED_TEXT)))].splitlines()
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["drop", "double", "swap", "value", "value", "junk"]))
        i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
        if op == "drop" and len(lines) > 1:
            del lines[i]
        elif op == "double":
            lines.insert(i, lines[i])
        elif op == "swap":
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "value" and " = " in lines[i]:
            lines[i] = lines[i].split(" = ")[0] + " = " + _toml_value(draw(toml_values()))
        else:
            k = draw(st.integers(0, len(lines[i])))
            lines[i] = lines[i][:k] + draw(st.text(max_size=6)) + lines[i][k:]
    return ScenarioCase(text="\n".join(lines))


def scenario_inputs(wide: bool = False) -> st.SearchStrategy:
    return st.one_of(
        st.builds(ScenarioCase, data=st.dictionaries(SCENARIO_KEYS, toml_values(wide), max_size=6)),
        st.builds(ScenarioCase, text=st.text(max_size=60)),
        _mutated_text(), _mutated_scenario(wide), _mutated_scenario(wide), _mutated_scenario(wide))


def _all_finite(*values: Any) -> bool:
    return all((type(x) is float and math.isfinite(x)) or (type(x) is int and abs(x) < 2**1023) for x in values)


def attempt_scenario(case: ScenarioCase) -> str | None:
    data = case.data
    if case.text is not None:
        try:
            data = tomllib.loads(case.text)
        except tomllib.TOMLDecodeError as exc:  # scenarios.read: ConfigError "is not valid TOML: ..."
            return bucket("ConfigError: not valid TOML: " + str(exc).split(" (at ")[0])
    try:
        sc = scenarios.parse("fuzz", data, case.overrides, case.mode, None if case.zetas is None else list(case.zetas))
    except ConfigError as exc:
        check(not case.pristine, f"a shipped scenario refused: {exc}")
        reason = re.sub(r"^fuzz: (run \d+ \(.*?\): )?", "", str(exc))
        return bucket("ConfigError: " + reason)
    check(sc.kind in (scenarios.ROBOT, scenarios.BENCHMARK, scenarios.FLEET), f"kind {sc.kind!r}")
    check(len(sc.thesis) == len(sc.runs) and all(isinstance(t, dict) for t in sc.thesis), "thesis figures")
    check(bool(sc.runs) or case.mode is not None or case.zetas is not None, "no runs")
    types = {scenarios.ROBOT: RunDescriptor, scenarios.BENCHMARK: BenchmarkRun, scenarios.FLEET: FleetRun}
    for run in sc.runs:
        check(isinstance(run, types[sc.kind]), f"a {type(run).__name__} in a {sc.kind} scenario")
        check(_all_finite(run.T, run.dt, run.zeta) and 0 < run.dt <= run.T, f"T={run.T!r}, dt={run.dt!r}")
        if isinstance(run, RunDescriptor):
            check(_all_finite(*run.initial_pose, *run.sensor_noise, *run.accel) and run.steps >= 1,
                  f"initial_pose={run.initial_pose!r}, sensor_noise, accel")
            check(run.mode == "tt" or 0 < run.zeta < 1, f"zeta={run.zeta!r}")
            for direction in ("sc", "ca"):
                wrong = _spec_ok(run.netem(direction))
                check(wrong is None, f"netem_{direction} accepted with {wrong}", f"netem: {wrong}")
        elif isinstance(run, BenchmarkRun):
            check(_all_finite(*run.x0, *run.sensor_noise, run.tau), f"x0={run.x0!r}")
        else:
            check(_all_finite(*(x for pose in run.poses for x in pose), *run.c1, *run.c2, run.kappa1, run.tau),
                  f"poses={run.poses!r}")
            wrong = _spec_ok(netem_spec.parse(run.netem))
            check(wrong is None, f"netem accepted with {wrong}", f"netem: {wrong}")
    return None


# ---------------------------------------------------------------------------------------------------------------

def decoders(wide: bool = False) -> list[Decoder]:
    """Every decoder under fuzzing; ``wide`` adds scenario data beyond TOML's domain (toml_values)."""
    return [
        Decoder("messages.decode", MESSAGE_INPUTS, attempt_message, "(None, reason)"),
        Decoder("control.unpack", REQUEST_INPUTS, attempt_request, "(None, reason)"),
        Decoder("arcos.Receiver.feed", st.one_of(streams(), streams().map(_one_chunk)), attempt_stream,
                "dropped bytes, counted (garbage_bytes, bad_length, bad_checksum, truncated)"),
        Decoder("arcos.Sip.decode", SIP_INPUTS, attempt_sip, "PacketError"),
        Decoder("arcos.decode_config", CONFIG_INPUTS, attempt_config, "none (short fields read 0 or '')"),
        Decoder("arcos.identity", IDENTITY_INPUTS, attempt_identity, "none (missing strings read '')"),
        Decoder("arcos.command_argument", COMMAND_INPUTS, attempt_command, "none (another form: its bytes)"),
        Decoder("arcos.ArcosTwin.handle", _TWIN_STEPS, attempt_twin, "SessionEnded on CLOSE"),
        Decoder("netem.parse", SPEC_INPUTS, attempt_spec, "SpecError"),
        Decoder("scenarios.parse", scenario_inputs(wide), attempt_scenario, "ConfigError (TOMLDecodeError: read's)"),
    ]


def _one_chunk(case: StreamCase) -> StreamCase:
    """The same stream as one chunk (a whole read): a clean stream must give the same packets."""
    return StreamCase((case.stream,), (case.times[-1] if case.times else 0.0,), (False,), case.expected,
                      case.garbage)


DECODERS = {d.name: d for d in decoders()}

