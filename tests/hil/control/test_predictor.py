import math

import pytest

from hil.control.models import VelocityRobot, rk4
from hil.control.predictor import StatePredictor

DT, TAU_SC, TAU_CA = 0.02, 0.1, 0.1
D_SC, D_CA = round(TAU_SC / DT), round(TAU_CA / DT)


def _command(k):
    return (0.3 + 0.1 * (k % 50 > 25), 0.2) if k >= 0 else (0.0, 0.0)


def test_predictor_converges_from_a_wrong_start():
    """x-hat(t) predicts x(t + tau_ca) with measurements x(t - tau_sc), a command every dt."""
    model = VelocityRobot()
    pred = StatePredictor(model, (2.0,) * 5, tau_ca=TAU_CA)
    pred.measure(0.0, -TAU_SC - TAU_CA, (0.3, -0.2, 0.1, 0.0, 0.0))  # a wrong first estimate
    x, states, predictions = (0.0,) * 5, [], {}
    for k in range(1500):
        states.append(x)
        if k >= D_SC:
            pred.measure(k * DT, (k - D_SC) * DT - TAU_CA, states[k - D_SC])  # sample time - tau_ca
        predictions[k + D_CA] = pred.x_hat
        pred.step(k * DT, DT, _command(k))
        x = rk4(model.rhs, k * DT, x, _command(k - D_CA), DT, 4)

    def error(k):
        return max(abs(a - b) for a, b in zip(predictions[k][:3], states[k][:3]))

    assert error(D_CA) > 0.1
    assert error(1499) < 0.01 * error(D_CA)


def test_measurement_is_matched_with_the_prediction_made_for_it():
    pred = StatePredictor(VelocityRobot(), (2.0,) * 5, tau_ca=0.1)
    pred.measure(0.1, 0.0 - 0.1, (0.0, 0.0, 0.0, 0.0, 0.0))
    for k in range(10):
        pred.step(0.1 + 0.02 * k, 0.02, (0.0, 0.0))
    # x-hat(0.1) = 0 was recorded at 0.1; a sample taken at s = 0.2 is matched with it (s - tau_ca):
    # eps = -0.05. The correction is (1 - exp(-K h)) eps, h = min(0.1 - (-0.1), 0.3 - 0.1) = 0.2.
    pred.measure(0.3, 0.2 - 0.1, (0.05, 0.0, 0.0, 0.0, 0.0))
    assert pred.x_hat == pytest.approx((0.05 * (1 - math.exp(-2.0 * 0.2)), 0.0, 0.0, 0.0, 0.0))
