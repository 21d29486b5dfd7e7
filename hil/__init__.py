"""zenoh-hil: distributed hardware-in-the-loop runtime for networked control of mobile robots."""

__version__ = "0.1.0"
