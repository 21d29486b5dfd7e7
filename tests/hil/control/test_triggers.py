import math

import pytest

from hil.control.backstepping import LawOutput, TrackingErrors
from hil.control.models import TorqueRobot
from hil.control.references import Line
from hil.control.triggers import Estimates, LyapunovTrigger, StateErrorTrigger, TrackingErrorHoldTrigger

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
EST = Estimates(theta_norm=2.0, g_norm=1.5, alpha1=(0.46, 0.0))


def test_sensor_errors_use_the_controllers_alpha1():
    err = TrackingErrorHoldTrigger(0.8, C1, C2).errors((0.1, 0.0, 0.0), (0.2, 0.1), REF.sample(0.0), EST)
    assert err.z1 == pytest.approx((0.1, 0.0, 0.0))
    assert err.z2 == pytest.approx((0.2 - 0.46, 0.1)) and err.alpha1_norm == pytest.approx(0.46)


def test_sensor_thresholds_by_hand():
    trig = TrackingErrorHoldTrigger(0.8, C1, C2)
    err = trig.errors((0.1, 0.0, 0.0), (0.0, 0.0), REF.sample(0.0), EST)  # Z1 = (0.1, 0, 0), Z2 = (-0.46, 0)
    assert trig.position_bound(err) == pytest.approx(4.0 / (4.0 + 0.46) * 0.8 * 0.1)            # (4.43)
    assert trig.velocity_bound(err, EST) == pytest.approx(
        2.0 / (2.0 + 0.1 + 1.0 * 2.0 * 0.46 + 1.0) * 0.8 * 0.46)                                 # (5.80)


def test_hold_trigger_fires_first_then_on_a_change_of_the_tracking_error():
    trig = TrackingErrorHoldTrigger(0.8, C1, C2)
    ref = REF.sample(0.0)
    assert trig.fires((0.1, 0.0, 0.0), (0.0, 0.0), ref, EST, (0, 0))
    assert not trig.fires((0.1, 0.0, 0.0), (0.0, 0.0), ref, EST, (0, 0))
    # the robot moves with the reference: the tracking error is unchanged, no event
    assert not trig.fires((0.6, 0.0, 0.0), (0.0, 0.0), REF.sample(1.0), EST, (0, 0))
    # |e1| = 0.1 against 4 / 4.46 * 0.8 * 0.2 = 0.1435: held; |e1| = 0.3 against 0.287: event
    assert not trig.fires((0.2, 0.0, 0.0), (0.0, 0.0), ref, EST, (0, 0))
    assert trig.fires((0.4, 0.0, 0.0), (0.0, 0.0), ref, EST, (0, 0))
    # a new virtual control changes Z2 = nu - alpha1: |e2| = 0.3 > the (5.80) bound
    assert trig.fires((0.4, 0.0, 0.0), (0.0, 0.0), ref, EST._replace(alpha1=(0.16, 0.0)), (0, 0))


def test_literal_trigger_fires_on_the_robots_own_motion():
    trig = StateErrorTrigger(0.8, C1, C2)
    assert trig.fires((0.1, 0.0, 0.0), (0.5, 0.0), REF.sample(0.0), EST, (0, 0))
    # same tracking error one second later, but the state moved by 0.5 m: e_q = q - q(t_k) fires
    assert trig.fires((0.6, 0.0, 0.0), (0.5, 0.0), REF.sample(1.0), EST, (0, 0))


def test_literal_torque_trigger_uses_4_52():
    trig = StateErrorTrigger(0.8, C1, C2, torque=True, phi=TorqueRobot.phi)
    nu, nuk, u = (0.3, 0.2), (0.1, 0.1), (1.0, -2.0)
    err = trig.errors((0.1, 0.0, 0.0), nu, REF.sample(0.0), EST)
    z2 = math.hypot(*err.z2)
    phi = math.hypot(0.2 ** 2, 0.3 * 0.2)
    phik = math.hypot(0.1 ** 2, 0.1 * 0.1)
    gamma = 2 * 1.5 * math.hypot(1.0, -2.0) + 2.0 * (phik + phi)                                 # (4.51)
    expected = 2.0 * 0.8 * z2 ** 2 / ((2.0 + 0.1 + 2.0 * z2 + 1.0) * z2 + gamma)               # (4.52)
    assert trig.gamma_bound(err, EST, nu, nuk, u) == pytest.approx(expected)
    # held state nu_k, current nu: |e_nu| = 0.2236 exceeds the (4.52) bound, so it fires
    assert trig.fires((0.1, 0.0, 0.0), nuk, REF.sample(0.0), EST, u)
    assert math.hypot(0.2, 0.1) > expected and trig.fires((0.1, 0.0, 0.0), nu, REF.sample(0.0), EST, u)
