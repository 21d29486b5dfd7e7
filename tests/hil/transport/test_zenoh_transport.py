"""The Zenoh transport over two real sessions on loopback, in one process."""

import json
import time
from collections import Counter

import pytest
import zenoh

from hil.cli.common import free_port
from hil.protocol.messages import StateMsg, TickMsg, encode
from hil.transport.zenoh_link import ZenohTransport
from netem import Channel
from tests.waiting import connected, matched, until


def _session(**endpoints):
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    for kind, eps in endpoints.items():
        conf.insert_json5(f"{kind}/endpoints", json.dumps(eps))
    return zenoh.open(conf)


@pytest.fixture
def pair():
    ep = f"tcp/127.0.0.1:{free_port()}"
    a = _session(listen=[ep])
    b = _session(connect=[ep])
    connected(a, b)
    yield a, b
    b.close()
    a.close()


def test_lockstep_delivery_uses_the_virtual_send_time_and_sequence_order(pair, caplog):
    a, b = pair
    rx = ZenohTransport(b, 5, [], {"t/state": (StateMsg, Channel("delay 100ms"))}, {"t/state/tick": "t/state"},
                        fifo="t/state")
    raw = a.declare_publisher("t/state")
    matched(raw)
    raw.put(encode(StateMsg(3, 0.04, (0.0, 0.0, 0.0), (0.0, 0.0)), 5))
    assert not rx.wait_received("t/state", 3, 0.3)  # 3 came, but 0, 1, 2 have not
    for seq in (2, 0, 1, 1):  # out of order and one duplicated, all sent at virtual time 0.04
        raw.put(encode(StateMsg(seq, 0.04, (0.0, 0.0, 0.0), (0.0, 0.0)), 5))
    raw.put(b"garbage")
    raw.put(b"garbage again")
    raw.put(encode(StateMsg(9, 0.04, (0.0, 0.0, 0.0), (0.0, 0.0)), 6))  # another run
    assert rx.wait_received("t/state", 3, 5.0)
    assert rx.poll("t/state", 0.12) == []  # due at 0.04 + 0.1
    assert [m.seq for m in rx.poll("t/state", 0.14)] == [0, 1, 2, 3]
    expected = {"not msgpack": 2, "other run": 1, "duplicate sequence number": 1}
    until(lambda: rx.poll("t/state", 1.0) == [] and rx.drops()["t/state"] == expected, what="the four drops")
    assert sum("not msgpack" in r.message for r in caplog.records) == 1  # logged once per reason
    rx.close()


def test_ticks_and_realtime_arrival(pair):
    a, b = pair
    clock_start = time.monotonic()
    rx = ZenohTransport(b, 1, [], {"t/state": (StateMsg, Channel())}, {"t/state/tick": "t/state"},
                        clock=lambda: time.monotonic() - clock_start, timed=["t/state"])
    tx = ZenohTransport(a, 1, ["t/state", "t/state/tick"], {}, clock=lambda: 0.0)  # real time: puts at once
    for key in ("t/state", "t/state/tick"):  # session a knows b's subscribers (as tx's publishers will)
        matched(a.declare_publisher(key))
    tx.publish("t/state/tick", TickMsg(3, 1), 0.0)
    tx.publish("t/state/tick", TickMsg(3, 1), 0.0)  # a duplicate
    tx.publish("t/state/tick", TickMsg(7, 2), 0.0)  # a later tick is not the one waited for
    assert not rx.wait_hand_over("t/state/tick", 3, 0.3)  # the tick is in, the message it counts is not
    tx.publish("t/state", StateMsg(0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0)), 0.0)
    assert rx.wait_hand_over("t/state/tick", 3, 5.0)
    assert not rx.wait_hand_over("t/state/tick", 4, 0.3)
    assert rx.drops()["t/state/tick"] == {"duplicate sequence number": 1}
    assert rx.wait_received("t/state", 1, 5.0)
    assert [m.seq for m in rx.poll("t/state", time.monotonic() - clock_start)] == [0]
    assert 0.0 < rx.ages["t/state"][0] < 5.0  # arrival on the receiver's clock minus the t carried
    rx.close()
    tx.close()


