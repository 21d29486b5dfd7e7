"""The sensor-side ETAC of section 3.2 on the cylindrical arm: the Lyapunov bound where J <= 0,
the printed trigger's every-sample firing, the adaptive laws and the projection."""

import numpy as np
import pytest

from hil.strict_feedback.loop import simulate
from hil.strict_feedback.plants import CylindricalArm, MimoModel
from hil.strict_feedback.sensor_etac import SensorSideETAC, SensorTrigger, errors, law

ARM = CylindricalArm()
MODEL = ARM.model()
X0, DT = (1.0, -4.0, 4.0, 0.0, 0.0, 0.0), 0.001  # section 3.4
C1, C2 = 4.0 * np.eye(3), np.eye(3)
GAMMA1, GAMMA2 = np.full(3, 0.1), np.full(3, 1e-4)


def _scheme(zeta=0.8, bound="product", box=(0.25, 4.0)):
    trigger = SensorTrigger(C1, C2, zeta, theta_star=12.0, g_star=1.5, bound=bound)
    return SensorSideETAC(MODEL.phi, 0.5 * MODEL.theta, 0.8 * MODEL.G, trigger, GAMMA1, GAMMA2, DT, box, trace=[])


def test_v_dot_is_below_the_bound_wherever_j_is_not_positive():
    """(3.22) along a run with constant parameters and the projection inactive: V2 of (3.12),
    differentiated along the plant's own derivative, the command in force and the estimates'
    actual rates, is at most -(1 - zeta)(Z1^T C1 Z1 + Z2^T C2 Z2) wherever J <= 0."""
    scheme = _scheme()
    r = simulate(ARM.f, scheme, X0, 8.0, DT)
    assert scheme.projection_steps == 0 and not r.diverged
    theta, G = MODEL.theta, MODEL.G
    checked = 0
    for k in range(1, len(r.t) - 1):
        st, nxt = scheme.trace[k], scheme.trace[k + 1]
        # the estimates move as (3.17) says, and the plant gets the command computed at this sample
        assert (nxt.theta_hat - st.theta_hat) / DT == pytest.approx(st.theta_hat_dot, abs=1e-9)
        assert np.asarray(r.u[k]) == pytest.approx(st.u, abs=0)
        if st.event:
            continue
        assert st.J <= 0.0
        x = np.asarray(r.x[k])
        assert st.u == pytest.approx(law(st.x_et, MODEL.phi, C1, C2, st.theta_hat, st.G_hat), abs=1e-12)
        xd = np.asarray(ARM.f(0.0, x, r.u[k]))
        z1, z2 = errors(x, st.x_et, C1)
        theta_err, g_err = theta - st.theta_hat, G - st.G_hat
        v_dot = (z1 @ xd[:3] + z2 @ xd[3:] - theta_err @ (st.theta_hat_dot / GAMMA1)
                 - np.trace(g_err.T @ (st.G_hat_dot / GAMMA2[:, None])))
        s = z1 @ C1 @ z1 + z2 @ C2 @ z2
        assert v_dot <= -(1.0 - scheme.trigger.zeta) * s + 1e-9
        checked += 1
    assert checked > 0.8 * len(r.t)  # most samples are quiet ones


def _v_dot(x, x_et, theta_hat, G_hat):
    """V2-dot of (3.12) at the plant's state x while the command of x_et is in force, with the
    estimates' rates (3.17), the plant's own derivative and its true (constant) parameters."""
    u = law(x_et, MODEL.phi, C1, C2, theta_hat, G_hat)
    z1, z2 = errors(x, x_et, C1)
    z2_et = errors(x_et, x_et, C1)[1]
    xd = np.asarray(ARM.f(0.0, x, u))
    theta_dot = GAMMA1 * (MODEL.phi(x_et) @ z2_et)
    g_dot = (G_hat != 0) * (GAMMA2[:, None] * np.outer(z2_et, u))
    return (z1 @ xd[:3] + z2 @ xd[3:] - (MODEL.theta - theta_hat) @ (theta_dot / GAMMA1)
            - np.trace((MODEL.G - G_hat).T @ (g_dot / GAMMA2[:, None]))), z1 @ C1 @ z1 + z2 @ C2 @ z2


def test_the_trigger_s_bound_holds_at_every_sample_events_included():
    """(3.18) itself: V2-dot <= -S + gamma |e| + Theta* |Z2| |Phi(X) - Phi(X^ET)| = -(1 - zeta) S + J
    at every sample, with the command of the held state still in force (as it is until the sensor
    sends), so also just before each event, where the error is largest."""
    scheme = _scheme()
    r = simulate(ARM.f, scheme, X0, 8.0, DT)
    zeta = scheme.trigger.zeta
    for k, st in enumerate(scheme.trace):
        if st.x_et is None:
            continue
        v_dot, s = _v_dot(np.asarray(r.x[k]), st.x_et, st.theta_hat, st.G_hat)
        assert v_dot <= -(1.0 - zeta) * s + st.J + 1e-9


def test_it_stabilises_the_arm_with_few_events_and_the_printed_trigger_fires_at_every_sample():
    product = _scheme()
    r = simulate(ARM.f, product, X0, 25.0, DT)
    assert not r.diverged and np.linalg.norm(r.final[:3]) < 1e-3
    assert len(r.events) < 0.1 * len(r.t) and len(r.sent) == len(r.t)  # u moves with the estimates
    printed = _scheme(bound="printed")
    p = simulate(ARM.f, printed, X0, 0.5, DT)
    assert len(p.events) == len(p.t)  # |gamma|^2 > 2 zeta S, whatever the error (ERRATA)


