"""FollowerArray against the per-agent code it replaces (issue 19): every figure of every follower
to 1e-9, under each option of a fleet run, for any split of the fleet into arrays."""

import dataclasses
import math

import numpy as np
import pytest

from hil import scenarios
from hil.consensus import fleet
from hil.consensus.array import FollowerArray

NOISE = [0.002, 0.002, 0.004, 0.004, 0.004]
CASES = {
    "consensus (6.4)-(6.22)": ("ch6-consensus", 0, []),
    "consensus, predictor": ("ch6-consensus", 1, []),
    "formation, time-triggered": ("ch6-formation", 2, []),
    "formation, predictor": ("ch6-formation", 1, []),
    "no compensation": ("ch6-consensus", 0, [("compensation", "none")]),
    "loss, delay and jitter on every link": ("ch6-consensus", 1, [("netem", "delay 40ms 10ms loss 10%"), ("seed", 3)]),
    "sensor noise": ("ch6-consensus", 0, [("sensor_noise", NOISE)]),
    "ARCOS sensing, dynamic trigger": ("ch6-consensus", 1, [("sensing", "arcos"), ("sip_period", 0.02),
                                                            ("sensor_noise", NOISE), ("trigger_form", "dynamic")]),
    "space trigger, fixed margin": ("ch6-formation", 0, [("trigger_form", "space"), ("trigger_margin", 0.5)]),
    "no delay": ("ch6-formation", 0, [("tau", 0.0)]),
}


def _run(name, index, overrides, T=10.0):
    return dataclasses.replace(scenarios.load(name, overrides=overrides).runs[index], T=T)


def _assert_close(a, b, where="figures"):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_close(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert len(a) == len(b), where
        for n, (x, y) in enumerate(zip(a, b)):
            _assert_close(x, y, f"{where}[{n}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9) or (math.isnan(a) and math.isnan(b)), (where, a, b)
    else:
        assert a == b, where


@pytest.mark.parametrize("case", CASES)
def test_the_arrays_give_the_per_agent_figures(case):
    run = _run(*CASES[case])
    arrays, agents = fleet.simulate(run), fleet.simulate_agents(run)
    _assert_close(arrays.figures, agents.figures)
    assert arrays.figures["agents"][0]["events"] > 0
    for a, b in zip(arrays.followers, agents.followers):  # the traces the plots draw
        assert a.index == b.index and a.trace.events == b.trace.events
        assert np.allclose(a.trace.x, b.trace.x, rtol=1e-9, atol=1e-9)
        assert [t for t, _ in a.trace.z1] == [t for t, _ in b.trace.z1]


def test_the_options_reach_the_arrays():
    """The cases differ: each option changes the figures (so a case cannot pass by ignoring it)."""
    events = {case: [a["events"] for a in fleet.simulate(_run(*spec)).figures["agents"]]
              for case, spec in CASES.items() if spec[0] == "ch6-consensus" and spec[1] == 0}
    assert len({tuple(e) for e in events.values()}) == len(events), events


@pytest.mark.parametrize("index, gain", [(0, -2.0), (1, -20.0), (2, -200.0)])
def test_a_diverging_fleet_stops_each_follower_where_the_per_agent_code_does(index, gain):
    """Out of bounds (the compensated scheme), or raising in the middle of a step as the per-agent
    code does (the predictor's forecast of an infinite heading; time-triggered, squares that overflow)."""
    run = _run("ch6-consensus", index, [], T=6.0)
    bad = dataclasses.replace(run, robot=dataclasses.replace(run.robot, u_max=1e9), c2=(gain, gain))
    arrays = fleet.simulate(bad).figures
    assert all(a["diverged_at_s"] is not None for a in arrays["agents"])
    _assert_close(arrays, fleet.simulate_agents(bad).figures)


def test_a_follower_whose_state_is_no_longer_finite_goes_on_publishing_its_last_finite_one():
    run = _run("ch6-consensus", 0, [])
    followers = FollowerArray(run, [0, 1])
    first = followers.states(0)
    followers.x[:, 1] = np.nan
    second = followers.states(1)
    assert np.isfinite(second).all() and (second[:, 1] == first[:, 1]).all()


def test_any_split_into_arrays_gives_the_same_numbers():
    """Two arrays (as two hosts hold) take the same table of states and step to the one array's figures."""
    run = _run("ch6-formation", 1, [("netem", "loss 5%")])
    parts = [FollowerArray(run, [0, 2, 5]), FollowerArray(run, [1, 3, 4])]
    for k in range(run.steps):
        states = np.zeros((9, run.graph.size + 1))
        states[:, 0] = np.reshape(fleet.leader_state(run, k), 9)
        for part in parts:
            states[:, [i + 1 for i in part.indices]] = part.states(k)
        for part in parts:
            part.take(k, states)
            part.step(k)
    path = fleet.leader_path(run)
    by_id = {agent["id"]: (agent, links) for part in parts for agent, links in part.figures(path)}
    whole = fleet.simulate(run).figures
    assert [by_id[a["id"]][0] for a in whole["agents"]] == whole["agents"]
    assert [x for a in whole["agents"] for x in by_id[a["id"]][1]] == whole["links"]
