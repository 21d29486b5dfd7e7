"""The benchmark plants: (2.62) and (3.64) as written, and their strict-feedback structure."""

import math

import pytest

from hil.strict_feedback.plants import CylindricalArm, SingleLinkManipulator


def test_the_manipulator_is_2_62():
    p = SingleLinkManipulator()
    assert p.f(0.0, (0.0, 0.0), (0.0,)) == (0.0, 0.0)  # hanging down, at rest: an equilibrium
    x1, x2, u = 0.7, -1.3, 2.5
    assert p.f(0.0, (x1, x2), (u,)) == pytest.approx((x2, -10.0 * math.sin(x1) - 2.0 * x2 + u))


def test_the_cylindrical_arm_is_3_64_and_its_phi_theta_g_form():
    arm = CylindricalArm()
    x, u = (0.3, -0.4, 1.2, 0.5, -0.6, 0.7), (1.0, -2.0, 3.0)
    m1, m2, J, g = 3.0, 1.0, 5.0, 9.81
    printed = (x[3], x[4], x[5], 2 / J * m2 * x[2] * x[3] * x[5] + u[0] / J, g * x[2] + u[1] / (m1 + m2),
               -m2 * x[2] * x[3] + u[2] / m2)
    assert arm.f(0.0, x, u) == pytest.approx(printed)
    phi, theta, gd = arm.phi_diag(x), arm.theta(), arm.g_diag()
    assert arm.f(0.0, x, u)[3:] == pytest.approx(tuple(p * t + gi * ui for p, t, gi, ui in zip(phi, theta, gd, u)))


def test_the_arm_s_model_is_the_arm():
    arm = CylindricalArm()
    x, u = (0.3, -0.4, 1.2, 0.5, -0.6, 0.7), (1.0, -2.0, 3.0)
    model = arm.model()
    assert model.n == 3 and model.f(0.0, x, u) == pytest.approx(arm.f(0.0, x, u), abs=1e-15)
