"""The fleet runtime's pure parts (hil.consensus.process): how agents are dealt to processes and
how a run's messages are told apart."""

import dataclasses

from hil import scenarios
from hil.consensus import process
from hil.protocol import keys
from hil.protocol.control import FollowerSummary, pack


def test_agents_are_one_per_process_or_dealt_in_runs_of_consecutive_agents():
    ids = ["leader", "f1", "f2", "f3", "f4"]
    assert process.split(ids, None) == [[a] for a in ids]
    assert process.split(ids, 2) == [["leader", "f1"], ["f2", "f3", "f4"]]
    assert process.split(ids, 9) == [[a] for a in ids]  # no empty process
    assert process.split(ids, 0) == [ids]


def test_a_group_s_key_names_its_agents_and_nothing_else():
    assert keys.fleet_group("F", ["f3", "leader", "f1", "f2", "f7"]) == "F-leader+f1..f3+f7"
    for agents in (["leader"], ["f9"], ["leader", "f2", "f4", "f5"], [f"f{i}" for i in range(1, 501)]):
        assert keys.group_agents("F", keys.fleet_group("F", agents)) == sorted(agents, key=_order)
    for junk in ("F-", "F-f0", "F-f01", "F-f3..f1", "F-f2+f1", "F-f1+f1", "F-leader+leader", "F-f1..", "G-f1",
                 "F-robot", "F-f1+leader"):
        assert keys.group_agents("F", junk) is None, junk


def _order(agent):
    return -1 if agent == "leader" else int(agent[1:])


def test_a_run_s_tag_changes_with_its_number_and_its_configuration():
    run = scenarios.load("ch6-consensus").runs[0]
    assert process.agent_ids(run) == ["leader", "f1", "f2", "f3", "f4"]
    tag = process.run_tag(run, 0)
    assert tag == process.run_tag(run, 0) and 0 <= tag < 2 ** 48
    assert tag != process.run_tag(run, 1)
    assert tag != process.run_tag(dataclasses.replace(run, seed=run.seed + 1), 0)


def test_a_summary_counts_only_on_its_own_agent_s_key():
    """Access control lets a host put only its own agents' summary keys: the key, not the body, says
    whose summary it is (a host cannot hand in another follower's figures)."""
    mine = pack(FollowerSummary(fleet="F", run=0, agent={"id": "f2"}, links=[], dropped={}))
    assert process.own_summary("F", keys.summary("F-f2"), mine).agent["id"] == "f2"
    assert process.own_summary("F", keys.summary("F-f1"), mine) is None  # f1's host, in f2's name
    assert process.own_summary("G", keys.summary("F-f2"), mine) is None  # another fleet's
    assert process.own_summary("F", keys.summary("F-f2"), b"\xc1") is None
