"""Event-triggering conditions (thesis chapters 4 and 5).

- ``LyapunovTrigger``: the controller-to-actuator condition J > 0 of (4.32) / (5.35).
- ``TrackingErrorHoldTrigger``: the sensor-to-controller condition used by default: the measurement
  error is taken on the tracking-error variables, e = Z(t) - Z(t_k), and checked against
  (4.43) / (5.74) for Z1 and a (5.80)-style threshold for Z2 (docs/errata.md explains why).
- ``StateErrorTrigger``: the sensor-to-controller conditions as printed: e = state(t) - state(t_k)
  with (4.43) and (4.52) for the torque robot, (5.74) and (5.80) for the velocity robot.

Each condition takes the run's form (hil.control.regularisation): ``thesis`` as printed, or a noise-robust
``space`` or ``dynamic`` form with a margin.

Matrix norms are spectral norms (for the diagonal gains, the largest entry); vector norms are
Euclidean.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from hil.control.backstepping import LawOutput, error_form, wrap
from hil.control.references import RefSample
from hil.control.regularisation import TriggerForm, TriggerRule

Vec = tuple[float, ...]


def norm(v: Sequence[float]) -> float:
    """Euclidean norm."""
    return math.sqrt(sum(x * x for x in v))


class LyapunovDecision:
    """fire: J > 0; j: J; j0: the part of J without the measurement error. (A plain class, as
    hil.control.backstepping.LawOutput: one is made at every control update.)"""

    __slots__ = ("fire", "j", "j0")

    def __init__(self, fire: bool, j: float, j0: float) -> None:
        self.fire = fire
        self.j = j
        self.j0 = j0

    def __repr__(self) -> str:
        return f"LyapunovDecision(fire={self.fire}, j={self.j}, j0={self.j0})"


@dataclass
class LyapunovTrigger:
    """J(e, Z1, Z2) = |e|^2 - 2 zeta (Z1^T C1 Z1 + Z2^T C2 Z2) + |Z2^T G-hat|^2   (4.32) / (5.35).

    (4.32) is printed with the norm squared twice; the form of (4.31) and (5.35) is used.
    ``j0`` is positive when the scheme would fire whatever the error (counted as j_positive_steps).
    The decision is the form's (``form``) on J, with the law's output u as the noise band's signal.

    Parameters
    ----------
    zeta : trigger parameter in (0, 1)
    c1, c2 : diagonals of C1, C2 [1/s]
    form : the run's trigger form (default: as printed)
    """

    zeta: float
    c1: Vec
    c2: Vec
    form: TriggerForm = TriggerForm()
    rule: TriggerRule = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.rule = self.form.rule(2)

    def evaluate(self, e: Sequence[float], out: LawOutput, fresh: bool = True) -> LyapunovDecision:
        """Decide for the measurement error e = u - u^ET [input units] and the law's current output;
        ``fresh``: u comes from a measurement the previous evaluation did not have."""
        j0 = out.z2g[0] ** 2 + out.z2g[1] ** 2 - 2.0 * self.zeta * error_form(out.err, self.c1, self.c2)
        j = e[0] ** 2 + e[1] ** 2 + j0
        self.rule.take(out.u, fresh)
        return LyapunovDecision(self.rule.fires(j, j0, e), j, j0)

    def sent(self) -> None:
        """The command was sent (whatever made it so): u^ET = u from now on."""
        self.rule.sent()


class Estimates(NamedTuple):
    """Controller-only quantities the smart sensor needs; they travel with each command message.

    theta_norm : |Theta-hat| (units of Theta); g_norm : Frobenius norm of G-hat (units of G);
    alpha1 : the controller's last virtual control (4.41) / (5.72) [m/s, rad/s].
    """

    theta_norm: float = 0.0
    g_norm: float = 0.0
    alpha1: Vec = (0.0, 0.0)


class SensorErrors(NamedTuple):
    """The error variables as the robot side sees them.

    z1 = q(t) - q_r(t) [m, m, rad] (4.36); z2 = nu(t) - alpha1 [m/s, rad/s] with the controller's
    alpha1 from the last command; alpha1_norm = |alpha1| [m/s, rad/s mixed, Euclidean].
    """

    z1: Vec
    z2: Vec
    alpha1_norm: float


@dataclass
class SensorTrigger:
    """Common part of the sensor-to-controller triggers: gains and the robot-side error variables.

    Parameters
    ----------
    zeta : trigger parameter in (0, 1)
    c1, c2 : diagonals of C1 [1/s], C2 [1/s] (from the channel configuration)
    lipschitz : L of (4.52) / (5.80), the Lipschitz constant of phi [1/(m/s)]
    form : the run's trigger form, applied to the position and to the velocity condition alike

    Each condition |e| <= bound is decided as J = |e| - bound > 0 in the form. With an automatic
    margin each condition's signal (the position part, the velocity part) is taken as the short
    mean the noise band gives (``TriggerRule.take``): errors and held values are of means.
    """

    zeta: float
    c1: Vec
    c2: Vec
    lipschitz: float = 1.0
    form: TriggerForm = TriggerForm()
    # set in __post_init__, as compiled code needs (hil/native.py)
    _held: tuple | None = field(init=False, repr=False)
    _measured: tuple | None = field(init=False, repr=False)  # the last sample's (q, nu)
    rules: tuple[TriggerRule, TriggerRule] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._held = None
        self._measured = None
        self.rules = (self.form.rule(3), self.form.rule(2))

    def reset(self) -> None:
        """Forget the held event: the next sample is an event."""
        self._held = None

    def _take(self, q: Sequence[float], nu: Sequence[float],
              signals: tuple[Sequence[float], Sequence[float]]) -> tuple[Vec, Vec]:
        """The two conditions' signals of the sample (q, nu), as their rules decide on them (a
        sample equal to the last one, a held SIP, brings no new measurement)."""
        fresh = (tuple(q), tuple(nu)) != self._measured
        self._measured = (tuple(q), tuple(nu))
        return self.rules[0].take(signals[0], fresh), self.rules[1].take(signals[1], fresh)

    def _decide(self, errors: tuple[Vec, Vec] | None, bounds) -> bool:
        """With a held event (``errors`` given), fire iff either condition fires (``bounds()``
        gives their thresholds); without, an event. On an event both conditions restart."""
        if errors is not None:
            fired = [rule.fires(norm(e) - b, -b, e) for rule, e, b in zip(self.rules, errors, bounds())]
            if not any(fired):
                return False
        for rule in self.rules:
            rule.sent()
        return True

    @staticmethod
    def errors(q: Sequence[float], nu: Sequence[float], ref: RefSample, est: Estimates) -> SensorErrors:
        """Z1 = q - q_r (4.36), Z2 = nu - alpha1 with the controller's alpha1 (4.36, 4.41)."""
        z1 = (q[0] - ref.q[0], q[1] - ref.q[1], wrap(q[2] - ref.q[2]))
        a = est.alpha1
        return SensorErrors(z1, (nu[0] - a[0], nu[1] - a[1]), norm(a))

    def position_bound(self, err: SensorErrors) -> float:
        """Threshold (4.43) / (5.74): |C1| / (|C1| + |alpha1|) zeta |Z1|."""
        n1 = max(self.c1)
        return n1 / (n1 + err.alpha1_norm) * self.zeta * norm(err.z1)

    def velocity_bound(self, err: SensorErrors, est: Estimates) -> float:
        """Threshold (5.80): |C2| / (|C2| + |Z1| + L |Theta-hat| |Z2| + 1) zeta |Z2|."""
        n2, z2 = max(self.c2), norm(err.z2)
        return n2 / (n2 + norm(err.z1) + self.lipschitz * est.theta_norm * z2 + 1.0) * self.zeta * z2


