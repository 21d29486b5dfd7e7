"""Two real OS processes over Zenoh on loopback give the numbers of the in-process simulator."""

import json
import time

import pytest
import zenoh

from hil.protocol import keys
from tests.integration.conftest import assert_same_figures, endpoint, hil, sim_figures, start, wait_running
from tests.waiting import until

# each event-triggered scenario runs its time-triggered baselines too
EQUIVALENCE = [("ch4-circle", "ca"), ("ch4-circle", "sc"), ("ch5-lemniscate", "ca"), ("ch5-predictor-circle", "sc")]


@pytest.mark.long
@pytest.mark.parametrize("scenario, mode", EQUIVALENCE)
def test_lockstep_demo_equals_hil_sim(scenario, mode):
    zetas = [0.8] if scenario == "ch5-lemniscate" else None  # one of its three: hil sim's tests sweep them
    zeta = ["--zeta", "0.8"] if zetas else []
    r = hil("demo", "--scenario", scenario, "--mode", mode, *zeta, "--clock", "lockstep", "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    runs = json.loads(r.stdout)["runs"]
    assert all(run["clock"] == "lockstep" for run in runs)
    assert_same_figures(runs, sim_figures(scenario, mode, zetas=zetas))
    assert all(run["thesis"] for run in runs if "time-triggered" in run["label"])


@pytest.mark.parametrize("scenario, mode", [("ch5-lemniscate-noisy", "ca"), ("ch5-predictor-circle-noisy", "sc")])
def test_lockstep_equals_hil_sim_with_arcos_sensing_noise_and_the_robust_forms(scenario, mode):
    r = hil("demo", "--scenario", scenario, "--mode", mode, "--clock", "lockstep", "--set", "T=20.0", "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    runs = json.loads(r.stdout)["runs"]
    assert [run["trigger_form"] for run in runs] == ["thesis", "thesis", "dynamic"]
    assert all(run["sensing"] == "arcos" and run["estimates"] for run in runs)
    assert_same_figures(runs, sim_figures(scenario, mode, [("T", 20.0)]))


def test_robot_and_controller_started_by_hand_equal_hil_sim(pair):
    agents = pair("hand")
    robot = agents.robot()
    # one robot agent serves each in turn (10 s of each: the demo's tests run them whole)
    for scenario, mode, zetas in (("ch4-circle", "sc", None), ("ch5-lemniscate", "ca", [0.8])):
        zeta = ["--zeta", "0.8"] if zetas else []
        r = agents.run_controller("--scenario", scenario, "--mode", mode, *zeta, "--set", "T=10", "--json")
        assert r.returncode == 0, r.stderr[-3000:]
        assert_same_figures(json.loads(r.stdout)["runs"], sim_figures(scenario, mode, [("T", 10.0)], zetas))
    assert robot.poll() is None


def test_controller_without_a_robot_says_so_and_exits_non_zero():
    t0 = time.monotonic()
    r = hil("controller", "--id", "ghost", "--scenario", "ch4-circle", "--timeout", "1.5", "--connect", endpoint())
    assert r.returncode == 1 and "robot 'ghost' did not appear within 1.5 s" in r.stderr
    assert time.monotonic() - t0 < 15


def test_controller_reports_a_robot_that_vanishes(pair):
    agents = pair("gone")
    robot = agents.robot()
    ctrl = agents.controller("--scenario", "ch5-lemniscate", "--mode", "tt", "--clock", "realtime", "--timeout", "3")
    wait_running(agents.id, agents.endpoint, steps=50)
    robot.kill()
    _, err = ctrl.communicate(timeout=30)
    assert ctrl.returncode == 1 and "robot 'gone' vanished during the run" in err


def test_robot_stops_when_its_controller_vanishes_and_gives_up_later(pair):
    agents = pair("lost")
    robot = agents.robot("--give-up", "2")
    ctrl = agents.controller("--scenario", "ch5-lemniscate", "--mode", "tt", "--clock", "realtime")
    wait_running(agents.id, agents.endpoint, steps=50)
    ctrl.kill()
    t_kill = time.monotonic()
    _, err = robot.communicate(timeout=30)
    waited = time.monotonic() - t_kill
    assert robot.returncode == 1
    assert "the controller vanished during run" in err and "robot stopped" in err
    assert "no controller came back within 2.0 s" in err and 2.0 <= waited < 10.0


def test_the_robot_refuses_a_bad_descriptor_and_names_the_value(pair):
    import msgpack
    import zenoh

    from hil import scenarios

    agents = pair("picky")
    robot = agents.robot()
    desc = scenarios.load("ch4-circle").runs[0].to_dict()
    conf = zenoh.Config()
    conf.insert_json5("connect/endpoints", json.dumps([agents.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        deadline = time.monotonic() + 10
        replies = []
        while not replies and time.monotonic() < deadline:
            request = {"run": 1, "controller": "hil/picky/alive/controller/x", "descriptor": {**desc, "dt": 0.0}}
            replies = list(session.get("hil/picky/run", payload=msgpack.packb(request), timeout=2.0))
        assert replies and replies[0].err is not None
        assert "refused: dt=0.0 must be > 0" in replies[0].err.payload.to_bytes().decode()
        replies = list(session.get("hil/picky/run", payload=b"\x00garbage", timeout=2.0))
        assert "refused" in replies[0].err.payload.to_bytes().decode()
    assert robot.poll() is None


def test_a_second_controller_is_refused_while_a_run_goes_on(pair):
    agents = pair("busy")
    agents.robot()
    first = agents.controller("--scenario", "ch5-lemniscate", "--mode", "tt", "--clock", "realtime", "--set", "T=8")
    wait_running(agents.id, agents.endpoint)
    r = agents.run_controller("--scenario", "ch4-circle", "--mode", "tt")
    assert r.returncode == 1 and "refused: busy with another run" in r.stderr
    first.communicate(timeout=30)
    assert first.returncode == 0


def test_a_controller_started_before_its_robot_waits_for_it(stop_all):
    """The controller is up (its token is seen through a router the test holds) before the robot starts."""
    ep = endpoint()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps([ep]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as router:
        ctrl = start("controller", "--id", "late", "--connect", ep, "--scenario", "ch4-circle", "--mode", "tt",
                     "--set", "T=2", "--json", "--timeout", "60")
        stop_all.append(ctrl)
        until(lambda: [r for r in router.liveliness().get(keys.alive("late", "controller/*"), timeout=1.0) if r.ok],
              60, "the controller's token")
        stop_all.append(start("robot", "--id", "late", "--connect", ep))
        out, err = ctrl.communicate(timeout=120)
    assert ctrl.returncode == 0, err[-2000:]
    assert_same_figures(json.loads(out)["runs"], sim_figures("ch4-circle", "tt", [("T", 2.0)]))


def test_a_lost_lockstep_controller_stops_the_robot_and_another_may_take_over(pair):
    agents = pair("relay")
    robot = agents.robot("--give-up", "20")
    ctrl = agents.controller("--scenario", "ch5-lemniscate", "--mode", "ca")
    wait_running(agents.id, agents.endpoint, steps=100)
    ctrl.kill()
    r = agents.run_controller("--scenario", "ch4-circle", "--mode", "tt", "--json")
    assert r.returncode == 0, r.stderr[-2000:]
    assert_same_figures(json.loads(r.stdout)["runs"], sim_figures("ch4-circle", "tt"))
    robot.terminate()
    _, err = robot.communicate(timeout=30)
    assert "the controller vanished during run" in err and "commanded zero velocity" in err


@pytest.mark.parametrize("args, message", [
    (["robot", "--id", "a*"], "'a*' is not a robot id"),
    (["robot", "--runs", "0"], "'0' must be at least 1"),
    (["robot", "--robot", "arcos://x:1"], "'arcos://x:1': expected twin, arcos+tcp://"),
    (["controller", "--scenario", "ch4-circle", "--cfg", "nonsense"], "--cfg 'nonsense' is not of the form"),
    (["controller", "--scenario", "ch4-circle", "--set", "dt=0"], "dt=0 must be > 0"),
    (["demo", "--zeta", "2"], "zeta '2' must be in (0, 1)"),
    (["demo", "--scenario", "nosuch"], "unknown scenario 'nosuch'"),
])
def test_bad_agent_arguments_exit_2_and_name_the_value(args, message):
    r = hil(*args, timeout=60)
    assert r.returncode == 2 and message in r.stderr, r.stderr[-2000:]


def test_lockstep_under_netem_equals_hil_sim():
    spec_sc = "delay 40ms 20ms loss 10% duplicate 2%"
    spec_ca = "delay 60ms 10ms 25% distribution normal loss gemodel 5% 30%"
    r = hil("demo", "--scenario", "ch5-predictor-circle", "--mode", "sc", "--netem-sc", spec_sc,
            "--netem-ca", spec_ca, "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    runs = json.loads(r.stdout)["runs"]
    assert all(run["netem"]["sc"]["dropped"].get("loss", 0) > 0 for run in runs)
    assert_same_figures(runs, sim_figures("ch5-predictor-circle", "sc", [("netem_sc", spec_sc), ("netem_ca", spec_ca)]))
