"""Xing et al.'s event-triggered adaptive controller, the fixed, relative and switching baselines
of Table 2.1 (thesis (1.1)-(1.3); the controller itself is not in the thesis).

Source: L. Xing, C. Wen, Z. Liu, H. Su and J. Cai, "Event-triggered adaptive control for a class
of uncertain nonlinear systems", IEEE Trans. Automatic Control 62(4), 2017, as we implement it
(docs/strict-feedback.md). The backstepping part is the same as the proposed controller's without
compensation (its alpha_n, written alpha here, and the adaptive law); the command sent is w(t_k),
held until the threshold is crossed, with e = w - u:

- fixed (1.1):     w = alpha - m_bar tanh(z_n m_bar / eps),  send when |e| >= m  (m_bar > m);
- relative (1.2):  w = -(1 + delta)(alpha tanh(z_n alpha / eps) + m1_bar tanh(z_n m1_bar / eps)),
                   send when |e| >= delta |u| + m1  (m1_bar > m1 / (1 - delta));
- switching (1.3): the relative pair while |u| < D, the fixed pair once |u| >= D.

With these, at every sample (the trigger keeps the held error within its threshold)
z_n u <= z_n alpha + 0.2785 eps for the fixed law and + 0.557 eps for the relative one, which keeps
the backstepping argument; eps, m_bar and m1_bar are not given in the thesis, and the event counts depend strongly on
eps (bench/xing_sweep.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.strict_feedback.etac import BacksteppingETAC
from hil.strict_feedback.loop import Decision

Vec = tuple[float, ...]
KINDS = ("fixed", "relative", "switching")


@dataclass
class XingScheme:
    """One of Xing's thresholds on a second-order plant; a ``hil.strict_feedback.loop.Scheme``.

    Parameters
    ----------
    backstepping : the uncompensated backstepping law (alpha, z_n and the adaptive law)
    kind : ``fixed``, ``relative`` or ``switching``
    m : the fixed threshold rho_1 [input units]
    m1 : the relative threshold's offset rho_2 [input units]
    delta : the relative threshold's factor sigma, in (0, 1)
    D : the switching level Omega [input units]
    eps : the smoothing of the tanh terms [input units x error units]; 10 gives the switching
        threshold about Table 2.1's event count (82 against 85)
    m_bar, m1_bar : the robustness margins of the fixed and relative laws (default 1.25 m and
        1.25 m1 / (1 - delta))
    """

    backstepping: BacksteppingETAC
    kind: str = "switching"
    m: float = 8.0
    m1: float = 1.0
    delta: float = 0.2
    D: float = 30.0
    eps: float = 10.0
    m_bar: float | None = None
    m1_bar: float | None = None
    trace: list | None = None  # (z_n, alpha, u held) per sample, when a list is given

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r} is not one of {', '.join(KINDS)}")
        if self.backstepping.compensate and self.backstepping.tau:
            raise ValueError("Xing's controller has no delay compensation: give an uncompensated law")
        self.m_bar = 1.25 * self.m if self.m_bar is None else self.m_bar
        self.m1_bar = 1.25 * self.m1 / (1.0 - self.delta) if self.m1_bar is None else self.m1_bar
        self.u: float | None = None

    def _fixed(self) -> bool:
        return self.kind == "fixed" or (self.kind == "switching" and self.u is not None and abs(self.u) >= self.D)

    def command(self, z: float, alpha: float, fixed: bool) -> float:
        """w: the law of the fixed or relative threshold."""
        m_bar, m1_bar = self.m_bar, self.m1_bar
        assert m_bar is not None and m1_bar is not None, "__post_init__ gives the bounds"
        if fixed:
            return alpha - m_bar * math.tanh(z * m_bar / self.eps)
        return -(1.0 + self.delta) * (alpha * math.tanh(z * alpha / self.eps)
                                      + m1_bar * math.tanh(z * m1_bar / self.eps))

    def crossed(self, w: float, fixed: bool) -> bool:
        """The threshold (1.1) or (1.2) is reached by the held error |w - u|."""
        assert self.u is not None, "a command is held"
        e = abs(w - self.u)
        return e >= self.m if fixed else e >= self.delta * abs(self.u) + self.m1

    def step(self, k: int, t: float, x: Vec) -> Decision:
        _, z2, alpha, theta_dot = self.backstepping.law(x)
        fixed = self._fixed()
        w = self.command(z2, alpha, fixed)
        event = self.u is None or self.crossed(w, fixed)
        if event:
            self.u = w
        assert self.u is not None, "the first sample is an event"
        if self.trace is not None:
            self.trace.append((z2, alpha, self.u))
        self.backstepping.advance(theta_dot)
        return Decision((self.u,), event, event)
