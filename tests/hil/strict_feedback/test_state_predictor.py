"""Section 3.3's predictor-based scheme on the cylindrical arm with state and input delays: what
the predictor predicts, the Lyapunov bound where J <= 0, the sensor's wait and the correction."""

import numpy as np
import pytest

from hil.strict_feedback.loop import simulate
from hil.strict_feedback.plants import CylindricalArm
from hil.strict_feedback.sensor_etac import SensorTrigger, errors, law
from hil.strict_feedback.state_predictor import PredictorETAC

ARM = CylindricalArm()
MODEL = ARM.model()
X0, DT = (1.0, -4.0, 4.0, 0.0, 0.0, 0.0), 0.001
C1, C2 = 4.0 * np.eye(3), np.eye(3)
ZETA = 0.8


def _run(tau_sc, tau_ca, T=6.0, predictor=True, plant=ARM, K=(2.0, 2.0, 2.0), correction="exponential"):
    trigger = SensorTrigger(C1, C2, ZETA, float(np.linalg.norm(MODEL.theta)))
    scheme = PredictorETAC(MODEL, trigger, tau_sc, tau_ca, DT, predictor, K, K, correction, trace=[])
    return scheme, simulate(plant.f, scheme, X0, T, DT, tau=tau_ca)


def _landings(scheme, tau_ca):
    """(step at which it reached the plant, the state it was computed from) of every command."""
    n = round(tau_ca / DT)
    return [(k + n, st.computed_from) for k, st in enumerate(scheme.trace) if st.computed_from is not None]


def test_each_command_is_computed_from_the_state_the_plant_has_when_it_arrives():
    """With an exact model X-hat(t) is X(t + tau_ca): the prediction a command was computed from is
    the plant's state when that command lands, and the correction never acts."""
    scheme, r = _run(0.05, 0.05)
    landed = [(k, ref) for k, ref in _landings(scheme, 0.05) if k < len(r.x)]
    assert len(landed) > 10
    for k, ref in landed:
        assert ref == pytest.approx(np.asarray(r.x[k]), abs=1e-9)
    assert max(st.prediction_error for st in scheme.trace) < 1e-9


def test_v_dot_is_below_the_bound_wherever_j_is_not_positive():
    """(3.63) along the plant without delays, V = (|Z1|^2 + |Z2|^2) / 2 with Z2 = X2 + C1 X1^ET, the
    state the sensor last sent, from which the command in force was computed."""
    scheme, r = _run(0.0, 0.0)
    checked = 0
    for k, st in enumerate(scheme.trace):
        if st.event:
            continue
        u = np.asarray(r.u[k])
        assert u == pytest.approx(law(st.x_et, MODEL.phi, C1, C2, MODEL.theta, MODEL.G), abs=1e-9)
        assert st.J <= 0.0
        x = np.asarray(r.x[k])
        xd = np.asarray(ARM.f(0.0, x, u))
        z1, z2 = errors(x, st.x_et, C1)
        v_dot = z1 @ xd[:3] + z2 @ xd[3:]
        assert v_dot <= -(1.0 - ZETA) * (z1 @ C1 @ z1 + z2 @ C2 @ z2) + 1e-9
        checked += 1
    assert checked > 0.9 * len(r.t)


@pytest.mark.long
def test_the_predictor_stabilises_at_tau_0_1_where_the_delayed_state_alone_does_not():
    with_predictor = _run(0.05, 0.05, T=25.0)[1]
    without = _run(0.05, 0.05, T=25.0, predictor=False)[1]
    final = [np.linalg.norm(r.final[:3]) for r in (with_predictor, without)]
    assert not with_predictor.diverged and final[0] < 0.01 and final[1] > 1.0
    assert len(with_predictor.events) < 0.1 * len(with_predictor.t)


def test_the_literal_correction_pulls_the_prediction_toward_a_stale_state():
    """(3.36) read literally with (3.38): the moving X-hat(t - tau) against the held X(t_k). The
    arm is then not stabilised at tau = 0.1 s, where the exponential correction is (above)."""
    literal = _run(0.05, 0.05, T=25.0, correction="literal")[1]
    assert np.linalg.norm(literal.final[:3]) > 1.0


def test_the_sensor_holds_the_last_state_it_sent_and_each_reaches_the_controller_tau_sc_later():
    scheme, r = _run(0.05, 0.05)
    last = None
    for k, st in enumerate(scheme.trace):
        assert (st.x_et is None and last is None) or np.array_equal(st.x_et, r.x[last])
        if st.event:
            last = k
    assert r.sent == [k + 50 for k in r.events if k + 50 < len(r.t)]


def test_with_a_wrong_model_the_correction_keeps_the_prediction_close():
    """The plant's m2 and J are 20 % and 10 % off the model's: with K = 2 the state a command was
    computed from stays near the plant's state when it lands; with K = 0 the prediction drifts."""
    wrong = CylindricalArm(m2=1.2, J=5.5)
    errs = {}
    for k in (0.0, 2.0):
        scheme, r = _run(0.05, 0.05, T=10.0, plant=wrong, K=(k, k, k))
        landed = [(j, ref) for j, ref in _landings(scheme, 0.05) if j < len(r.x)]
        late = landed[len(landed) // 2:]
        errs[k] = np.mean([np.linalg.norm(ref - np.asarray(r.x[j])) for j, ref in late])
    assert errs[2.0] < 0.1 * errs[0.0]


def test_the_delays_must_be_whole_samples_and_the_loop_s_tau_the_scheme_s():
    trigger = SensorTrigger(C1, C2, ZETA, 10.0)
    with pytest.raises(ValueError, match="tau=0.0005"):
        PredictorETAC(MODEL, trigger, 0.0005, 0.0, DT)
    with pytest.raises(ValueError, match="tau_ca=0.05"):
        simulate(ARM.f, PredictorETAC(MODEL, trigger, 0.05, 0.05, DT), X0, 1.0, DT, tau=0.1)
    with pytest.raises(ValueError, match="'guess'"):
        PredictorETAC(MODEL, trigger, correction="guess")
