"""Robots behind one interface: the in-process twin, and ARCOS robots (a PatrolBot, MobileSim, ``hil twin``)."""

from robot_agent.adapters.arcos import ArcosAdapter
from robot_agent.adapters.base import RobotAdapter, check_adapter
from robot_agent.adapters.twin import TwinAdapter

__all__ = ["ArcosAdapter", "RobotAdapter", "TwinAdapter", "check_adapter"]
