"""What the small objects of every step cost to build, as this build has them, against the forms they
had until issue 19's stop 28.

Run: python bench/object_cost.py [--json]

Each object of a step (lockstep's events, the reference's sample, the law's errors and output, the
trigger's decision, the two channel messages) is built with its fields as a step builds it, with
timeit (the best of 5 repeats of 50000 calls, in ns per object), and so is a twin with the same
fields in the earlier form: a ``NamedTuple`` (``collections.namedtuple``) or a frozen dataclass
(``dataclasses.make_dataclass``, slotted like the messages). The calls come from Python, where a
compiled class is built through its type's call: from compiled code, as a step builds them, the
plain classes are cheaper still, so the ratios are a floor. ``--json``: one JSON object, last, on one
line: per object its ``now`` and ``before`` [ns], the earlier form, and ``native``.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import timeit

from hil import native
from hil.control.backstepping import LawOutput, TrackingErrors
from hil.control.references import RefSample
from hil.control.triggers import LyapunovDecision
from hil.protocol.messages import CommandMsg, StateMsg
from hil.transport.lockstep import Await, HandOver

CALLS, REPEATS = 50000, 5
Q, NU, U = (0.1, -0.2, 0.3), (0.4, 0.05), (0.2, -0.1)
ERRORS = TrackingErrors(Q, NU, U, Q)
# (the class, its fields, arguments as a step gives them, the form it had before stop 28)
OBJECTS = [
    (HandOver, ("k", "sent"), (12, 13), "frozen dataclass"),
    (Await, ("k",), (12,), "frozen dataclass"),
    (RefSample, ("q", "dq", "ddq"), (Q, Q, Q), "NamedTuple"),
    (TrackingErrors, ("z1", "z2", "alpha1", "a"), (Q, NU, U, Q), "NamedTuple"),
    (LawOutput, ("u", "err", "z2g"), (U, ERRORS, U), "NamedTuple"),
    (LyapunovDecision, ("fire", "j", "j0"), (False, -0.5, -0.6), "NamedTuple"),
    (StateMsg, ("seq", "t", "q", "nu", "cmd_seq", "hold", "cfg"), (7, 0.14, Q, NU, 6, 0.02, 1), "frozen dataclass"),
    (CommandMsg, ("seq", "t", "u", "theta_norm", "g_norm", "alpha1", "state_seq", "cfg"),
     (6, 0.12, U, 1.5, 2.5, U, 6, 1), "frozen dataclass"),
]


def _ns(cls, args: tuple) -> float:
    return 1e9 * min(timeit.repeat(lambda: cls(*args), number=CALLS, repeat=REPEATS)) / CALLS


def _before(cls, fields: tuple[str, ...], form: str):
    if form == "NamedTuple":
        return collections.namedtuple(cls.__name__, fields)
    return dataclasses.make_dataclass(cls.__name__, fields, frozen=True, slots=True)


def costs() -> dict[str, dict]:
    out = {}
    for cls, fields, args, form in OBJECTS:
        out[cls.__name__] = {"now": _ns(cls, args), "before": _ns(_before(cls, fields, form), args), "form": form}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="also print one JSON object, last, on one line")
    args = parser.parse_args()
    result = costs()
    print(f"building each object [ns], this build ({native.status()}) against its form before stop 28:")
    for name, c in result.items():
        print(f"  {name:17s} {c['now']:7.0f}  against {c['before']:7.0f} as a {c['form']:16s}"
              f" ({c['before'] / c['now']:.1f} x)")
    if args.json:
        print(json.dumps({"objects": result, "native": native.status()}))


if __name__ == "__main__":
    main()
