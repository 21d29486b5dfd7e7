"""The in-process twin: the scenario's plant model integrated with RK4, behind the adapter interface."""

from __future__ import annotations

import math
from collections.abc import Sequence

from hil.control.models import RobotModel, VelocityRobot, rk4
from hil.control.patrolbot import SERVO_TOLERANCE, Ramp, Sensor, Servo, quantised_command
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
    dynamics on top). ``move`` and ``turn_to`` hand an input to a position servo (ARCOS's MOVE and
    HEAD; hil.control.patrolbot.Servo) until ``cancel``. ``truth`` is the state itself, whatever the
    sensor reports.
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
        self.servos: list[tuple[Servo, float] | None] = [None, None]  # (servo, its speed limit) per input
        self.travelled = 0.0  # [m] the signed path length MOVE's servo measures, while one runs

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

    def move(self, distance: float, speed_max: float) -> None:
        """Translate ``distance`` [m] from here, at most ``speed_max`` [m/s] (ARCOS's MOVE)."""
        self._servo(0, self.travelled + distance, speed_max)

    def turn_to(self, heading: float, speed_max: float) -> None:
        """Turn to the true heading ``heading`` [rad] (unwrapped: the way to it is the robot's to
        take), at most ``speed_max`` [rad/s] (ARCOS's HEAD)."""
        self._servo(1, heading, speed_max)

    def _servo(self, index: int, target: float, speed_max: float) -> None:
        if not isinstance(self.model, VelocityRobot):
            raise ValueError("a position servo needs a velocity-input robot")
        self.servos[index] = (Servo(target, SERVO_TOLERANCE[index]), speed_max)

    def cancel(self, index: int) -> None:
        """End input ``index``'s servo: the input goes back to following ``command``."""
        self.servos[index] = None

    def place(self, pose: Sequence[float]) -> None:
        """Put the robot at the true pose (x [m], y [m], theta [rad]), its velocities kept."""
        self.x = (float(pose[0]), float(pose[1]), float(pose[2]), *self.x[3:])

    def _ramped(self) -> bool:
        return (self.ramps[0].limited or self.ramps[1].limited or self.servos[0] is not None
                or self.servos[1] is not None)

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
        self.u = tuple(r.toward(u, self._goal(i, x), h) for i, (u, r) in enumerate(zip(self.u, self.ramps)))
        after = rk4(self.model.rhs, t, x, self.u, h)
        if self.servos[0] is not None:
            self.travelled += math.copysign(math.hypot(after[0] - x[0], after[1] - x[1]), after[3])
        return after

    def _goal(self, index: int, x: Vec) -> float:
        """Where input ``index`` is headed: the command, or its servo's goal from where the robot
        would come to rest were its input zeroed now."""
        held = self.servos[index]
        if held is None:
            return self.target[index]
        servo, speed_max = held
        assert isinstance(self.model, VelocityRobot)  # _servo saw to it
        position = self.travelled if index == 0 else x[2]
        rest = position + x[3 + index] * self.model.time_constants()[index]
        return servo.goal(rest, speed_max, min(self.ramps[index].decel, 1e9))
