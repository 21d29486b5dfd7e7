"""Reference trajectories with analytic first and second derivatives.

A reference is a planar path (x_r(t), y_r(t)) given with its derivatives up to third order; the
reference heading is the path's tangent, theta_r = atan2(y_r', x_r'), and its first and second
derivatives follow analytically from those of the path:

    theta_r'  = (x' y'' - y' x'') / (x'^2 + y'^2)
    theta_r'' = (x' y''' - y' x''') / s - 2 (x' y'' - y' x'') (x' x'' + y' y'') / s^2,  s = x'^2 + y'^2

so ``sample(t)`` returns q_r, q_r-dot and q_r-ddot as used by (4.16)-(4.26) and (5.15)-(5.21).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

Vec = tuple[float, ...]


class RefSample:
    """q_r = (x [m], y [m], theta [rad]), its first [m/s, rad/s] and second [m/s^2, rad/s^2] derivatives.

    A plain class, not a NamedTuple: two are made each step, and compiled code builds a plain class
    in C where a NamedTuple's constructor runs as Python (docs/performance.md).
    """

    __slots__ = ("ddq", "dq", "q")

    def __init__(self, q: Vec, dq: Vec, ddq: Vec) -> None:
        self.q = q
        self.dq = dq
        self.ddq = ddq

    def __repr__(self) -> str:
        return f"RefSample(q={self.q}, dq={self.dq}, ddq={self.ddq})"


# a path's x and y at one time, each with its first three derivatives: a plain tuple, which compiled
# code builds in C (a NamedTuple's constructor is Python's)
PathDerivs = tuple[tuple[float, float, float, float], tuple[float, float, float, float]]


class Reference:
    """Base class: subclasses give ``path(t)`` with (value, d1, d2, d3) for x and y."""

    def path(self, t: float) -> PathDerivs:  # pragma: no cover - abstract
        raise NotImplementedError

    def sample(self, t: float) -> RefSample:
        """Reference pose and its derivatives at time t [s]."""
        (x, x1, x2, x3), (y, y1, y2, y3) = self.path(t)
        s = x1 * x1 + y1 * y1
        if s < 1e-18:
            raise ValueError(f"reference speed is zero at t={t}: heading undefined")
        cross = x1 * y2 - y1 * x2
        th1 = cross / s
        th2 = (x1 * y3 - y1 * x3) / s - 2.0 * cross * (x1 * x2 + y1 * y2) / (s * s)
        return RefSample((x, y, math.atan2(y1, x1)), (x1, y1, th1), (x2, y2, th2))


@dataclass(frozen=True)
class Circle(Reference):
    """x = cx + r cos(w t + phase), y = cy + r sin(w t + phase).

    Parameters
    ----------
    radius : r [m]
    omega : w [rad/s]; positive is counter-clockwise
    centre : (cx, cy) [m]
    phase : angle of the start point seen from the centre [rad]
    """

    radius: float = 1.0
    omega: float = 0.5
    centre: tuple[float, float] = (0.0, 0.0)
    phase: float = 0.0

    @staticmethod
    def through(pose: Vec, radius: float, omega: float) -> Circle:
        """The circle that starts at ``pose`` (x, y, heading [rad]) moving along the heading."""
        x, y, th = pose
        side = 1.0 if omega >= 0 else -1.0
        cx, cy = x - side * radius * math.sin(th), y + side * radius * math.cos(th)
        return Circle(radius, omega, (cx, cy), math.atan2(y - cy, x - cx))

    def path(self, t: float) -> PathDerivs:
        r, w = self.radius, self.omega
        a = w * t + self.phase
        c, s = math.cos(a), math.sin(a)
        return ((self.centre[0] + r * c, -r * w * s, -r * w * w * c, r * w**3 * s),
                (self.centre[1] + r * s, r * w * c, -r * w * w * s, -r * w**3 * c))


def _quotient(n: Vec, d: Vec) -> tuple[float, float, float, float]:
    """Derivatives 0..3 of n/d from those of n and d (Leibniz rule on n = f d)."""
    f0 = n[0] / d[0]
    f1 = (n[1] - f0 * d[1]) / d[0]
    f2 = (n[2] - 2.0 * f1 * d[1] - f0 * d[2]) / d[0]
    f3 = (n[3] - 3.0 * f2 * d[1] - 3.0 * f1 * d[2] - f0 * d[3]) / d[0]
    return f0, f1, f2, f3


@dataclass(frozen=True)
class Lemniscate(Reference):
    """Lemniscate of Bernoulli (5.37), shifted by ``origin``.

    x = a sin(w t) / (1 + sin^2(w t)),  y = a sin(w t) cos(w t) / (1 + sin^2(w t))

    Parameters
    ----------
    a : a_ref [m]
    omega : w_ref [rad/s]
    origin : (x0, y0) [m]
    """

    a: float = 1.2
    omega: float = 0.1
    origin: tuple[float, float] = (0.0, 0.0)

    def path(self, t: float) -> PathDerivs:
        a, w = self.a, self.omega
        p = w * t
        s, c, s2, c2 = math.sin(p), math.cos(p), math.sin(2 * p), math.cos(2 * p)
        den = (1.0 + s * s, w * s2, 2 * w * w * c2, -4 * w**3 * s2)
        nx = (a * s, a * w * c, -a * w * w * s, -a * w**3 * c)
        ny = (0.5 * a * s2, a * w * c2, -2 * a * w * w * s2, -4 * a * w**3 * c2)
        fx, fy = _quotient(nx, den), _quotient(ny, den)
        return (fx[0] + self.origin[0], fx[1], fx[2], fx[3]), (fy[0] + self.origin[1], fy[1], fy[2], fy[3])


@dataclass(frozen=True)
class FigureEight(Reference):
    """Lemniscate of Gerono: x = x0 + a sin(w t), y = y0 + (a/2) sin(2 w t).

    Parameters
    ----------
    a : half-width [m]
    omega : w [rad/s]
    origin : (x0, y0) [m]
    """

    a: float = 1.0
    omega: float = 0.2
    origin: tuple[float, float] = (0.0, 0.0)

    def path(self, t: float) -> PathDerivs:
        a, w = self.a, self.omega
        s, c = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        return ((self.origin[0] + a * s, a * w * c, -a * w * w * s, -a * w**3 * c),
                (self.origin[1] + 0.5 * a * s2, a * w * c2, -2 * a * w * w * s2, -4 * a * w**3 * c2))


@dataclass(frozen=True)
class Line(Reference):
    """Straight line at constant speed from ``start`` along ``heading``.

    Parameters
    ----------
    start : (x0, y0) [m]
    heading : direction [rad]
    speed : [m/s], positive
    """

    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 0.2

    def path(self, t: float) -> PathDerivs:
        vx, vy = self.speed * math.cos(self.heading), self.speed * math.sin(self.heading)
        return (self.start[0] + vx * t, vx, 0.0, 0.0), (self.start[1] + vy * t, vy, 0.0, 0.0)


KINDS: dict[str, type[Reference]] = {
    "circle": Circle,
    "lemniscate": Lemniscate,
    "figure-eight": FigureEight,
    "line": Line,
}


def make_reference(spec: dict, start_pose: Vec) -> Reference:
    """Build a reference from a scenario's ``reference`` table.

    ``{"kind": "circle", "through_start": true, ...}`` builds the circle through the robot's
    start pose (docs/errata.md, "reference phase and centre").
    """
    params: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in spec.items() if k != "kind"}
    if spec["kind"] == "circle" and params.pop("through_start", False):
        return Circle.through(start_pose, params.get("radius", 1.0), params.get("omega", 0.5))
    return KINDS[spec["kind"]](**params)
