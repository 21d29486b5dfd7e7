"""The fleet runtime's pure parts (hil.consensus.process): how agents are dealt to processes and
how a run's messages are told apart."""

import dataclasses

from hil import scenarios
from hil.consensus import process


def test_agents_are_one_per_process_or_dealt_round_robin():
    ids = ["leader", "f1", "f2", "f3", "f4"]
    assert process.split(ids, None) == [[a] for a in ids]
    assert process.split(ids, 2) == [["leader", "f2", "f4"], ["f1", "f3"]]
    assert process.split(ids, 9) == [[a] for a in ids]  # no empty process
    assert process.split(ids, 0) == [ids]


def test_a_run_s_tag_changes_with_its_number_and_its_configuration():
    run = scenarios.load("ch6-consensus").runs[0]
    assert process.agent_ids(run) == ["leader", "f1", "f2", "f3", "f4"]
    tag = process.run_tag(run, 0)
    assert tag == process.run_tag(run, 0) and 0 <= tag < 2 ** 48
    assert tag != process.run_tag(run, 1)
    assert tag != process.run_tag(dataclasses.replace(run, seed=run.seed + 1), 0)
