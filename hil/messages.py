"""Channel messages. Every message carries the schema version and a per-sender sequence number."""

from __future__ import annotations

import math
from dataclasses import dataclass

SCHEMA_VERSION = 1

Vec = tuple[float, ...]


@dataclass(frozen=True, slots=True)
class StateMsg:
    """A sample of the robot: sent on the sensor channel.

    seq : sequence number; t : sample time on the robot's clock [s];
    q : (x [m], y [m], theta [rad]); nu : (v [m/s], w [rad/s]).
    """

    seq: int
    t: float
    q: Vec
    nu: Vec
    version: int = SCHEMA_VERSION


@dataclass(frozen=True, slots=True)
class CommandMsg:
    """A command: sent on the actuator channel.

    seq : sequence number; t : time the controller computed it [s]; u : the robot's input
    (torques [N m] or velocities [m/s, rad/s]); theta_norm, g_norm, alpha1 : |Theta-hat|, |G-hat|
    and the virtual control alpha1 [m/s, rad/s], which only the controller knows and the smart
    sensor's trigger needs (DESIGN.md section 3).
    """

    seq: int
    t: float
    u: Vec
    theta_norm: float
    g_norm: float
    alpha1: Vec = (0.0, 0.0)
    version: int = SCHEMA_VERSION


def _finite_vector(v, n: int) -> bool:
    return (isinstance(v, (tuple, list)) and len(v) == n
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v))


def problem(msg, kind: type) -> str | None:
    """Why ``msg`` is not a valid message of ``kind`` (StateMsg or CommandMsg), or None if it is."""
    if not isinstance(msg, kind):
        return f"not a {kind.__name__}"
    if msg.version != SCHEMA_VERSION:
        return "schema version"
    if not isinstance(msg.seq, int) or isinstance(msg.seq, bool) or msg.seq < 0:
        return "sequence number"
    if kind is StateMsg:
        ok = _finite_vector((msg.t,), 1) and _finite_vector(msg.q, 3) and _finite_vector(msg.nu, 2)
    else:
        ok = (_finite_vector((msg.t, msg.theta_norm, msg.g_norm), 3) and _finite_vector(msg.u, 2)
              and _finite_vector(msg.alpha1, 2))
    return None if ok else "non-finite or misshapen field"
