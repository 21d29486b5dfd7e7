"""The shipped benchmarks ch2-manipulator and ch3-cylindrical: issue 7's acceptance figures, the
JSON keys, and the validation of benchmark scenario files."""

import tomllib

import pytest

from hil import scenarios
from hil.errors import ConfigError
from hil.strict_feedback import benchmark


def _run_all(name, overrides=(), zetas=None):
    bench = scenarios.load(name, overrides, zetas=zetas)
    return bench, {r.run.label: r.figures for r in map(benchmark.simulate_run, bench.runs)}


@pytest.fixture(scope="module")
def ch2():
    return _run_all("ch2-manipulator")


@pytest.fixture(scope="module")
def ch3():
    return _run_all("ch3-cylindrical")


def test_ch2_etsmc_is_table_2_1_s_column_within_15_percent(ch2):
    f = ch2[1]["ETSMC (A.1)-(A.3)"]
    assert f["events"] == pytest.approx(273, rel=0.15)
    assert f["iet_min"] == pytest.approx(0.041, rel=0.15) and f["iet_max"] == pytest.approx(0.148, rel=0.15)


def test_ch2_the_proposed_scheme_beats_etsmc_and_needs_its_compensation_under_delay(ch2):
    figures = ch2[1]
    assert figures["proposed, tau = 0"]["events"] < figures["ETSMC (A.1)-(A.3)"]["events"]
    compensated, bare = figures["proposed, tau = 0.1"], figures["proposed, tau = 0.1, no compensation"]
    assert not compensated["diverged"] and compensated["stabilization_error"] < 0.05
    assert bare["diverged"] is True and bare["stabilization_error"] > 100.0 and 0 < bare["diverged_at_s"] < 20.0
    assert all(not f["diverged"] for label, f in figures.items() if label != "proposed, tau = 0.1, no compensation")


@pytest.mark.long
def test_ch3_needs_under_10_percent_of_the_time_triggered_events_and_the_predictor_helps(ch3):
    figures = ch3[1]
    tt = figures["time-triggered, unknown parameters"]["events"]
    assert tt == 25000
    for label, f in figures.items():
        if f["scheme"] != "tt":
            assert f["events"] < 0.1 * tt, label
    with_predictor, without = figures["3.3, tau = 0.1, predictor"], figures["3.3, tau = 0.1, no predictor"]
    assert with_predictor["stabilization_error"] < without["stabilization_error"]
    assert not with_predictor["diverged"] and figures["3.2, unknown parameters, tau = 0"]["stabilization_error"] < 1e-3
    assert figures["3.2, unknown parameters, tau = 0"]["projection_steps"] == 0


def test_the_figures_carry_the_robot_runs_keys_and_the_benchmark_s(ch2):
    ch3 = _run_all("ch3-cylindrical", [("T", 1.0)])  # the keys: a second of each run will do
    robot_keys = {"scenario", "label", "mode", "zeta", "uncertainty", "compensation", "sensor_trigger", "clock", "T",
                  "dt", "seed", "delay_sc", "delay_ca", "control_updates", "tx_sensor", "tx_actuator",
                  "usage_sensor_pct", "usage_actuator_pct", "saving_sensor_pct", "saving_actuator_pct",
                  "saving_total_pct", "ise", "max_err_first_half", "max_err_second_half", "max_heading_err_first_half",
                  "max_heading_err_second_half", "l2_u", "iet_min", "iet_mean", "iet_max", "j_positive_steps",
                  "projection_steps", "clamped_commands", "resent_states", "dropped_commands", "dropped_states",
                  "netem", "phases"}
    for f in [*ch2[1].values(), *ch3[1].values()]:
        assert robot_keys | {"scheme", "tau", "events", "stabilization_error", "diverged"} <= set(f)
        assert f["scheme"] in ("tt", "etac", "etsmc", "xing-fixed", "xing-relative", "xing-switching")
    etsmc, etac = ch2[1]["ETSMC (A.1)-(A.3)"], ch2[1]["proposed, tau = 0.1"]
    assert etsmc["mode"] == "sc" and etsmc["tx_sensor"] == etsmc["tx_actuator"] == etsmc["events"]
    assert (etac["mode"], etac["tx_sensor"], etac["delay_ca"], etac["zeta"]) == ("ca", 20000, 0.1, 0.5)
    arm = ch3[1]["3.3, tau = 0.1, predictor"]
    assert (arm["delay_sc"], arm["delay_ca"], arm["tx_sensor"]) == (0.05, 0.05, arm["events"])


def test_overrides_and_zetas_reach_the_runs_and_drop_the_thesis_figures():
    bench = scenarios.load("ch2-manipulator", [("gains.kappa1", 1.0), ("T", 2.0)])
    assert all(r.gains["kappa1"] == 1.0 and r.T == 2.0 for r in bench.runs) and not any(bench.thesis)
    swept = scenarios.load("ch2-manipulator", zetas=[0.3, 0.6])
    assert [r.zeta for r in swept.runs if r.label == "proposed, tau = 0"] == [0.3, 0.6]
    assert len([r for r in swept.runs if r.scheme == "etsmc"]) == 1  # the baselines have no zeta
    assert scenarios.load("ch2-manipulator").thesis[0] == {"events": 273, "stabilization_error": 0.034,
                                                           "iet_min": 0.041,
                                                      "iet_max": 0.148}


