"""The transport seam in memory (hil.transport.base): each key's netem per configuration version."""

from hil.protocol.messages import StateMsg, encode
from hil.transport import InMemoryTransport, PhasedChannel, wire_size
from netem import Channel


def _state(seq, t, cfg=1):
    return StateMsg(seq, t, (0.0, 0.0, 0.0), (0.0, 0.0), cfg=cfg)


def test_a_message_goes_through_the_channel_of_its_version_and_all_come_out_by_sequence_number():
    channel = PhasedChannel(Channel())
    channel.add(2, Channel("delay 100ms"))
    assert channel.offer(_state(0, 0.0, cfg=2), 0.0) and channel.offer(_state(1, 0.02, cfg=1), 0.02)
    assert channel.next_delivery() == 0.02
    assert [m.seq for m in channel.due(0.05)] == [1]  # version 1 has no delay, version 2 has 100 ms
    assert [m.seq for m in channel.due(0.1)] == [0]
    assert channel.stats()["delivered"] == 2 and channel.stats([2])["delay_ms"]["max"] == 100.0


def test_due_messages_of_two_versions_are_merged_by_sequence_number():
    channel = PhasedChannel(Channel("delay 10ms"))
    channel.add(2, Channel())
    channel.offer(_state(0, 0.0, cfg=1), 0.0)
    channel.offer(_state(1, 0.005, cfg=2), 0.005)
    assert [m.seq for m in channel.due(0.02)] == [0, 1]


def test_an_unknown_version_is_refused_and_the_first_version_is_never_discarded():
    channel = PhasedChannel(Channel())
    assert not channel.offer(_state(0, 0.0, cfg=3), 0.0)
    channel.discard(1)
    assert channel.offer(_state(0, 0.0), 0.0)  # the last version stays
    channel.add(2, Channel())
    channel.discard(2)
    assert list(channel.versions) == [1]


def test_in_memory_transport_polls_what_is_due_and_rate_charges_the_wire_size():
    transport = InMemoryTransport({"k": Channel("rate 8kbit")})
    msg = _state(0, 0.0)
    transport.publish("k", msg, 0.0)
    size = wire_size(msg)
    assert size == len(encode(msg, 0))
    assert transport.poll("k", 0.0) == []
    assert transport.poll("k", size * 8 / 8000 + 1e-9) == [msg]  # serialised at 8 kbit/s
