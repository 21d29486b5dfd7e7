"""The in-process simulator: the robot-agent and controller-agent logic over the in-memory transport.

The loop is the lockstep schedule of a distributed run: at each step the robot agent samples
(and maybe sends), the controller agent steps, then the robot agent applies the commands due and
lets dt pass. Only the transport differs from a run over Zenoh.
"""

from __future__ import annotations

from dataclasses import dataclass

from controller_agent.agent import ControllerAgent, ControllerTrace
from hil import keys, metrics
from hil.descriptor import RunDescriptor
from hil.transport import InMemoryTransport
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent, RobotTrace

ROBOT_ID = "r1"


@dataclass
class RunResult:
    """A finished run: its descriptor, its figures (the JSON keys) and the two sides' traces."""

    descriptor: RunDescriptor
    figures: dict
    robot: RobotTrace
    controller: ControllerTrace

    def events(self) -> list[int]:
        """Step indices of the scheme's events: sensor transmissions in sc, actuator ones otherwise."""
        return metrics.event_steps(self.descriptor.mode, self.robot.sent, self.controller.sent)


def run(desc: RunDescriptor) -> RunResult:
    """Run one descriptor to the end with the twin in-process."""
    sc, ca = keys.state(ROBOT_ID), keys.cmd(ROBOT_ID)
    channels = {sc: desc.channel("sc"), ca: desc.channel("ca")}
    transport = InMemoryTransport(channels)
    adapter = TwinAdapter.for_run(desc)
    # the robot agent gets the descriptor as plain data, as it would over the network
    robot = RobotAgent(RunDescriptor.from_dict(desc.to_dict()), adapter, transport, ROBOT_ID)
    controller = ControllerAgent(desc, transport, ROBOT_ID)
    for k in range(desc.steps):
        robot.sample(k)
        controller.step(k)
        robot.actuate(k)
    netem = {"sc": channels[sc].stats(), "ca": channels[ca].stats()}
    figures = metrics.run_figures(desc, robot.summary(), controller.summary(), netem)
    return RunResult(desc, figures, robot.trace, controller.trace)
