"""Fuzzing of every decoder of outside bytes or text, far longer than tests/test_fuzz.py, with the same strategies
(tests/fuzzing.py).

Run: python bench/fuzz.py [--examples N] [--seed S] [--decoders NAME,...] [--toml-only]

Feeds each decoder N hypothesis-generated inputs (default 100000; random bytes or text, and near-valid messages,
ARCOS frames, netem specs and scenarios with mutations). Prints per decoder the inputs tried, the rejections by
reason (bucketed: the reason's first words, values elided), the inputs accepted, the crashes (any other
exception, or an input that took longer than --time-limit: ``Hang``) by type and where it was raised, and the
violations (an accepted input whose result broke an invariant, or a valid one refused) by the check that failed,
each with its first input. Scenario data goes beyond TOML's domain (integers past 64 bits, which tomllib gives,
and None) unless --toml-only. The last line is the JSON of every count.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
import traceback
from collections import Counter
from pathlib import Path

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as hypothesis_seed

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root, for tests.fuzzing
from tests import fuzzing as F


def drive(decoder: F.Decoder, examples: int, seed: int, limit: float) -> dict:
    """Feed ``decoder`` ``examples`` inputs; its counts."""
    rejected: Counter = Counter()
    crashes: Counter = Counter()  # by exception type and where it was raised
    violations: Counter = Counter()  # accepted inputs whose results broke an invariant, by the check that failed
    first: dict[str, dict] = {}
    counts = {"tried": 0, "accepted": 0}

    @hypothesis_seed(seed)
    @settings(max_examples=examples, database=None, deadline=None, phases=[Phase.generate],
              suppress_health_check=list(HealthCheck))
    @given(decoder.inputs)
    def run(case):
        counts["tried"] += 1
        try:
            with F.time_limit(limit):
                reason = decoder.attempt(case)
        except Exception as exc:  # anything but the documented rejection (which attempt returns) is a crash
            frames = traceback.extract_tb(exc.__traceback__)
            violation = isinstance(exc, F.Violation)
            frame = frames[-2] if violation and frames[-1].name == "check" and len(frames) > 1 else frames[-1]
            where = f"{Path(frame.filename).name}:{frame.lineno} ({frame.name})"
            kind = f"check at {where}" if violation else f"{type(exc).__name__} at {where}"
            kind += " (known)" if F.fault(exc) in F.KNOWN_FAULTS else ""
            tally = violations if violation else crashes
            tally[kind] += 1
            first.setdefault(kind, {"input": repr(case)[:600], "error": str(exc)[:300]})
            return
        if reason is None:
            counts["accepted"] += 1
        else:
            rejected[reason] += 1

    run()
    return {**counts, "rejected": dict(rejected.most_common()), "crashes": dict(crashes.most_common()),
            "violations": dict(violations.most_common()), "first": first}


def report(name: str, rejects: str, out: dict, seconds: float) -> None:
    n_rejected, n_crashed = sum(out["rejected"].values()), sum(out["crashes"].values())
    print(f"{name}: {out['tried']} inputs in {seconds:.1f} s: {out['accepted']} accepted, {n_rejected} rejected "
          f"({rejects}), {n_crashed} crashes, {sum(out['violations'].values())} violations")
    for reason, n in list(out["rejected"].items())[:15]:
        print(f"    {n:8d}  {reason}")
    if len(out["rejected"]) > 15:
        others = sum(list(out["rejected"].values())[15:])
        print(f"    {others:8d}  ({len(out['rejected']) - 15} other reasons)")
    for what, found in (("CRASH", out["crashes"]), ("VIOLATION", out["violations"])):
        for kind, n in found.items():
            first = out["first"][kind]
            print(f"    {what} x {n}: {kind}: {first['error']}\n        first input: {first['input']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=100_000, help="inputs per decoder")
    ap.add_argument("--seed", type=int, default=0, help="hypothesis's seed")
    ap.add_argument("--decoders", default="", help=f"comma-separated, of {', '.join(F.DECODERS)} (default: all)")
    ap.add_argument("--toml-only", action="store_true", help="scenario data only within TOML's domain")
    ap.add_argument("--time-limit", type=float, default=10.0, help="[s] per input: longer is a hang")
    args = ap.parse_args()
    logging.disable(logging.WARNING)  # the twin's watchdog warnings
    chosen = [d for d in F.decoders(wide=not args.toml_only)
              if not args.decoders or d.name in args.decoders.split(",")]
    if not chosen:
        ap.error(f"no decoder among {args.decoders!r}; known: {', '.join(F.DECODERS)}")
    results = {}
    for decoder in chosen:
        t0 = time.perf_counter()
        results[decoder.name] = drive(decoder, args.examples, args.seed, args.time_limit)
        report(decoder.name, decoder.rejects, results[decoder.name], time.perf_counter() - t0)
    print(json.dumps({"examples": args.examples, "seed": args.seed, "decoders": results}))


if __name__ == "__main__":
    main()
