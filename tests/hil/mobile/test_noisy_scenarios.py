"""Event-triggering that survives real sensors (issue 14's acceptance criteria): the PatrolBot's sensing
and actuation, the noise-robust forms with their automatic margin, robust adaptation."""

import math

import pytest

from controller_agent.agent import ControllerAgent
from hil import scenarios
from hil.control.backstepping import error_form
from hil.mobile import sim
from hil.protocol import keys
from hil.protocol.descriptor import RunDescriptor
from hil.transport import InMemoryTransport
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent

TWICE = [("sensor_noise", [0.002, 0.002, 0.004, 0.004, 0.004])]


def _run(name, overrides=()):
    return [sim.run(s).figures for s in scenarios.load(name, list(overrides)).runs]


def _events(f):
    return f["tx_sensor"] if f["mode"] == "sc" else f["tx_actuator"]


def _robust(figures):
    tt, thesis, robust = figures
    assert (tt["mode"], thesis["trigger_form"], robust["trigger_form"]) == ("tt", "thesis", "dynamic")
    return tt, thesis, robust


@pytest.fixture(scope="module")
def lemniscate():
    return _run("ch5-lemniscate-noisy")


@pytest.fixture(scope="module")
def circle():
    return _run("ch5-predictor-circle-noisy")


def test_the_noisy_scenarios_sense_as_a_patrolbot_does(lemniscate, circle):
    for f in lemniscate + circle:
        assert f["sensing"] == "arcos" and f["trigger_margin"] == "auto"


def test_controller_side_uses_under_9_pct_at_most_1_2_times_the_time_triggered_error(lemniscate):
    tt, thesis, robust = _robust(lemniscate)
    assert robust["usage_actuator_pct"] <= 9.0 < thesis["usage_actuator_pct"]
    assert robust["max_err_second_half"] <= 1.2 * tt["max_err_second_half"]
    assert robust["consecutive_events"] <= 0.05 * _events(robust) < thesis["consecutive_events"]


def test_sensor_side_uses_under_15_pct_of_both_channels_at_most_1_2_times_the_error(circle):
    tt, thesis, robust = _robust(circle)
    assert max(robust["usage_sensor_pct"], robust["usage_actuator_pct"]) <= 15.0 < thesis["usage_sensor_pct"]
    assert robust["max_err_second_half"] <= 1.2 * tt["max_err_second_half"]
    assert robust["consecutive_events"] <= 0.05 * _events(robust)


@pytest.mark.parametrize("name, mode, budget", [("ch5-lemniscate-noisy", "ca", 15.0),
                                                ("ch5-predictor-circle-noisy", "sc", 25.0)])
def test_twice_the_noise_with_the_same_defaults(name, mode, budget):
    tt, _, robust = _robust(_run(name, TWICE))
    usage = max(robust["usage_actuator_pct"], robust["usage_sensor_pct"] if mode == "sc" else 0.0)
    assert usage <= budget and robust["max_err_second_half"] <= 1.3 * tt["max_err_second_half"]


def _decisions(desc):
    r = sim.run(desc)
    return r.robot.sent, r.controller.commands


@pytest.mark.parametrize("name, changes", [("ch5-lemniscate-noisy", {}), ("ch5-predictor-circle-noisy", {}),
                                           ("ch5-predictor-circle-noisy", {"sensor_trigger": "literal"}),
                                           ("ch4-circle", {"sensor_noise": [0.001, 0.001, 0.002, 0.002, 0.002]}),
                                           ("ch4-circle", {"sensor_noise": [0.001, 0.001, 0.002, 0.002, 0.002],
                                                           "sensor_trigger": "literal"})])
def test_a_zero_margin_gives_the_thesis_forms_decisions(name, changes):
    for spec in scenarios.load(name).runs:
        base = {**spec.to_dict(), **changes, "T": 10.0}  # sigma "auto": none with a zero margin
        if base["mode"] == "tt":
            continue
        thesis = RunDescriptor.from_dict({**base, "trigger_form": "thesis"})
        space = RunDescriptor.from_dict({**base, "trigger_form": "space", "trigger_margin": 0})
        assert _decisions(thesis) == _decisions(space)


@pytest.mark.parametrize("name", ["ch5-lemniscate", "ch5-predictor-circle"])
def test_noise_free_the_robust_form_costs_at_most_a_tenth_more(name):
    thesis, robust = _run(name), _run(name, [("trigger_form", "dynamic")])
    for a, b in zip(thesis, robust):
        if a["mode"] != "tt":
            assert _events(b) <= 1.1 * _events(a) and b["max_err_second_half"] <= 1.1 * a["max_err_second_half"]


def test_the_shipped_scenarios_default_to_the_printed_triggers_and_laws():
    for name in ("ch4-circle", "ch5-lemniscate", "ch5-predictor-circle"):
        for spec in scenarios.load(name).runs:
            d = spec
            assert (d.sensing, d.trigger_form, d.leakage) == ("ideal", "thesis", 0.0)


