import math
import struct

import msgpack
import pytest

from hil.protocol.messages import (
    AgentStatesMsg,
    CommandMsg,
    HeartbeatMsg,
    StateMsg,
    TickMsg,
    decode,
    decode_folded,
    encode,
)

STATE = StateMsg(3, 0.06, (1.0, 2.0, 0.5), (0.1, 0.2))
CMD = CommandMsg(7, 0.1, (0.3, -0.1), 2.5, 3.5, (0.2, 0.1))


AGENT = AgentStatesMsg(5, struct.pack("<18d", 1.0, -2.0, 0.3, 0.5, 0.1, 0.2, 0.0, -0.1, 0.05, *range(9)))


@pytest.mark.parametrize("msg", [STATE, CMD, TickMsg(4, 9), HeartbeatMsg(2),
                                 StateMsg(1, 0.0, (0.0,) * 3, (0.0,) * 2, cfg=3),
                                 AGENT])
def test_round_trip(msg):
    assert decode(encode(msg, 11), type(msg), 11) == (msg, None)


def _map(**changes):
    return msgpack.packb({**msgpack.unpackb(encode(STATE, 11)), **changes})


@pytest.mark.parametrize("data, reason", [
    (b"\xc1", "not msgpack"),
    (msgpack.packb([1, 2]), "not a map"),
    (_map(v=2), "schema version"),
    (encode(CMD, 11), "wrong type"),
    (encode(STATE, 12), "other run"),
    (_map(extra=1), "missing or extra field"),
    (_map(q=[1.0, math.nan, 0.0]), "non-finite number"),
    (_map(nu=[math.inf, 0.0]), "non-finite number"),
    (_map(q=[1.0, 2.0]), "misshapen field"),
    (_map(q="abc"), "misshapen field"),
    (_map(seq=-1), "sequence number"),
    (_map(seq=1.5), "sequence number"),
    (_map(hold=math.nan), "non-finite number"),
    (_map(cmd_seq="x"), "misshapen field"),
    (_map(cmd_seq=-2), "misshapen field"),
    (_map(cfg=0), "misshapen field"),
    (_map(cfg=1.0), "misshapen field"),
])
def test_bad_payloads_are_refused_with_a_reason(data, reason):
    assert decode(data, StateMsg, 11) == (None, reason)


def test_a_command_with_a_bad_state_seq_is_refused():
    data = msgpack.packb({**msgpack.unpackb(encode(CMD, 11)), "state_seq": 1.5})
    assert decode(data, CommandMsg, 11) == (None, "misshapen field")


@pytest.mark.parametrize("change, reason", [
    ({"states": struct.pack("<8d", *range(8))}, "misshapen field"),  # not a whole agent's 9 numbers
    ({"states": b""}, "misshapen field"),
    ({"states": struct.pack("<9d", 0.0, math.nan, *range(7))}, "non-finite number"),
    ({"states": [0.0] * 9}, "misshapen field"),
    ({"states": "fast"}, "misshapen field"),
    ({"seq": -3}, "sequence number"),
    ({"extra": 1}, "missing or extra field"),
])
def test_bad_agents_states_are_refused_with_a_reason(change, reason):
    data = msgpack.packb({**msgpack.unpackb(encode(AGENT, 2)), **change})
    assert decode(data, AgentStatesMsg, 2) == (None, reason)


def test_a_hand_over_folded_into_a_channel_message_comes_back_with_it():
    assert decode_folded(encode(STATE, 11, tick=4), StateMsg, 11) == (STATE, None, 4)
    assert decode_folded(encode(CMD, 11, tick=0), CommandMsg, 11) == (CMD, None, 0)
    assert decode_folded(encode(STATE, 11), StateMsg, 11) == (STATE, None, None)  # the wire form before folding
    assert decode(encode(STATE, 11, tick=4), StateMsg, 11) == (STATE, None)


@pytest.mark.parametrize("data, kind, reason", [
    (_map(tick=-1), StateMsg, "misshapen field"),
    (_map(tick=None), StateMsg, "misshapen field"),
    (msgpack.packb({**msgpack.unpackb(encode(TickMsg(4, 9), 11)), "tick": None}), TickMsg, "missing or extra field"),
    (_map(tick=1.5), StateMsg, "misshapen field"),
    (_map(tick=True), StateMsg, "misshapen field"),
    (msgpack.packb({**msgpack.unpackb(encode(TickMsg(4, 9), 11)), "tick": 4}), TickMsg, "missing or extra field"),
    (msgpack.packb({**msgpack.unpackb(encode(HeartbeatMsg(2), 11)), "tick": 4}), HeartbeatMsg,
     "missing or extra field"),
])
def test_a_bad_or_misplaced_hand_over_is_refused(data, kind, reason):
    assert decode_folded(data, kind, 11) == (None, reason, None)
