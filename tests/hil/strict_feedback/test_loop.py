"""The event-triggered loop: only events' commands go out, each reaching the plant tau later."""

import pytest

from hil.control.sampling import delay_steps
from hil.strict_feedback.loop import Decision, simulate


class _Counting:
    """Commands k at step k, an event every 5 steps."""

    dt = 0.01

    def step(self, k, t, x):
        return Decision((float(k),), k % 5 == 0, k % 5 == 0)


def _integrator(t, x, u):
    return (u[0],)


def test_only_events_go_out_and_each_arrives_tau_later():
    r = simulate(_integrator, _Counting(), (0.0,), T=0.12, dt=0.01, tau=0.03)
    assert r.events == [0, 5, 10] and r.iet() == (0.05, 0.05, 0.05)
    # the command of step 0 arrives at step 3, that of step 5 at 8; nothing before step 3
    assert [u[0] for u in r.u] == [0.0] * 3 + [0.0] * 5 + [5.0] * 4
    assert r.final == pytest.approx((0.04 * 5.0,)) and not r.diverged  # held 5.0 over steps 8-11


def test_a_state_beyond_the_bound_ends_the_run_as_diverged():
    r = simulate(lambda t, x, u: (10.0 * x[0],), _Counting(), (1.0,), T=10.0, dt=0.01, bound=100.0)
    assert r.diverged and len(r.t) < 100 and abs(r.final[0]) > 100.0


def test_delays_are_whole_samples_and_the_scheme_samples_at_the_loop_s_rate():
    assert delay_steps(0.3, 0.001) == 300 and delay_steps(0.0, 0.02) == 0
    with pytest.raises(ValueError, match="tau=0.0105"):
        delay_steps(0.0105, 0.001)
    with pytest.raises(ValueError, match="samples every 0.01 s, the loop every 0.02 s"):
        simulate(_integrator, _Counting(), (0.0,), T=0.1, dt=0.02)


class _SendsEveryOther:
    """An event at step 0 only; a command k sent at every odd step."""

    def step(self, k, t, x):
        return Decision((float(k),), k == 0, k % 2 == 1)


def test_events_and_sends_are_recorded_apart_and_only_sent_commands_reach_the_plant():
    r = simulate(_integrator, _SendsEveryOther(), (0.0,), T=0.06, dt=0.01, tau=0.01)
    assert r.events == [0] and r.sent == [1, 3, 5]
    assert [u[0] for u in r.u] == [0.0, 0.0, 1.0, 1.0, 3.0, 3.0]
