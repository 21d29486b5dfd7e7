"""The transport seam between the robot agent and the controller agent.

An agent publishes a message under a key at its send time and polls a key at a step boundary
for the messages due by then. Emulated impairments (``netem``) sit at the receiving side of
each key. ``InMemoryTransport`` is what ``hil sim`` uses; the Zenoh transport has the same
interface.
"""

from __future__ import annotations

from typing import Any, Protocol

from netem import Channel


class Transport(Protocol):
    """What an agent needs from the network."""

    def publish(self, key: str, msg: Any, t: float) -> None:
        """Send ``msg`` under ``key`` at time t [s]."""

    def poll(self, key: str, now: float) -> list:
        """Messages under ``key`` due at or before ``now`` [s], by sequence number."""


class InMemoryTransport:
    """Both agents in one process; each key has its receiving-side netem channel."""

    def __init__(self, channels: dict[str, Channel]):
        self.channels = channels

    def publish(self, key: str, msg: Any, t: float) -> None:
        self.channels[key].offer(msg, t)

    def poll(self, key: str, now: float) -> list:
        return self.channels[key].due(now)
