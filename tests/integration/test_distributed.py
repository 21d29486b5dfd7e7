"""Two real OS processes over Zenoh on loopback give the numbers of the in-process simulator."""

import json
import time

import pytest

from tests.integration.conftest import assert_same_figures, endpoint, hil, sim_figures, start

EQUIVALENCE = [("ch4-circle", "tt"), ("ch4-circle", "ca"), ("ch4-circle", "sc"),
               ("ch5-lemniscate", "tt"), ("ch5-lemniscate", "ca"), ("ch5-predictor-circle", "sc")]


@pytest.mark.parametrize("scenario, mode", EQUIVALENCE)
def test_lockstep_demo_equals_hil_sim(scenario, mode):
    r = hil("demo", "--scenario", scenario, "--mode", mode, "--clock", "lockstep", "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    runs = json.loads(r.stdout)["runs"]
    assert all(run["clock"] == "lockstep" for run in runs)
    assert_same_figures(runs, sim_figures(scenario, mode))
    assert all(run["thesis"] for run in runs if "time-triggered" in run["label"])


def test_robot_and_controller_started_by_hand_equal_hil_sim(stop_all):
    ep = endpoint()
    robot = start("robot", "--id", "hand", "--listen", ep)
    stop_all.append(robot)
    r = hil("controller", "--id", "hand", "--scenario", "ch4-circle", "--mode", "sc", "--json", "--connect", ep)
    assert r.returncode == 0, r.stderr[-3000:]
    assert_same_figures(json.loads(r.stdout)["runs"], sim_figures("ch4-circle", "sc"))
    # the robot agent serves another run for another controller
    r = hil("controller", "--id", "hand", "--scenario", "ch5-predictor-circle", "--mode", "sc",
            "--set", "T=4", "--json", "--connect", ep)
    assert r.returncode == 0, r.stderr[-3000:]
    assert_same_figures(json.loads(r.stdout)["runs"], sim_figures("ch5-predictor-circle", "sc", [("T", 4.0)]))
    assert robot.poll() is None


def test_controller_without_a_robot_says_so_and_exits_non_zero():
    t0 = time.monotonic()
    r = hil("controller", "--id", "ghost", "--scenario", "ch4-circle", "--timeout", "1.5", "--connect", endpoint())
    assert r.returncode == 1 and "robot 'ghost' did not appear within 1.5 s" in r.stderr
    assert time.monotonic() - t0 < 15


def test_controller_reports_a_robot_that_vanishes(stop_all):
    ep = endpoint()
    robot = start("robot", "--id", "gone", "--listen", ep)
    stop_all.append(robot)
    ctrl = start("controller", "--id", "gone", "--scenario", "ch5-lemniscate", "--mode", "tt", "--clock",
                 "realtime", "--timeout", "3", "--connect", ep)
    stop_all.append(ctrl)
    time.sleep(3.0)
    robot.kill()
    _, err = ctrl.communicate(timeout=30)
    assert ctrl.returncode == 1 and "robot 'gone' vanished during the run" in err


def test_robot_stops_when_its_controller_vanishes_and_gives_up_later(stop_all):
    ep = endpoint()
    robot = start("robot", "--id", "lost", "--listen", ep, "--give-up", "2")
    stop_all.append(robot)
    ctrl = start("controller", "--id", "lost", "--scenario", "ch5-lemniscate", "--mode", "tt", "--clock",
                 "realtime", "--connect", ep)
    stop_all.append(ctrl)
    time.sleep(3.0)
    ctrl.kill()
    t_kill = time.monotonic()
    _, err = robot.communicate(timeout=30)
    waited = time.monotonic() - t_kill
    assert robot.returncode == 1
    assert "the controller vanished during run" in err and "robot stopped" in err
    assert "no controller came back within 2.0 s" in err and 2.0 <= waited < 10.0


def test_a_refused_descriptor_is_reported():
    # the robot validates what it receives; here the controller's own validation catches it first
    r = hil("controller", "--id", "x", "--scenario", "ch4-circle", "--set", "dt=0", "--connect", endpoint())
    assert r.returncode == 2 and "dt=0 must be > 0" in r.stderr
