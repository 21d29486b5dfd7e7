"""Adaptive backstepping tracking control of the mobile robot (thesis chapters 4 and 5).

One law serves both robot models, written on their common linear-in-parameters structure
(``hil.control.models``):

    Z1 = q - q_r + eta1                                         (4.16) / (5.15)
    alpha1 = -S^T (C1 Z1 - q_r-dot - kappa1 eta1)               (4.21) / (5.21)
    Z2 = nu - alpha1 + eta2                                      (4.17) / (5.16)
    u = -G-hat^-1 (C2 Z2 - alpha1-dot + S^T Z1 + phi Theta-hat - h-hat)   (4.28) / (5.26)
    Theta-hat-dot = Gamma1 (phi^T Z2 - sigma (Theta-hat - Theta0))         (4.30) / (5.29)
    P-hat-dot     = Gamma2 (Y(u_d)^T Z2 - sigma (P-hat - P0))

with eta = 0 without the auxiliary compensation system (5.14), and u_d the command the plant
receives now (u^ET(t - tau)). Evaluated on event-held or predicted states and without the
alpha1-dot feed-forward it is the sensor-side law (4.41, 4.48, 4.50) / (5.72, 5.78).
Departures from the printed equations (wrapped heading error, the adaptive laws written as
derivatives of the estimates, the sign of phi Theta-hat in (4.48)/(5.78), the projection of
G-hat, the sigma-modification toward the nominal Theta0, P0, zero unless a robust trigger form is
chosen) are listed in docs/errata.md.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple, overload

from hil.control.models import RobotModel
from hil.control.references import RefSample

if TYPE_CHECKING:
    import numpy as np

Vec = tuple[float, ...]
ZERO3 = (0.0, 0.0, 0.0)
ZERO2 = (0.0, 0.0)


@overload
def wrap(angle: float) -> float: ...
@overload
def wrap(angle: np.ndarray) -> np.ndarray: ...
def wrap(angle: Any) -> Any:  # Any: compiled, it takes the fleet's arrays too (hil/native.py)
    """Angle [rad] wrapped to [-pi, pi), or an array of them."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class Gains(NamedTuple):
    """Design parameters, as diagonals.

    c1 : C1 [1/s] (3); c2 : C2 [1/s] (2); kappa1 : decay rate of (5.14) [1/s];
    gamma1, gamma2 : adaptation gains Gamma1 (n_theta), Gamma2 (n_p), in the units that make
    Theta-hat-dot and P-hat-dot those of Theta and P per second.
    """

    c1: Vec
    c2: Vec
    kappa1: float = 0.0
    gamma1: Vec = ()
    gamma2: Vec = ()


class TrackingErrors:
    """Z1 [m, m, rad], Z2 [m/s, rad/s], alpha1 [m/s, rad/s], and a = C1 Z1 - q_r-dot - kappa1 eta1 [m/s, m/s, rad/s].

    Like LawOutput, a plain class that compiled code builds in C (hil.control.references.RefSample).
    """

    __slots__ = ("a", "alpha1", "z1", "z2")

    def __init__(self, z1: Vec, z2: Vec, alpha1: Vec, a: Vec) -> None:
        self.z1 = z1
        self.z2 = z2
        self.alpha1 = alpha1
        self.a = a

    def __repr__(self) -> str:
        return f"TrackingErrors(z1={self.z1}, z2={self.z2}, alpha1={self.alpha1}, a={self.a})"


