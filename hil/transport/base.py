"""The transport seam between the robot agent and the controller agent.

An agent publishes a message under a key at its send time and polls a key at a step boundary
for the messages due by then. Emulated impairments (``netem``) sit at the receiving side of
each key, one ``netem.Channel`` per channel configuration version (``PhasedChannel``): a message
goes through the impairments of the version it was sent under. ``InMemoryTransport`` is what
``hil sim`` uses; the Zenoh transport has the same interface.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from typing import Any, Protocol

from hil.protocol import messages
from netem import Channel, combined_stats


def wire_size(msg: Any) -> int:
    """The size [bytes] netem's rate charges a message: its msgpack form (with run id 0), so that
    in-process and Zenoh runs charge the same."""
    return len(messages.encode(msg, 0))


class PhasedChannel:
    """The receiving side's emulation of one key: one netem Channel per configuration version.

    A message goes through the channel of the version it carries (``cfg``), so a live change
    applies to what is sent under the new version and messages in flight keep their old
    impairments. Due messages of all versions come out together, by sequence number.
    """

    def __init__(self, first: Channel, version: int = 1):
        self.versions: dict[int, Channel] = {version: first}

    def add(self, version: int, channel: Channel) -> None:
        self.versions[version] = channel

    def discard(self, version: int) -> None:
        if len(self.versions) > 1:
            self.versions.pop(version, None)

    def offer(self, msg: Any, arrival: float) -> bool:
        """Offer msg at its arrival time [s]; False if its version has no channel here. (In-process
        tests offer objects that are not messages: they go through the first version's channel.)"""
        channel = self.versions.get(getattr(msg, "cfg", min(self.versions)))
        if channel is None:
            return False
        channel.offer(msg, arrival, wire_size(msg) if channel.spec.rate else 0)
        return True

    def due(self, now: float) -> list:
        if len(self.versions) == 1:
            return next(iter(self.versions.values())).due(now)
        return list(heapq.merge(*(c.due(now) for c in list(self.versions.values())), key=lambda m: m.seq))

    def next_delivery(self) -> float | None:
        times = [t for c in list(self.versions.values()) if (t := c.next_delivery()) is not None]
        return min(times) if times else None

    def peek(self) -> tuple | None:
        heads = [h for c in list(self.versions.values()) if (h := c.peek()) is not None]
        return min(heads, key=lambda h: h[0]) if heads else None

    def stats(self, versions: list[int] | None = None) -> dict:
        """What netem did for the messages of ``versions`` (default: every version it has)."""
        return combined_stats([self.versions[v] for v in (self.versions if versions is None else versions)])


class Transport(Protocol):
    """What an agent needs from the network: publish, poll, and each received key's emulation
    (``channels``: its PhasedChannel, the same in memory and over Zenoh)."""

    channels: dict[str, PhasedChannel]

    def publish(self, key: str, msg: Any, t: float) -> None:
        """Send ``msg`` under ``key`` at time t [s]."""

    def poll(self, key: str, now: float) -> list:
        """Messages under ``key`` due at or before ``now`` [s], by sequence number."""


class InMemoryTransport:
    """Both agents in one process; each key has its receiving-side netem channel. ``tap``, if
    given, sees every message published (key, message), as a recorder on the network would."""

    def __init__(self, channels: dict[str, Channel], tap: Callable[[str, Any], None] | None = None):
        self.channels = {key: PhasedChannel(c) for key, c in channels.items()}
        self.tap = tap

    def publish(self, key: str, msg: Any, t: float) -> None:
        if self.tap:
            self.tap(key, msg)
        self.channels[key].offer(msg, t)

    def poll(self, key: str, now: float) -> list:
        return self.channels[key].due(now)