def _state(seq: int) -> StateMsg:
    return StateMsg(seq, 0.02 * seq, (0.0, 0.0, 0.0), (0.0, 0.0))


def test_a_lockstep_hand_over_rides_on_the_phases_last_message_or_goes_as_a_tick(pair):
    a, b = pair
    rx = ZenohTransport(b, 1, [], {"t/state": (StateMsg, Channel())}, {"t/state/tick": "t/state"}, fifo="t/state")
    tx = ZenohTransport(a, 1, ["t/state", "t/state/tick"], {})  # lockstep: no clock
    puts: list[str] = []
    raw = b.declare_subscriber("t/**", lambda sample: sample.kind == zenoh.SampleKind.PUT and puts.append(
        str(sample.key_expr)))  # not rx's waker's session-local deletes
    for key in ("t/state", "t/state/tick"):
        matched(a.declare_publisher(key))
    tx.publish("t/state", _state(0), 0.0)
    tx.publish("t/state", _state(1), 0.0)  # the held 0 goes now, plain
    tx.hand_over("t/state/tick", 0, 2)  # 1 goes with the hand-over of step 0
    assert rx.wait_hand_over("t/state/tick", 0, 5.0) and rx.wait_received("t/state", 2, 5.0)
    tx.hand_over("t/state/tick", 1, 2)  # nothing sent in step 1: a tick
    assert rx.wait_hand_over("t/state/tick", 1, 5.0)
    tx.publish("t/state", _state(2), 0.0)
    tx.hand_over("t/state/tick", 2, 4)  # the held message is not the last of the phase's four: it goes plain
    assert not rx.wait_hand_over("t/state/tick", 2, 0.3)  # it counts four messages; three came
    assert rx.wait_received("t/state", 3, 5.0)
    until(lambda: len(puts) == 5, what="the five puts")
    assert Counter(puts) == {"t/state": 3, "t/state/tick": 2}  # step 0's hand-over rode on message 1
    assert [m.seq for m in rx.poll("t/state", 1.0)] == [0, 1, 2]  # netem saw every message
    assert rx.drops() == {"t/state": {}, "t/state/tick": {}}
    raw.undeclare()
    rx.close()
    tx.close()


def test_a_folded_hand_over_is_taken_once_and_only_on_the_key_that_carries_them(pair):
    a, b = pair
    rx = ZenohTransport(b, 1, [], {"t/state": (StateMsg, Channel()), "t/other": (StateMsg, Channel())},
                        {"t/state/tick": "t/state"}, fifo="t/state")  # t/other: through the inbox
    raw, other = a.declare_publisher("t/state"), a.declare_publisher("t/other")
    matched(raw)
    matched(other)
    raw.put(encode(_state(0), 1, tick=3))
    raw.put(encode(_state(1), 1, tick=3))  # a second hand-over of step 3
    other.put(encode(_state(0), 1, tick=4))  # a key that carries none: the tick is an extra field
    assert rx.wait_hand_over("t/state/tick", 3, 5.0)
    until(lambda: rx.take_all() or (rx.drops()["t/other"] and rx.drops()["t/state/tick"]), what="the two drops")
    assert rx.drops() == {"t/state": {}, "t/other": {"missing or extra field": 1},
                          "t/state/tick": {"duplicate sequence number": 1}}
    assert rx.wait_received("t/state", 2, 5.0)  # both messages on the right key are valid
    assert rx.poll("t/other", 1.0) == []  # the misplaced one never reaches the agent
    rx.close()