def _recorded_run(desc):
    """The run of ``desc`` as hil.mobile.sim runs it, with every Lyapunov decision of the controller
    recorded: (W, |Z2^T G-hat|, |e| after the decision, |G-hat| (Frobenius), eta). A decision is
    read off the controller after its step (the compiled trigger's methods cannot be wrapped)."""
    sc, ca = keys.state("r1"), keys.cmd("r1")
    transport = InMemoryTransport({sc: desc.channel("sc"), ca: desc.channel("ca")})
    robot = RobotAgent(desc, TwinAdapter.for_run(desc), transport)
    controller = ControllerAgent(desc, transport)
    trigger, law, records = controller.trigger, controller.law, []
    for k in range(desc.steps):
        robot.sample(k)
        held, updates = controller.u_et, controller.control_updates
        controller.step(k)
        robot.actuate(k)
        if controller.control_updates == updates:
            continue
        out = controller._previous[0]  # this step's update
        e = (out.u[0] - held[0], out.u[1] - held[1])  # the measurement error the decision saw
        fired = bool(controller.trace.commands) and controller.trace.commands[-1] == k
        records.append((error_form(out.err, trigger.c1, trigger.c2), math.hypot(*out.z2g),
                        0.0 if fired else math.hypot(*e), math.sqrt(sum(g * g for g in law.g_hat())),
                        trigger.rule.eta))  # the dynamic variable the decision compared with
    return records, trigger.rule.held_back


@pytest.mark.parametrize("form", ["space", "dynamic"])
def test_the_practical_stability_inequality_holds_along_a_noisy_run(form):
    """docs/robust-triggering.md, (R2): after every decision -W + |Z2^T G-hat| |e| is at most
    -(1 - zeta) W + |G-hat|^2 eps^2 / (4 zeta c2_min), plus eta / (2 theta) in the dynamic form,
    with eps the largest error the margin held back."""
    spec = scenarios.load("ch5-lemniscate-noisy").runs[2]
    desc = RunDescriptor.from_dict({**spec.to_dict(), "trigger_form": form, "T": 20.0})
    records, eps = _recorded_run(desc)
    zeta, c2 = desc.zeta, min(desc.gain("c2"))
    assert eps > 0.0 and len(records) == desc.steps
    for w, z2g, e, g, eta in records:
        slack = g * g * eps * eps / (4 * zeta * c2) + (eta / (2 * desc.dynamic_theta) if form == "dynamic" else 0.0)
        assert -w + z2g * e <= -(1 - zeta) * w + slack + 1e-12


def test_robust_adaptation_keeps_the_torque_robots_estimates_still_and_off_the_box():
    base = scenarios.load("ch4-circle").runs[3]  # controller-side, with the uncertainty
    assert base.uncertainty and base.mode == "ca"
    desc = RunDescriptor.from_dict({**base.to_dict(), "T": 600.0, "trigger_form": "dynamic",
                                    "sensor_noise": [0.001, 0.001, 0.002, 0.002, 0.002]})
    f = sim.run(desc).figures
    assert f["projection_steps"] <= 0.05 * desc.steps
    early = [e for e in f["estimates"] if 100.0 <= e[0] < 200.0]
    late = [e for e in f["estimates"] if e[0] >= 500.0]
    for i in (1, 2):
        assert sum(r[i] for r in late) / len(late) == pytest.approx(sum(r[i] for r in early) / len(early), rel=0.1)


def test_every_run_reports_its_sensing_form_and_estimates_every_10_s():
    f = _run("ch5-lemniscate", [("T", 30.0)])[1]
    assert (f["sensing"], f["trigger_form"], f["trigger_margin"], f["sigma_modification"]) == ("ideal", "thesis",
                                                                                              "auto", 0.0)
    assert [e[0] for e in f["estimates"]] == pytest.approx([0.0, 10.0, 20.0])
    assert all(len(e) == 3 and e[1] > 0 and e[2] > 0 for e in f["estimates"])
    assert isinstance(f["consecutive_events"], int)


def test_figures_are_of_the_true_pose_not_of_the_measurement():
    desc = RunDescriptor.from_dict({"T": 2.0, "sensor_noise": [0.5, 0.5, 0.5, 0.5, 0.5]})
    transport = InMemoryTransport({keys.state("r1"): desc.channel("sc"), keys.cmd("r1"): desc.channel("ca")})
    twin = TwinAdapter.for_run(desc)
    robot, controller = RobotAgent(desc, twin, transport), ControllerAgent(desc, transport)
    for k in range(desc.steps):
        robot.sample(k)
        assert robot.trace.q[-1] == twin.truth()[0]
        controller.step(k)
        robot.actuate(k)


def test_a_long_run_takes_each_sip_once():
    desc = RunDescriptor.from_dict({"sensing": "arcos", "sip_period": 0.02})
    twin = TwinAdapter.for_run(desc)
    sensor = twin.sensor
    for _ in range(30000):  # 600 s of 20 ms steps: a clock summed from dt drifts by more than 1e-9 s
        twin.advance(0.02)
    assert sensor._captured == 30000  # the SIPs taken


def test_with_sips_slower_than_dt_the_robust_form_still_tracks():
    tt, thesis, robust = _robust(_run("ch5-lemniscate-noisy", [("sip_period", 0.1)]))
    assert robust["usage_actuator_pct"] < thesis["usage_actuator_pct"]
    assert robust["max_err_second_half"] <= 1.3 * tt["max_err_second_half"]
