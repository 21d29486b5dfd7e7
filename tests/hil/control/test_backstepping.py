"""The controller-side laws against their Lyapunov analysis, along simulated trajectories.

With constant nominal parameters, the projection inactive and the trigger as printed (4.32 /
5.35), the design gives V-dot = -Z1^T C1 Z1 - Z2^T C2 Z2 - Z2^T G-hat e (4.31 / 5.30), so that
wherever J <= 0, V-dot <= -(1 - zeta)(Z1^T C1 Z1 + Z2^T C2 Z2) (4.33 / 5.34).

One term escapes the design: S is 3 x 2, so the least-squares virtual control (4.21) / (5.21)
gives S alpha1 = -S S^T a instead of -a (ERRATA (4.20)), and V1-dot carries the residual
r = Z1^T (I - S S^T) a, the lateral error times the lateral part of a = C1 Z1 - q_r-dot -
kappa1 eta1 (docs/errata.md, 4.20-4.22). The test computes V-dot and r independently of the
library's code (numpy matrices, the plant's true derivative, the continuous adaptive laws) and
checks (4.31) / (5.30) to 1e-9 and the decrease of V-dot - r wherever J <= 0.
"""

import math

import numpy as np
import pytest

from controller_agent.agent import ControllerAgent
from hil import scenarios
from hil.control.backstepping import alpha1_dot, tracking_errors
from hil.control.references import Lemniscate
from hil.protocol import keys
from hil.transport import InMemoryTransport
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent


def S(th):
    return np.array([[math.cos(th), 0.0], [math.sin(th), 0.0], [0.0, 1.0]])


def v_dot(desc, ctrl, x, eta1, eta2, t):
    """V-dot of (4.23) / (5.22) at t, from first principles."""
    model, truth = ctrl.law.model, desc.model()
    out, _, u_plant, t_out = ctrl._previous
    assert t_out == pytest.approx(t)
    g = ctrl.gains
    C1, C2, k1 = np.diag(g.c1), np.diag(g.c2), g.kappa1
    q, nu = np.array(x[:3]), np.array(x[3:])
    ref = ctrl.reference.sample(t)
    qr, dqr, ddqr = map(np.array, (ref.q, ref.dq, ref.ddq))
    z1 = q - qr + eta1
    z1[2] = (q[2] - qr[2] + math.pi) % (2 * math.pi) - math.pi + eta1[2]
    s = S(q[2])
    a = C1 @ z1 - dqr - k1 * eta1
    alpha1 = -s.T @ a
    z2 = nu - alpha1 + eta2
    assert np.allclose(z1, out.err.z1, atol=1e-12) and np.allclose(z2, out.err.z2, atol=1e-12)
    g_hat = np.array(model.g_matrix(ctrl.law.p_hat)).reshape(2, 2)
    u_now, u_old = np.array(ctrl.u_et), np.array(ctrl.held_at(t - ctrl.modelled_delay))
    deta1 = s @ eta2 - k1 * eta1
    deta2 = g_hat @ (u_now - u_old) if ctrl.compensator else np.zeros(2)
    dz1 = s @ nu - dqr + deta1
    s_dot = nu[1] * np.array([[-math.sin(q[2]), 0.0], [math.cos(q[2]), 0.0], [0.0, 0.0]])
    dalpha1 = -s_dot.T @ a - s.T @ (C1 @ dz1 - ddqr - k1 * deta1)
    dnu = np.array(truth.rhs(t, tuple(x), tuple(u_plant))[3:])
    dz2 = dnu - dalpha1 + deta2
    theta, p = map(np.array, truth.parameters(t))
    phi = np.array(model.phi(*nu))
    Y = np.array(model.regressor(u_plant))
    dtheta_hat = np.diag(g.gamma1) @ phi.T @ z2
    dp_hat = np.diag(g.gamma2) @ Y.T @ z2
    theta_t, p_t = theta - np.array(ctrl.law.theta_hat), p - np.array(ctrl.law.p_hat)
    vd = z1 @ dz1 + z2 @ dz2 - theta_t @ np.linalg.solve(np.diag(g.gamma1), dtheta_hat) \
        - p_t @ np.linalg.solve(np.diag(g.gamma2), dp_hat)
    w = z1 @ C1 @ z1 + z2 @ C2 @ z2
    residual = z1 @ (np.eye(3) - s @ s.T) @ a
    e = np.array(out.u) - u_now  # e^ET = u - u^ET with the command held after the decision
    j = e @ e - 2 * desc.zeta * w + np.sum((z2 @ g_hat) ** 2)
    assert vd - residual == pytest.approx(-w - z2 @ g_hat @ e, rel=1e-9, abs=1e-9)
    return vd - residual, w, j


