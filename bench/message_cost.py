"""What one channel message costs its sender and its receiver: encoding, decoding with validation,
and the agents' own check of a message they take (``messages.problem``).

Run: python bench/message_cost.py [--json]

Times a state and a command as the agents send them (floats, a lockstep hand-over folded in) with
timeit, the best of 5 repeats of 20000 calls each, in microseconds per call. The fast paths of
hil/protocol/messages.py take these; ``--slow`` times the same messages with one integer where a
float goes (valid, but off the fast path): the full rules, which every message went through before
the fast paths. Run on an earlier checkout (PYTHONPATH=that checkout) it times that code.
``--json``: one JSON object, last, on one line: the times [us] by message and operation.
"""

from __future__ import annotations

import argparse
import json
import timeit

from hil.protocol import messages
from hil.protocol.messages import CommandMsg, StateMsg

CALLS, REPEATS = 20000, 5


def _per_call(fn) -> float:
    return 1e6 * min(timeit.repeat(fn, number=CALLS, repeat=REPEATS)) / CALLS


def costs(slow: bool) -> dict[str, dict[str, float]]:
    one = 1 if slow else 1.0  # an int where a float goes: valid, but not a sender of ours
    sent = {"state": StateMsg(5, 0.1, (1.0, 2.0, 0.3), (0.4, one), 3, 0.02, 1),
            "command": CommandMsg(5, 0.1, (1.0, 2.0), 0.3, 0.4, (0.1, one), 3, 1)}
    return {name: _costs(msg) for name, msg in sent.items()}


def _costs(msg) -> dict[str, float]:
    kind, wire = type(msg), messages.encode(msg, 7, tick=5)
    assert messages.decode_folded(wire, kind, 7) == (msg, None, 5)
    return {"encode": _per_call(lambda: messages.encode(msg, 7, tick=5)),
            "decode": _per_call(lambda: messages.decode_folded(wire, kind, 7)),
            "problem": _per_call(lambda: messages.problem(msg, kind))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slow", action="store_true", help="messages off the fast paths (an int where a float goes)")
    ap.add_argument("--json", action="store_true", help="also print one JSON object, last, on one line")
    args = ap.parse_args()
    result = costs(args.slow)
    for name, times in result.items():
        print(f"{name:8s} " + "  ".join(f"{op} {us:5.2f} us" for op, us in times.items()))
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
