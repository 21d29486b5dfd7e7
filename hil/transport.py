"""The transport seam between the robot agent and the controller agent.

An agent publishes a message under a key at its send time and polls a key at a step boundary
for the messages due by then. Emulated impairments (``netem``) sit at the receiving side of
each key. ``InMemoryTransport`` is what ``hil sim`` uses; the Zenoh transport has the same
interface.
"""

from __future__ import annotations

from typing import Any, Protocol

from hil import messages
from netem import Channel


def wire_size(msg: Any) -> int:
    """The size [bytes] netem's rate charges a message: its msgpack form (with run id 0), so that
    in-process and Zenoh runs charge the same."""
    return len(messages.encode(msg, 0))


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
        channel = self.channels[key]
        channel.offer(msg, t, wire_size(msg) if channel.spec.rate else 0)

    def poll(self, key: str, now: float) -> list:
        return self.channels[key].due(now)