# ch4's Gamma2 = 10 drives G-hat into its projection box within a second; Gamma2 = 1 keeps it inside.
@pytest.mark.parametrize("name, overrides", [
    ("ch4-circle", [("T", 15.0), ("gains.gamma2", [1.0] * 4)]),
    ("ch4-circle", [("T", 15.0), ("adaptation", False)]),
    ("ch5-lemniscate", [("T", 20.0)]),
])
def test_lyapunov_decrease_wherever_j_is_not_positive(name, overrides):
    spec = [s for s in scenarios.load(name, overrides, mode="ca").runs
            if s.mode == "ca" and not s.uncertainty][-1]
    desc = spec
    assert not desc.uncertainty
    chans = {keys.state("r1"): desc.channel("sc"), keys.cmd("r1"): desc.channel("ca")}
    transport = InMemoryTransport(chans)
    adapter = TwinAdapter(desc.model(), desc.initial_pose, desc.plant_step)
    robot, ctrl = RobotAgent(desc, adapter, transport), ControllerAgent(desc, transport)
    checked = held = 0
    for k in range(desc.steps):
        t = k * desc.dt
        robot.sample(k)
        c = ctrl.compensator
        eta1, eta2 = (np.array(c.eta1), np.array(c.eta2)) if c else (np.zeros(3), np.zeros(2))
        ctrl.step(k)
        if k > 0:
            vd, w, j = v_dot(desc, ctrl, adapter.x, eta1, eta2, t)
            if j <= 0:
                assert vd <= -(1 - desc.zeta) * w + 1e-9, (t, vd, w)
                checked += 1
                held += ctrl.trace.sent[-1] != k
        robot.actuate(k)
    assert ctrl.law.projection_steps == 0 and robot.clamped == 0
    assert checked > 0.5 * desc.steps and held > 0.5 * desc.steps


def test_alpha1_dot_matches_a_finite_difference_along_the_flow():
    ref = Lemniscate(1.2, 0.1)
    c1, k1 = (0.8, 0.9, 1.2), 6.0
    q, nu, eta1, eta2 = (0.1, -0.05, 0.9), (0.12, 0.05), (0.01, -0.02, 0.03), (0.02, -0.01)
    t, h = 3.0, 1e-6
    deta1 = (math.cos(q[2]) * eta2[0] - k1 * eta1[0], math.sin(q[2]) * eta2[0] - k1 * eta1[1], eta2[1] - k1 * eta1[2])
    dq = (nu[0] * math.cos(q[2]), nu[0] * math.sin(q[2]), nu[1])

    def alpha(s):
        qs = tuple(a + s * b for a, b in zip(q, dq))
        es = tuple(a + s * b for a, b in zip(eta1, deta1))
        return tracking_errors(qs, nu, ref.sample(t + s), c1, es, eta2, k1).alpha1

    err = tracking_errors(q, nu, ref.sample(t), c1, eta1, eta2, k1)
    analytic = alpha1_dot(q, nu, ref.sample(t), err, c1, deta1, k1)
    numeric = [(a - b) / (2 * h) for a, b in zip(alpha(h), alpha(-h))]
    assert analytic == pytest.approx(numeric, abs=1e-7)


def test_projection_keeps_g_hat_in_its_box_with_the_nominal_sign_and_counts():
    from hil.control.backstepping import AdaptiveBackstepping, Gains, LawOutput, TrackingErrors
    from hil.control.models import TorqueRobot

    model = TorqueRobot()
    theta, p = model.parameters(0.0)  # G = [[1, 1], [1, -1]]
    law = AdaptiveBackstepping(model, Gains((1, 1, 1), (1, 1), 0.0, (0.0, 0.0), (1.0,) * 4), theta, p)
    out = LawOutput((0.0, 0.0), TrackingErrors((0, 0, 0), (1.0, -1.0), (0, 0), (0, 0, 0)), (0, 0))
    law.adapt(out, (0.0, 0.0), (0.3, 0.0), 1.0)  # P-hat += (Z21 u1, Z21 u2, Z22 u1, Z22 u2) = (0.3, 0, -0.3, 0)
    assert law.p_hat == pytest.approx((1.3, 1.0, 0.7, -1.0)) and law.projection_steps == 0
    law.adapt(out, (0.0, 0.0), (3.0, 0.0), 1.0)  # (4.3, 1, -2.3, -1) -> g11 capped at 2, g21 floored at 0.5
    assert law.p_hat == pytest.approx((2.0, 1.0, 0.5, -1.0)) and law.projection_steps == 1