def test_messages_go_through_the_netem_of_their_version_and_drops_count_per_phase(pair):
    a, b = pair
    rx = ZenohTransport(b, 5, [], {"t/state": (StateMsg, Channel())})
    raw = a.declare_publisher("t/state")
    matched(raw)
    raw.put(b"junk")
    raw.put(encode(StateMsg(0, 0.0, (0.0,) * 3, (0.0,) * 2, cfg=2), 5))  # version 2 is not known yet
    until(lambda: rx.take_all() or sum(rx.drops()["t/state"].values()) == 2, what="the two drops")
    rx.channels["t/state"].add(2, Channel("delay 100ms"))
    rx.mark_phase()
    raw.put(encode(StateMsg(1, 0.02, (0.0,) * 3, (0.0,) * 2, cfg=2), 5))
    raw.put(encode(StateMsg(2, 0.02, (0.0,) * 3, (0.0,) * 2, cfg=1), 5))
    raw.put(b"\x00")
    until(lambda: rx.take_all() or rx.phase_drops("t/state")[1], what="the third drop")
    assert [m.seq for m in rx.poll("t/state", 0.02)] == [2]  # version 1: no delay
    assert [m.seq for m in rx.poll("t/state", 0.12)] == [1]  # version 2: 100 ms
    first, second = rx.phase_drops("t/state")
    assert first == {"not msgpack": 1, "unknown configuration version": 1} and second == {"not a map": 1}
    rx.close()
    raw.undeclare()


def test_a_fifo_wait_ends_by_its_waker_and_strays_under_its_key_are_counted(pair):
    a, b = pair
    rx = ZenohTransport(b, 1, [], {"t/state": (StateMsg, Channel())}, fifo="t/state")  # lockstep
    raw, stray, wake = (a.declare_publisher(k) for k in ("t/state", "t/state/x", "t/state/wake"))
    for publisher in (raw, stray, wake):
        matched(publisher)
    t0 = time.monotonic()
    assert not rx.wait_received("t/state", 1, 0.3)  # nothing comes: the waker ends the wait
    assert 0.3 <= time.monotonic() - t0 < 3.0
    stray.put(encode(_state(0), 1))  # under the FIFO's key, but not a key it takes
    wake.delete()  # a remote delete where the waker's go, without its token: no wake-up
    raw.delete()  # a remote delete on the channel key: a payload, and not msgpack
    raw.put(encode(_state(0), 1))
    assert rx.wait_received("t/state", 1, 5.0)
    until(lambda: rx.take_all() or sum(rx.drops()["t/state"].values()) == 3, what="the three drops")
    assert rx.drops()["t/state"] == {"unexpected key": 2, "not msgpack": 1}
    rx.close()


def test_a_realtime_fifo_stamps_arrivals_on_the_clock_and_its_timed_wait_ends_by_the_waker(pair):
    a, b = pair
    clock_start = time.monotonic()
    rx = ZenohTransport(b, 1, [], {"t/state": (StateMsg, Channel("delay 50ms"))},
                        clock=lambda: time.monotonic() - clock_start, timed=["t/state"], fifo="t/state")
    raw = a.declare_publisher("t/state")
    matched(raw)
    t0 = time.monotonic()
    rx.wait(0.3)  # nothing comes: the waker ends the wait
    assert 0.3 <= time.monotonic() - t0 < 3.0 and rx.peek("t/state") is None
    raw.put(encode(_state(0), 1))  # t = 0 carried
    until(lambda: rx.peek("t/state") is not None, what="the state")
    send, msg, arrival = rx.peek("t/state")
    assert msg.seq == 0 and send == pytest.approx(arrival + 0.05)  # netem's delay from the arrival
    assert 0.3 <= arrival <= time.monotonic() - clock_start  # on the receiver's clock, when taken
    assert rx.ages["t/state"] == [arrival]
    stray = a.declare_publisher("t/state/x")  # under the key: only a FIFO on its subtree sees it
    matched(stray)
    stray.put(encode(_state(1), 1))
    until(lambda: rx.take_all() or rx.drops()["t/state"] == {"unexpected key": 1}, what="the stray's drop")
    rx.close()


def test_a_fifo_takes_only_its_key_and_its_tick_key(pair):
    _, b = pair
    state = {"t/state": (StateMsg, Channel())}
    for kwargs, match in (({"ticks": {"t/tick": "t/state"}}, "not under its channel key"),
                          ({"beats": ["t/state/beat"]}, "lies under the FIFO's key"),
                          ({"fifo": "t/other"}, "not a received channel key")):
        with pytest.raises(ValueError, match=match):
            ZenohTransport(b, 1, [], state, **{"fifo": "t/state", **kwargs})
