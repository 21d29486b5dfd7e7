"""Noise-robust forms of the event-triggering conditions (docs/robust-triggering.md).

Every trigger of the project decides at each sample on a condition J > 0 whose J grows with an
error e between a signal s and its value at the last event: u - u^ET for (2.59), (4.32)/(5.35) and
(6.22), the tracking errors Z1, Z2 for the smart sensor's hold trigger (4.43)/(5.74) with (5.80),
the state for the literal (4.43)+(4.52) / (5.74)+(5.80) and chapter 3's (3.18)/(3.61). On a robot's
noisy, quantised measurements such a J fires on noise: near the reference its threshold tends to
zero while the noise does not. ``TriggerRule`` gives a condition one of three forms:

- ``thesis``: an event iff J > 0, as printed;
- ``space`` (space regularisation, Scheres, Postoyan and Heemels 2024): an event iff J > 0 and the
  error is outside a margin;
- ``dynamic`` (Girard 2015, with the same margin): an event iff theta J > eta and the error is
  outside the margin, where the dynamic variable follows eta-dot = -lambda eta - J (forward Euler at
  dt, clamped at 0), so that slack banked while J < 0 postpones events.

The margin is a number eps (an event needs |e| > eps; 0 leaves the decision to J alone, so that
``space`` with 0 is ``thesis``), or ``auto``: a ``NoiseBand`` estimated online from the signal
itself, which tends to zero on ideal measurements.
"""

from __future__ import annotations

import math
from bisect import bisect_left, insort
from collections import deque
from collections.abc import Collection, Iterable
from dataclasses import dataclass
from statistics import NormalDist
from typing import Literal, get_args

Form = Literal["thesis", "space", "dynamic"]
FORMS: tuple[str, ...] = get_args(Form)
SIGMA_MODIFICATION = 0.01  # sigma of the adaptive laws' leakage under the robust forms (docs/robust-triggering.md)

WINDOW = 100  # second differences in the noise estimate (2 s at dt = 0.02 s)
TRIM = 0.1  # the largest fraction of them left out (jumps of the signal at events, outliers)
MEAN_OF = 4  # samples averaged on each side of a change
FALSE_ALARM = 0.02  # probability that white noise alone puts one sample's change outside the band
_Q = NormalDist().inv_cdf(1.0 - TRIM / 2.0) ** 2  # the chi-square(1) quantile 1 - TRIM
# E[X | X <= _Q] for X ~ chi-square(1): E[X 1{X <= q}] is P(chi-square(3) <= q)
_TRIMMED_MEAN = (math.erf(math.sqrt(_Q / 2.0)) - math.sqrt(2.0 * _Q / math.pi) * math.exp(-_Q / 2.0)) / (1.0 - TRIM)


class NoiseBand:
    """The white-noise level of a sampled vector signal, estimated online, and the test whether the
    signal has moved by more than that noise explains since the last event.

    The estimate: for white noise of standard deviation sigma_i on component i, the second
    difference d = s_k - 2 s_(k-1) + s_(k-2) of successive fresh samples has variance 6 sigma_i^2,
    while a smooth signal contributes only its second derivative times the spacing squared;
    sigma_i^2 is the mean of the smallest (1 - TRIM) of the last WINDOW values of d^2, divided by 6
    and by that trimmed mean's expectation for Gaussian noise (so jumps of the signal, at events, are
    left out). A sample that repeats a measurement (a held SIP) is not fresh and is left out too.

    The test: the signal's value is the mean of its fresh samples among the last MEAN_OF samples
    (the latest fresh one if none), of n samples; it is outside the band around its value at the last
    event (``hold``, of n_k samples) when some component's change exceeds
    z sigma_i sqrt(1/n + 1/n_k), z the standard normal quantile 1 - FALSE_ALARM / (2 dim): white noise
    alone leaves the band with probability about FALSE_ALARM at a sample. Before any estimate
    (sigma = 0) every change is outside.

    Parameters
    ----------
    dim : the number of components of the signal
    """

    def __init__(self, dim: int):
        self.dim = dim
        self._k = 0  # samples seen
        self._recent: deque = deque()  # (sample number, value) of the fresh samples of the last MEAN_OF
        self._last: deque = deque(maxlen=2)  # the two fresh samples before this one
        self._fifo: list[deque[float]] = [deque() for _ in range(dim)]  # d^2 in arrival order
        self._sorted: list[list[float]] = [[] for _ in range(dim)]  # the same, sorted
        self._held: tuple | None = None  # (mean, its number of samples) at the last event
        self._z = NormalDist().inv_cdf(1.0 - FALSE_ALARM / (2.0 * dim))

    def observe(self, s: Iterable[float], fresh: bool = True) -> None:
        """Take the signal's sample of this step; ``fresh``: it carries a new measurement."""
        self._k += 1
        if fresh:
            s = tuple(s)
            if len(self._last) == 2:
                a, b = self._last
                for i in range(self.dim):
                    d2 = (a[i] - 2.0 * b[i] + s[i]) ** 2
                    fifo, srt = self._fifo[i], self._sorted[i]
                    fifo.append(d2)
                    insort(srt, d2)
                    if len(fifo) > WINDOW:
                        del srt[bisect_left(srt, fifo.popleft())]
            self._last.append(s)
            self._recent.append((self._k, s))
        while len(self._recent) > 1 and self._recent[0][0] <= self._k - MEAN_OF:
            self._recent.popleft()

    def sigma(self) -> tuple[float, ...]:
        """The estimated noise standard deviation of each component (signal units)."""
        out = []
        for srt in self._sorted:
            keep = max(1, int((1.0 - TRIM) * len(srt))) if srt else 0
            out.append(math.sqrt(sum(srt[:keep]) / keep / (6.0 * _TRIMMED_MEAN)) if keep else 0.0)
        return tuple(out)

    def half_widths(self, n_held: int | None = None) -> tuple[float, ...]:
        """The band's half-width on each component (signal units), for a change from a mean of
        ``n_held`` samples (default: as many as the present mean's) to the present mean."""
        n = max(1, len(self._recent))
        scale = self._z * math.sqrt(1.0 / n + 1.0 / (n_held or n))
        return tuple(scale * s for s in self.sigma())

    def mean(self) -> tuple[float, ...]:
        """The signal's present value: the mean of its recent fresh samples (module docstring)."""
        n = len(self._recent)
        return tuple(sum(r[i] for _, r in self._recent) / n for i in range(self.dim))

    def outside(self) -> bool:
        """The mean has left the band around its value at the last event (always, before one)."""
        if self._held is None:
            return True
        held, n_held = self._held
        return any(abs(m - h) > w for m, h, w in zip(self.mean(), held, self.half_widths(n_held)))

    def hold(self) -> None:
        """An event: changes are measured from the present mean on."""
        self._held = (self.mean(), len(self._recent))