def tracking_errors(
    q: Sequence[float],
    nu: Sequence[float],
    ref: RefSample,
    c1: Vec,
    eta1: Vec = ZERO3,
    eta2: Vec = ZERO2,
    kappa1: float = 0.0,
) -> TrackingErrors:
    """Backstepping error variables (4.16, 4.17, 4.21), with compensation (5.15, 5.16, 5.21)."""
    z1 = (
        q[0] - ref.q[0] + eta1[0],
        q[1] - ref.q[1] + eta1[1],
        wrap(q[2] - ref.q[2]) + eta1[2],
    )
    dq = ref.dq
    a = (c1[0] * z1[0] - dq[0] - kappa1 * eta1[0], c1[1] * z1[1] - dq[1] - kappa1 * eta1[1],
         c1[2] * z1[2] - dq[2] - kappa1 * eta1[2])
    c, s = math.cos(q[2]), math.sin(q[2])
    alpha1 = (-(c * a[0] + s * a[1]), -a[2])
    z2 = (nu[0] - alpha1[0] + eta2[0], nu[1] - alpha1[1] + eta2[1])
    return TrackingErrors(z1, z2, alpha1, a)


def alpha1_dot(
    q: Sequence[float],
    nu: Sequence[float],
    ref: RefSample,
    err: TrackingErrors,
    c1: Vec,
    eta_dot1: Vec = ZERO3,
    kappa1: float = 0.0,
) -> Vec:
    """Time derivative of alpha1 along the plant (4.26), with compensation (from 5.17, 5.21).

    alpha1-dot = -S-dot^T a - S^T (C1 Z1-dot - q_r-ddot - kappa1 eta1-dot),
    Z1-dot = S nu - q_r-dot + eta1-dot.
    """
    c, s = math.cos(q[2]), math.sin(q[2])
    qdot = (nu[0] * c, nu[0] * s, nu[1])
    a_dot = [ci * (qd - dr + ed) - ddr - kappa1 * ed
             for ci, qd, dr, ddr, ed in zip(c1, qdot, ref.dq, ref.ddq, eta_dot1)]
    a = err.a
    return (-(nu[1] * (-s * a[0] + c * a[1])) - (c * a_dot[0] + s * a_dot[1]), -a_dot[2])


class LawOutput:
    """One evaluation of the control law: u (the robot's input units), the error variables, and
    Z2^T G-hat (units of Z2 times those of G) for the trigger (4.32) / (5.35)."""

    __slots__ = ("err", "u", "z2g")

    def __init__(self, u: Vec, err: TrackingErrors, z2g: Vec) -> None:
        self.u = u
        self.err = err
        self.z2g = z2g

    def __repr__(self) -> str:
        return f"LawOutput(u={self.u}, err={self.err}, z2g={self.z2g})"


