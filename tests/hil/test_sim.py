"""The headline scenarios reproduce the thesis's trends (issue 2's acceptance criteria)."""

import pytest

from hil import scenarios, sim


def _run(name, overrides=()):
    return [sim.run(s.descriptor).figures for s in scenarios.load(name, list(overrides)).runs]


@pytest.fixture(scope="module")
def lemniscate():
    return _run("ch5-lemniscate")


@pytest.fixture(scope="module")
def circle():
    return _run("ch4-circle")


@pytest.fixture(scope="module")
def predictor():
    return _run("ch5-predictor-circle")


def test_lemniscate_transmissions_fall_as_zeta_grows(lemniscate):
    tt = [f for f in lemniscate if f["mode"] == "tt"][0]
    et = sorted((f for f in lemniscate if f["mode"] == "ca"), key=lambda f: f["zeta"])
    assert [f["zeta"] for f in et] == [0.4, 0.6, 0.8]
    tx = [f["tx_actuator"] for f in et]
    assert tx[0] > tx[1] > tx[2]
    assert 100 * (1 - tx[2] / tt["tx_actuator"]) >= 80.0
    assert all(f["control_updates"] == tt["control_updates"] == 3000 for f in et)
    assert all(f["max_err_second_half"] <= 0.05 for f in lemniscate)


def test_circle_controller_side_saves_and_needs_more_events_with_uncertainty(circle):
    ca = {f["uncertainty"]: f for f in circle if f["mode"] == "ca"}
    assert ca[True]["saving_actuator_pct"] >= 80.0
    assert ca[True]["tx_actuator"] > ca[False]["tx_actuator"]


def test_circle_sensor_side_saves_on_both_channels(circle):
    for f in (f for f in circle if f["mode"] == "sc"):
        assert f["saving_sensor_pct"] >= 80.0 and f["saving_actuator_pct"] >= 80.0, f["label"]
        assert f["control_updates"] == f["tx_sensor"]


def test_circle_tracks_in_every_run(circle):
    assert all(f["max_err_second_half"] <= 0.06 for f in circle)


def test_predictor_circle_uses_little_and_the_predictor_helps(predictor):
    sc = {f["compensation"]: f for f in predictor if f["mode"] == "sc"}
    for f in sc.values():
        assert f["usage_sensor_pct"] <= 20.0 and f["usage_actuator_pct"] <= 20.0
    assert sc["predictor"]["max_err_second_half"] < sc["none"]["max_err_second_half"]


def test_inter_event_times_are_reported_and_never_below_dt(circle, lemniscate, predictor):
    for f in circle + lemniscate + predictor:
        assert f["iet_min"] is not None and f["iet_min"] >= f["dt"] - 1e-12
        if f["mode"] != "tt":
            assert f["iet_max"] > f["dt"]  # events are sparser than samples


def test_the_same_seed_gives_the_same_numbers_and_another_seed_others():
    noisy = [("sensor_noise", [0.002, 0.002, 0.002, 0.001, 0.001]), ("T", 10.0)]
    a = _run("ch5-predictor-circle", noisy + [("seed", 3)])
    b = _run("ch5-predictor-circle", noisy + [("seed", 3)])
    c = _run("ch5-predictor-circle", noisy + [("seed", 4)])
    assert a == b
    assert [f["ise"] for f in a] != [f["ise"] for f in c]
