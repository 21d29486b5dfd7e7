"""The transport seam between the agents: in memory (``base``), over Zenoh (``zenoh_link``, with the
common session options of ``session``), the real-time clock, and the lockstep driver."""

from hil.transport.base import InMemoryTransport, PhasedChannel, Transport, wire_size

__all__ = ["InMemoryTransport", "PhasedChannel", "Transport", "wire_size"]
