"""State predictor for state and input delays (5.42).

    x-hat-dot = f(x-hat, u(t)) - K (x-hat(t - tau) - x(t - tau_rc))

x-hat(t) predicts the state the plant will have when the command sent now reaches it,
x(t + tau_ca). A measurement sampled at robot time s is therefore compared with the prediction
made for it, x-hat(s - tau_ca): with s = t - tau_rc this is the printed x-hat(t - tau).

Measurements reach the controller only on sensor events, so the correction is applied when a
measurement arrives, as the correction the continuous term would have made since the previous
measurement: x-hat <- x-hat - (1 - exp(-K h)) eps, with h the time since the previous
measurement's sample, capped at the round trip tau (so that corrections not yet visible in
x-hat(s - tau_ca) are not made twice). With a measurement every dt this is the exponential
discretisation of (5.42)'s correction (K dt to first order) (docs/errata.md).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

from hil.control.backstepping import wrap
from hil.control.models import RobotModel, rk4
from hil.control.sampling import at_or_before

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
    _last_sample: float = field(default=0.0, repr=False)

    def measure(self, t: float, match: float, x: Sequence[float]) -> None:
        """Correct x-hat at time t [s] with a measurement x = (q, nu) whose matching prediction is
        x-hat(``match``) (the controller's time at which x-hat predicted the sampled instant: the
        sample time minus tau_ca for constant delays; ControllerAgent measures it)."""
        if self.x_hat is None:
            self.x_hat = tuple(x)
            self._history.append((match, self.x_hat))
            self._last_sample = match
            return
        past = self._prediction_at(match)
        eps = [p - m for p, m in zip(past, x)]
        eps[2] = wrap(eps[2])
        h = max(0.0, min(match - self._last_sample, t - match))
        self._last_sample = max(self._last_sample, match)  # jitter can bring an older match later
        self.x_hat = tuple(a - (1.0 - math.exp(-k * h)) * e for a, k, e in zip(self.x_hat, self.gains, eps))

    def step(self, t: float, dt: float, u: Sequence[float]) -> None:
        """Record x-hat(t), then advance it over dt [s] with the command u sent at t."""
        if self.x_hat is None:
            return
        self._history.append((t, self.x_hat))
        while self._history and self._history[0][0] < t - self.horizon:
            self._history.popleft()
        self.x_hat = rk4(self.model.rhs, t, self.x_hat, u, dt)

    def _prediction_at(self, when: float) -> Vec:
        best = self._history[0][1]
        for t, x in self._history:
            if not at_or_before(t, when):
                break
            best = x
        return best
