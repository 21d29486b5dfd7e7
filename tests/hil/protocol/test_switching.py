"""ChannelSwitch: a change is applied at its step on commit, dropped on abort, waited for while undecided."""

import threading

import pytest

from hil.protocol.descriptor import RunDescriptor
from hil.protocol.switching import ChannelSwitch, SwitchStalled

DESC = RunDescriptor(mode="ca", zeta=0.4, T=10.0)


def _switch_at(k):
    sw = ChannelSwitch(DESC)
    for j in range(k):
        assert sw.boundary(j) is None
    return sw


def test_a_committed_change_starts_at_its_step_and_not_before():
    sw = _switch_at(3)
    new = DESC.changed({"mode": "sc"})
    assert sw.prepare(new, 5, "a") is None
    assert sw.decide("a", True) and sw.outcome("a") is True
    assert sw.boundary(3) is None and sw.boundary(4) is None
    assert sw.boundary(5) == new and sw.desc == new
    assert [(p.version, p.start) for p in sw.phases] == [(1, 0), (2, 5)]
    assert sw.info()["since_step"] == 5 and sw.info()["pending"] is None


def test_an_aborted_attempt_is_dropped_and_the_next_attempt_at_that_version_can_succeed():
    sw = _switch_at(1)
    new = DESC.changed({"zeta": 0.8})
    assert sw.prepare(new, 4, "a") is None
    assert sw.decide("a", False) and sw.outcome("a") is False
    assert all(sw.boundary(k) is None for k in range(1, 6))
    assert sw.desc == DESC and "already aborted" in sw.prepare(new, 8, "a")
    assert sw.prepare(new, 8, "b") is None and sw.decide("b", True)
    assert [sw.boundary(k) for k in range(6, 9)] == [None, None, new]


def test_an_abort_that_overtakes_its_prepare_wins_and_a_decision_for_another_attempt_is_ignored():
    sw = _switch_at(1)
    assert not sw.decide("a", False)
    assert "already aborted" in sw.prepare(DESC.changed({"zeta": 0.8}), 4, "a")
    assert sw.prepare(DESC.changed({"zeta": 0.8}), 4, "b") is None
    assert not sw.decide("c", True) and sw.pending.decided is None


@pytest.mark.parametrize("version_step, why", [((3, 9), "does not follow version 1"), ((2, 2), "step 2 has begun")])
def test_a_prepare_out_of_turn_is_refused(version_step, why):
    sw = _switch_at(3)
    version, step = version_step
    new = RunDescriptor(**{**DESC.to_dict(), "version": version})
    assert why in sw.prepare(new, step, "a")


def test_only_one_change_at_a_time():
    sw = _switch_at(1)
    assert sw.prepare(DESC.changed({"zeta": 0.8}), 4, "a") is None
    assert "being switched to" in sw.prepare(DESC.changed({"zeta": 0.6}), 5, "b")


def test_the_robot_places_the_change_ahead_of_the_step_begun_and_of_its_clock():
    sw = _switch_at(7)
    step, problem = sw.place(DESC.changed({"mode": "tt"}), lead=2, floor=3, attempt="a")
    assert (step, problem) == (8, None)
    sw.decide("a", False)
    assert sw.place(DESC.changed({"mode": "tt"}), lead=2, floor=30, attempt="b") == (32, None)


def test_the_boundary_waits_for_an_undecided_change():
    sw = _switch_at(1)
    new = DESC.changed({"mode": "tt"})
    sw.prepare(new, 2, "a")
    threading.Timer(0.2, sw.decide, ("a", True)).start()
    assert sw.boundary(2) == new  # blocked until the decision came


def test_an_undecided_boundary_asks_the_deciding_agent():
    sw = _switch_at(1)
    new = DESC.changed({"mode": "tt"})
    sw.prepare(new, 2, "a")
    asked = []
    assert sw.boundary(2, ask=lambda attempt: asked.append(attempt) or (len(asked) > 2 or None)) == new
    assert asked == ["a"] * 3


def test_an_undecided_change_whose_decider_is_gone_stalls():
    sw = _switch_at(1)
    sw.prepare(DESC.changed({"mode": "tt"}), 2, "a")
    with pytest.raises(SwitchStalled):
        sw.boundary(2, alive=lambda: False)
    with pytest.raises(SwitchStalled):
        sw.boundary(2, timeout=0.2)


def test_a_held_change_stops_every_step_until_decided():
    sw = _switch_at(1)
    sw.place(DESC.changed({"mode": "tt"}), lead=2, floor=0, attempt="a", hold=True)
    with pytest.raises(SwitchStalled):
        sw.boundary(1, timeout=0.2)  # step 1 waits, though the change is for step 2
    sw.decide("a", True)
    assert sw.boundary(2).mode == "tt"
