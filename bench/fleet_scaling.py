"""Lockstep real-time factor of a fleet against its size, in-process and over Zenoh.

Run: python bench/fleet_scaling.py [--followers N ...] [--graph chain|ring] [--json]   (default 4 16 64 128, both)

A leader on section 6.5's circle and a chain (leader -> 1 -> 2 -> ... -> N) or a ring (leader -> 1,
i -> i+1, N -> 1) of N followers with ch6-consensus's agents, gains and delays, 30 s at dt = 0.02.
For each: the real-time factor (simulated time / wall time) of ``hil sim`` in-process, and of
``hil fleet run`` over Zenoh on localhost with every agent in one process and with the agents in
two processes (this machine has two cores). Figures from one run each: the machines are shared,
so compare the ratios within a row. ``--json``: one JSON object, last, on one line:
``{"native": ..., "runs": [{graph, followers, rtf_inprocess, rtf_zenoh_1proc, rtf_zenoh_2proc, same_figures}]}``,
``native`` telling whether the hot modules ran compiled (hil/native.py's ``status()``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hil import native
from hil.cli.common import progress
from hil.consensus.graph import LeaderFollowerGraph

T = 30.0


def scenario(kind: str, n: int) -> str:
    graph = LeaderFollowerGraph.chain(n) if kind == "chain" else LeaderFollowerGraph.ring(n)
    poses = ", ".join(f"{{ x = {-0.5 - 0.3 * (i % 8):.2f}, y = {-1.2 - 0.3 * (i // 8):.2f}, heading_deg = 0.0 }}"
                      for i in range(n))
    rows = ", ".join(str(list(r)) for r in graph.A)
    return f"""name = "{kind}-{n}"
kind = "consensus"
[defaults]
T = {T}
dt = 0.02
zeta = 0.6
tau = 0.1
leader = {{ radius = 1.0, omega = 0.5, start = {{ x = 0.0, y = -1.0, heading_deg = 0.0 }} }}
followers = [{poses}]
graph = {{ A = [{rows}], B = {list(graph.B)} }}
[[runs]]
mode = "ca"
"""


def timed(args: list[str]) -> tuple[float, dict]:
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "hil.cli", *args, "--json"], capture_output=True, text=True,
                         timeout=3600)
    wall = time.perf_counter() - start
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(args)}: {out.stderr.strip()}")
    return wall, json.loads(out.stdout)["runs"][0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--followers", type=int, nargs="+", default=[4, 16, 64, 128], metavar="N")
    ap.add_argument("--graph", choices=("chain", "ring"), help="one graph (default: both)")
    ap.add_argument("--json", action="store_true", help="also print one JSON object, last, on one line")
    args = ap.parse_args()
    graphs = [args.graph] if args.graph else ["chain", "ring"]
    print(f"{'graph':<6} {'N':>4}  {'in-process':>10}  {'Zenoh, 1 process':>16}  {'Zenoh, 2 processes':>18}"
          f"  same figures  events (mean per follower)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp, progress(len(graphs) * len(args.followers), "fleets", False) as bar:
        for kind in graphs:
            for n in args.followers:
                bar.set_postfix_str(f"{kind} {n}", refresh=False)
                path = Path(tmp) / f"{kind}-{n}.toml"
                path.write_text(scenario(kind, n))
                sim, figures = timed(["sim", str(path)])
                one, f1 = timed(["fleet", "run", str(path), "--processes", "1", "--timeout", "60"])
                two, f2 = timed(["fleet", "run", str(path), "--processes", "2", "--timeout", "60"])
                same = all({k: v for k, v in f.items() if k != "processes"} == figures for f in (f1, f2))
                events = sum(a["events"] for a in figures["agents"]) / n
                bar.write(f"{kind:<6} {n:>4}  {T / sim:>10.1f}  {T / one:>16.2f}  {T / two:>18.2f}  {same!s:>12}"
                          f"  {events:.0f}", file=sys.stdout)
                rows.append({"graph": kind, "followers": n, "rtf_inprocess": T / sim, "rtf_zenoh_1proc": T / one,
                             "rtf_zenoh_2proc": T / two, "same_figures": same})
                bar.update(1)
    if args.json:
        print(json.dumps({"native": native.status(), "runs": rows}))


if __name__ == "__main__":
    main()
