"""The benchmark plants of chapters 2 and 3, as update functions ``f(t, x, u)``; pure maths.

Both are in the parametric strict-feedback form x1-dot = x2, x2-dot = Phi(x)^T Theta + G u, with
the delayed input u(t - tau) supplied by the loop (hil.strict_feedback.loop).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

Vec = tuple[float, ...]


@dataclass(frozen=True)
class MimoModel:
    """What a chapter-3 scheme knows of a plant of the class (3.2):
    X1-dot = X2, X2-dot = Phi(X)^T Theta + G u, with X = (X1, X2), X1, X2, u in R^n.

    Parameters
    ----------
    phi : X (2n,) -> Phi(X), a (d, n) array
    theta : Theta, (d,)
    G : the input matrix, (n, n)
    """

    phi: Callable[[np.ndarray], np.ndarray]
    theta: np.ndarray
    G: np.ndarray

    @property
    def n(self) -> int:
        """Number of inputs (and of outputs X1)."""
        return self.G.shape[0]

    def f(self, t: float, x: Sequence[float], u: Sequence[float]) -> Vec:
        """(3.2) as an update function."""
        state = np.asarray(x, dtype=float)
        n = self.n
        return tuple(np.concatenate((state[n:], self.phi(state).T @ self.theta + self.G @ np.asarray(u, dtype=float))))


@dataclass(frozen=True)
class SingleLinkManipulator:
    """The single-link manipulator (2.61), in the state form (2.62).

    J q-ddot + B q-dot + M g_a L sin q = u(t - tau); state x = (q [rad], q-dot [rad/s]),
    input u [N m]. (2.62) as printed lets u enter x2-dot directly, where (2.61) gives u / J: the
    same for section 2.4's J = 1, and the form the chapter's laws (2.64), (A.2) are written for;
    the code follows (2.62). Section 2.4's values: M g_a L = 10 N m, J = 1 kg m^2, B = 2 N m s.

    Parameters
    ----------
    J : total rotational inertia [kg m^2]
    B : damping coefficient [N m s] (the unknown parameter of the adaptive schemes)
    MgL : M g_a L, the gravity torque amplitude [N m]
    """

    J: float = 1.0
    B: float = 2.0
    MgL: float = 10.0

    n = 2  # state dimension
    m = 1  # input dimension

    def f(self, t: float, x: Sequence[float], u: Sequence[float]) -> Vec:
        """(2.62): x1-dot = x2, x2-dot = -(MgL/J) sin x1 - (B/J) x2 + u."""
        return (x[1], -self.MgL / self.J * math.sin(x[0]) - self.B / self.J * x[1] + u[0])


@dataclass(frozen=True)
class CylindricalArm:
    """The three-link cylindrical robotic arm (3.64) of section 3.4 (after Huang et al. [3]).

    State x = (x1, x2, x3, x4, x5, x6): the three joint coordinates (rotation [rad], height [m],
    reach [m]) and their rates; input u = (u1 [N m], u2 [N], u3 [N]). With
    Theta = (2 m2 / J, g, m2), G = diag(1/J, 1/(m1 + m2), 1/m2) and
    Phi = diag(x3 x4 x6, x3, -x3 x4), the rates obey X2-dot = Phi^T Theta + G u.
    Section 3.4's values: m1 = 3 kg, m2 = 1 kg, J = 5 kg m^2; g = 9.81 m/s^2.

    Parameters
    ----------
    m1, m2 : link masses [kg]
    J : rotational inertia of the base [kg m^2]
    g : the coefficient of x3 in the x5 equation, as (3.64) writes it [m/s^2 per m]
    """

    m1: float = 3.0
    m2: float = 1.0
    J: float = 5.0
    g: float = 9.81

    n = 6
    m = 3

    def theta(self) -> Vec:
        """Theta = (2 m2 / J, g, m2) of (3.68)."""
        return (2.0 * self.m2 / self.J, self.g, self.m2)

    def g_diag(self) -> Vec:
        """The diagonal of G = diag(1/J, 1/(m1 + m2), 1/m2)."""
        return (1.0 / self.J, 1.0 / (self.m1 + self.m2), 1.0 / self.m2)

    @staticmethod
    def phi_diag(x: Sequence[float] | np.ndarray) -> Vec:
        """The diagonal of Phi(x) = diag(x3 x4 x6, x3, -x3 x4)."""
        return (x[2] * x[3] * x[5], x[2], -x[2] * x[3])

    def model(self) -> MimoModel:
        """The arm as (3.2): Phi = diag(x3 x4 x6, x3, -x3 x4), Theta, G (what a scheme with known
        parameters knows)."""
        return MimoModel(lambda x: np.diag(self.phi_diag(x)), np.array(self.theta()), np.diag(self.g_diag()))

    def f(self, t: float, x: Sequence[float], u: Sequence[float]) -> Vec:
        """(3.64): X1-dot = X2, X2-dot = Phi(x)^T Theta + G u."""
        acc = tuple(p * th + g * ui for p, th, g, ui in zip(self.phi_diag(x), self.theta(), self.g_diag(), u))
        return (x[3], x[4], x[5], *acc)
