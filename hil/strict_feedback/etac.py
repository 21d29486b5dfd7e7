"""The proposed event-triggered adaptive backstepping controller of chapter 2, for n = 2.

For second-order strict-feedback plants with a pure integrator first (phi_1 = Delta_1 = 0):

    x1-dot = x2,   x2-dot = Delta_2(x) + phi_2(x)^T Theta* + u^ET(t - tau)

(the manipulator (2.62): Delta_2 = -(MgL/J) sin x1, phi_2 = -x2 / J, Theta* = B). With the
auxiliary compensation system (2.35)-(2.36), eta1-dot = eta2 - kappa1 eta1 and
eta2 = integral of u^ET over [t - tau, t], the error variables (2.37)-(2.38) are
z1 = x1 + eta1, z2 = x2 - alpha1 + eta2, and

    alpha1 = -c1 z1 + kappa1 eta1                                                    (2.42)
    u      = -c2 z2 - z1 - psi2^T Theta-hat - c1 x2 + (kappa1 - c1) eta1-dot - Delta_2    (2.57)
    Theta-hat-dot = Gamma psi2 z2,  psi2 = phi_2                                        (2.57)
    J      = e^2 - 2 zeta (c1 z1^2 + c2 z2^2) + z2^2,   e = u - u^ET                    (2.59)

and a command is sent when J > 0 (2.3). Without compensation eta = 0 and these are (2.9), (2.22),
(2.24) and (2.29) of section 2.2. Departures from the printed equations (docs/errata.md): (2.63)
writes alpha1 = -c1 x1 + kappa1 eta1 and (2.64) follows it; the code keeps (2.42)'s -c1 z1, with
which V-dot <= -(1 - zeta) sum c_j z_j^2 holds wherever J <= 0 (the printed form leaves a
c1 z1 eta1 term); (2.57)'s sum of d alpha/d eta_k times eta_k is taken with eta_k-dot, as in (2.51);
the adaptive law is the derivative of the estimate (ERRATA: the thesis writes it with tildes).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hil.control.regularisation import TriggerForm
from hil.control.sampling import delay_steps
from hil.strict_feedback.loop import Decision

Vec = tuple[float, ...]


@dataclass
class Step:
    """What the controller computed at one sample (for traces and the Lyapunov check): the values
    at the sample, before its decision (z1, z2, u, e, J, eta1, eta2, Theta-hat and its derivative),
    and the command in force after it (u_et)."""

    z1: float
    z2: float
    u: float  # the control law's value
    u_et: float  # the command in force after this sample
    e: float  # u - u_et before this sample's decision
    J: float
    eta1: float
    eta2: float
    theta_hat: Vec
    theta_hat_dot: Vec


@dataclass
class BacksteppingETAC:
    """ETAC (2.22)-(2.29), with the input-delay compensation (2.35)-(2.59) when ``compensate``;
    a ``hil.strict_feedback.loop.Scheme``.

    Parameters
    ----------
    delta2 : Delta_2(x), the known part of x2-dot
    phi2 : phi_2(x), the regressor of the unknown parameters
    theta0 : the initial estimate Theta-hat(0)
    c1, c2 : gains [1/s]
    gamma : adaptation gain (one per parameter)
    zeta : trigger parameter in (0, 1)
    kappa1 : gain of the auxiliary system (2.35) [1/s]
    tau : the input delay the compensation assumes [s]
    dt : the sampling period [s] (the estimates and eta1 advance by forward Euler over it); tau is
        a whole number of them
    compensate : use the auxiliary system (False: eta = 0, section 2.2's controller)
    time_triggered : send the command at every sample (the time-triggered baseline), whatever J
    trace : when a list is given, a Step is appended to it at every sample
    form : the trigger's form (hil.control.regularisation; default: (2.59) as printed), with u as the
        noise band's signal
    """

    delta2: Callable[[Sequence[float]], float]
    phi2: Callable[[Sequence[float]], Vec]
    theta0: Vec
    c1: float = 0.5
    c2: float = 1.0
    gamma: Vec = (1.0,)
    zeta: float = 0.5
    kappa1: float = 2.0
    tau: float = 0.0
    dt: float = 0.001
    compensate: bool = True
    time_triggered: bool = False
    trace: list | None = None
    form: TriggerForm = TriggerForm()

    def __post_init__(self) -> None:
        self._rule = self.form.rule(1)
        self.theta_hat = tuple(self.theta0)
        self.eta1 = 0.0
        self.u_et: float | None = None
        self._n = delay_steps(self.tau, self.dt) if self.compensate else 0  # the delay in samples
        self._window: deque = deque([0.0] * self._n)  # u^ET of the last n samples: [t - tau, t)
        self._eta2 = 0.0  # dt * sum of the window
        self.j_positive_steps = 0  # samples at which J without its error term was already > 0 (ERRATA)

    def law(self, x: Sequence[float]) -> tuple[float, float, float, Vec]:
        """(z1, z2, u, Theta-hat-dot) at state x with the current estimates and compensator."""
        eta1, eta2 = self.eta1, self._eta2
        eta1_dot = eta2 - self.kappa1 * eta1
        z1 = x[0] + eta1
        alpha1 = -self.c1 * z1 + self.kappa1 * eta1
        z2 = x[1] - alpha1 + eta2
        psi2 = self.phi2(x)
        u = (-self.c2 * z2 - z1 - sum(p * th for p, th in zip(psi2, self.theta_hat)) - self.c1 * x[1]
             + (self.kappa1 - self.c1) * eta1_dot - self.delta2(x))
        return z1, z2, u, tuple(g * p * z2 for g, p in zip(self.gamma, psi2))

    def trigger(self, e: float, z1: float, z2: float) -> float:
        """J of (2.29) / (2.59)."""
        return e * e - 2.0 * self.zeta * (self.c1 * z1 * z1 + self.c2 * z2 * z2) + z2 * z2

    def step(self, k: int, t: float, x: Vec) -> Decision:
        z1, z2, u, theta_dot = self.law(x)
        e = u - (self.u_et if self.u_et is not None else 0.0)
        J = self.trigger(e, z1, z2)
        if J - e * e > 0.0:
            self.j_positive_steps += 1
        self._rule.take((u,))
        event = self._rule.fires(J, J - e * e, (e,)) or self.u_et is None or self.time_triggered
        if event:
            self._rule.sent()
            self.u_et = u
        assert self.u_et is not None, "the first sample is an event"
        if self.trace is not None:
            self.trace.append(Step(z1, z2, u, self.u_et, e, J, self.eta1, self._eta2, self.theta_hat, theta_dot))
        self.advance(theta_dot)
        return Decision((self.u_et,), event, event)

    def advance(self, theta_dot: Vec) -> None:
        """Let dt pass: the estimates, eta1 (2.35) and the window of eta2 (2.36)."""
        dt = self.dt
        self.theta_hat = tuple(th + dt * d for th, d in zip(self.theta_hat, theta_dot))
        if not self._n:
            return
        self.eta1 += dt * (self._eta2 - self.kappa1 * self.eta1)
        self._eta2 += dt * (self.u_et - self._window.popleft())
        self._window.append(self.u_et)
