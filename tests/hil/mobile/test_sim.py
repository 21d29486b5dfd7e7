"""The headline scenarios reproduce the thesis's trends (issue 2's acceptance criteria); phases."""


import pytest

from hil import scenarios
from hil.mobile import sim


def _run(name, overrides=()):
    return [sim.run(s).figures for s in scenarios.load(name, list(overrides)).runs]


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
    tt = next(f for f in lemniscate if f["mode"] == "tt")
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


def test_inter_event_times_are_the_gaps_between_the_scheme_s_events():
    for desc in scenarios.load("ch4-circle", [("T", 10.0)]).runs:
        result = sim.run(desc)
        gaps = [desc.dt * (b - a) for a, b in zip(result.events(), result.events()[1:])]
        f = result.figures
        assert f["iet_min"] == pytest.approx(min(gaps)) and f["iet_max"] == pytest.approx(max(gaps))
        assert f["iet_mean"] == pytest.approx(sum(gaps) / len(gaps))
        if f["mode"] != "tt":
            assert f["iet_max"] > f["dt"]  # events are sparser than samples


def test_the_same_seed_gives_the_same_numbers_and_another_seed_others():
    noisy = [("sensor_noise", [0.002, 0.002, 0.002, 0.001, 0.001]), ("T", 10.0)]
    a = _run("ch5-predictor-circle", [*noisy, ("seed", 3)])
    b = _run("ch5-predictor-circle", [*noisy, ("seed", 3)])
    c = _run("ch5-predictor-circle", [*noisy, ("seed", 4)])
    assert a == b
    assert [f["ise"] for f in a] != [f["ise"] for f in c]


PHASE_KEYS = ("tx_sensor", "tx_actuator", "control_updates", "ise", "max_err_first_half", "max_err_second_half",
              "l2_u", "usage_sensor_pct", "usage_actuator_pct", "iet_min", "iet_mean", "iet_max")


def test_a_run_without_changes_is_one_phase_with_the_run_s_figures():
    desc = scenarios.load("ch5-lemniscate", [("T", 10.0)], mode="ca").runs[1]
    fig = sim.run(desc).figures
    (phase,) = fig["phases"]
    assert (phase["version"], phase["start_step"], phase["end_step"]) == (1, 0, desc.steps)
    assert all(phase[k] == fig[k] for k in PHASE_KEYS)


def test_the_first_phase_of_a_changed_run_is_the_shorter_run_and_phases_add_up():
    desc = scenarios.load("ch5-lemniscate", [("T", 20.0), ("delay_ca", 0.0)], mode="ca").runs[1]
    changed = sim.run(desc, {500: {"mode": "sc"}, 750: {"netem_ca": "delay 100ms", "zeta": 0.8}}).figures
    first = sim.run(desc.replaced(T=10.0)).figures
    p1, p2, p3 = changed["phases"]
    assert all(p1[k] == first[k] for k in PHASE_KEYS)  # the past does not depend on what comes later
    assert [(p["start_step"], p["end_step"], p["mode"], p["zeta"]) for p in (p1, p2, p3)] == [
        (0, 500, "ca", 0.4), (500, 750, "sc", 0.4), (750, 1000, "sc", 0.8)]
    assert p2["usage_sensor_pct"] < 100.0 == p1["usage_sensor_pct"]
    assert abs(p3["netem"]["ca"]["delay_ms"]["p50"] - 100.0) < 1e-6 and p2["netem"]["ca"]["delay_ms"]["max"] == 0.0
    for k in ("tx_sensor", "tx_actuator", "control_updates"):
        assert sum(p[k] for p in (p1, p2, p3)) == changed[k]
    assert changed["max_err_second_half"] < 0.1
