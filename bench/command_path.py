"""Where a real-time command's age goes: the stretches of the path from the robot's sample instant to
the command's arrival back at the robot, timed inside both agents.

Run: python bench/command_path.py [--seconds 10] [--json]

Runs ``hil demo --scenario ch5-lemniscate --mode tt --clock realtime`` with a ``sitecustomize``
module (written to a temporary directory put first on ``PYTHONPATH``) that wraps the Zenoh
transport's callback, its taking of a payload, its publish and its wait in both agents
(hil.transport.zenoh_link) and notes each event's ``time.monotonic()``: one clock for both
processes on one host. A wrapper takes its time first, then decodes the payload once more to match
a command with its state. Per state message: the robot's sample instant to its wake-up, its
wake-up to the state's publish, the publish to the controller's thread taking it (from the FIFO it
waits on, with no callback in between: controller_agent.runs), taking it to the command's
publish, that publish to the robot's callback, and the whole age. Prints p10 / p50 / p90 [ms].
The wrappers cost a few microseconds per event: read the stretches against each other and against
bench/latency.py's figures.
``--json``: one JSON object, last, on one line: the percentiles [ms] by stretch, and ``native``.
"""

from __future__ import annotations

import argparse
import ast
import bisect
import json
import os
import statistics
import tempfile
from pathlib import Path

from latency import command_age

from hil import native
from hil.cli.common import positive_seconds
from hil.control.metrics import percentiles

HOOK = '''
import atexit, os, sys, time
if "robot" in sys.argv or "controller" in sys.argv:
    import msgpack
    import hil.transport.zenoh_link as zl
    role, mono, events = ("robot" if "robot" in sys.argv else "controller"), time.monotonic, []

    def _fields(data):
        try:
            o = msgpack.unpackb(data)
            return o.get("seq"), o.get("state_seq")
        except Exception:
            return None, None

    callback = zl.ZenohTransport._callback
    def _callback(self, key):
        arrive = callback(self, key)
        def timed(sample):
            t = mono()
            arrive(sample)
            events.append(("callback", key, *_fields(sample.payload.to_bytes()), t))
        return timed
    zl.ZenohTransport._callback = _callback

    handle = zl.ZenohTransport._handle
    def _handle(self, key, arrival, data):
        events.append(("take", key, *_fields(data), mono()))
        return handle(self, key, arrival, data)
    zl.ZenohTransport._handle = _handle

    publish = zl.ZenohTransport.publish
    def _publish(self, key, msg, t):
        events.append(("publish", key, msg.seq, getattr(msg, "state_seq", None), mono(), msg.t,
                       self.clock() if self.clock else None))
        return publish(self, key, msg, t)
    zl.ZenohTransport.publish = _publish

    wait = zl.ZenohTransport.wait
    def _wait(self, timeout):
        wait(self, timeout)
        events.append(("woke", None, None, None, mono()))
    zl.ZenohTransport.wait = _wait

    def _dump():
        with open(os.path.join(os.environ["HIL_COMMAND_PATH"], role + ".txt"), "w") as out:
            out.writelines(repr(e) + "\\n" for e in events)
    atexit.register(_dump)
'''
STRETCHES = ("the robot: sample instant to its wake-up", "the robot: wake-up to its state's publish",
             "the state's publish to the controller taking it", "taking it to the command's publish",
             "the command's publish to the robot's callback", "the whole command age")


def _events(directory: Path, role: str) -> list[tuple]:
    return [ast.literal_eval(line) for line in (directory / f"{role}.txt").read_text().splitlines()]


def stretches(robot: list[tuple], controller: list[tuple]) -> dict[str, list[float]]:
    """The six stretches [s] of every state whose command came back."""
    states = {e[2]: e for e in robot if e[0] == "publish" and "state" in e[1]}
    offset = statistics.median(e[4] - e[6] for e in states.values())  # monotonic - the robot's clock
    wakes = sorted(e[4] for e in robot if e[0] == "woke")
    taken = {e[2]: e[4] for e in controller if e[0] == "take" and "state" in e[1]}
    answered = {e[3]: e[4] for e in controller if e[0] == "publish" and "cmd" in e[1]}
    back: dict[int, float] = {}
    for e in robot:
        if e[0] == "callback" and "cmd" in e[1]:
            back.setdefault(e[3], e[4])
    out: dict[str, list[float]] = {name: [] for name in STRETCHES}
    for seq, e in states.items():
        i = bisect.bisect_right(wakes, e[4]) - 1
        if i < 0 or not all(seq in d for d in (taken, answered, back)):
            continue
        instant = e[5] + offset
        times = (instant, wakes[i], e[4], taken[seq], answered[seq], back[seq])
        for name, a, b in zip(STRETCHES, times, times[1:]):
            out[name].append(b - a)
        out[STRETCHES[-1]].append(back[seq] - instant)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=positive_seconds, default=10.0, help="length of the demo run [s]")
    ap.add_argument("--json", action="store_true", help="also print one JSON object, last, on one line")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        (directory / "sitecustomize.py").write_text(HOOK)
        path = os.pathsep.join(p for p in (tmp, os.environ.get("PYTHONPATH")) if p)
        command_age(args.seconds, env={**os.environ, "PYTHONPATH": path, "HIL_COMMAND_PATH": tmp})
        found = stretches(_events(directory, "robot"), _events(directory, "controller"))
    result = {name: [1e3 * v for v in percentiles(values, (0.1, 0.5, 0.9))] for name, values in found.items()}
    print(f"{len(found[STRETCHES[-1]])} commands, p10 / p50 / p90 [ms]:")
    for name, (p10, p50, p90) in result.items():
        print(f"  {name:50s} {p10:6.3f} {p50:6.3f} {p90:6.3f}")
    if args.json:
        print(json.dumps({"stretches_ms": result, "commands": len(found[STRETCHES[-1]]), "native": native.status()}))


if __name__ == "__main__":
    main()
