"""State predictor for state and input delays (5.42).

    x-hat-dot = f(x-hat, u(t)) - K (x-hat(t - tau) - x(t - tau_rc))

x-hat(t) predicts the state the plant will have when the command sent now reaches it,
x(t + tau_ca). A measurement sampled at robot time s is therefore compared with the prediction
made for it, x-hat(s - tau_ca): with s = t - tau_rc this is the printed x-hat(t - tau), and taking
s from the measurement itself (its age) keeps the correction right when the delay varies.

Measurements reach the controller only on sensor events; the correction term is applied in the
step in which a measurement arrives and is zero in between ("no news, no correction"); with a
measurement every dt this is the forward-Euler discretisation of (5.42) (docs/errata.md).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Sequence

from hil.control.backstepping import wrap
from hil.models import RobotModel, rk4

Vec = tuple[float, ...]


@dataclass
class StatePredictor:
    """Predictor (5.42) on the robot model with known parameters.

    Parameters
    ----------
    model : plant model with the controller's nominal parameters
    gains : diagonal of K, five entries [1/s]; stability needs K tau small (5.60)
    tau_ca : controller-to-actuator delay the prediction spans [s]
    horizon : how long predictions are kept for matching measurements [s]
    """

    model: RobotModel
    gains: Vec
    tau_ca: float
    horizon: float = 5.0
    x_hat: Vec | None = None
    _history: deque = field(default_factory=deque, repr=False)
    _innovation: Vec | None = field(default=None, repr=False)

    def measure(self, t: float, sample_time: float, x: Sequence[float]) -> None:
        """Take a measurement x = (q, nu) sampled at ``sample_time`` [s], received at t [s]."""
        if self.x_hat is None:
            self.x_hat = tuple(x)
            self._history.append((sample_time - self.tau_ca, self.x_hat))
            return
        past = self._prediction_at(sample_time - self.tau_ca)
        eps = [p - m for p, m in zip(past, x)]
        eps[2] = wrap(eps[2])
        self._innovation = tuple(eps)

    def step(self, t: float, dt: float, u: Sequence[float]) -> None:
        """Record x-hat(t), then advance it over dt [s] with the command u sent at t."""
        if self.x_hat is None:
            return
        self._history.append((t, self.x_hat))
        while self._history and self._history[0][0] < t - self.horizon:
            self._history.popleft()
        x = rk4(self.model.rhs, t, self.x_hat, u, dt)
        if self._innovation is not None:
            x = tuple(a - dt * k * e for a, k, e in zip(x, self.gains, self._innovation))
            self._innovation = None
        self.x_hat = x

    def _prediction_at(self, when: float) -> Vec:
        best = self._history[0][1]
        for t, x in self._history:
            if t > when + 1e-9:
                break
            best = x
        return best
