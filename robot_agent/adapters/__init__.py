"""Velocity (and torque) adapters behind one interface: the in-process twin; ARCOS later."""

from robot_agent.adapters.base import RobotAdapter, check_adapter
from robot_agent.adapters.twin import TwinAdapter

__all__ = ["RobotAdapter", "TwinAdapter", "check_adapter"]
