import math

import pytest

from hil import scenarios
from hil.control.models import TorqueRobot, VelocityRobot
from hil.protocol import keys
from hil.protocol.messages import CommandMsg
from hil.transport import InMemoryTransport
from netem import Channel
from robot_agent.adapters import TwinAdapter, check_adapter
from robot_agent.agent import RobotAgent


def test_twins_pass_the_adapter_checker():
    check_adapter(TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0)))
    check_adapter(TwinAdapter(TorqueRobot(), (1.0, 2.0, 0.5)))


def test_twin_clamps_to_its_limits():
    twin = TwinAdapter(VelocityRobot(v_max=0.5, w_max=1.0), (0.0, 0.0, 0.0))
    twin.command((3.0, -7.0))
    assert twin.u == (0.5, -1.0)


def test_twin_integration_does_not_depend_on_the_control_period():
    a, b = (TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0), plant_step=0.005) for _ in range(2))
    a.command((0.4, 0.3))
    b.command((0.4, 0.3))
    for _ in range(100):
        a.advance(0.02)
    for _ in range(40):
        b.advance(0.05)
    assert all(math.isclose(x, y, abs_tol=1e-9) for x, y in zip(a.x, b.x))


def _agent():
    desc = scenarios.load("ch5-lemniscate", [("T", 1.0)]).runs[0]
    transport = InMemoryTransport({keys.state("r1"): Channel(), keys.cmd("r1"): Channel()})
    twin = TwinAdapter(desc.model(), desc.initial_pose)
    return RobotAgent(desc, twin, transport), transport, twin


class _Junk:
    """Not a command message, but it has a sequence number."""

    seq = 99


def test_a_bad_command_is_dropped_counted_and_never_reaches_the_robot():
    agent, transport, twin = _agent()
    for msg in (CommandMsg(0, 0.0, (0.2, 0.1), 1.0, 1.0), CommandMsg(1, 0.0, (math.nan, 0.0), 1.0, 1.0),
                CommandMsg(2, 0.0, (0.1,), 1.0, 1.0), CommandMsg(3, 0.0, (0.1, 0.1), math.nan, 1.0),
                CommandMsg(4, 0.0, (0.1, 0.1), 1.0, 1.0, version=2),
                CommandMsg(0, 0.0, (0.9, 0.9), 1.0, 1.0), _Junk()):
        transport.publish(keys.cmd("r1"), msg, 0.0)
    agent.actuate(0)
    assert twin.u == (0.2, 0.1)
    assert agent.dropped == {"non-finite number": 2, "misshapen field": 1, "schema version": 1,
                             "stale sequence number": 1, "not a CommandMsg": 1}


def test_commands_beyond_the_limits_are_clamped_and_counted():
    agent, transport, twin = _agent()
    transport.publish(keys.cmd("r1"), CommandMsg(0, 0.0, (10.0, -10.0), 1.0, 1.0), 0.0)
    agent.actuate(0)
    lim = twin.limits()
    assert twin.u == (lim[0], -lim[1]) and agent.clamped == 1


def test_a_ramp_limits_how_fast_the_input_follows_each_way():
    twin = TwinAdapter(VelocityRobot(), (0.0, 0.0, 0.0))
    twin.set_ramp(0, 0.5)  # speed up at 0.5 m/s^2
    twin.set_ramp(0, 2.0, decel=True)  # slow down at 2 m/s^2
    twin.command((1.0, 0.5))
    twin.advance(1.0)
    assert twin.u[0] == pytest.approx(0.5) and twin.u[1] == 0.5  # the angular input has no ramp
    twin.command((-1.0, 0.0))
    twin.advance(0.2)
    assert twin.u[0] == pytest.approx(0.1)  # slowing down: 0.5 - 2 * 0.2
    twin.advance(0.2)
    assert twin.u[0] == pytest.approx(-0.075, abs=0.0026)  # to zero, then speeding up in reverse (one 5 ms substep)
    twin.set_ramp(0, math.inf)
    twin.set_ramp(0, math.inf, decel=True)
    twin.command((0.3, 0.0))
    assert twin.u == (0.3, 0.0)
