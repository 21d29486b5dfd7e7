"""How the real-time loops wait: where they spin and where they sleep (pure arithmetic)."""

import math

import pytest

from hil.transport.clock import SPIN, spin_plan

DT = 0.02  # [s] 50 Hz: the window is SPIN (0.5 ms)


def test_a_wait_in_the_middle_of_a_step_sleeps_and_ends_where_the_last_stretch_begins():
    timeout, spin = spin_plan(now=0.005, until=0.02, end=0.02, dt=DT)
    assert spin == 0.0
    assert timeout == pytest.approx(0.02 - SPIN - 0.005)


def test_a_wait_for_something_due_before_the_last_stretch_keeps_its_own_deadline():
    assert spin_plan(now=0.005, until=0.008, end=0.02, dt=DT) == pytest.approx((0.003, 0.0))


def test_the_last_stretch_before_a_steps_end_is_spun_all_the_way():
    timeout, spin = spin_plan(now=0.0198, until=0.02, end=0.02, dt=DT)
    assert timeout == spin == pytest.approx(0.0002)


def test_the_first_stretch_of_a_step_is_spun_then_the_wait_sleeps():
    timeout, spin = spin_plan(now=0.0001, until=0.02, end=0.02, dt=DT, start=0.0)
    assert spin == pytest.approx(SPIN - 0.0001)
    assert timeout == pytest.approx(0.02 - SPIN - 0.0001)
    assert spin_plan(now=0.001, until=0.02, end=0.02, dt=DT, start=0.0)[1] == 0.0  # past the first stretch


def test_without_a_start_only_the_end_is_spun():
    assert spin_plan(now=0.0001, until=0.02, end=0.02, dt=DT)[1] == 0.0
    assert spin_plan(now=0.0001, until=0.02, end=0.02, dt=DT, start=-math.inf)[1] == 0.0


def test_the_window_is_at_most_a_twentieth_of_the_step():
    dt = 0.002  # 500 Hz: a twentieth is 0.1 ms, less than SPIN
    assert spin_plan(now=0.00192, until=0.002, end=0.002, dt=dt) == pytest.approx((0.00008, 0.00008))
    assert spin_plan(now=0.0018, until=0.002, end=0.002, dt=dt) == pytest.approx((0.0001, 0.0))
