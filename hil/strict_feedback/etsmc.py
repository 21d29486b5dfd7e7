"""The event-triggered sliding-mode controller (ETSMC) of Appendix A.1, the baseline of Table 2.1.

For the manipulator (2.62), with the sliding variable s = c^T x, c = (c1, 1) (A.1), the law (A.2)

    u = -0.5 x2 + (MgL/J) sin x1 + (B/J) x2 - K sign(s)     (0.5 = c1: then s-dot = -K sign(s))

is evaluated on the last transmitted state x(t_i) and held; the state is transmitted again when
(A.3) fails, i.e. when L |c| |e| >= sigma alpha with e = x(t_i) - x(t) (a sensor-side scheme;
ERRATA: L is a Lipschitz constant, and ETSMC uses the true B). Appendix A.1's values: c1 = 0.5,
K = 1, L = 6, sigma = 0.8, alpha = 0.8.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hil.strict_feedback.loop import Decision
from hil.strict_feedback.plants import SingleLinkManipulator

Vec = tuple[float, ...]


@dataclass
class SlidingModeScheme:
    """ETSMC (A.1)-(A.3) on the manipulator; a ``hil.strict_feedback.loop.Scheme``.

    Parameters
    ----------
    plant : the manipulator whose (true) parameters the law uses
    c1 : slope of the sliding line [1/s]
    K : switching gain [N m]
    L : Lipschitz constant of the trigger (A.3)
    sigma, alpha : the trigger's threshold factors, sigma alpha [rad]
    """

    plant: SingleLinkManipulator = field(default_factory=SingleLinkManipulator)
    c1: float = 0.5
    K: float = 1.0
    L: float = 6.0
    sigma: float = 0.8
    alpha: float = 0.8
    _held: Vec | None = field(default=None, init=False)  # x(t_i)
    _u: Vec = field(default=(0.0,), init=False)

    def law(self, x: Vec) -> Vec:
        """(A.2) at state x, with its 0.5 written as c1 (which it is)."""
        p = self.plant
        s = self.c1 * x[0] + x[1]
        sign = (s > 0) - (s < 0)
        return (-self.c1 * x[1] + p.MgL / p.J * math.sin(x[0]) + p.B / p.J * x[1] - self.K * sign,)

    def fires(self, x: Vec) -> bool:
        """(A.3) fails: L |c| |x(t_i) - x| >= sigma alpha (always at the first sample)."""
        if self._held is None:
            return True
        e = math.hypot(self._held[0] - x[0], self._held[1] - x[1])
        return self.L * math.hypot(self.c1, 1.0) * e >= self.sigma * self.alpha

    def step(self, k: int, t: float, x: Vec) -> Decision:
        event = self.fires(x)
        if event:
            self._held, self._u = x, self.law(x)
        return Decision(self._u, event, event)
