from controller_agent.agent import ControllerAgent
from hil import scenarios
from hil.protocol import keys
from hil.protocol.messages import StateMsg
from hil.transport import InMemoryTransport


def _controller(name, overrides, mode):
    desc = next(s for s in scenarios.load(name, overrides, mode=mode).runs if s.mode == mode)
    transport = InMemoryTransport({keys.state("r1"): desc.channel("sc"), keys.cmd("r1"): desc.channel("ca")})
    return ControllerAgent(desc, transport), transport, desc


def _feed(transport, desc, k, seq):
    t = k * desc.dt
    q = desc.initial_pose
    transport.publish(keys.state("r1"), StateMsg(seq, t, tuple(q), (0.0, 0.0)), t)


def test_computes_on_each_delayed_sample_and_not_before():
    ctrl, transport, desc = _controller("ch4-circle", [("delay_sc", 0.1)], "tt")
    for k in range(20):
        _feed(transport, desc, k, k)
        ctrl.step(k)
    assert ctrl.trace.t[0] == 5 * desc.dt and ctrl.control_updates == 15
    assert transport.channels[keys.cmd("r1")].stats()["in_flight"] == 15  # tt: every update is sent


def test_sc_computes_only_when_a_sample_arrives():
    ctrl, transport, desc = _controller("ch5-predictor-circle", [("delay_sc", 0.0), ("delay_ca", 0.0)], "sc")
    for k, seq in ((0, 0), (7, 1), (9, 2)):
        _feed(transport, desc, k, seq)
    for k in range(12):
        ctrl.step(k)
    assert [round(t / desc.dt) for t in ctrl.trace.t] == [0, 7, 9] and ctrl.trace.sent == [0, 7, 9]


def test_ca_sends_fewer_commands_than_it_computes_and_the_first_always():
    ctrl, transport, desc = _controller("ch4-circle", [], "ca")
    for k in range(50):
        _feed(transport, desc, k, k)  # the robot stands still at its start: u settles
        ctrl.step(k)
    assert ctrl.control_updates == 50 and ctrl.trace.sent[0] == 0 and len(ctrl.trace.sent) < 50


def test_stale_and_duplicate_samples_are_not_used_twice():
    ctrl, transport, desc = _controller("ch4-circle", [], "tt")
    _feed(transport, desc, 0, 5)
    ctrl.step(0)
    _feed(transport, desc, 1, 5)
    _feed(transport, desc, 1, 4)
    ctrl.step(1)
    assert ctrl.control_updates == 1


def test_held_command_lookup():
    ctrl, _, _ = _controller("ch5-lemniscate", [], "ca")
    ctrl.history.extend([(0.0, (1.0, 0.0)), (0.06, (2.0, 0.0))])
    # queried at non-decreasing times, as the agent does (t - tau, step after step)
    assert [ctrl.held_at(t) for t in (-0.01, 0.0, 0.04, 0.06, 1.0)] == [
        (0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (2.0, 0.0), (2.0, 0.0)]
