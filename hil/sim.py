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
from netem import Channel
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
        return event_steps(self.descriptor, self.robot, self.controller)


def event_steps(desc: RunDescriptor, robot: RobotTrace, controller: ControllerTrace) -> list[int]:
    """The events whose inter-event times a run reports (docs/metrics.md)."""
    return robot.sent if desc.mode == "sc" else controller.sent


def run(desc: RunDescriptor) -> RunResult:
    """Run one descriptor to the end with the twin in-process."""
    sc, ca = keys.state(ROBOT_ID), keys.cmd(ROBOT_ID)
    channels = {sc: Channel(desc.delay_sc), ca: Channel(desc.delay_ca)}
    transport = InMemoryTransport(channels)
    adapter = TwinAdapter(desc.model(), desc.initial_pose, desc.plant_step, desc.sensor_noise, desc.seed)
    # the robot agent gets the descriptor as plain data, as it would over the network
    robot = RobotAgent(RunDescriptor.from_dict(desc.to_dict()), adapter, transport, ROBOT_ID)
    controller = ControllerAgent(desc, transport, ROBOT_ID)
    for k in range(desc.steps):
        robot.sample(k)
        controller.step(k)
        robot.actuate(k)
    netem = {"sc": channels[sc].stats(), "ca": channels[ca].stats()}
    figures = summarize(desc, robot, controller, netem)
    return RunResult(desc, figures, robot.trace, controller.trace)


def summarize(desc: RunDescriptor, robot: RobotAgent, controller: ControllerAgent, netem: dict) -> dict:
    """The run's figures, keyed as in the JSON output (docs/metrics.md)."""
    T, dt = desc.T, desc.dt
    rc, cc = robot.counters(), controller.counters()
    ex, ey, eth = robot.trace.errors()
    pos = [(x * x + y * y) ** 0.5 for x, y in zip(ex, ey)]
    e1, e2 = metrics.max_by_half(robot.trace.t, pos, T)
    h1, h2 = metrics.max_by_half(robot.trace.t, eth, T)
    iet_min, iet_mean, iet_max = metrics.iet_stats(event_steps(desc, robot.trace, controller.trace), dt)
    usage_s = metrics.usage_pct(rc["tx_sensor"], dt, T)
    usage_a = metrics.usage_pct(cc["tx_actuator"], dt, T)
    usage_c = metrics.usage_pct(cc["control_updates"], dt, T)
    return {
        "scenario": desc.scenario, "label": desc.label, "mode": desc.mode,
        "zeta": None if desc.mode == "tt" else desc.zeta, "uncertainty": desc.uncertainty,
        "compensation": desc.compensation, "sensor_trigger": desc.sensor_trigger,
        "T": T, "dt": dt, "seed": desc.seed, "delay_sc": desc.delay_sc, "delay_ca": desc.delay_ca,
        "control_updates": cc["control_updates"], "tx_sensor": rc["tx_sensor"], "tx_actuator": cc["tx_actuator"],
        "usage_sensor_pct": usage_s, "usage_actuator_pct": usage_a,
        "saving_sensor_pct": 100.0 - usage_s, "saving_actuator_pct": 100.0 - usage_a,
        "saving_total_pct": metrics.saving_total_pct(usage_c, usage_s, usage_a),
        "ise": metrics.ise(ex, ey, dt), "max_err_first_half": e1, "max_err_second_half": e2,
        "max_heading_err_first_half": h1, "max_heading_err_second_half": h2,
        "l2_u": metrics.l2_norm(robot.trace.u),
        "iet_min": iet_min, "iet_mean": iet_mean, "iet_max": iet_max,
        "j_positive_steps": cc["j_positive_steps"] if desc.mode != "sc" else None,
        "projection_steps": cc["projection_steps"],
        "clamped_commands": rc["clamped"], "dropped_commands": rc["dropped"], "dropped_states": cc["dropped"],
        "netem": netem,
    }
