import math
import random

import pytest

from hil.control.regularisation import FALSE_ALARM, MEAN_OF, NoiseBand, TriggerForm, TriggerRule


def _signal(n, sigma, seed=0, dt=0.02):
    rng = random.Random(seed)
    return [(math.sin(0.5 * k * dt) + rng.gauss(0.0, sigma), 0.3 * k * dt + rng.gauss(0.0, 2 * sigma))
            for k in range(n)]


def test_the_band_estimates_white_noise_on_a_smooth_signal():
    estimates = []
    for seed in range(20):  # one window's estimate scatters by about 10 %: their mean is the test
        band = NoiseBand(2)
        for s in _signal(400, 0.001, seed):
            band.observe(s)
        estimates.append(band.sigma())
    a, b = (sum(e[i] for e in estimates) / len(estimates) for i in (0, 1))
    assert a == pytest.approx(0.001, rel=0.05) and b == pytest.approx(0.002, rel=0.05)


def test_on_ideal_measurements_the_band_is_the_signals_curvature_only():
    ideal, noisy = NoiseBand(2), NoiseBand(2)
    for s, n in zip(_signal(400, 0.0), _signal(400, 0.001)):
        ideal.observe(s)
        noisy.observe(n)
    # the sine's second difference is 0.25 dt^2 sin, the line's 0: a band 20 times narrower than 1 mm of noise's
    assert max(ideal.half_widths()) < 0.05 * min(noisy.half_widths())
    assert ideal.half_widths()[1] < 1e-12


def test_the_bands_jumps_are_left_out_of_the_estimate():
    band, clean = NoiseBand(1), NoiseBand(1)
    for k, (s, _) in enumerate(_signal(400, 0.001)):
        band.observe((s + (0.05 if (k // 40) % 2 else 0.0),))  # a step every 40 samples
        clean.observe((s,))
    assert band.sigma()[0] == pytest.approx(clean.sigma()[0], rel=0.15)


def test_white_noise_alone_leaves_the_band_about_as_often_as_the_false_alarm_rate():
    band = NoiseBand(2)
    rng = random.Random(1)
    samples = [(rng.gauss(0.0, 0.01), rng.gauss(0.0, 0.02)) for _ in range(20200)]
    for s in samples[:200]:
        band.observe(s)
    band.hold()
    outside = 0
    for i, s in enumerate(samples[200:]):
        band.observe(s)
        if i % MEAN_OF == 0:  # a fresh mean each time: (nearly) independent tests
            outside += band.outside()
            band.hold()
    rate = outside / (20000 / MEAN_OF)
    assert FALSE_ALARM / 2 < rate < 2 * FALSE_ALARM


def test_before_any_estimate_every_change_is_outside():
    band = NoiseBand(3)
    band.observe((0.0, 0.0, 0.0))
    band.hold()
    band.observe((1e-9, 0.0, 0.0))
    assert band.outside()


def test_space_with_a_zero_margin_decides_as_the_thesis():
    rng = random.Random(2)
    thesis, space = TriggerRule("thesis"), TriggerRule("space", margin=0.0)
    for _ in range(2000):
        j, e = rng.uniform(-1, 1), (rng.gauss(0, 1), rng.gauss(0, 1))
        assert thesis.fires(j, j - 1.0, e) == space.fires(j, j - 1.0, e)


def test_a_fixed_margin_holds_back_errors_inside_it_and_reports_the_largest():
    rule = TriggerRule("space", margin=0.5)
    assert not rule.fires(1.0, 0.0, (0.3, 0.4))  # |e| = 0.5: inside
    assert rule.fires(1.0, 0.0, (0.3, 0.41))
    assert not rule.fires(-1.0, -2.0, (3.0, 0.0))  # J <= 0: no event whatever the error
    assert rule.held_back == pytest.approx(0.5)


def test_the_dynamic_variable_banks_slack_and_stays_non_negative():
    form = TriggerForm("dynamic", margin=0.0, dt=0.02, theta=2.0, rate=2.0)
    dynamic, thesis = form.rule(1), TriggerRule("thesis")
    for _ in range(50):  # J < 0 for a second: eta grows
        assert not dynamic.fires(-1.0, -1.0, (0.0,))
    assert dynamic.eta > 0.0
    assert thesis.fires(0.05, -1.0, (0.1,)) and not dynamic.fires(0.05, -1.0, (0.1,))
    for _ in range(500):  # J > 0 persistently: eta is spent, then the event comes
        if dynamic.fires(0.05, -1.0, (0.1,)):
            break
    else:
        pytest.fail("the dynamic form never fired on a persistent J > 0")
    assert dynamic.eta >= 0.0
