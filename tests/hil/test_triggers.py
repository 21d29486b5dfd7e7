import math

import pytest

from hil.control.backstepping import LawOutput, TrackingErrors
from hil.models import TorqueRobot
from hil.references import Line, RefSample
from hil.triggers import Estimates, LyapunovTrigger, StateErrorTrigger, TrackingErrorHoldTrigger

C1, C2 = (0.4, 0.4, 4.0), (2.0, 2.0)


def _out(z1, z2, z2g):
    return LawOutput((0.0, 0.0), TrackingErrors(z1, z2, (0.0, 0.0), (0.0, 0.0, 0.0)), z2g)


def test_lyapunov_trigger_by_hand():
    # W = 0.4*1 + 2*0.25 = 0.9; |Z2^T G|^2 = 1; J0 = 1 - 2*0.8*0.9 = -0.44
    out = _out((1.0, 0.0, 0.0), (0.5, 0.0), (1.0, 0.0))
    trig = LyapunovTrigger(0.8, C1, C2)
    d = trig.evaluate((0.6, 0.0), out)
    assert d.j0 == pytest.approx(-0.44) and d.j == pytest.approx(0.36 - 0.44) and not d.fire
    assert trig.evaluate((0.7, 0.0), out).fire  # 0.49 - 0.44 > 0


def test_error_free_part_of_j_can_fire_alone():
    # ERRATA: |Z2^T G-hat|^2 > 2 zeta W fires whatever the error
    d = LyapunovTrigger(0.4, C1, C2).evaluate((0.0, 0.0), _out((0.0, 0.0, 0.0), (1.0, 0.0), (2.5, 0.0)))
    assert d.j0 == pytest.approx(6.25 - 0.8 * 2.0) and d.fire


REF = Line((0.0, 0.0), 0.0, 0.5)


def test_hold_trigger_thresholds_by_hand():
    trig = TrackingErrorHoldTrigger(0.8, C1, C2)
    ref = REF.sample(0.0)  # q_r = 0, q_r-dot = (0.5, 0, 0)
    err = trig.errors((0.1, 0.0, 0.0), (0.0, 0.0), ref)
    # Z1 = (0.1, 0, 0); a = C1 Z1 - q_r-dot = (-0.46, 0, 0); alpha1 = (0.46, 0); Z2 = (-0.46, 0)
    assert err.z1 == pytest.approx((0.1, 0, 0)) and err.alpha1 == pytest.approx((0.46, 0.0))
    assert trig.position_bound(err) == pytest.approx(4.0 / (4.0 + 0.46) * 0.8 * 0.1)
    assert trig.velocity_bound(err, Estimates(2.0, 0.0)) == pytest.approx(
        2.0 / (2.0 + 0.1 + 1.0 * 2.0 * 0.46 + 1.0) * 0.8 * 0.46)


def test_hold_trigger_fires_first_then_on_a_change_of_the_tracking_error():
    trig = TrackingErrorHoldTrigger(0.8, C1, C2)
    ref, est = REF.sample(0.0), Estimates(1.0, 1.0)
    assert trig.fires((0.1, 0.0, 0.0), (0.0, 0.0), ref, est, (0, 0))
    assert not trig.fires((0.1, 0.0, 0.0), (0.0, 0.0), ref, est, (0, 0))
    # the robot moves with the reference: the tracking error is unchanged, no event
    assert not trig.fires((0.6, 0.0, 0.0), (0.0, 0.0), REF.sample(1.0), est, (0, 0))
    assert not trig.fires((0.3, 0.0, 0.0), (0.0, 0.0), ref, est, (0, 0))  # e1 = 0.2 <= 0.219
    assert trig.fires((0.5, 0.0, 0.0), (0.0, 0.0), ref, est, (0, 0))  # e1 = 0.4 > 0.372


def test_literal_trigger_fires_on_the_robots_own_motion():
    trig = StateErrorTrigger(0.8, C1, C2)
    est = Estimates(1.0, 1.0)
    assert trig.fires((0.1, 0.0, 0.0), (0.5, 0.0), REF.sample(0.0), est, (0, 0))
    # same tracking error one second later, but the state moved by 0.5 m: e_q = q - q(t_k) fires
    assert trig.fires((0.6, 0.0, 0.0), (0.5, 0.0), REF.sample(1.0), est, (0, 0))


def test_literal_torque_trigger_uses_4_52():
    trig = StateErrorTrigger(0.8, C1, C2, phi=TorqueRobot.phi)
    ref, est = REF.sample(0.0), Estimates(1.0, 2.0)
    trig.fires((0.1, 0.0, 0.0), (0.0, 0.0), ref, est, (1.0, 0.0))
    err = trig.errors((0.1, 0.0, 0.0), (0.0, 0.0), ref)
    z2 = math.hypot(*err.z2)
    gamma = 2 * 2.0 * 1.0 + 1.0 * (0.0 + 0.0)
    expected = 2.0 * 0.8 * z2 ** 2 / ((2.0 + 0.1 + 1.0 * z2 + 1.0) * z2 + gamma)
    assert trig._gamma_bound(err, est, (0.0, 0.0), (0.0, 0.0), (1.0, 0.0)) == pytest.approx(expected)
