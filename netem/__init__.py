"""Message-level network emulation, applied at the receiving side of each channel direction.

For now one stage: a constant delay (``Channel``). tc-netem's other impairments come in a later
issue; they plug into the same ``Channel.offer`` / ``Channel.due`` seam.
"""

from netem.channel import Channel

__all__ = ["Channel"]
