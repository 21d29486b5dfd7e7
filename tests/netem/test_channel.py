"""netem's semantics, checked statistically with fixed seeds."""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from netem import Channel


@dataclass
class M:
    seq: int


def _run(spec, n, period=0.001, seed=1, size=0):
    """Offer n messages every ``period`` s; return (delivered (seq, time) in delivery order, channel)."""
    ch = Channel(spec, seed)
    out = []
    for i in range(n):
        t = i * period
        ch.offer(M(i), t, size)
        out += [(m.seq, t) for m in ch.due(t)]
    out += [(m.seq, math.inf) for m in ch.due(math.inf)]
    return out, ch


def test_constant_delay_delivers_at_the_first_step_at_or_after_arrival_plus_delay():
    ch = Channel("delay 100ms")
    ch.offer(M(0), 0.0)
    assert ch.due(0.08) == []
    assert [m.seq for m in ch.due(5 * 0.02)] == [0]  # 0.1 although 5 * 0.02 != 0.1 in floating point
    assert ch.stats()["delay_ms"]["mean"] == pytest.approx(100.0)


def test_due_messages_come_out_by_sequence_number():
    ch = Channel()
    for seq in (3, 1, 2):
        ch.offer(M(seq), 0.0)
    assert [m.seq for m in ch.due(0.0)] == [1, 2, 3]


def test_random_loss_10_percent():
    out, ch = _run("loss 10%", 20000)
    assert ch.dropped["loss"] / 20000 == pytest.approx(0.10, abs=0.01)
    assert len(out) + ch.dropped["loss"] == 20000


def _losses(spec, n=10**6):
    ch = Channel(spec, 3)
    lost = np.fromiter((ch._loss() for _ in range(n)), dtype=bool, count=n)
    starts = np.count_nonzero(lost[1:] & ~lost[:-1]) + int(lost[0])
    return lost.mean(), lost.sum() / starts


def _stationary(P):
    w, v = np.linalg.eig(P.T)
    pi = np.real(v[:, np.argmin(abs(w - 1))])
    return pi / pi.sum()


def test_gilbert_elliott_gives_its_stationary_loss_and_mean_burst():
    p, r, one_h, one_k = 0.02, 0.25, 0.8, 0.01
    loss, burst = _losses(f"loss gemodel {p * 100}% {r * 100}% {one_h * 100}% {one_k * 100}%")
    P = np.array([[1 - p, p], [r, 1 - r]])  # states good, bad
    lose = np.array([one_k, one_h])
    pi = _stationary(P)
    p_loss = pi @ lose
    p_start = sum(pi[s] * (1 - lose[s]) * P[s, s2] * lose[s2] for s in range(2) for s2 in range(2))
    assert loss == pytest.approx(p_loss, rel=0.05) and burst == pytest.approx(p_loss / p_start, rel=0.05)


def test_four_state_markov_gives_its_stationary_loss_and_mean_burst():
    p13, p31, p32, p23, p14 = 0.01, 0.3, 0.2, 0.4, 0.005
    loss, burst = _losses(f"loss state {p13 * 100}% {p31 * 100}% {p32 * 100}% {p23 * 100}% {p14 * 100}%")
    P = np.array([[1 - p13 - p14, 0, p13, p14], [0, 1 - p23, p23, 0],
                  [p31, p32, 1 - p31 - p32, 0], [1, 0, 0, 0]])
    pi = _stationary(P)
    p_loss = pi[2] + pi[3]
    p_start = pi[0] * (p13 + p14) + pi[1] * p23
    assert loss == pytest.approx(p_loss, rel=0.05) and burst == pytest.approx(p_loss / p_start, rel=0.05)


def test_gemodel_with_p_alone_is_bernoulli():
    loss, burst = _losses("loss gemodel 5%", 200000)
    assert loss == pytest.approx(0.05, rel=0.05) and burst == pytest.approx(1 / 0.95, rel=0.05)


def test_normal_jitter_mean_and_std():
    _, ch = _run("delay 100ms 10ms distribution normal", 20000)
    d = np.array(ch.delays)
    assert d.mean() == pytest.approx(0.100, rel=0.03) and d.std() == pytest.approx(0.010, rel=0.03)


def test_uniform_jitter_stays_within_its_bounds_and_reorders():
    _out, ch = _run("delay 30ms 15ms", 20000)
    d = np.array(ch.delays)
    assert d.min() >= 0.015 - 1e-12 and d.max() <= 0.045 + 1e-12
    assert d.std() == pytest.approx(0.015 / math.sqrt(3), rel=0.03)
    assert ch.reordered > 0  # later messages overtook earlier ones, as netem's tfifo lets them


@pytest.mark.parametrize("spec", ["delay 30ms", "delay 30ms 15ms rate 10mbit", "delay 30ms 15ms inorder"])
def test_order_is_preserved_without_jitter_or_with_rate_or_inorder(spec):
    out, ch = _run(spec, 5000, size=100)
    seqs = [seq for seq, _ in out]
    assert ch.reordered == 0 and seqs == sorted(seqs) == list(range(5000))


