"""The sensor-side ETAC of section 3.2 for the MIMO class (3.1)-(3.2), and its trigger.

A smart sensor at the plant holds X^ET, the state the command in force was computed from, and
transmits the plant's state X when its trigger's J > 0 (3.4). From X^ET the controller computes

    Z1 = X1,  alpha1 = -C1 Z1^ET,  Z2 = X2 - alpha1                                  (3.5), (3.8)
    u  = -G-hat^-1 (C2 Z2^ET + Z1^ET + Phi(X^ET)^T Theta-hat)                         (3.15)
    Theta-hat-dot = Gamma1 Phi(X^ET) Z2^ET,   G-hat-dot = Gamma2 Z2^ET u^T              (3.17)

With e = X - X^ET and S = Z1^T C1 Z1 + Z2^T C2 Z2, V2 of (3.12) obeys (3.18)'s

    V2-dot <= -S + gamma |e| + Theta* |Z2| |Phi(X) - Phi(X^ET)|

(gamma: ``SensorTrigger.gamma``), so J = gamma |e| + Theta* |Z2| |Phi(X) - Phi(X^ET)| - zeta S <= 0
gives V2-dot <= -(1 - zeta) S, (3.22), between events. At an event alpha1 = -C1 X1^ET is
re-sampled, so Z2 and V2 jump (by Z2 C1 e1 terms); section 3.2's Remark (3.24)-(3.28) bounds the
jumps by assumption, and ``bench/cylindrical_sweep.py`` measures them. Departures from the
printed equations (docs/errata.md, chapter 3): (3.23) and (3.62) square that bound with Young's
inequality, and with |C1| >= 2 zeta |gamma|^2 alone is larger than 2 zeta S
(|gamma| >= |C1| |Z1| + (|C2| + 1) |Z2|), so the printed J is positive at every sample: the
default is the product form above (the printed one stays as ``bound="printed"``). The
Lipschitz bound L |e| of Assumption 2 (3.3) is evaluated as |Phi(X) - Phi(X^ET)|, which the
sensor has: the arm's Phi is not globally Lipschitz, so no constant L makes the printed bound
true. The estimates move between events, so the controller recomputes u at every sample from
the held X^ET (the proof of (3.16) needs G-hat(t) u = -(C2 Z2^ET + ...)); the events are the
sensor's transmissions. Norms of C1 and C2 are spectral norms, those of Phi and G-hat Frobenius norms
(an upper bound on the spectral norm, so the bound stays true and costs less).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from hil.control.regularisation import TriggerForm, TriggerRule
from hil.strict_feedback.loop import Decision

Bound = Literal["product", "printed"]
BOUNDS: tuple[str, ...] = get_args(Bound)


def _norm(m: np.ndarray) -> float:
    """The Euclidean norm of a vector, the Frobenius norm of a matrix (a bound on its spectral norm)."""
    return math.sqrt(float(np.vdot(m, m)))


def errors(x: np.ndarray, x_et: np.ndarray, C1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Z1, Z2) of (3.5) at the plant's state x, with alpha1 = -C1 X1^ET (3.8)."""
    n = C1.shape[0]
    return x[:n], x[n:] + C1 @ x_et[:n]


def law(x_et: np.ndarray, phi: Callable, C1: np.ndarray, C2: np.ndarray, theta: np.ndarray,
        G: np.ndarray) -> np.ndarray:
    """u of (3.15) (estimates theta, G) or (3.59) (known theta, G) from the held state x_et."""
    z1, z2 = errors(x_et, x_et, C1)
    return -np.linalg.solve(G, C2 @ z2 + z1 + phi(x_et).T @ theta)