@dataclass
class AdaptiveBackstepping:
    """Adaptive backstepping law (4.28, 4.30) / (5.26, 5.29); held-state form (4.48, 4.50) / (5.78).

    Parameters
    ----------
    model : the robot model whose structure (phi, Y, G, h) the law uses
    gains : C1, C2, kappa1, Gamma1, Gamma2
    theta_hat, p_hat : initial estimates (the nominal parameters)
    feedforward : include -alpha1-dot (true in (4.28), (5.26); false in (4.48), (5.78))
    adaptive : integrate the adaptive laws; false for known parameters (section 5.4)
    box : the projection keeps each entry of G-hat within [box[0], box[1]] times its nominal
        value, with the nominal sign, so G-hat stays invertible (docs/errata.md)
    leakage : sigma of the sigma-modification: each estimate also decays toward its initial
        (nominal) value at the rate Gamma_i sigma [1/s] (Ioannou and Sun, Robust Adaptive Control,
        1996, chapter 8, "leakage"; docs/robust-triggering.md); 0: the laws as printed
    """

    model: RobotModel
    gains: Gains
    theta_hat: Vec
    p_hat: Vec
    feedforward: bool = True
    adaptive: bool = True
    box: tuple[float, float] = (0.5, 2.0)
    leakage: float = 0.0
    projection_steps: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self.projection_steps = 0  # compiled (hil/native.py), a dataclass leaves init=False fields unset
        self._theta_nominal = tuple(self.theta_hat)
        self._p_nominal = tuple(self.p_hat)

    def g_hat(self) -> tuple[float, float, float, float]:
        """Current G-hat as (g11, g12, g21, g22)."""
        return self.model.g_matrix(self.p_hat)

    def control(
        self,
        q: Sequence[float],
        nu: Sequence[float],
        ref: RefSample,
        eta1: Vec = ZERO3,
        eta2: Vec = ZERO2,
        eta_dot1: Vec = ZERO3,
        coupling: float = 1.0,
    ) -> LawOutput:
        """Evaluate u for the state (q, nu) [SI] against the reference sample ``ref``.

        ``coupling`` scales the S^T Z1 term: 1 for tracking; (a-bar_i + b_i)^2 for follower i of a
        consensus (hil.consensus.law), whose error is (a-bar_i + b_i) times the tracking one."""
        g = self.gains
        err = tracking_errors(q, nu, ref, g.c1, eta1, eta2, g.kappa1)
        z1, z2 = err.z1, err.z2
        ad = alpha1_dot(q, nu, ref, err, g.c1, eta_dot1, g.kappa1) if self.feedforward else ZERO2
        r0, r1 = self.model.phi(nu[0], nu[1])
        th = self.theta_hat
        h0, h1 = self.model.h(self.p_hat)
        c, s = math.cos(q[2]), math.sin(q[2])
        b0 = g.c2[0] * z2[0] - ad[0] + coupling * (c * z1[0] + s * z1[1]) + sum(map(operator.mul, r0, th), 0.0) - h0
        b1 = g.c2[1] * z2[1] - ad[1] + coupling * z1[2] + sum(map(operator.mul, r1, th), 0.0) - h1
        g11, g12, g21, g22 = self.g_hat()
        det = g11 * g22 - g12 * g21
        u = (-(g22 * b0 - g12 * b1) / det, -(-g21 * b0 + g11 * b1) / det)
        z2g = (z2[0] * g11 + z2[1] * g21, z2[0] * g12 + z2[1] * g22)
        return LawOutput(u, err, z2g)

    def adapt(self, out: LawOutput, nu: Sequence[float], u_plant: Sequence[float], dt: float) -> None:
        """Integrate the adaptive laws over dt [s] (forward Euler) with Z2 and phi held; the
        leakage, if any, as its exact decay over dt (stable for intervals of any length).

        ``u_plant`` is the command the plant receives over the interval, u^ET(t - tau).
        """
        if not self.adaptive:
            return
        z2 = out.err.z2
        r0, r1 = self.model.phi(nu[0], nu[1])
        g1, g2 = self.gains.gamma1, self.gains.gamma2
        self.theta_hat = tuple([t + dt * k * (a * z2[0] + b * z2[1]) for t, k, a, b in zip(self.theta_hat, g1, r0, r1)])
        y0, y1 = self.model.regressor(u_plant)
        p = [ph + dt * k * (a * z2[0] + b * z2[1]) for ph, k, a, b in zip(self.p_hat, g2, y0, y1)]
        if self.leakage:
            self.theta_hat = tuple(t0 + math.exp(-k * self.leakage * dt) * (t - t0)
                                   for t, t0, k in zip(self.theta_hat, self._theta_nominal, g1))
            p = [p0 + math.exp(-k * self.leakage * dt) * (x - p0) for x, p0, k in zip(p, self._p_nominal, g2)]
        if self._project(p):
            self.projection_steps += 1
        self.p_hat = tuple(p)

    def _project(self, p: list[float]) -> bool:
        lo, hi = self.box
        acted = False
        for i in self.model.g_index:
            nominal = self._p_nominal[i]
            mag = min(max(p[i] * math.copysign(1.0, nominal), lo * abs(nominal)), hi * abs(nominal))
            clipped = math.copysign(mag, nominal)
            if clipped != p[i]:
                p[i], acted = clipped, True
        return acted


def error_form(err: TrackingErrors, c1: Vec, c2: Vec) -> float:
    """W = Z1^T C1 Z1 + Z2^T C2 Z2, the quadratic form of (4.33) / (5.34)."""
    return sum((c * z * z for c, z in zip(c1, err.z1)), 0.0) + sum((c * z * z for c, z in zip(c2, err.z2)), 0.0)
