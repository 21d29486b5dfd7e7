"""Key expressions, one namespace per robot id (DESIGN.md section 4)."""

from __future__ import annotations


def state(robot: str) -> str:
    """Sensor channel, robot to controller."""
    return f"hil/{robot}/state"


def cmd(robot: str) -> str:
    """Actuator channel, controller to robot."""
    return f"hil/{robot}/cmd"