def test_reorder_100_percent_gap_5_is_netems_deterministic_pattern():
    ch = Channel("delay 10ms reorder 100% gap 5")
    for i in range(20):
        ch.offer(M(i), 0.0)
    assert [m.seq for m in ch.due(0.0)] == [4, 9, 14, 19]  # every 5th is sent at once ...
    assert [m.seq for m in ch.due(0.010)] == [i for i in range(20) if i % 5 != 4]  # ... the rest after 10 ms
    assert ch.sent_at_once == 4 and ch.reordered == 16  # the loop sees 16 behind seq 19


def test_duplicate_5_percent():
    out, ch = _run("duplicate 5%", 20000)
    assert ch.duplicated / 20000 == pytest.approx(0.05, abs=0.01)
    assert len(out) == 20000 + ch.duplicated


def test_rate_serialises_by_size_and_queues_back_to_back_messages():
    ch = Channel("rate 1mbit")
    for i in range(3):
        ch.offer(M(i), 0.0, 125)  # 125 B = 1000 bit = 1 ms at 1 Mbit/s, all at once
    assert sorted(t for t, *_ in ch._queue) == pytest.approx([0.001, 0.002, 0.003])
    ch.offer(M(3), 0.010, 250)  # after the queue drained: 2 ms of its own
    assert max(t for t, *_ in ch._queue) == pytest.approx(0.012)
    cells = Channel("rate 1mbit 10 50 6")  # (125 + 10) B -> 3 cells of 56 B = 168 B
    cells.offer(M(0), 0.0, 125)
    assert cells._queue[0][0] == pytest.approx(168 * 8 / 1e6)


def test_limit_drops_when_the_queue_is_full():
    ch = Channel("delay 1s limit 10")
    for i in range(15):
        ch.offer(M(i), 0.0)
    assert ch.dropped["limit"] == 5 and len(ch.due(2.0)) == 10


def test_the_same_seed_gives_the_same_decisions_and_another_seed_others():
    spec = "delay 20ms 5ms 25% loss gemodel 5% 30% duplicate 2% reorder 10% 0%"
    a, _ = _run(spec, 5000, seed=11)
    b, _ = _run(spec, 5000, seed=11)
    c, _ = _run(spec, 5000, seed=12)
    assert a == b and a != c
    d, _ = _run(spec + " seed 5", 5000, seed=11)
    e, _ = _run(spec + " seed 5", 5000, seed=99)
    assert d == e  # the spec's own seed wins


def test_a_live_change_applies_to_new_messages_only():
    ch = Channel("delay 100ms")
    ch.offer(M(0), 0.0)
    ch.set_spec("delay 10ms")
    ch.offer(M(1), 0.0)
    assert [m.seq for m in ch.due(0.05)] == [1] and [m.seq for m in ch.due(0.1)] == [0]


@pytest.mark.parametrize("shape", ["pareto", "paretonormal"])
def test_pareto_shapes_have_the_delay_as_mean_and_jitter_as_spread(shape):
    _, ch = _run(f"delay 100ms 10ms distribution {shape}", 50000)
    d = np.array(ch.delays)
    assert d.mean() == pytest.approx(0.100, rel=0.01) and d.std() == pytest.approx(0.010, rel=0.15)
    assert d.min() >= 0.0 and np.median(d) < d.mean()  # skewed to the right


def test_delay_correlation_makes_successive_delays_alike():
    from netem.impairments import Delay, stream

    def lag1(rho):
        d = Delay(0.1, 0.01, rho, "uniform", stream(1, "delay"))
        x = np.array([d.sample() for _ in range(20000)])  # in arrival order
        return np.corrcoef(x[:-1], x[1:])[0, 1]

    assert abs(lag1(0.0)) < 0.03 and lag1(0.75) > 0.5


def test_rate_after_a_delay_queues_behind_the_message_ahead():
    ch = Channel("delay 10ms rate 1mbit")
    ch.offer(M(0), 0.0, 125)   # 10 ms + 1 ms
    ch.offer(M(1), 0.0005, 125)  # behind it: 0.011 + 1 ms, not 0.0105 + 1 ms
    assert sorted(t for t, *_ in ch._queue) == pytest.approx([0.011, 0.012])


def test_a_live_change_to_rate_queues_behind_what_is_in_flight():
    ch = Channel("delay 50ms 40ms", 4)
    for i in range(10):
        ch.offer(M(i), 0.0)
    latest = max(t for t, *_ in ch._queue)
    ch.set_spec("rate 1mbit")
    ch.offer(M(10), 0.001, 125)
    assert max(t for t, *_ in ch._queue) == pytest.approx(latest + 0.001)


def test_the_two_directions_of_a_run_never_share_decisions():
    a, b = Channel("loss 50% seed 5", 0, "sc"), Channel("loss 50% seed 5", 0, "ca")
    for i in range(200):
        a.offer(M(i), 0.0)
        b.offer(M(i), 0.0)
    assert [m.seq for m in a.due(1.0)] != [m.seq for m in b.due(1.0)]


def test_a_duplicate_faces_loss_again_as_in_netem():
    _, ch = _run("duplicate 50% loss 50%", 20000)
    # original: lost unless duplicated (copies = 1 + dup - loss); the copy is lost again with 50 %
    assert ch.duplicated / 20000 == pytest.approx(0.25, abs=0.02)
    assert ch.dropped["loss"] / 20000 == pytest.approx(0.25 + 0.125, abs=0.02)
