import math

import pytest

from hil.control import metrics


def test_usage():
    assert metrics.usage_pct(271, 0.02, 60.0) == pytest.approx(9.0333, abs=1e-4)
    assert metrics.usage_pct(3000, 0.02, 60.0) == pytest.approx(100.0)


def test_ise():
    # errors (0.1, 0), (0, 0.2), (0.3, 0.4) with dt 0.5: (0.01 + 0.04 + 0.25) * 0.5
    assert metrics.ise([0.1, 0.0, 0.3], [0.0, 0.2, 0.4], 0.5) == pytest.approx(0.15)


def test_max_by_half():
    t = [0.0, 1.0, 2.0, 3.0]
    assert metrics.max_by_half(t, [0.5, -0.7, 0.1, -0.2], 4.0) == (0.7, 0.2)
    first, second = metrics.max_by_half([0.0], [1.0], 4.0)
    assert first == 1.0 and math.isnan(second)


def test_l2_norm():
    assert metrics.l2_norm([(3.0, 0.0), (0.0, 4.0), (0.0, 0.0)]) == pytest.approx(5.0)


def test_inter_event_times_are_multiples_of_dt():
    assert metrics.inter_event_times([0, 1, 4, 10], 0.02) == pytest.approx([0.02, 0.06, 0.12])
    assert metrics.iet_stats([0, 1, 4, 10], 0.02) == pytest.approx((0.02, 0.2 / 3, 0.12))
    assert metrics.iet_stats([3], 0.02) == (None, None, None)


def test_saving_total_is_the_mean_of_the_three_savings():
    # Table 5.3: 230 updates and transmissions of 1500 on both channels -> 15.33 % usage each, 84.67 % saving
    u = metrics.usage_pct(230, 0.02, 30.0)
    assert metrics.saving_total_pct(u, u, u) == pytest.approx(100 - 230 / 15)
    assert metrics.saving_total_pct(100.0, 100.0, 10.0) == pytest.approx(30.0)
