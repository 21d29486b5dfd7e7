"""The in-process simulator: the robot-agent and controller-agent logic over the in-memory transport.

The loop is the lockstep schedule of a distributed run (hil.transport.lockstep): at each step the
robot agent samples (and maybe sends), the controller agent steps, then the robot agent applies the
commands due and lets dt pass. Only the transport differs from a run over Zenoh. Scheduled channel changes
(``changes``) start new configuration versions at given steps on both agents, as a live
``hil channel set`` does in a distributed run, so that such a run can be reproduced here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from controller_agent.agent import ControllerAgent, ControllerTrace
from hil.control import metrics
from hil.protocol import keys
from hil.protocol.descriptor import RunDescriptor
from hil.transport import InMemoryTransport, lockstep
from robot_agent.adapters.twin import TwinAdapter
from robot_agent.agent import RobotAgent, RobotTrace

ROBOT_ID = "r1"


@dataclass
class RunResult:
    """A finished run: its descriptor, its figures (the JSON keys), the two sides' traces, their
    summaries (RobotAgent.summary, ControllerAgent.summary) and, if asked for, every message
    published, as (key, message)."""

    descriptor: RunDescriptor
    figures: dict
    robot: RobotTrace
    controller: ControllerTrace
    summaries: tuple[dict, dict] = ({}, {})
    published: list[tuple[str, Any]] = field(default_factory=list)

    def events(self) -> Sequence[int]:
        """Step indices of the scheme's events: sensor transmissions in sc, actuator ones otherwise."""
        return metrics.event_steps(self.descriptor.mode, self.robot.sent, self.controller.sent)


def run(desc: RunDescriptor, changes: dict[int, dict] | None = None, keep: bool = False) -> RunResult:
    """Run one descriptor to the end with the twin in-process; ``changes`` maps steps to the
    channel changes that take effect there (RunDescriptor.changed); ``keep``: keep every message
    published (``hil sim --record``)."""
    sc, ca = keys.state(ROBOT_ID), keys.cmd(ROBOT_ID)
    published: list[tuple[str, Any]] = []
    transport = InMemoryTransport({sc: desc.channel("sc"), ca: desc.channel("ca")},
                                  tap=(lambda key, msg: published.append((key, msg))) if keep else None)
    adapter = TwinAdapter.for_run(desc)
    # the robot agent gets the descriptor as plain data, as it would over the network
    robot = RobotAgent(RunDescriptor.from_dict(desc.to_dict()), adapter, transport, ROBOT_ID)
    controller = ControllerAgent(desc, transport, ROBOT_ID)
    versions, starts = {desc.version: desc}, {}
    # each version's channels wait, as the agents prepare them before it starts
    for k, change in sorted((changes or {}).items()):
        new = versions[max(versions)].changed(change)
        versions[new.version], starts[k] = new, new
        transport.channels[sc].add(new.version, new.channel("sc"))
        transport.channels[ca].add(new.version, new.channel("ca"))

    def begin(agent):  # a side's step boundary: a change starts there (nothing to do without changes)
        if not starts:
            return None
        return lambda k: agent.reconfigure(starts[k], k) if k in starts else None

    lockstep.in_process(lockstep.robot_side(robot, desc.steps, begin(robot)),
                        lockstep.controller_side(controller, desc.steps, begin(controller)))
    netem = {"sc": transport.channels[sc].stats(), "ca": transport.channels[ca].stats()}
    phases = {v: (d, {"sc": transport.channels[sc].stats([v]), "ca": transport.channels[ca].stats([v])})
              for v, d in versions.items()}
    summaries = robot.summary(), controller.summary()
    figures = metrics.run_figures(desc, *summaries, netem, phases)
    return RunResult(desc, figures, robot.trace, controller.trace, summaries, published)
