"""The shipped fleets ch6-consensus and ch6-formation in-process: issue 8's acceptance figures,
message loss on every link, determinism, and a fleet that diverges."""

import dataclasses

import pytest

from hil import scenarios
from hil.consensus import fleet
from hil.errors import ConfigError


def _load(name, **kw):
    return scenarios.load(name, **kw)


def _runs(name, **kw):
    return {r.label: fleet.simulate(r).figures for r in _load(name, **kw).runs}


@pytest.fixture(scope="module")
def consensus():
    return _runs("ch6-consensus")


@pytest.fixture(scope="module")
def formation():
    return _runs("ch6-formation")


ETA = "event-triggered (6.22), compensation (6.4)"
PREDICTOR = "event-triggered, predictor (not in the thesis)"


def test_consensus_saves_bandwidth_and_the_leader_s_follower_triggers_least(consensus):
    for label in (ETA, PREDICTOR):
        agents = consensus[label]["agents"]
        assert [a["leader_linked"] for a in agents] == [True, False, False, False]
        assert all(a["bandwidth_usage_pct"] <= 10.0 for a in agents), label
        assert all(agents[0]["events"] < a["events"] for a in agents[1:]), label
        assert all(a["final_error"] <= 0.15 for a in agents), label
        assert consensus[label]["links"] and all(link["transmissions"] == 1500 for link in consensus[label]["links"])


def test_the_compensator_leaves_a_steady_offset_that_the_predictor_variant_removes(consensus):
    """ERRATA: 0.04 to 0.13 m with (6.4)-(6.5), even time-triggered; hop by hop from the leader."""
    eta = [a["final_error"] for a in consensus[ETA]["agents"]]
    tt = [a["final_error"] for a in consensus["time-triggered"]["agents"]]
    predictor = [a["final_error"] for a in consensus[PREDICTOR]["agents"]]
    assert min(eta) > 0.03 and max(eta) < 0.15 and min(tt) > 0.03
    assert all(p < e / 2 for p, e in zip(predictor, eta))


def test_formation_uses_at_most_a_quarter_of_the_bandwidth_and_the_predictor_keeps_the_places(formation):
    for label in (ETA, PREDICTOR):
        assert all(a["bandwidth_usage_pct"] <= 25.0 for a in formation[label]["agents"]), label
    assert all(a["final_error"] <= 0.15 for a in formation[PREDICTOR]["agents"])


def test_without_delay_the_chapter_s_scheme_keeps_the_formation():
    """The offsets of the chapter's scheme on graph II come with the delay: at tau = 0 every
    follower ends within 0.02 m of its place (docs/consensus.md)."""
    run = dataclasses.replace(_load("ch6-formation").runs[0], tau=0.0)
    assert all(a["final_error"] < 0.02 for a in fleet.simulate(run).figures["agents"])


def test_under_10_percent_loss_on_every_link_the_fleet_stays_bounded_and_reports_the_drops():
    run = _load("ch6-consensus", overrides=[("netem", "loss 10%"), ("seed", 3)]).runs[0]
    f = fleet.simulate(run).figures
    assert not f["diverged"] and all(a["max_err_second_half"] < 0.3 for a in f["agents"])
    for link in f["links"]:
        assert link["transmissions"] == 1500 and 100 < link["dropped"] < 200
        assert link["delivered"] == link["transmissions"] - link["dropped"]
    again = fleet.simulate(run).figures
    assert again == f  # a seed gives the same numbers
    other = fleet.simulate(dataclasses.replace(run, seed=4)).figures
    assert [link["dropped"] for link in other["links"]] != [link["dropped"] for link in f["links"]]


def test_a_diverging_fleet_is_reported_not_raised():
    run = _load("ch6-consensus").runs[0]
    bad = dataclasses.replace(run, robot=dataclasses.replace(run.robot, u_max=1e9), c2=(-2.0, -2.0))
    f = fleet.simulate(bad).figures
    assert f["diverged"] is True and 0 < f["diverged_at_s"] < 30.0


def test_every_run_of_a_fleet_has_the_same_followers():
    origin, data = scenarios.read("ch6-consensus")
    data["runs"][1]["graph"] = {"A": [[0, 0], [1, 0]], "B": [1, 0]}
    data["runs"][1]["followers"] = [{"x": 0.0, "y": 0.0}, {"x": 1.0, "y": 0.0}]
    with pytest.raises(ConfigError, match="the runs' graphs have 2 and 4"):
        scenarios.parse(origin, data)


def test_under_noise_the_robust_form_keeps_every_follower_under_15_pct_near_the_time_triggered_error():
    noisy = [("sensing", "arcos"), ("sip_period", 0.02), ("sensor_noise", [0.001, 0.001, 0.002, 0.002, 0.002]),
             ("trigger_form", "dynamic")]
    runs = _runs("ch6-consensus", overrides=noisy)
    tt = runs["time-triggered"]["agents"]
    for label in (ETA, PREDICTOR):
        for agent, base in zip(runs[label]["agents"], tt):
            assert agent["bandwidth_usage_pct"] <= 15.0, (label, agent["id"])
            assert agent["final_error"] <= 1.3 * base["final_error"], (label, agent["id"])
    assert all(a["consecutive_events"] <= 0.05 * a["events"] for a in runs[ETA]["agents"])
    thesis = _runs("ch6-consensus", overrides=noisy[:3])[ETA]["agents"]
    assert sum(a["events"] for a in thesis) > sum(a["events"] for a in runs[ETA]["agents"])


def test_arcos_sensing_quantises_and_holds_what_each_follower_measures():
    run = _load("ch6-consensus", overrides=[("sensing", "arcos"), ("sip_period", 0.1)]).runs[0]
    follower = fleet.Follower(run, 0)
    follower.x = (0.1234567, -0.7654321, *follower.x[2:])  # off the millimetre grid
    first = follower.state(0)
    assert first.q[:2] == pytest.approx((0.123, -0.765)) and follower.sensor.fresh
    follower.x = (follower.x[0] + 0.05, *follower.x[1:])  # it moves, but no SIP has come since
    assert follower.state(1).q == first.q and not follower.sensor.fresh
