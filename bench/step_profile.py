"""Where a step spends its time: an in-process step, a lockstep and a real-time step over Zenoh, a follower step.

Run: python bench/step_profile.py [inprocess] [lockstep] [realtime] [follower] [--top N]   (default: all four)

- ``inprocess``: cProfile of ch5-lemniscate's two runs at zeta 0.8 through ``hil.mobile.sim``
  (3000 steps each): the share of the time in each module, and the functions with the most time
  of their own.
- ``lockstep``: ``hil robot`` and ``hil controller`` each under cProfile, running the same runs in
  lockstep over Zenoh on loopback: the share of each agent's main thread spent waiting for its peer
  (blocked on the transport's FIFO), putting, decoding, and in the agent's own phases.
- ``realtime``: the same agents in real time at 50 Hz and in lockstep (10 s runs): the mean time
  per call of the robot's sense and of the controller's taking of a state (what the
  state-to-command latency is made of), in real time against lockstep. In real time each call
  follows an idle wait of most of a period; in lockstep the agents run back to back.
- ``follower``: cProfile of an in-process fleet (bench/fleet_scaling.py's ring of 64 followers):
  the time per follower-step and its share by module.
cProfile sees only the main thread and adds a cost to every Python call: read the shares and the
ratios, not the absolute times. It sees no compiled function either, so this profiles the pure-Python
build (``HIL_PURE_PYTHON=1``, hil/native.py), whatever ``scripts/setup`` compiled.
"""

from __future__ import annotations

import argparse
import collections
import cProfile
import math
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fleet_scaling import scenario

from hil import native, scenarios
from hil.cli.common import free_port
from hil.consensus import fleet
from hil.mobile import sim

ROOT = Path(__file__).resolve().parent.parent
# main-thread functions of an agent in lockstep, by what they are
LOCKSTEP_PARTS = {
    "waiting for the peer": ("<method 'recv' of 'builtins.Subscriber' objects>",),
    "putting (channel messages, ticks, trace batches)": ("<method 'put' of 'builtins.Publisher' objects>",),
    "decoding and validating": ("decode_folded",),
    "the robot's sense": ("sense",), "the robot's record (after its hand-over)": ("record",),
    "the robot's actuate": ("actuate",),
    "the controller's receive": ("receive",), "the controller's advance": ("advance",),
}


def _module(path: str) -> str:
    if path == "~":
        return "built-in"
    return str(Path(path).relative_to(ROOT)) if path.startswith(str(ROOT)) else "standard library and others"


def by_module(stats: pstats.Stats) -> list[tuple[str, float]]:
    """Each module's share of the time spent in its own functions."""
    own: collections.Counter = collections.Counter()
    for (path, _, _), (_, _, tottime, _, _) in stats.stats.items():  # type: ignore[attr-defined]
        own[_module(path)] += tottime
    total = sum(own.values())
    return [(m, t / total) for m, t in own.most_common()]


def show(title: str, stats: pstats.Stats, top: int) -> None:
    print(f"\n{title}: share of the time by module")
    for module, share in by_module(stats)[:top]:
        print(f"  {100 * share:5.1f} %  {module}")
    total = sum(v[2] for v in stats.stats.values())  # type: ignore[attr-defined]
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:top]  # type: ignore[attr-defined]
    print("  functions with the most time of their own:")
    for (path, line, name), (_, calls, tottime, _, _) in rows:
        print(f"  {100 * tottime / total:5.1f} %  {calls:7d} calls  {name} ({_module(path)}:{line})")


def profile_inprocess(top: int) -> None:
    specs = scenarios.load("ch5-lemniscate", mode="ca", zetas=[0.8]).runs
    sim.run(specs[0])  # imports and caches warm
    profiler = cProfile.Profile()
    profiler.enable()
    for spec in specs:
        sim.run(spec)
    profiler.disable()
    show(f"in-process, {sum(s.steps for s in specs)} steps of ch5-lemniscate", pstats.Stats(profiler), top)


def _parts(stats: pstats.Stats) -> dict[str, float]:
    """Cumulative time of the main thread's lockstep parts, and of the whole run loop."""
    out: collections.Counter = collections.Counter()
    for (path, _, name), (_, _, _, cumtime, _) in stats.stats.items():  # type: ignore[attr-defined]
        agent = "robot_agent/agent.py" in path or "controller_agent/agent.py" in path
        for part, names in LOCKSTEP_PARTS.items():
            if name in names and (agent or not part.startswith("the ")):
                out[part] += cumtime
        if name == "over" and path.endswith("lockstep.py"):
            out["loop"] += cumtime
    return out


