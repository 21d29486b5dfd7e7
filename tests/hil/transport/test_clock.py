"""When a real-time loop wakes before an instant (pure arithmetic)."""

import pytest

from hil.transport.clock import EARLY, wake_before

DT = 0.02  # [s] 50 Hz: the loop wakes EARLY (0.5 ms) before the instant


def test_a_sleep_past_the_early_wake_ends_there():
    assert wake_before(now=0.005, until=0.02, instant=0.02, dt=DT) == pytest.approx(0.02 - EARLY)


def test_something_due_before_the_early_wake_keeps_its_own_deadline():
    assert wake_before(now=0.005, until=0.008, instant=0.02, dt=DT) == 0.008


def test_once_awake_early_the_loop_sleeps_to_the_instant():
    assert wake_before(now=0.02 - EARLY, until=0.02, instant=0.02, dt=DT) == 0.02
    assert wake_before(now=0.0199, until=0.02, instant=0.02, dt=DT) == 0.02


def test_the_early_wake_is_at_most_a_twentieth_of_the_step_ahead():
    dt = 0.002  # 500 Hz: a twentieth is 0.1 ms, less than EARLY
    assert wake_before(now=0.0, until=0.002, instant=0.002, dt=dt) == pytest.approx(0.0019)
    assert wake_before(now=0.00192, until=0.002, instant=0.002, dt=dt) == 0.002
