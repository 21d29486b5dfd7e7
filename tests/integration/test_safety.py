"""The robot's safety stop (DESIGN.md section 9): a killed controller, an e-stop, an invalid command."""

import json
import math
import signal
import time

import msgpack
import pytest
import zenoh

from tests.integration.conftest import epochs, hil, single_run, wait_running
from tests.waiting import until

pytestmark = pytest.mark.serial  # stop latencies on the wall clock


def test_a_killed_controller_gets_the_robot_stopped_within_half_a_second(pair, tmp_path):
    p = pair("kill")
    robot = p.robot("--give-up", "60")
    ctrl = p.controller("--scenario", single_run(tmp_path, 30.0))
    wait_running(p.id, p.endpoint, steps=50)
    killed = time.time()
    ctrl.send_signal(signal.SIGKILL)
    # the robot agent stays up for the give-up timeout, and serves a fresh controller
    r = p.run_controller("--scenario", "ch4-circle", "--mode", "ca", "--set", "T=2", "--json")
    assert r.returncode == 0, r.stderr[-2000:]
    assert robot.poll() is None
    robot.terminate()
    log = robot.communicate(timeout=20)[1]
    stopped = [e for e in epochs(log, "zero velocity commanded") if e > killed]
    assert stopped and stopped[0] - killed <= 0.5, (stopped, killed, log[-2000:])
    print(f"SIGKILL of the controller -> zero velocity in {stopped[0] - killed:.3f} s")


def test_estop_ends_the_run_latches_until_released_and_the_agent_stays_up(pair, tmp_path):
    p = pair("stop")
    robot = p.robot()
    ctrl = p.controller("--scenario", single_run(tmp_path, 30.0))
    wait_running(p.id, p.endpoint)
    r = hil("estop", "--id", p.id, "--connect", p.endpoint)
    assert r.returncode == 0 and "robot stopped" in r.stdout, (r.stdout, r.stderr)
    _, err = ctrl.communicate(timeout=20)
    assert ctrl.returncode == 1 and "e-stopped by hil estop" in err, err[-2000:]
    r = hil("channel", "show", "--id", p.id, "--connect", p.endpoint, "--json")
    (agent,) = json.loads(r.stdout)["agents"]
    assert robot.poll() is None and agent["state"] == "e-stopped"
    r = hil("channel", "set", "--id", p.id, "--connect", p.endpoint, "--zeta", "0.6")
    assert r.returncode == 1 and "is e-stopped: no run to change" in r.stderr, r.stderr
    short = ("--scenario", "ch4-circle", "--mode", "ca", "--set", "T=2")
    r = p.run_controller(*short)
    assert r.returncode == 1 and "e-stopped by hil estop" in r.stderr and "--release" in r.stderr, r.stderr[-2000:]
    r = hil("estop", "--id", p.id, "--connect", p.endpoint, "--release")
    assert r.returncode == 0 and "released" in r.stdout
    r = p.run_controller(*short)
    assert r.returncode == 0, r.stderr[-2000:]


def test_an_invalid_command_halts_the_robot_until_a_fresh_valid_one(pair, tmp_path):
    p = pair("nan")
    p.robot()
    ctrl = p.controller("--scenario", single_run(tmp_path, 6.0, mode="tt"), "--json")
    wait_running(p.id, p.endpoint)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([p.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        seen = []
        sub = session.declare_subscriber(f"hil/{p.id}/cmd", lambda s: seen.append(s.payload.to_bytes()))
        until(lambda: seen, 30, "a command of the run")
        run = msgpack.unpackb(seen[0], raw=False)["run"]
        bad = {"v": 1, "type": "cmd", "run": run, "seq": 10**6, "t": 0.0, "u": [math.nan, 0.0], "theta_norm": 1.0,
               "g_norm": 1.0, "alpha1": [0.0, 0.0], "state_seq": -1, "cfg": 1}
        session.put(f"hil/{p.id}/cmd", msgpack.packb(bad))
        out, err = ctrl.communicate(timeout=60)  # the session stays up until the run is over
        sub.undeclare()
    assert ctrl.returncode == 0, err[-2000:]
    (fig,) = json.loads(out)["runs"]
    (stop,) = fig["safety_stops"]
    assert stop["reason"] == "an invalid command (non-finite number)"
    assert stop["resumed"] is not None and stop["resumed"] - stop["t"] <= 2 * fig["dt"], stop
    assert fig["dropped_commands"] == {"non-finite number": 1}
    assert fig["heartbeats"]["received"] > 0 and fig["heartbeats"]["dropped"] == {}


def test_estop_stops_a_lockstep_run_whose_controller_is_frozen(pair, tmp_path):
    p = pair("lockstop")
    p.robot()
    ctrl = p.controller("--scenario", single_run(tmp_path, 400.0), "--clock", "lockstep")
    wait_running(p.id, p.endpoint)
    ctrl.send_signal(signal.SIGSTOP)
    try:
        r = hil("estop", "--id", p.id, "--connect", p.endpoint)
    finally:
        ctrl.send_signal(signal.SIGCONT)
    assert r.returncode == 0 and "robot stopped" in r.stdout, (r.stdout, r.stderr)
    _, err = ctrl.communicate(timeout=30)
    assert ctrl.returncode == 1 and "e-stopped" in err, err[-2000:]
