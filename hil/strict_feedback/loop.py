"""The sampled, event-triggered loop of chapters 2 and 3, in-process, with an input delay.

Every ``dt`` the scheme sees the plant's state and returns a ``Decision``: the command the
controller holds, whether that step was an event (the trigger's transmission: a command sent in
the controller-to-actuator schemes, a state sent in the sensor-side ones), and whether the
command goes to the actuator at that step. The plant receives a sent command ``tau`` seconds
later (a whole number of samples; zero input before the first arrives) and is integrated with
RK4 between samples. The scheme sees the state through white measurement noise of the given
standard deviations (seeded; none by default); the result keeps the true states. A state that is
not finite, or whose first coordinate leaves ``bound``, ends the run as diverged: a result, not an
error.
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

from hil.control import metrics
from hil.control.models import rk4
from hil.control.sampling import delay_steps

Vec = tuple[float, ...]


class Decision(NamedTuple):
    """What a scheme decided at one sample."""

    command: Vec  # the command the controller holds after this sample
    event: bool  # the trigger fired: a transmission over the event-triggered channel
    send: bool  # the command goes to the actuator now (it reaches the plant tau later)


class Scheme(Protocol):
    """A control scheme with its trigger."""

    def step(self, k: int, t: float, x: Vec) -> Decision:
        """At sample k (t = k dt [s]) with the plant's state x."""


@dataclass
class LoopResult:
    """A finished (or diverged) run: samples, the input the plant received, the event steps."""

    dt: float
    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    u: list = field(default_factory=list)  # the input applied at the plant over each step
    events: list = field(default_factory=list)  # steps at which the trigger fired
    sent: list = field(default_factory=list)  # steps at which a command went to the actuator
    diverged: bool = False
    final: Vec = ()  # the state at the end: at T, or where the run diverged

    def iet(self) -> tuple[float | None, float | None, float | None]:
        """(min, mean, max) inter-event time [s]."""
        return metrics.iet_stats(self.events, self.dt)


def simulate(f: Callable[[float, Vec, Sequence[float]], Vec], scheme: Scheme, x0: Sequence[float], T: float,
             dt: float, tau: float = 0.0, bound: float = 100.0, substeps: int = 1,
             noise: Sequence[float] = (), seed: int = 0) -> LoopResult:
    """Run ``scheme`` against the plant ``x-dot = f(t, x, u)`` from x0 for T [s], sampled every dt [s],
    with the input delayed by tau [s] (a whole number of samples); the run stops early, ``diverged``,
    if |x[0]| > bound. A scheme with its own ``dt`` (or ``tau_ca``) must use this one. ``noise``
    gives the standard deviation of the measurement noise on each state (units of the state), drawn
    from ``seed``."""
    delay = delay_steps(tau, dt)
    scheme_dt, scheme_tau = getattr(scheme, "dt", dt), getattr(scheme, "tau_ca", tau)
    if abs(scheme_dt - dt) > 1e-12:
        raise ValueError(f"the scheme samples every {scheme_dt!r} s, the loop every {dt!r} s")
    if abs(scheme_tau - tau) > 1e-12:
        raise ValueError(f"the scheme's commands take tau_ca={scheme_tau!r} s to the plant, the loop's tau={tau!r} s")
    x = tuple(float(v) for v in x0)
    out = LoopResult(dt)
    in_flight: deque = deque()  # (step of arrival, command) not yet at the plant
    applied: Vec | None = None
    rng = random.Random(seed)
    for k in range(round(T / dt)):
        if not all(math.isfinite(v) for v in x) or abs(x[0]) > bound:
            out.diverged = True
            break
        t = k * dt
        seen = tuple(v + rng.gauss(0.0, s) if s else v for v, s in zip(x, noise)) if any(noise) else x
        command, event, send = scheme.step(k, t, seen)
        if event:
            out.events.append(k)
        if send:
            out.sent.append(k)
            in_flight.append((k + delay, command))
        while in_flight and in_flight[0][0] <= k:
            applied = in_flight.popleft()[1]
        u = applied if applied is not None else (0.0,) * len(command)
        out.t.append(t)
        out.x.append(x)
        out.u.append(u)
        x = rk4(f, t, x, u, dt, substeps)
    out.final = x
    return out
