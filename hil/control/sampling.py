"""Time on the loop's grid: sampling instants t_k = k dt, the tolerance for comparing times, and
delays as whole numbers of samples."""

from __future__ import annotations

TIME_EPS = 1e-9  # [s] a delivery or hold time within this of a sampling instant counts as at it


def at_or_before(t: float, now: float) -> bool:
    """True if time t [s] is at or before ``now`` [s], within TIME_EPS."""
    return t <= now + TIME_EPS


def delay_steps(tau: float, dt: float) -> int:
    """tau [s] as a whole number of sampling periods dt [s]; ValueError if it is not one."""
    n = round(tau / dt)
    if tau < 0 or abs(n * dt - tau) > 1e-9 * max(1.0, tau):
        raise ValueError(f"the delay tau={tau!r} s must be a whole number (>= 0) of sampling periods dt={dt!r} s")
    return n
