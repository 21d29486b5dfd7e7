"""The random decisions of netem, one object per impairment, each with its own seeded stream.

Following tc-netem's ``q_netem.c``:

- correlated uniform numbers: u_n = (1 - rho) r_n + rho u_{n-1} (netem's ``get_crandom``, "an
  approximation", not a true correlation);
- delay: uniform in [delay - jitter, delay + jitter] by default; with ``distribution`` the jitter
  scales a standard shape: normal; pareto (alpha = 3, shifted and scaled to mean 0 and unit
  standard deviation); paretonormal (netem's mix, (normal + 3 pareto) / 4, rescaled to unit
  standard deviation). netem draws from tables; we draw from the shapes (docs/netem.md);
- loss: Bernoulli ``random``; the 4-state Markov ``state`` model and the Gilbert-Elliott ``gemodel``
  with netem's transitions and defaults;
- duplicate, reorder: Bernoulli on correlated uniforms.
A negative sampled delay counts as zero, as in netem.
"""

from __future__ import annotations

import hashlib
import math
import random
from statistics import NormalDist

_NORMAL = NormalDist()
_PARETO_ALPHA = 3.0
_PARETO_MEAN = _PARETO_ALPHA / (_PARETO_ALPHA - 1.0)  # of Pareto(alpha, x_m = 1)
_PARETO_STD = math.sqrt(_PARETO_ALPHA / ((_PARETO_ALPHA - 1.0) ** 2 * (_PARETO_ALPHA - 2.0)))


def stream(seed: int, name: str) -> random.Random:
    """An independent random stream for impairment ``name`` of a channel seeded ``seed``."""
    digest = hashlib.sha256(f"{seed}:{name}".encode()).digest()
    return random.Random(int.from_bytes(digest[:8], "big"))


class Correlated:
    """Uniform numbers in [0, 1) with netem's correlation ``rho`` to the previous one."""

    def __init__(self, rng: random.Random, rho: float):
        self.rng, self.rho, self.last = rng, rho, rng.random()

    def __call__(self) -> float:
        value = self.rng.random()
        if self.rho:
            value = (1.0 - self.rho) * value + self.rho * self.last
        self.last = value
        return value


def _shape(name: str, u: float, rng: random.Random) -> float:
    """A sample of zero mean and unit standard deviation of the named shape, from uniform u."""
    u = min(max(u, 1e-12), 1.0 - 1e-12)
    if name == "normal":
        return _NORMAL.inv_cdf(u)
    pareto = ((1.0 - u) ** (-1.0 / _PARETO_ALPHA) - _PARETO_MEAN) / _PARETO_STD
    if name == "pareto":
        return pareto
    normal = _NORMAL.inv_cdf(min(max(rng.random(), 1e-12), 1.0 - 1e-12))
    return (normal + 3.0 * pareto) / math.sqrt(10.0)  # paretonormal: var (1 + 9) / 16, rescaled to 1


class Delay:
    """Sampled one-way delay [s]: ``delay`` with ``jitter`` of the given shape and correlation."""

    def __init__(self, delay: float, jitter: float, corr: float, distribution: str, rng: random.Random):
        self.delay, self.jitter, self.distribution = delay, jitter, distribution
        self.u = Correlated(rng, corr)
        self.rng = rng

    def sample(self) -> float:
        if not self.jitter:
            return self.delay
        u = self.u()
        if self.distribution == "uniform":
            d = self.delay + self.jitter * (2.0 * u - 1.0)
        else:
            d = self.delay + self.jitter * _shape(self.distribution, u, self.rng)
        return max(0.0, d)


class Bernoulli:
    """Event with probability p on correlated uniforms (loss random, duplicate, reorder)."""

    def __init__(self, p: float, corr: float, rng: random.Random):
        self.p = p
        self.u = Correlated(rng, corr)

    def __call__(self) -> bool:
        return self.p > 0.0 and self.u() < self.p


class FourState:
    """netem's 4-state Markov loss (``loss state p13 p31 p32 p23 p14``).

    States: 1 reception in a gap, 2 reception in a burst, 3 loss in a burst, 4 isolated loss.
    Each message moves the chain; it is lost if the chain enters state 3 or 4:
    1 -> 4 (p14), 1 -> 3 (p13), else stay; 2 -> 3 (p23), else stay;
    3 -> 2 (p32), 3 -> 1 (p31), else stay; 4 -> 1.
    """

    def __init__(self, p13: float, p31: float, p32: float, p23: float, p14: float, rng: random.Random):
        self.p = (p13, p31, p32, p23, p14)
        self.rng, self.state = rng, 1

    def __call__(self) -> bool:
        p13, p31, p32, p23, p14 = self.p
        r = self.rng.random()
        s = self.state
        if s == 1:
            s = 4 if r < p14 else 3 if r < p14 + p13 else 1
        elif s == 2:
            s = 3 if r < p23 else 2
        elif s == 3:
            s = 2 if r < p32 else 1 if r < p32 + p31 else 3
        else:
            s = 1
        self.state = s
        return s in (3, 4)


class GilbertElliott:
    """netem's Gilbert-Elliott loss (``loss gemodel p r 1-h 1-k``): a message is lost with 1-k in the
    good state and 1-h in the bad one; after it, good -> bad with p, bad -> good with r."""

    def __init__(self, p: float, r: float, one_h: float, one_k: float, rng: random.Random):
        self.p, self.r, self.one_h, self.one_k = p, r, one_h, one_k
        self.rng, self.bad = rng, False

    def __call__(self) -> bool:
        rng = self.rng
        lost = rng.random() < (self.one_h if self.bad else self.one_k)
        self.bad = (rng.random() < self.p) if not self.bad else not (rng.random() < self.r)
        return lost


def make_loss(loss: tuple, rng: random.Random):
    """The loss decision of a parsed ``loss`` clause (None: no loss)."""
    if not loss:
        return None
    kind, *params = loss
    if kind == "random":
        return Bernoulli(params[0], params[1], rng)
    if kind == "state":
        p13, p31, p32, p23, p14 = params
        return FourState(p13, p31, p32, p23, p14, rng)
    p, r, one_h, one_k = params
    return GilbertElliott(p, r, one_h, one_k, rng)