BASE = """
name = "mine"
kind = "strict-feedback"
[defaults]
plant = "cylindrical-arm"
T = 1.0
dt = 0.001
x0 = [1.0, -4.0, 4.0, 0.0, 0.0, 0.0]
"""


@pytest.mark.parametrize("run, message", [
    ('scheme = "etac"\ncolour = 3', "unknown run key 'colour'"),
    ('scheme = "etsmc"', "scheme='etsmc' is not one of tt, etac"),
    ('scheme = "etac"\nplant = "pendulum"', "plant='pendulum' is not one of manipulator, cylindrical-arm"),
    ('scheme = "etac"\nx0 = [1.0, 2.0]', "x0 must list the 6 states of the cylindrical-arm, got [1.0, 2.0]"),
    ('scheme = "etac"\ntau = 0.0005', "tau=0.0005 s must be a whole number"),
    ('scheme = "etac"\ntau = 0.1\nuncertainty = true',
     "section 3.2's adaptive scheme (uncertainty = true) has no delay"),
    ('scheme = "etac"\nzeta = 1.0', "run 1 (etac): zeta=1.0 must be < 1"),
    ('scheme = "etac"\ncompensation = "eta"', "compensation='eta' is not one of none, predictor"),
    ('scheme = "etac"\ngains = { kapa1 = 2.0 }', "unknown gain 'kapa1'"),
    ('scheme = "etac"\ngains = { C1 = [4.0, 4.0] }', "gains.C1 must be a list of 3 numbers"),
    ('scheme = "etac"\nsensor_trigger = "young"', "sensor_trigger='young' is not one of product, printed"),
    ('scheme = "etac"\nthesis = { evnts = 3 }', "unknown figure 'evnts' (did you mean 'events'?)"),
    ('scheme = "xing-fixed"\nplant = "manipulator"\nx0 = [20.0, 0.0]\ncompensation = "eta"',
     "Xing et al.'s controller has no delay compensation"),
    ('scheme = "etac"\nplant = "manipulator"\nx0 = [20.0, 0.0]\nuncertainty = false',
     "the manipulator's damping B is unknown"),
    ('scheme = "etac"\ngains = 3', "run 1 (etac): gains must be a table, got 3"),
    ('scheme = "etac"\ngains = { g_box = [0.0, 2.0] }',
     "gains.g_box=[0.0, 2.0] must be [lo, hi] with 0 < lo <= 1 <= hi"),
    ('scheme = "etac"\ngains = { G0 = [0.16, 0.0, 0.8] }', "every diagonal entry of G-hat(0) must be nonzero"),
    ('scheme = "etac"\ngains = { m2 = 0.0 }', "gains.m2=0.0 must be > 0"),
    ('scheme = "etac"\ngains = { C2 = [1.0, -1.0, 1.0] }', "gains.C2=[1.0, -1.0, 1.0] must be > 0"),
    ('scheme = "etac"\ngains = { theta_star = 9.0 }', "must exceed |Theta| = 9.869"),
    ('scheme = "etac"\nT = 0.0005', "T=0.0005 is shorter than one sample"),
])
def test_a_bad_benchmark_run_is_refused_naming_the_value(run, message):
    data = tomllib.loads(BASE + "[[runs]]\n" + run)
    with pytest.raises(ConfigError) as exc:
        scenarios.parse("mine.toml", data)
    assert message in str(exc.value)


def test_a_benchmark_is_refused_where_a_robot_scenario_is_needed():
    with pytest.raises(ConfigError, match="strict-feedback benchmark .* runs in-process, with hil sim"):
        scenarios.load("ch2-manipulator", kinds=[scenarios.ROBOT])


NOISE = {"ch2-manipulator": [0.001, 0.002], "ch3-cylindrical": [0.001, 0.001, 0.001, 0.002, 0.002, 0.002]}
# one run of each proposed scheme, long enough for the noise to matter
NOISY_RUNS = {"ch2-manipulator": ("proposed, tau = 0.1", 20.0),
              "ch3-cylindrical": ("3.2, unknown parameters, tau = 0", 12.0)}


@pytest.mark.long
@pytest.mark.parametrize("name", ["ch2-manipulator", "ch3-cylindrical"])
def test_under_noise_the_robust_form_fires_far_less_and_a_zero_margin_is_the_thesis(name):
    label, T = NOISY_RUNS[name]
    def events(*overrides):
        bench = scenarios.load(name, [("sensor_noise", NOISE[name]), ("T", T), *overrides])
        [run] = [r for r in bench.runs if r.label == label]
        return benchmark.simulate_run(run).figures

    thesis, robust = events(), events(("trigger_form", "dynamic"))
    zero = events(("trigger_form", "space"), ("trigger_margin", 0))  # chapters 2 and 3 have no sigma-modification
    assert robust["events"] < 0.25 * thesis["events"]
    assert robust["consecutive_events"] < 0.1 * thesis["consecutive_events"]
    assert zero["events"] == thesis["events"] and thesis["seed"] == 0
