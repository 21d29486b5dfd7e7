import math
import random

import pytest

from hil.control.models import TorqueRobot, VelocityRobot, rk4, unicycle


def _kinematic(t, x, u):
    return unicycle(x, u)


def test_rk4_integrates_the_unicycle_onto_its_exact_arc():
    v, w, th0 = 0.5, 0.4, 0.3
    x = rk4(_kinematic, 0.0, (1.0, 2.0, th0), (v, w), 2.0, substeps=20)
    exact = (1.0 + v / w * (math.sin(th0 + 2 * w) - math.sin(th0)),
             2.0 - v / w * (math.cos(th0 + 2 * w) - math.cos(th0)), th0 + 2 * w)
    assert max(abs(a - b) for a, b in zip(x, exact)) < 1e-9


def test_rk4_is_fourth_order():
    def err(n):
        x = rk4(_kinematic, 0.0, (0.0, 0.0, 0.0), (1.0, 1.0), 3.0, substeps=n)
        return math.hypot(x[0] - math.sin(3.0), x[1] - (1 - math.cos(3.0)))

    assert err(10) / err(20) > 12.0


def test_torque_robot_g_has_the_1_over_r_of_4_7():
    robot = TorqueRobot()
    theta, p = robot.parameters(0.0)
    assert theta == pytest.approx((0.5, 10 * 0.5 / (10 * 0.25 + 2.5)))
    assert p == pytest.approx((1.0, 1.0, 1.0, -1.0))
    _, p_literal = TorqueRobot(literal_g=True).parameters(0.0)
    assert p_literal[2] == pytest.approx(0.1)


def test_torque_robot_uncertainty_of_section_4_5():
    t = 0.7
    theta, _ = TorqueRobot(uncertain=True).parameters(t)
    d, inertia = 0.5 + 0.4 * math.sin(2 * t), 2.5 + 0.5 * math.sin(t)
    assert theta == pytest.approx((d, 10 * d / (10 * d * d + inertia)))


def test_velocity_robot_is_a_first_order_loop_with_unit_gain():
    robot = VelocityRobot(theta=(2.5, 0.0, 0.0, 2.5))  # coupling off
    x = rk4(robot.rhs, 0.0, (0.0, 0.0, 0.0, 0.0, 0.0), (0.3, 0.0), 5.0, substeps=500)
    assert x[3] == pytest.approx(0.3 * (1 - math.exp(-2.5 * 5.0)), rel=1e-6)
    x = rk4(robot.rhs, 0.0, (0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.4), 5.0, substeps=500)
    assert x[4] == pytest.approx(0.4 * (1 - math.exp(-2.5 * 5.0)), rel=1e-6)


@pytest.mark.parametrize("robot", [TorqueRobot(), VelocityRobot(p=(2.0, 3.0, 0.1))])
def test_input_regressor_is_linear_in_the_parameters(robot):
    rng = random.Random(1)
    _, p = robot.parameters(0.0)
    for _ in range(20):
        u = (rng.uniform(-2, 2), rng.uniform(-2, 2))
        g11, g12, g21, g22 = robot.g_matrix(p)
        h0, h1 = robot.h(p)
        y0, y1 = robot.regressor(u)
        assert sum(a * b for a, b in zip(y0, p)) == pytest.approx(g11 * u[0] + g12 * u[1] - h0)
        assert sum(a * b for a, b in zip(y1, p)) == pytest.approx(g21 * u[0] + g22 * u[1] - h1)


@pytest.mark.parametrize("robot", [TorqueRobot(uncertain=True), VelocityRobot(uncertain=True)])
def test_rhs_equals_phi_theta_plus_input_map(robot):
    t, x, u = 1.3, (0.1, 0.2, 0.3, 0.4, -0.5), (0.6, -0.7)
    theta, p = robot.parameters(t)
    r0, r1 = robot.phi(x[3], x[4])
    y0, y1 = robot.regressor(u)
    dx = robot.rhs(t, x, u)
    assert dx[3] == pytest.approx(sum(a * b for a, b in zip(r0, theta)) + sum(a * b for a, b in zip(y0, p)))
    assert dx[4] == pytest.approx(sum(a * b for a, b in zip(r1, theta)) + sum(a * b for a, b in zip(y1, p)))
    assert dx[:3] == pytest.approx(unicycle(x[:3], x[3:]))
