import pytest

from hil.control.compensator import AuxiliaryCompensator


def test_eta2_holds_what_is_in_flight_during_the_delay():
    """eta2 = integral of G-hat u^ET over [t - tau, t] (5.14): a step in u shows up for tau, then leaves."""
    c = AuxiliaryCompensator(kappa1=6.0)
    g = (2.0, 0.0, 0.0, 3.0)
    dt, tau = 0.02, 0.1
    for _k in range(5):  # u steps to (1, 1) at t = 0; the plant sees it from t = tau
        c.step(dt, 0.0, g, (1.0, 1.0), (0.0, 0.0))
    assert c.eta2 == pytest.approx((2.0 * tau, 3.0 * tau))
    for _k in range(5):
        c.step(dt, 0.0, g, (1.0, 1.0), (1.0, 1.0))
    assert c.eta2 == pytest.approx((2.0 * tau, 3.0 * tau))  # nothing new in flight, nothing leaves
    c.step(dt, 0.0, g, (0.0, 0.0), (1.0, 1.0))
    assert c.eta2 == pytest.approx((2.0 * (tau - dt), 3.0 * (tau - dt)))


def test_eta1_decays_with_kappa1():
    c = AuxiliaryCompensator(kappa1=2.0, eta1=(1.0, 1.0, 1.0))
    for _ in range(100):
        c.step(0.01, 0.0, (1, 0, 0, 1), (0, 0), (0, 0))
    assert c.eta1 == pytest.approx(((1 - 0.02) ** 100,) * 3)
