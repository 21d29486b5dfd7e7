"""Plant models of the mobile robot (thesis chapters 4 and 5), pure maths, no I/O.

Both dynamic models share the form

    q-dot  = S(q) nu                       (4.2), S from (4.3)
    nu-dot = phi(nu) Theta + G(P) u - h(P)  (4.12) / (5.10)

with a regressor ``phi`` (2 x n_theta) that is linear in the parameters ``Theta`` and an
input map ``G(P) u - h(P) = Y(u) P`` that is linear in the parameters ``P``. The plant evaluates
it with the true (possibly time-varying) parameters, the adaptive controller with its estimates:
one structure, used by both.

State vector ``x = (x [m], y [m], theta [rad], v [m/s], w [rad/s])``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

Vec = tuple[float, ...]
Rhs = Callable[[float, Vec, Sequence[float]], Vec]


def unicycle(q: Sequence[float], nu: Sequence[float]) -> Vec:
    """Kinematics (4.1)-(4.3): q-dot = S(q) nu.

    Parameters
    ----------
    q : (x [m], y [m], theta [rad])
    nu : (v [m/s], w [rad/s])
    """
    v = nu[0]
    return (v * math.cos(q[2]), v * math.sin(q[2]), nu[1])


def rk4(f: Rhs, t: float, x: Vec, u: Sequence[float], dt: float, substeps: int = 1) -> Vec:
    """Integrate ``x-dot = f(t, x, u)`` over ``dt`` [s] with ``substeps`` RK4 steps, u held.

    The mobile robot's five states take ``_rk4_5``: the same arithmetic, term for term, written
    out (the simulator's hottest loop); other sizes take the general form.
    """
    if len(x) == 5:
        return _rk4_5(f, t, x, u, dt / substeps, substeps)
    h = dt / substeps
    h2, h6 = 0.5 * h, h / 6.0
    for _ in range(substeps):
        k1 = f(t, x, u)
        k2 = f(t + h2, tuple([a + h2 * b for a, b in zip(x, k1)]), u)
        k3 = f(t + h2, tuple([a + h2 * b for a, b in zip(x, k2)]), u)
        k4 = f(t + h, tuple([a + h * b for a, b in zip(x, k3)]), u)
        x = tuple([a + h6 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)])
        t += h
    return x


def _rk4_5(f: Rhs, t: float, x: Vec, u: Sequence[float], h: float, substeps: int) -> Vec:
    h2, h6 = 0.5 * h, h / 6.0
    x0, x1, x2, x3, x4 = x
    for _ in range(substeps):
        a0, a1, a2, a3, a4 = f(t, (x0, x1, x2, x3, x4), u)
        b0, b1, b2, b3, b4 = f(t + h2, (x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3, x4 + h2 * a4), u)
        c0, c1, c2, c3, c4 = f(t + h2, (x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3, x4 + h2 * b4), u)
        d0, d1, d2, d3, d4 = f(t + h, (x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4), u)
        x0 = x0 + h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        x1 = x1 + h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        x2 = x2 + h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        x3 = x3 + h6 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        x4 = x4 + h6 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        t += h
    return x0, x1, x2, x3, x4


@dataclass(frozen=True)
class TorqueRobot:
    """Torque-input dynamic model (4.12)-(4.13) of section 4.2.

    Parameters
    ----------
    m : mass [kg]
    r : wheel radius [m]
    b : half the wheel track [m]
    d : distance from the wheel axle to the centre of mass [m]
    I : moment of inertia [kg m^2]
    uncertain : if true, I(t) = I + 0.5 sin t and d(t) = d + 0.4 sin 2t (section 4.5)
    literal_g : if true, G's second row as printed in (4.13), without the 1/r of (4.7)
        (docs/errata.md, 4.13)
    u_max : torque limit per wheel [N m]

    Inputs u = (tau_r, tau_l) [N m]. Theta = (d, m d / (m d^2 + I)),
    P = vec(G) = (g11, g12, g21, g22), h = 0.
    """

    m: float = 10.0
    r: float = 0.1
    b: float = 0.5
    d: float = 0.5
    I: float = 2.5
    uncertain: bool = False
    literal_g: bool = False
    u_max: float = 100.0

    kind = "torque"
    n_theta = 2
    n_p = 4
    g_index = (0, 1, 2, 3)  # entries of P that form G (kept invertible by projection)

    def parameters(self, t: float) -> tuple[Vec, Vec]:
        """True (Theta, P) at time t [s]."""
        d, inertia = self.d, self.I
        if self.uncertain:
            inertia += 0.5 * math.sin(t)
            d += 0.4 * math.sin(2.0 * t)
        j = self.m * d * d + inertia
        g1 = 1.0 / (self.m * self.r)
        g2 = self.b / j if self.literal_g else self.b / (j * self.r)
        return (d, self.m * d / j), (g1, g1, g2, -g2)

    @staticmethod
    def phi(v: float, w: float) -> tuple[Vec, Vec]:
        """Regressor phi(nu) of (4.13), rows (2 x 2), for v [m/s], w [rad/s]."""
        return (w * w, 0.0), (0.0, -v * w)

    @staticmethod
    def g_matrix(p: Sequence[float]) -> tuple[float, float, float, float]:
        """G(P) as (g11, g12, g21, g22)."""
        return p[0], p[1], p[2], p[3]

    @staticmethod
    def h(p: Sequence[float]) -> tuple[float, float]:
        """Input offset h(P); zero for the torque model."""
        return 0.0, 0.0

    @staticmethod
    def regressor(u: Sequence[float]) -> tuple[Vec, Vec]:
        """Y(u) with G(P) u - h(P) = Y(u) P, rows (2 x 4), for torques u [N m]."""
        return (u[0], u[1], 0.0, 0.0), (0.0, 0.0, u[0], u[1])

    @functools.cached_property
    def _nominal(self) -> tuple[Vec, Vec]:
        """(Theta, P) of a robot whose parameters do not vary, computed once."""
        return self.parameters(0.0)

    def rhs(self, t: float, x: Vec, u: Sequence[float]) -> Vec:
        """x-dot of (4.14) for state x and torques u: phi(nu) Theta + G u, written out."""
        (th1, th2), (g11, g12, g21, g22) = self.parameters(t) if self.uncertain else self._nominal
        v, w = x[3], x[4]  # q-dot of unicycle(), written out
        return (v * math.cos(x[2]), v * math.sin(x[2]), w,
                th1 * w * w + g11 * u[0] + g12 * u[1], -th2 * v * w + g21 * u[0] + g22 * u[1])

    def limits(self) -> tuple[float, float]:
        """Input limits (|u1|, |u2|)."""
        return self.u_max, self.u_max


@dataclass(frozen=True)
class VelocityRobot:
    """Velocity-input dynamic model of commercial robots (5.10)-(5.11), signs of (5.41).

    v-dot = -Theta1 v + Theta2 w^2 + p1 v_in - p3
    w-dot = -Theta3 v w - Theta4 w + p2 w_in

    The defaults are PatrolBot-like (docs/patrolbot.md): first-order velocity loops with a time
    constant of 0.4 s (Theta1 = Theta4 = p1 = p2 = 2.5 1/s, unit steady-state gain), weak
    coupling (Theta2 = 0.05 m, Theta3 = 0.05 1/m), p3 = 0, and the operational limits of a
    PatrolBot as MobileSim's CONFIG reports them (2.2 m/s, 150 deg/s).

    Parameters
    ----------
    theta : (Theta1 [1/s], Theta2 [m], Theta3 [1/m], Theta4 [1/s])
    p : (p1 [1/s], p2 [1/s], p3 [m/s^2])
    uncertain : if true, Theta(t) = Theta(0) (1 + 0.5 sin t) (section 5.3.3)
    v_max : linear velocity limit [m/s]
    w_max : angular velocity limit [rad/s]

    Inputs u = (v_in [m/s], w_in [rad/s]).
    """

    theta: Vec = (2.5, 0.05, 0.05, 2.5)
    p: Vec = (2.5, 2.5, 0.0)
    uncertain: bool = False
    v_max: float = 2.2
    w_max: float = math.radians(150.0)

    kind = "velocity"
    n_theta = 4
    n_p = 3
    g_index = (0, 1)

    def parameters(self, t: float) -> tuple[Vec, Vec]:
        """True (Theta, P) at time t [s]."""
        if self.uncertain:
            f = 1.0 + 0.5 * math.sin(t)
            return tuple(c * f for c in self.theta), self.p
        return self.theta, self.p

    def time_constants(self) -> tuple[float, float]:
        """(1 / Theta1, 1 / Theta4) [s]: how long v and w lag their inputs (nominal parameters);
        a robot whose input is zeroed comes to rest v / Theta1 [m] and w / Theta4 [rad] further on."""
        return 1.0 / self.theta[0], 1.0 / self.theta[3]

    @staticmethod
    def phi(v: float, w: float) -> tuple[Vec, Vec]:
        """Regressor phi(nu) of (5.11), rows (2 x 4), for v [m/s], w [rad/s]."""
        return (-v, w * w, 0.0, 0.0), (0.0, 0.0, -v * w, -w)

    @staticmethod
    def g_matrix(p: Sequence[float]) -> tuple[float, float, float, float]:
        """G(P) = diag(p1, p2) as (g11, g12, g21, g22)."""
        return p[0], 0.0, 0.0, p[1]

    @staticmethod
    def h(p: Sequence[float]) -> tuple[float, float]:
        """h-bar(P) = (p3, 0) of (5.11)."""
        return p[2], 0.0

    @staticmethod
    def regressor(u: Sequence[float]) -> tuple[Vec, Vec]:
        """Y(u) with G(P) u - h(P) = Y(u) P, rows (2 x 3), for u [m/s, rad/s]; Y(u)^T Z2 is Psi-bar of (5.28)."""
        return (u[0], 0.0, -1.0), (0.0, u[1], 0.0)

    def rhs(self, t: float, x: Vec, u: Sequence[float]) -> Vec:
        """x-dot of (5.12) for state x and velocity commands u: phi(nu) Theta + G u - h, written out."""
        (th1, th2, th3, th4), (p1, p2, p3) = self.parameters(t) if self.uncertain else (self.theta, self.p)
        v, w = x[3], x[4]  # q-dot of unicycle(), written out
        return (v * math.cos(x[2]), v * math.sin(x[2]), w,
                -th1 * v + th2 * w * w + p1 * u[0] - p3, -th3 * v * w - th4 * w + p2 * u[1])

    def limits(self) -> tuple[float, float]:
        """Input limits (|v_in| [m/s], |w_in| [rad/s])."""
        return self.v_max, self.w_max


RobotModel = TorqueRobot | VelocityRobot


def make_model(kind: str, params: dict) -> RobotModel:
    """Build a plant model from its kind (``torque`` or ``velocity``) and keyword parameters."""
    cls = {"torque": TorqueRobot, "velocity": VelocityRobot}[kind]
    kw = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    return cls(**kw)