@dataclass
class SensorTrigger:
    """The sensor-side trigger of (3.18)-(3.23) (unknown parameters) and (3.61)-(3.62) (known).

    Parameters
    ----------
    C1, C2 : the control gains, (n, n) [1/s]
    zeta : the trigger parameter, in (0, 1)
    theta_star : Theta*, a bound on |Theta| (Assumption 3); |Theta| itself when it is known
    g_star : G*, a bound on |G| (Assumption 3); unused when the parameters are known
    bound : "product" (the bound of (3.18) / (3.61) itself; the default) or "printed" ((3.23) /
        (3.62), which fires at every sample)
    L : Assumption 2's Lipschitz constant, used by the printed form only
    form : the decision's form (hil.control.regularisation; default: J > 0 as printed), with the state
        as the noise band's signal (``decide``)
    """

    C1: np.ndarray
    C2: np.ndarray
    zeta: float
    theta_star: float
    g_star: float = 0.0
    bound: str = "product"
    L: float = 1.0
    form: TriggerForm = TriggerForm()
    rule: TriggerRule = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.rule = self.form.rule(self.C1.shape[0] * 2)
        if self.bound not in BOUNDS:
            raise ValueError(f"trigger bound {self.bound!r} is not one of {', '.join(BOUNDS)}")
        if not 0.0 < self.zeta < 1.0:
            raise ValueError(f"zeta={self.zeta!r} must be in (0, 1)")
        self._c1, self._c2 = (float(np.linalg.norm(c, 2)) for c in (self.C1, self.C2))  # spectral

    def margin(self, z1: np.ndarray, z2: np.ndarray) -> float:
        """zeta S, S = Z1^T C1 Z1 + Z2^T C2 Z2: what V-dot keeps of -S where J <= 0."""
        return self.zeta * float(z1 @ self.C1 @ z1 + z2 @ self.C2 @ z2)

    def gamma(self, z1: np.ndarray, z2: np.ndarray, phi_et: np.ndarray,
              estimates: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> float:
        """gamma of (3.18) (``estimates`` = (Theta-hat, G-hat, u)) or of (3.61) (None: known
        parameters), without the Lipschitz term; phi_et = Phi(X^ET)."""
        nz2 = _norm(z2)
        g = self._c1 * _norm(z1) + self._c2 * nz2 + nz2
        if estimates is not None:
            theta_hat, g_hat, u = estimates
            g += (self.theta_star + _norm(theta_hat)) * _norm(phi_et) + (self.g_star + _norm(g_hat)) * _norm(u)
        return g

    def J(self, x: np.ndarray, x_et: np.ndarray, phi: Callable,
          estimates: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> float:
        """The trigger function at the plant's state x against the held x_et: send when J > 0."""
        z1, z2 = errors(x, x_et, self.C1)
        e = _norm(x - x_et)
        phi_et = phi(x_et)
        gamma = self.gamma(z1, z2, phi_et, estimates)
        if self.bound == "printed":
            gamma += self.L * self.theta_star * _norm(z2)
            return e * e - 2.0 * self.margin(z1, z2) + gamma * gamma
        lipschitz = self.theta_star * _norm(z2) * _norm(phi(x) - phi_et)
        return gamma * e + lipschitz - self.margin(z1, z2)

    def decide(self, x: np.ndarray, x_et: np.ndarray | None, phi: Callable,
               estimates: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> tuple[bool, float]:
        """(send, J) at the plant's measured state x against the held x_et (None: no state sent
        yet, an event), in the trigger's form: J is taken at the state the rule decides on (its
        short mean with an automatic margin), the error is that state minus x_et (the state the
        controller holds); the caller calls ``rule.sent()`` on every event."""
        xs: np.ndarray = np.array(self.rule.take(x))
        if x_et is None:
            return True, np.inf
        J = self.J(xs, x_et, phi, estimates)
        return self.rule.fires(J, self.J(x_et, x_et, phi, estimates), xs - x_et), J

@dataclass
class SensorSample:
    """One sample of ``SensorSideETAC``: the held state and estimates at the sample, before its
    decision, the command sent over the step, the estimates' rates over it, and J."""

    x_et: np.ndarray | None
    theta_hat: np.ndarray
    G_hat: np.ndarray
    u: np.ndarray
    theta_hat_dot: np.ndarray
    G_hat_dot: np.ndarray
    J: float
    event: bool


@dataclass
class SensorSideETAC:
    """The adaptive sensor-side ETAC (3.15), (3.17) with the trigger (3.18)-(3.23) (in the form
    of ``SensorTrigger``), without delays; a ``hil.strict_feedback.loop.Scheme``.

    Parameters
    ----------
    phi : X -> Phi(X), (d, n): the known regressor
    theta0 : Theta-hat(0), (d,)
    G0 : G-hat(0), (n, n); its nonzero entries are adapted, the others stay zero (the structure
        of G is known)
    trigger : the sensor's trigger (C1 and C2 are the law's gains too)
    gamma1 : Gamma1's diagonal, (d,)
    gamma2 : Gamma2's diagonal, (n,)
    dt : the sampling period [s] (the estimates advance by forward Euler over it)
    g_box : the projection keeps each adapted entry of G-hat within these factors of its
        initial value (sign-preserving, so that G-hat stays invertible; ERRATA)
    time_triggered : send the state at every sample (the time-triggered baseline)
    trace : when a list is given, a SensorSample is appended to it at every sample
    """

    phi: Callable[[np.ndarray], np.ndarray]
    theta0: Sequence[float]
    G0: np.ndarray
    trigger: SensorTrigger
    gamma1: Sequence[float]
    gamma2: Sequence[float]
    dt: float = 0.001
    g_box: tuple[float, float] = (0.25, 4.0)
    time_triggered: bool = False
    trace: list | None = None
    projection_steps: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        if not 0.0 < self.g_box[0] <= 1.0 <= self.g_box[1]:
            raise ValueError(f"g_box={self.g_box!r} must be (lo, hi) with 0 < lo <= 1 <= hi")
        self.theta_hat = np.array(self.theta0, dtype=float)
        self.G_hat = np.array(self.G0, dtype=float)
        self._mask = self.G_hat != 0.0
        lo, hi = self.g_box[0] * self.G_hat, self.g_box[1] * self.G_hat
        self._lo, self._hi = np.minimum(lo, hi), np.maximum(lo, hi)
        self._gamma1, self._gamma2 = np.asarray(self.gamma1, dtype=float), np.asarray(self.gamma2, dtype=float)
        self.x_et: np.ndarray | None = None

    def _law(self, x_et: np.ndarray) -> np.ndarray:
        return law(x_et, self.phi, self.trigger.C1, self.trigger.C2, self.theta_hat, self.G_hat)

    def step(self, k: int, t: float, x) -> Decision:
        x = np.asarray(x, dtype=float)
        held = self.x_et
        u = self._law(held) if held is not None else None
        fire, J = self.trigger.decide(x, held, self.phi, (self.theta_hat, self.G_hat, u) if u is not None else None)
        event = fire or self.time_triggered
        if event:
            self.trigger.rule.sent()
            self.x_et = x
            u = self._law(x)
        x_et = self.x_et
        assert x_et is not None and u is not None, "the first sample is an event"
        z2 = errors(x_et, x_et, self.trigger.C1)[1]
        theta_dot = self._gamma1 * (self.phi(x_et) @ z2)
        g_dot = self._mask * (self._gamma2[:, None] * np.outer(z2, u))
        if self.trace is not None:
            self.trace.append(SensorSample(held, self.theta_hat.copy(), self.G_hat.copy(), u, theta_dot, g_dot, J,
                                           event))
        self._adapt(theta_dot, g_dot)
        return Decision(tuple(u), event, True)

    def _adapt(self, theta_dot: np.ndarray, g_dot: np.ndarray) -> None:
        """Let dt pass for the estimates; G-hat is projected onto its box."""
        self.theta_hat = self.theta_hat + self.dt * theta_dot
        g = self.G_hat + self.dt * g_dot
        projected = np.clip(g, self._lo, self._hi)
        if not np.array_equal(projected, g):
            self.projection_steps += 1
        self.G_hat = projected