def test_the_projection_keeps_g_hat_in_its_box_and_counts_the_samples_it_acted():
    scheme = _scheme(box=(0.9, 1.1))  # a tight box: the estimates fall toward it at once
    simulate(ARM.f, scheme, X0, 2.0, DT)
    g0 = np.diag(0.8 * MODEL.G)
    g = np.diag(scheme.G_hat)
    assert scheme.projection_steps > 0
    assert np.all(g >= 0.9 * g0 - 1e-15) and np.all(g <= 1.1 * g0 + 1e-15)
    assert np.count_nonzero(scheme.G_hat - np.diag(g)) == 0  # the structure of G is kept


def test_a_bad_trigger_is_refused():
    with pytest.raises(ValueError, match="zeta=1.0"):
        SensorTrigger(C1, C2, 1.0, 10.0)
    with pytest.raises(ValueError, match="'young'"):
        SensorTrigger(C1, C2, 0.5, 10.0, bound="young")


def test_j_is_the_bound_of_3_18_term_by_term():
    """J at one point, written out: gamma |e| + Theta* |Z2| |Phi(X) - Phi(X^ET)|_F - zeta S with
    gamma = |C1| |Z1| + |C2| |Z2| + |Z2| + (Theta* + |Theta-hat|) |Phi(X^ET)|_F + (G* + |G-hat|_F) |u|;
    without estimates (known parameters, (3.61)) the last two terms go."""
    trigger = SensorTrigger(C1, C2, 0.3, theta_star=12.0, g_star=1.5)
    x, x_et = np.array([0.5, -1.0, 2.0, 0.3, 0.1, -0.2]), np.array([0.4, -1.1, 2.2, 0.2, 0.0, -0.1])
    theta_hat, g_hat, u = np.array([0.1, 5.0, 0.7]), np.diag([0.2, 0.3, 0.9]), np.array([1.0, -2.0, 0.5])
    z1, z2 = x[:3], x[3:] + 4.0 * x_et[:3]
    n = np.linalg.norm
    fro = lambda m: np.sqrt(np.sum(m * m))  # noqa: E731
    known = 4.0 * n(z1) + 1.0 * n(z2) + n(z2)
    lip = 12.0 * n(z2) * fro(MODEL.phi(x) - MODEL.phi(x_et))
    margin = 0.3 * (4.0 * z1 @ z1 + z2 @ z2)
    adaptive = known + (12.0 + n(theta_hat)) * fro(MODEL.phi(x_et)) + (1.5 + fro(g_hat)) * n(u)
    e = n(x - x_et)
    assert trigger.J(x, x_et, MODEL.phi) == pytest.approx(known * e + lip - margin, rel=1e-12)
    assert trigger.J(x, x_et, MODEL.phi, (theta_hat, g_hat, u)) == pytest.approx(adaptive * e + lip - margin, rel=1e-12)


def test_with_a_full_g_the_bound_still_holds_at_every_sample():
    """A plant of the class (3.2) whose G is full (and Phi linear): G-hat-dot = Gamma2 Z2 u^T in
    every entry; V2-dot <= -(1 - zeta) S + J at every sample and <= -(1 - zeta) S where J <= 0."""
    G = np.array([[1.0, 0.3], [-0.2, 0.8]])
    plant = MimoModel(lambda x: np.array([[x[0], 0.0], [x[3], x[1]]]), np.array([-1.0, 0.5]), G)
    c1, c2, gamma1, gamma2 = 2.0 * np.eye(2), np.eye(2), np.full(2, 0.5), np.full(2, 0.05)
    trigger = SensorTrigger(c1, c2, 0.6, theta_star=1.5, g_star=1.5)
    scheme = SensorSideETAC(plant.phi, (0.0, 0.0), 0.9 * G, trigger, gamma1, gamma2, DT, (0.5, 2.0), trace=[])
    r = simulate(plant.f, scheme, (1.0, -0.5, 0.0, 0.3), 6.0, DT)
    assert scheme.projection_steps == 0 and not r.diverged
    assert np.count_nonzero(scheme.G_hat - 0.9 * G) == 4  # every entry adapted
    quiet = 0
    for k, st in enumerate(scheme.trace):
        if st.x_et is None:
            continue
        x = np.asarray(r.x[k])
        u = law(st.x_et, plant.phi, c1, c2, st.theta_hat, st.G_hat)
        z1, z2 = errors(x, st.x_et, c1)
        z2_et = errors(st.x_et, st.x_et, c1)[1]
        xd = np.asarray(plant.f(0.0, x, u))
        theta_dot = gamma1 * (plant.phi(st.x_et) @ z2_et)
        g_dot = gamma2[:, None] * np.outer(z2_et, u)
        v_dot = (z1 @ xd[:2] + z2 @ xd[2:] - (plant.theta - st.theta_hat) @ (theta_dot / gamma1)
                 - np.trace((G - st.G_hat).T @ (g_dot / gamma2[:, None])))
        s = z1 @ c1 @ z1 + z2 @ c2 @ z2
        assert v_dot <= -(1.0 - 0.6) * s + st.J + 1e-9
        if st.J <= 0.0:
            assert v_dot <= -(1.0 - 0.6) * s + 1e-9
            quiet += 1
    assert quiet > len(r.t) // 2
