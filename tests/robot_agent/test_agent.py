"""RobotAgent: the safety halt holds zero velocity until a command computed after it; phases."""

from hil.mobile import sim
from hil.protocol import keys
from hil.protocol.descriptor import RunDescriptor
from hil.protocol.messages import CommandMsg
from hil.transport import InMemoryTransport
from netem import Channel
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent

DESC = RunDescriptor(mode="tt", T=1.0)


def _agent():
    transport = InMemoryTransport({keys.state("r1"): Channel(), keys.cmd("r1"): Channel()})
    twin = TwinAdapter.for_run(DESC)
    return RobotAgent(DESC, twin, transport), transport, twin


def _command(seq, state_seq, u=(0.3, 0.1)):
    return CommandMsg(seq, 0.0, u, 1.0, 1.0, state_seq=state_seq)


def test_a_halt_holds_zero_until_a_command_computed_from_a_later_sample():
    agent, transport, twin = _agent()
    for k in range(3):
        agent.sample(k)
    transport.publish(keys.cmd("r1"), _command(0, 1), 0.0)
    agent.actuate(2)
    assert twin.u == (0.3, 0.1)
    agent.halt("test", 0.05)  # after the samples of steps 0-2 (t = 0, 0.02, 0.04)
    assert twin.u == (0.0, 0.0) and agent.halted == ("test", 0.05)
    transport.publish(keys.cmd("r1"), _command(1, 2), 0.0)  # from the sample at 0.04: stale
    agent.apply_commands(0.06)
    assert twin.u == (0.0, 0.0) and agent.held.seq == 0  # not held either
    agent.sample(3)  # t = 0.06
    transport.publish(keys.cmd("r1"), _command(2, 3, (0.2, 0.0)), 0.06)
    agent.apply_commands(0.07)
    assert twin.u == (0.2, 0.0) and agent.halted is None
    assert agent.halts == [{"reason": "test", "t": 0.05, "resumed": 0.07}]


def test_a_reconfigured_agent_stamps_its_states_with_the_new_version():
    agent, transport, _ = _agent()
    agent.sample(0)
    new = DESC.changed({"mode": "sc", "zeta": 0.5})
    transport.channels[keys.state("r1")].add(2, Channel())
    agent.reconfigure(new, 1)
    agent.sample(1)  # the smart sensor's first sample is an event
    assert [m.cfg for m in transport.poll(keys.state("r1"), 1.0)] == [1, 2]
    phases = agent.summary()["phases"]
    assert [(p["version"], p["start_step"], p["end_step"]) for p in phases] == [(1, 0, 1), (2, 1, DESC.steps)]


def test_sim_and_agents_share_the_phase_boundaries():
    fig = sim.run(RunDescriptor(mode="ca", T=2.0), {40: {"mode": "tt"}}).figures
    assert [(p["start_step"], p["end_step"]) for p in fig["phases"]] == [(0, 40), (40, 100)]
