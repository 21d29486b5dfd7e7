"""Message-level network emulation, applied at the receiving side of each channel direction.

``Channel`` emulates one direction with tc-netem's impairments (delay, jitter and its
distribution, loss random / state / gemodel, duplicate, reorder with gap, rate, limit, seed),
written as netem writes them (``netem.spec.parse``). docs/netem.md has the semantics.
"""

import hil  # noqa: F401  (hil.native decides first whether the compiled netem.channel is used)
from netem.channel import Channel, combined_stats
from netem.spec import Spec, SpecError, parse

__all__ = ["Channel", "Spec", "SpecError", "combined_stats", "parse"]