def _agents(clock: str, overrides: tuple[str, ...] = ()) -> dict[str, pstats.Stats]:
    """ch5-lemniscate's runs at zeta 0.8 by ``hil robot`` and ``hil controller``, each under cProfile."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    hil = [sys.executable, "-m", "cProfile", "-o"]
    with tempfile.TemporaryDirectory() as tmp:
        robot_out, ctrl_out = Path(tmp) / "robot.prof", Path(tmp) / "controller.prof"
        runs = len(scenarios.load("ch5-lemniscate", mode="ca", zetas=[0.8]).runs)
        robot = subprocess.Popen([*hil, str(robot_out), "-m", "hil.cli", "--log-level", "warning", "robot",
                                  "--id", "profile", "--listen", endpoint, "--runs", str(runs)])
        try:
            time.sleep(1.0)  # the controller's connect is retried, this only spares it the first refusal
            subprocess.run([*hil, str(ctrl_out), "-m", "hil.cli", "--log-level", "warning", "controller", "--id",
                            "profile", "--scenario", "ch5-lemniscate", "--mode", "ca", "--zeta", "0.8", "--clock",
                            clock, *overrides, "--connect", endpoint, "--json"], check=True,
                           stdout=subprocess.DEVNULL)
            robot.wait(timeout=60)
        finally:
            if robot.poll() is None:
                robot.kill()
        return {"robot agent": pstats.Stats(str(robot_out)), "controller agent": pstats.Stats(str(ctrl_out))}


def profile_lockstep(top: int) -> None:
    for who, stats in _agents("lockstep").items():
        parts = _parts(stats)
        print(f"\nlockstep over Zenoh, the {who}'s main thread over its run loop:")
        for part in LOCKSTEP_PARTS:
            if parts[part]:
                print(f"  {100 * parts[part] / parts['loop']:5.1f} %  {part}")
        print(f"  {100 * (1 - sum(v for k, v in parts.items() if k != 'loop') / parts['loop']):5.1f} %  "
              "the rest (step boundaries, waits' bookkeeping, building the trace batches)")


def _per_call(stats: pstats.Stats, where: str, name: str) -> float:
    """Mean time [s] per call of function ``name`` of a file ending in ``where``, with what it calls."""
    for (path, _, fn), (_, calls, _, cumtime, _) in stats.stats.items():  # type: ignore[attr-defined]
        if fn == name and path.endswith(where):
            return cumtime / calls
    return math.nan


def profile_realtime(top: int) -> None:
    rows = [("robot agent", "hil/control/references.py", "sample", "the robot's reference sample"),
            ("robot agent", "hil/protocol/messages.py", "encode", "the robot's encoding of a state"),
            ("controller agent", "hil/protocol/messages.py", "decode_folded", "the controller's decoding of a state"),
            ("controller agent", "controller_agent/agent.py", "_evaluate", "the controller's control law")]
    lock, real = _agents("lockstep", ("--set", "T=10")), _agents("realtime", ("--set", "T=10"))
    print("\nreal time (50 Hz) against lockstep (back to back): the same computation, mean per call under cProfile")
    for who, where, name, what in rows:
        a, b = _per_call(lock[who], where, name), _per_call(real[who], where, name)
        print(f"  {1e6 * b:6.0f} us in real time, {1e6 * a:6.0f} us in lockstep ({b / a:4.1f} x): {what}")
    print("in real time, the whole path:")
    for who, where, name, what in (("robot agent", "robot_agent/agent.py", "sense", "the robot's sense "
                                    "(read, build, put the state)"),
                                   ("controller agent", "controller_agent/agent.py", "receive", "the controller's "
                                    "taking of a state (law, trigger, put the command)")):
        print(f"  {1e6 * _per_call(real[who], where, name):6.0f} us: {what}")


def profile_follower(top: int, n: int = 64) -> None:
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for size in (4, 8, 16, n):
            path = Path(tmp) / f"ring{size}.toml"
            path.write_text(scenario("ring", size))
            runs[size] = scenarios.load(str(path)).runs[0]
    run = runs[n]
    print("\nfollower steps, without the profiler (rings; the arrays against the per-agent reference):")
    for size, r in runs.items():
        arrays, agents = _wall(fleet.simulate, r), _wall(fleet.simulate_agents, r)
        per = 1e6 / (size * r.steps)
        print(f"  {size:4d} followers: arrays {arrays * per:6.1f} us, per agent {agents * per:6.1f} us per "
              f"follower-step ({agents / arrays:.2f} x)")
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.enable()
    fleet.simulate(run)
    profiler.disable()
    wall = time.perf_counter() - start
    print(f"follower steps: a ring of {n} followers, {run.steps} steps: "
          f"{1e6 * wall / (n * run.steps):.0f} us per follower-step under cProfile")
    show("follower steps", pstats.Stats(profiler), top)


def _wall(simulate, run) -> float:
    """The best of three wall times [s] of ``simulate(run)``."""
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        simulate(run)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    if native.status() != "pure":  # cProfile sees no compiled function (hil/native.py): profile the sources
        os.execve(sys.executable, [sys.executable, *sys.argv], {**os.environ, "HIL_PURE_PYTHON": "1"})
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", nargs="*", help="inprocess, lockstep, realtime or follower (default: all four)")
    ap.add_argument("--top", type=int, default=12, help="rows per table (default 12)")
    args = ap.parse_args()
    profiles = {"inprocess": profile_inprocess, "lockstep": profile_lockstep, "realtime": profile_realtime,
                "follower": profile_follower}
    if bad := [w for w in args.what if w not in profiles]:
        ap.error(f"unknown profile {bad[0]!r}: choose from {', '.join(profiles)}")
    for what in args.what or profiles:
        profiles[what](args.top)


if __name__ == "__main__":
    main()
