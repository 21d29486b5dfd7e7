"""The in-process twin: the scenario's plant model integrated with RK4, behind the adapter interface."""

from __future__ import annotations

import math
import random
from typing import Sequence

from hil.models import RobotModel, rk4
from robot_agent.adapters.base import RobotAdapter, Vec


class TwinAdapter(RobotAdapter):
    """Simulated robot.

    Parameters
    ----------
    model : plant model (hil.models), with its true parameters
    pose : initial (x [m], y [m], theta [rad]); the robot starts at rest
    plant_step : largest RK4 step [s]; the integration is independent of the control period
    noise : standard deviations of the measurement noise on (x, y, theta, v, w)
    seed : seed of the noise

    The input follows each command at once unless ``set_ramp`` limits how fast it may change,
    as an ARCOS robot's SETA/SETRA do (the model of section 5.2 has its own velocity dynamics).
    """

    def __init__(self, model: RobotModel, pose: Sequence[float], plant_step: float = 0.005,
                 noise: Sequence[float] = (0.0,) * 5, seed: int = 0):
        self.model = model
        self.x: Vec = (float(pose[0]), float(pose[1]), float(pose[2]), 0.0, 0.0)
        self.t = 0.0
        self.u: Vec = (0.0, 0.0)  # the input acting on the plant
        self.target: Vec = (0.0, 0.0)  # the last command, clamped
        self.ramp = [[math.inf, math.inf], [math.inf, math.inf]]  # per input: (accel, decel) [unit/s]
        self.plant_step = plant_step
        self.noise = tuple(noise)
        self._rng = random.Random(seed)

    @classmethod
    def for_run(cls, desc) -> "TwinAdapter":
        """The twin a run descriptor describes: its plant, start pose, step, noise and seed."""
        return cls(desc.model(), desc.initial_pose, desc.plant_step, desc.sensor_noise, desc.seed)

    def read(self) -> tuple[Vec, Vec]:
        x = self.x
        if any(self.noise):
            x = tuple(a + self._rng.gauss(0.0, s) if s else a for a, s in zip(x, self.noise))
        return x[:3], x[3:]

    def command(self, u: Sequence[float]) -> None:
        lim = self.limits()
        self.target = tuple(max(-m, min(m, float(c))) for c, m in zip(u, lim))
        if not self._ramped():
            self.u = self.target

    def halt(self) -> None:
        """Zero the command and the input at once, past any deceleration ramp (an e-stop)."""
        self.command((0.0, 0.0))
        self.u = (0.0, 0.0)

    def set_ramp(self, index: int, rate: float, decel: bool = False) -> None:
        """Limit how fast input ``index`` speeds up (or, with ``decel``, slows down) [unit/s]; inf: at once."""
        self.ramp[index][int(decel)] = rate if rate > 0 else math.inf

    def _ramped(self) -> bool:
        return any(math.isfinite(r) for pair in self.ramp for r in pair)

    def limits(self) -> tuple[float, float]:
        return self.model.limits()

    def advance(self, dt: float) -> None:
        n = max(1, math.ceil(dt / self.plant_step - 1e-9))
        if not self._ramped():
            self.x = rk4(self.model.rhs, self.t, self.x, self.u, dt, n)
        else:
            h = dt / n
            for i in range(n):
                self.u = tuple(_toward(u, goal, rates, h) for u, goal, rates in zip(self.u, self.target, self.ramp))
                self.x = rk4(self.model.rhs, self.t + i * h, self.x, self.u, h)
        self.t += dt


def _toward(u: float, goal: float, rates: list[float], h: float) -> float:
    """u moved toward goal over h [s]: at rates[0] while speeding up, rates[1] while slowing down
    (a reversal slows down to zero first)."""
    if u * goal < 0.0:
        goal = 0.0
    step = (rates[0] if abs(goal) > abs(u) else rates[1]) * h
    return goal if abs(goal - u) <= step else u + math.copysign(step, goal - u)
