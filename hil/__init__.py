"""zenoh-hil: distributed hardware-in-the-loop runtime for networked control of mobile robots."""

__version__ = "0.1.0"

from hil import native  # before any module it may compile is imported

native.use()
