"""The auxiliary compensation system for input delay (5.14) (the chapter-2 form is (2.35)).

    eta1-dot = S eta2 - kappa1 eta1
    eta2-dot = G-hat (u^ET(t) - u^ET(t - tau))

eta2 approximates the integral of G-hat u^ET over [t - tau, t]: what has been commanded but has
not yet reached the plant. The control law uses Z1 = q - q_r + eta1 and Z2 = nu - alpha1 + eta2
(5.15, 5.16).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

Vec = tuple[float, ...]


@dataclass
class AuxiliaryCompensator:
    """State (eta1 [m, m, rad], eta2 [m/s, rad/s]) of (5.14), integrated by forward Euler at dt.

    Parameters
    ----------
    kappa1 : decay rate of eta1 [1/s], > 1/2 (Proposition 5)
    """

    kappa1: float
    eta1: Vec = (0.0, 0.0, 0.0)
    eta2: Vec = (0.0, 0.0)

    def eta1_dot(self, heading: float) -> Vec:
        """eta1-dot = S(heading) eta2 - kappa1 eta1."""
        e1, e2, k = self.eta1, self.eta2, self.kappa1
        return (
            math.cos(heading) * e2[0] - k * e1[0],
            math.sin(heading) * e2[0] - k * e1[1],
            e2[1] - k * e1[2],
        )

    def step(self, dt: float, heading: float, g_hat: Sequence[float], u_now: Sequence[float],
             u_delayed: Sequence[float]) -> None:
        """Advance over dt [s]; g_hat = (g11, g12, g21, g22); u_now = u^ET(t), u_delayed = u^ET(t - tau)."""
        d1 = self.eta1_dot(heading)
        du0, du1 = u_now[0] - u_delayed[0], u_now[1] - u_delayed[1]
        self.eta1 = tuple(e + dt * d for e, d in zip(self.eta1, d1))
        self.eta2 = (
            self.eta2[0] + dt * (g_hat[0] * du0 + g_hat[1] * du1),
            self.eta2[1] + dt * (g_hat[2] * du0 + g_hat[3] * du1),
        )
