"""The controller-side process: reference, control law, adaptation, compensation, trigger."""

import hil  # noqa: F401  (hil.native decides first whether this package's compiled modules are used)
