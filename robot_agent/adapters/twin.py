"""The in-process twin: the scenario's plant model integrated with RK4, behind the adapter interface."""

from __future__ import annotations

import math
from collections.abc import Sequence

from hil.control.models import RobotModel, rk4
from hil.control.patrolbot import Ramp, Sensor, quantised_command
from robot_agent.adapters.base import RobotAdapter, Vec


class TwinAdapter(RobotAdapter):
    """Simulated robot.

    Parameters
    ----------
    model : plant model (hil.control.models), with its true parameters
    pose : initial (x [m], y [m], theta [rad]); the robot starts at rest
    plant_step : largest RK4 step [s]; the integration is independent of the control period
    sensor : what ``read`` reports of the true state (hil.control.patrolbot.Sensor; default: exact)
    arcos_commands : obey commands as an ARCOS robot does, in VEL [whole mm/s] and RVEL [whole deg/s]

    The input follows each command at once unless ``set_ramp`` limits how fast it may change,
    as an ARCOS robot's acceleration profile does (the model of section 5.2 has its own velocity
    dynamics on top). ``truth`` is the state itself, whatever the sensor reports.
    """

    def __init__(self, model: RobotModel, pose: Sequence[float], plant_step: float = 0.005,
                 sensor: Sensor | None = None, arcos_commands: bool = False):
        self.model = model
        self.x: Vec = (float(pose[0]), float(pose[1]), float(pose[2]), 0.0, 0.0)
        self.t = 0.0
        self.u: Vec = (0.0, 0.0)  # the input acting on the plant
        self.target: Vec = (0.0, 0.0)  # the last command, clamped
        self.ramps = (Ramp(), Ramp())
        self.plant_step = plant_step
        self.sensor = sensor or Sensor()
        self.arcos_commands = arcos_commands

    @classmethod
    def for_run(cls, desc) -> TwinAdapter:
        """The twin a run descriptor describes: its plant, start pose, step, sensing and seed; with
        ``arcos`` sensing a velocity robot also takes its commands and accelerations as ARCOS does."""
        twin = cls(desc.model(), desc.initial_pose, desc.plant_step, desc.sensor(),
                   arcos_commands=desc.arcos_actuation)
        if desc.arcos_actuation:
            for i, (up, down) in enumerate((desc.accel[:2], desc.accel[2:])):
                twin.set_ramp(i, up)
                twin.set_ramp(i, down, decel=True)
        return twin

    def read(self) -> tuple[Vec, Vec]:
        return self.sensor.read(self.x)

    def truth(self) -> tuple[Vec, Vec]:
        return self.x[:3], self.x[3:]

    def command(self, u: Sequence[float]) -> None:
        lim = self.limits()
        target = tuple(max(-m, min(m, float(c))) for c, m in zip(u, lim))
        self.target = quantised_command(target) if self.arcos_commands else target
        if not self._ramped():
            self.u = self.target

    def halt(self) -> None:
        """Zero the command and the input at once, past any deceleration ramp (an e-stop)."""
        self.command((0.0, 0.0))
        self.u = (0.0, 0.0)

    def set_ramp(self, index: int, rate: float, decel: bool = False) -> None:
        """Limit how fast input ``index`` speeds up (or, with ``decel``, slows down) [unit/s]; inf: at once."""
        setattr(self.ramps[index], "decel" if decel else "accel", rate if rate > 0 else math.inf)

    def _ramped(self) -> bool:
        return any(r.limited for r in self.ramps)

    def limits(self) -> tuple[float, float]:
        return self.model.limits()

    def advance(self, dt: float) -> None:
        n = max(1, math.ceil(dt / self.plant_step - 1e-9))
        if not self._ramped() and self.sensor.sensing == "ideal":
            self.x = rk4(self.model.rhs, self.t, self.x, self.u, dt, n)
        else:
            self.x = self.sensor.integrate(self.t, dt, self.x, self._step, n)
        self.t += dt

    def _step(self, t: float, x: Vec, h: float) -> Vec:
        """x after h [s] from t: the inputs move along their ramps, the plant follows (one RK4 step)."""
        self.u = tuple(r.toward(u, goal, h) for u, goal, r in zip(self.u, self.target, self.ramps))
        return rk4(self.model.rhs, t, x, self.u, h)
