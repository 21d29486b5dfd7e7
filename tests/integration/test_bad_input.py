"""A third process puts bad payloads on the channel keys during a lockstep run."""

import json
import math
import sys
from pathlib import Path

from tests.integration.conftest import assert_same_figures, endpoint, hil, sim_figures, start

INJECTOR = Path(__file__).with_name("injector.py")


def test_bad_payloads_are_dropped_counted_and_change_nothing(stop_all):
    import subprocess

    inj_ep, robot_ep = endpoint(), endpoint()
    injector = subprocess.Popen([sys.executable, str(INJECTOR), "--listen", inj_ep, "--id", "bad"],
                                stdout=subprocess.PIPE, text=True)
    stop_all.append(injector)
    robot = start("robot", "--id", "bad", "--listen", robot_ep, "--connect", inj_ep)
    stop_all.append(robot)
    r = hil("controller", "--id", "bad", "--scenario", "ch5-lemniscate", "--mode", "ca", "--zeta", "0.8",
            "--set", "T=20", "--json", "--connect", robot_ep, "--connect", inj_ep)
    assert r.returncode == 0, r.stderr[-3000:]
    runs = json.loads(r.stdout)["runs"]
    assert robot.poll() is None  # still serving
    injector.terminate()  # it put bad payloads throughout both runs
    put = json.loads(injector.communicate(timeout=30)[0])
    assert put["nan"] > 0
    for run in runs:
        for side in ("dropped_commands", "dropped_states"):
            drops = run[side]
            assert drops.get("schema version", 0) > 0, (side, drops)
            assert drops.get("non-finite number", 0) > 0, (side, drops)
            assert drops.get("misshapen field", 0) > 0, (side, drops)
            assert drops.get("not msgpack", 0) + drops.get("not a map", 0) > 0, (side, drops)
        assert math.isfinite(run["l2_u"])
    assert_same_figures(runs, sim_figures("ch5-lemniscate", "ca", [("T", 20.0)], zetas=[0.8]), drops_may_differ=True)
