"""The controller agent's part in a live channel change (controller_agent.channel.answer): no network."""

import pytest

from controller_agent.channel import ActiveRun, answer
from hil.protocol import keys
from hil.protocol.control import Decision, Prepare
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.switching import ChannelSwitch
from hil.transport import InMemoryTransport


@pytest.fixture
def active():
    desc = RunDescriptor.from_dict({"mode": "sc", "T": 2.0})
    transport = InMemoryTransport({keys.state("r1"): desc.channel("sc")})
    return ActiveRun(7, ChannelSwitch(desc), transport, keys.state("r1"))


def _prepare(active, attempt="a1", step=5, **changes):
    new = active.switch.desc.replaced(version=2, **changes)
    return Prepare(run=7, step=step, attempt=attempt, descriptor=new.to_dict())


def test_a_prepared_change_readies_the_sensor_channel_and_a_commit_applies_it(active):
    assert answer(active, _prepare(active, zeta=0.5)).ok
    assert 2 in active.transport.channels[keys.state("r1")].versions
    assert answer(active, Decision(op="commit", run=7, attempt="a1")).ok
    assert active.switch.boundary(5).zeta == 0.5


def test_an_abort_discards_the_prepared_netem(active):
    answer(active, _prepare(active, netem_sc="delay 10ms"))
    assert answer(active, Decision(op="abort", run=7, attempt="a1")).ok
    assert list(active.transport.channels[keys.state("r1")].versions) == [1]
    assert active.switch.boundary(5) is None


def test_a_prepare_that_is_not_a_channel_change_of_this_run_is_refused(active):
    assert answer(active, _prepare(active, T=1.0)).error == "not a channel change of this run (T)"
    other = Prepare(run=8, step=5, attempt="a1", descriptor=active.switch.desc.to_dict())
    assert answer(active, other).error == "not running that run"
    assert answer(None, other).error == "not running that run"
    bad = Prepare(run=7, step=5, attempt="a1", descriptor={**active.switch.desc.to_dict(), "version": 2, "zeta": 2})
    assert "bad descriptor" in answer(active, bad).error and "zeta=2" in answer(active, bad).error
