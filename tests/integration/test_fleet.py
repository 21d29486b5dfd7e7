"""Fleets over Zenoh on localhost: one process per agent, or many agents per process, give the
figures of hil sim; so do they under 10 % loss on every link; a malformed state is dropped."""

import json

import msgpack
import numpy as np
import pytest
import zenoh

from hil import scenarios
from hil.cli.common import free_port
from hil.consensus import fleet, process
from hil.protocol import keys, messages
from hil.protocol.messages import AgentStatesMsg, encode
from tests.integration.conftest import hil
from tests.waiting import until


def _figures(*args):
    r = hil(*args, "--json", timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout)["runs"]


def _without_processes(runs):
    return [{k: v for k, v in run.items() if k != "processes"} for run in runs]


@pytest.mark.long
def test_ch6_consensus_over_zenoh_gives_the_figures_of_hil_sim_per_agent_and_in_one_process():
    short = ("--set", "T=10")  # a third of the scenario: the in-process tests run it whole
    sim = _figures("sim", "ch6-consensus", *short)
    per_agent = _figures("fleet", "run", "ch6-consensus", *short, "--port", str(free_port()))
    one = _figures("fleet", "run", "ch6-consensus", *short, "--processes", "1", "--port", str(free_port()))
    assert [r["processes"] for r in per_agent] == [5] * 3 and [r["processes"] for r in one] == [1] * 3
    assert _without_processes(per_agent) == sim and _without_processes(one) == sim


@pytest.mark.long
def test_under_loss_on_every_link_the_zenoh_fleet_is_the_simulated_one_and_reports_the_drops():
    args = ("--mode", "ca", "--set", 'netem="loss 10%"', "--set", "T=10", "--seed", "5")
    steps = 500  # 10 s at 20 ms
    sim = _figures("sim", "ch6-formation", *args)
    over = _figures("fleet", "run", "ch6-formation", *args, "--processes", "3", "--port", str(free_port()))
    assert _without_processes(over) == sim
    for run in over:
        assert not run["diverged"] and all(0.06 * steps < link["dropped"] < 0.14 * steps for link in run["links"])


@pytest.fixture
def session():
    """A Zenoh peer session of its own on loopback."""
    conf = zenoh.Config()
    conf.insert_json5("listen/endpoints", f'["tcp/127.0.0.1:{free_port()}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    s = zenoh.open(conf)
    yield s
    s.close()


def _short_run():
    return scenarios.load("ch6-consensus", [("T", 0.1)]).runs[0]


def _batch(*states):
    """Agents' states (q, dq, ddq of 9 floats each) as AgentStatesMsg.states."""
    return np.array(states, dtype="<f8").tobytes()


def test_a_malformed_or_foreign_message_is_dropped_and_counted_and_never_reaches_a_follower(session):
    run = _short_run()
    sibling = process.run_tag(run, 2)  # the scenario's next run: its states are not foreign
    host = process.Host(session, "t", run, 0, ["f1"], process.Roll(session, "t"), siblings=frozenset({sibling}))
    key, tag, zero = keys.states("t-leader"), process.run_tag(run, 0), [0.0] * 9
    for where, junk in ((key, encode(AgentStatesMsg(0, _batch(zero)), sibling)), (key, b"\xc1"),
                        (key, msgpack.packb({"v": 1, "type": "agent-states", "run": tag, "seq": 0})),
                        (key, encode(AgentStatesMsg(0, _batch([0.0, 0.0, float("nan"), *zero[3:]])), tag)),
                        (key, encode(AgentStatesMsg(0, _batch(zero)), process.run_tag(run, 1))),
                        (key, encode(AgentStatesMsg(0, _batch(zero, zero)), tag)),  # two states for one agent
                        (key, encode(AgentStatesMsg(99, _batch(zero)), tag)),  # beyond the run's last step
                        (keys.states("t-f1..f9"), encode(AgentStatesMsg(0, _batch(*[zero] * 9)), tag))):  # not in t
        session.put(where, junk)
    until(lambda: sum(host.dropped.values()) >= 7, 10, "the seven drops")
    assert host.dropped == {"not msgpack": 1, "missing or extra field": 1, "non-finite number": 1,
                            "other run": 1, "misshapen field": 1, "unknown sender": 1, "sequence number": 1}
    assert host._tables == {}  # nothing reached f1
    host.close()


def test_a_state_published_before_its_listener_subscribed_is_fetched_from_the_history(session):
    run = _short_run()
    roll = process.Roll(session, "h")
    leader = process.Host(session, "h", run, 0, ["leader"], roll)
    for k in range(3):  # nobody listens yet: these puts reach no one
        leader._publish(k, leader._states(k))
    follower = process.Host(session, "h", run, 0, ["f1"], roll)
    assert follower._tables == {}
    table = follower._await(2)  # asked for, after 0.5 s
    assert tuple(table[:, 0]) == tuple(np.reshape(fleet.leader_state(run, 2), 9))
    follower.close()
    leader.close()


class _Asking:
    """A session that notes the key of every query it sends."""

    def __init__(self, session):
        self.session, self.asked = session, []

    def get(self, key, **kwargs):
        self.asked.append(key)
        return self.session.get(key, **kwargs)

    def __getattr__(self, name):
        return getattr(self.session, name)


def test_a_late_state_is_asked_of_its_own_group_once_that_group_has_been_heard(session):
    run = _short_run()
    roll = process.Roll(session, "g")
    leader = process.Host(session, "g", run, 0, ["leader"], roll)
    follower = process.Host(session, "g", run, 0, ["f1"], roll)
    leader._publish(0, leader._states(0))
    until(lambda: 0 in follower._tables, 10, "the leader's state 0 at the follower")
    missed = messages.encode(AgentStatesMsg(1, leader._states(1).T.astype("<f8").tobytes()), process.run_tag(run, 0))
    leader._sent.append(missed)  # in the leader's history, never put: the follower missed it
    follower.session = _Asking(session)
    table = follower._await(1)
    assert tuple(table[:, 0]) == tuple(np.reshape(fleet.leader_state(run, 1), 9))
    assert follower.session.asked == [keys.history("g-leader")]  # not every group's
    follower.close()
    leader.close()
