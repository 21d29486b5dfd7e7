"""The fast paths of message validation (hil.protocol.messages.decode and ``problem``): a channel
message's fields with exactly the types and shapes a sender of ours gives them.

Integer counters are ``int`` and in range; the reals are floats, all finite; each vector has the
type ``vector`` (``tuple`` in a message built here, ``list`` in a decoded wire map) and its
length. What these accept, ``messages.problem``'s full rules accept too; anything else goes to
those rules, which name what is wrong. Compiled (hil/native.py): one runs for every message an
agent takes. Every value is taken as ``Any``: compiled code holds a typed argument to its type, and
a wrong-typed value from outside must be refused with its reason, not raise ``TypeError``.
"""

from __future__ import annotations

import math
from typing import Any


def finite_floats(xs: Any) -> bool:
    """Every item of ``xs`` a float, and finite."""
    return all(isinstance(x, float) and math.isfinite(x) for x in xs)  # compiled: a loop in C


def _counters(seq: Any, other: Any, cfg: Any) -> bool:
    """A sequence number (>= 0), a referenced one (>= -1) and a configuration version (>= 1)."""
    return (type(seq) is int and seq >= 0 and type(other) is int and other >= -1
            and type(cfg) is int and cfg >= 1)


def state(seq: Any, t: Any, q: Any, nu: Any, cmd_seq: Any, hold: Any, cfg: Any, vector: Any) -> bool:
    """StateMsg's fields as a sender of ours writes them."""
    return (_counters(seq, cmd_seq, cfg) and type(q) is vector and len(q) == 3 and type(nu) is vector
            and len(nu) == 2 and finite_floats((t, hold)) and finite_floats(q) and finite_floats(nu))


def command(seq: Any, t: Any, u: Any, theta_norm: Any, g_norm: Any, alpha1: Any, state_seq: Any, cfg: Any,
            vector: Any) -> bool:
    """CommandMsg's fields as a sender of ours writes them."""
    return (_counters(seq, state_seq, cfg) and type(u) is vector and len(u) == 2 and type(alpha1) is vector
            and len(alpha1) == 2 and finite_floats((t, theta_norm, g_norm)) and finite_floats(u)
            and finite_floats(alpha1))
