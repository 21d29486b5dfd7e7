from dataclasses import dataclass

import pytest

from netem import Channel


@dataclass
class M:
    seq: int


def test_constant_delay_delivers_at_the_first_sample_at_or_after_arrival_plus_delay():
    ch = Channel(delay=0.1)
    ch.offer(M(0), 0.0)
    assert ch.due(0.08) == []
    assert [m.seq for m in ch.due(5 * 0.02)] == [0]  # 0.1 despite 5 * 0.02 != 0.1 in floating point
    assert ch.stats()["offered"] == ch.stats()["delivered"] == 1


def test_due_messages_come_out_by_sequence_number():
    ch = Channel()
    for seq in (3, 1, 2):
        ch.offer(M(seq), 0.0)
    assert [m.seq for m in ch.due(0.0)] == [1, 2, 3]


def test_negative_delay_is_refused():
    with pytest.raises(ValueError, match="delay"):
        Channel(delay=-0.1)
