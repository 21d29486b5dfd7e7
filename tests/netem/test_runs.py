"""netem in the control loop (in-process runs; the distributed ones are in tests/integration)."""

import statistics

import pytest

from hil import scenarios
from hil.cli import main
from hil.mobile import sim


def _figures(name, overrides=(), mode=None, zetas=None):
    return [sim.run(s).figures for s in scenarios.load(name, list(overrides), mode=mode, zetas=zetas).runs]


def test_a_netem_spec_given_replaces_the_scenario_s_delay_shorthand(capsys):
    """ch5-lemniscate has delay_ca = 0.1; --netem-ca gives the direction's whole impairment."""
    import json

    assert main(["sim", "ch5-lemniscate", "--netem-ca", "delay 50ms 10ms loss 5%", "--set", "T=10", "--json"]) == 0
    runs = json.loads(capsys.readouterr().out)["runs"]
    for run in runs:
        ca = run["netem"]["ca"]
        assert run["delay_ca"] == 0.05 and ca["spec"].startswith("delay 50ms 10ms loss")  # nominal: 50 ms
        assert 40.0 < ca["delay_ms"]["p50"] < 60.0
    tt = runs[0]["netem"]["ca"]  # 500 commands: 5 % lost
    assert runs[0]["mode"] == "tt" and 0.02 < tt["dropped"]["loss"] / tt["offered"] < 0.1


def test_loss_on_both_channels_is_reported_and_the_loop_stays_bounded():
    runs = {f["label"]: f for f in _figures("ch4-loss")}
    for mode in ("controller-side", "sensor-side"):
        clean, lossy = runs[mode], runs[f"{mode}, loss 10%"]
        assert clean["netem"]["sc"]["dropped"] == {} and lossy["netem"]["sc"]["dropped"]["loss"] > 0
        assert lossy["netem"]["ca"]["dropped"]["loss"] > 0
        lost = lossy["netem"]["sc"]["dropped"]["loss"] / lossy["netem"]["sc"]["offered"]
        assert lost == pytest.approx(0.10, abs=0.05)
        assert lossy["max_err_second_half"] <= 0.1 and clean["max_err_second_half"] <= 0.1


@pytest.mark.long
def test_the_predictor_with_measured_ages_handles_jitter():
    jitter = [("netem_sc", "delay 100ms 20ms"), ("netem_ca", "delay 100ms 20ms")]  # 0.2 s round trip
    errors = {}
    for age in ("measured", "constant"):
        runs = [_figures("ch5-predictor-circle", [*jitter, ("predictor_age", age), ("seed", seed)], mode="sc")
                for seed in range(5)]
        errors[age] = [next(f for f in figures if f["compensation"] == "predictor")["max_err_second_half"]
                       for figures in runs]
    assert statistics.mean(errors["measured"]) <= 1.05 * statistics.mean(errors["constant"]), errors


def test_measured_ages_are_exact_for_constant_delays():
    measured = _figures("ch5-predictor-circle", mode="sc")
    constant = _figures("ch5-predictor-circle", [("predictor_age", "constant")], mode="sc")
    assert measured == constant


@pytest.mark.parametrize("flag, spec, word", [
    ("--netem-ca", "delay -5ms", "'-5ms'"),
    ("--netem-sc", "loss 120%", "'120%'"),
    ("--netem-ca", "reorder 5%", "'reorder' needs a delay"),
    ("--netem-sc", "delay 10ms wobble", "'wobble'"),
])
def test_a_bad_spec_exits_2_and_names_the_word(capsys, flag, spec, word):
    assert main(["sim", "ch4-circle", flag, spec]) == 2
    assert word in capsys.readouterr().err


def test_the_spec_and_its_statistics_are_in_the_json(capsys):
    assert main(["sim", "ch4-circle", "--mode", "ca", "--set", "T=4", "--netem-sc", "delay 20ms 5ms duplicate 5%",
                 "--json"]) == 0
    import json

    run = json.loads(capsys.readouterr().out)["runs"][-1]
    sc = run["netem"]["sc"]
    assert sc["spec"] == "delay 20ms 5ms duplicate 5%" and sc["offered"] == 200
    assert sc["delivered"] == 200 + sc["duplicated"] - sc["in_flight"]
    assert sc["delay_ms"]["min"] >= 15.0 and sc["delay_ms"]["max"] <= 25.0
    assert run["delay_sc"] == pytest.approx(0.02)


def test_every_ch4_circle_run_stays_bounded_under_loss_on_both_channels():
    for f in _figures("ch4-circle", [("netem_sc", "loss 10%"), ("netem_ca", "loss 10%")]):
        assert f["netem"]["sc"]["dropped"]["loss"] > 0 and f["max_err_second_half"] <= 0.1, f["label"]