class TrackingErrorHoldTrigger(SensorTrigger):
    """Default smart-sensor trigger: e1 = Z1(t) - Z1(t_k) against (4.43), e2 = Z2(t) - Z2(t_k) against (5.80)."""

    def fires(self, q: Sequence[float], nu: Sequence[float], ref: RefSample, est: Estimates,
              u: Sequence[float]) -> bool:
        """Evaluate at the current sample; on an event, hold its error variables."""
        err = self.errors(q, nu, ref, est)
        z1, z2 = self._take(q, nu, (err.z1, err.z2))
        err = err._replace(z1=z1, z2=z2)
        errors = None
        if self._held is not None:
            z1k, z2k = self._held
            errors = ((z1[0] - z1k[0], z1[1] - z1k[1], wrap(z1[2] - z1k[2])), (z2[0] - z2k[0], z2[1] - z2k[1]))

        def bounds():
            return self.position_bound(err), self.velocity_bound(err, est)

        if not self._decide(errors, bounds):
            return False
        self._held = (z1, z2)
        return True


@dataclass
class StateErrorTrigger(SensorTrigger):
    """Literal smart-sensor trigger: e_q = q(t) - q(t_k) against (4.43) / (5.74), and
    e_nu = nu(t) - nu(t_k) against (4.52) for the torque robot (``torque=True``; needs its
    regressor ``phi``) or (5.80) for the velocity robot.

    gamma of (4.51) uses the controller's estimates for the unknown bounds G* and Theta*:
    gamma = 2 |G-hat| |u| + |Theta-hat| (|phi(nu_k)| + |phi(nu)|)  (docs/errata.md).
    """

    torque: bool = False
    phi: Callable | None = None

    def fires(self, q: Sequence[float], nu: Sequence[float], ref: RefSample, est: Estimates,
              u: Sequence[float]) -> bool:
        """Evaluate at the current sample; on an event, hold the sampled state."""
        err = self.errors(q, nu, ref, est)
        qs, nus = self._take(q, nu, (q, nu))
        errors, nuk = None, None
        if self._held is not None:
            qk, nuk = self._held
            errors = ((qs[0] - qk[0], qs[1] - qk[1], wrap(qs[2] - qk[2])), (nus[0] - nuk[0], nus[1] - nuk[1]))

        def bounds():
            assert nuk is not None, "the thresholds are asked for with a held event"
            velocity = self.gamma_bound(err, est, nu, nuk, u) if self.torque else self.velocity_bound(err, est)
            return self.position_bound(err), velocity

        if not self._decide(errors, bounds):
            return False
        self._held = (qs, nus)
        return True

    def gamma_bound(self, err: SensorErrors, est: Estimates, nu: Sequence[float], nuk: Sequence[float],
                    u: Sequence[float]) -> float:
        """Threshold (4.52): |C2| zeta |Z2|^2 / ((|C2| + |Z1| + L |Theta-hat| |Z2| + 1) |Z2| + gamma)."""
        assert self.phi is not None, "the torque robot's trigger has its regressor"
        n2, z2 = max(self.c2), norm(err.z2)
        phi_now = norm([x for row in self.phi(nu[0], nu[1]) for x in row])
        phi_k = norm([x for row in self.phi(nuk[0], nuk[1]) for x in row])
        gamma = 2.0 * est.g_norm * norm(u) + est.theta_norm * (phi_k + phi_now)
        den = (n2 + norm(err.z1) + self.lipschitz * est.theta_norm * z2 + 1.0) * z2 + gamma
        return n2 * self.zeta * z2 * z2 / den if den > 0.0 else 0.0
