"""Channel messages. Every message carries the schema version and a per-sender sequence number."""

from __future__ import annotations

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
    (torques [N m] or velocities [m/s, rad/s]); theta_norm, g_norm : |Theta-hat| and |G-hat|,
    which only the controller knows and the smart sensor's trigger needs (DESIGN.md section 3).
    """

    seq: int
    t: float
    u: Vec
    theta_norm: float
    g_norm: float
    version: int = SCHEMA_VERSION
