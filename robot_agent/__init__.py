"""The robot-side process: adapters, smart sensor, hold-last-command (DESIGN.md section 3)."""

import hil  # noqa: F401  (hil.native decides first whether this package's compiled modules are used)