def norm(v: Iterable[float]) -> float:
    return math.sqrt(sum(x * x for x in v))


class TriggerRule:
    """One triggering condition's form (module docstring).

    Parameters
    ----------
    form : ``thesis``, ``space`` or ``dynamic``
    margin : ``"auto"`` or a number >= 0 (units of the error e)
    dim : the number of components of the signal s (and of e)
    dt : the sampling period [s] (the dynamic variable's step)
    theta : theta of the dynamic form [s]
    rate : lambda of the dynamic form [1/s]

    ``held_back`` is the largest |e| at which J alone would have fired but the margin held the
    event back: the eps of the practical-stability bound (R2) in docs/robust-triggering.md.

    Use per sample: ``take`` the signal, decide with ``fires``, and call ``sent`` when the sample
    was an event, whatever made it one (this rule, the other condition of the same trigger, a
    first or forced transmission). The dynamic variable takes each sample's J, or J with the error
    reset where the sample was an event, at the next sample's decision.
    """

    def __init__(self, form: str = "thesis", margin: float | str = "auto", dim: int = 1, dt: float = 0.02,
                 theta: float = 2.0, rate: float = 2.0):
        self.form, self.margin, self.dt, self.theta, self.rate = form, margin, dt, theta, rate
        self.band = NoiseBand(dim) if form != "thesis" and margin == "auto" else None
        self.eta = 0.0  # the dynamic variable [units of J times s]
        self.held_back = 0.0
        self._last: tuple[float, float] | None = None  # (J, J reset) of the previous sample
        self._event = False  # the previous sample was an event

    def take(self, s: Iterable[float], fresh: bool = True) -> tuple[float, ...]:
        """Take this sample's value of the signal (every sample, before ``fires``); ``fresh``: it
        comes from a measurement the previous sample did not have (a held SIP does not). The value to
        decide on: with an automatic margin the band's mean of the recent fresh samples, else s."""
        if self.band is None:
            return tuple(s)
        self.band.observe(s, fresh)
        return self.band.mean()

    def fires(self, j: float, j_reset: float, e: Collection[float]) -> bool:
        """Decide on J = ``j`` (the thesis's condition is j > 0) with the error e; ``j_reset`` is J
        with the error reset (as after an event)."""
        if self.form == "dynamic" and self._last is not None:
            previous = self._last[1] if self._event else self._last[0]
            self.eta = max(0.0, self.eta - self.dt * (self.rate * self.eta + previous))
        self._last, self._event = (j, j_reset), False
        if self.form == "thesis":
            return j > 0.0
        due = j > (self.eta / self.theta if self.form == "dynamic" else 0.0)
        fire = due and self._outside(e)
        if due and not fire:
            self.held_back = max(self.held_back, norm(e))
        return fire

    def _outside(self, e: Collection[float]) -> bool:
        if self.band is not None:
            return self.band.outside()
        assert not isinstance(self.margin, str), "an automatic margin has a band"
        return self.margin == 0 or norm(e) > self.margin

    def sent(self) -> None:
        """This sample was an event: the error restarts from zero."""
        self._event = True
        if self.band is not None:
            self.band.hold()


@dataclass(frozen=True)
class TriggerForm:
    """The form every trigger of a run takes (the run keys ``trigger_form``, ``trigger_margin``,
    ``dynamic_theta``, ``dynamic_rate``), and the sampling period [s]."""

    name: str = "thesis"
    margin: float | str = "auto"
    dt: float = 0.02
    theta: float = 2.0
    rate: float = 2.0

    def rule(self, dim: int) -> TriggerRule:
        """A fresh rule for a condition whose signal has ``dim`` components."""
        return TriggerRule(self.name, self.margin, dim, self.dt, self.theta, self.rate)
