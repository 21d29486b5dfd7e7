"""Live channel switching during a real-time run: hil channel show / set, versions, phases."""

import json
import signal
import time

import pytest
import zenoh

from hil.cli import console
from hil.protocol import keys
from hil.protocol.control import Answer, ChangeRequest
from hil.transport.zenoh_session import answers
from tests.integration.conftest import agents, epochs, hil, session_at, single_run, wait_running
from tests.waiting import until

T = 60.0  # [s] the run must outlast the test's changes: under two CPU hogs and the parallel tests 34 s and
# (once, with a third load beside them) 48 s did not
SAFETY = 0.5  # [s] the robot agent's default safety timeout


def _show(pair):
    r = hil("channel", "show", "--id", pair.id, "--connect", pair.endpoint, "--json")
    assert r.returncode == 0, r.stderr
    return {a["role"]: a for a in json.loads(r.stdout)["agents"]}


def _set(pair, *args):
    return hil("channel", "set", "--id", pair.id, "--connect", pair.endpoint, *args)


def _expired_change(pair):
    """Send the robot agent a change whose expiry, on its own clock, has passed; its error."""
    conf = zenoh.Config()
    conf.insert_json5("connect/endpoints", json.dumps([pair.endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        robot, *_ = console.read(session, pair.id)
        request = ChangeRequest(from_version=robot["version"], changes={"zeta": 0.7}, expires=robot["now"] - 0.001)
        (answer,) = answers(session, keys.channel(pair.id, "robot"), request, kind=Answer)
    assert not answer.ok
    return answer.error


def _in_force(pair, version, since=None):
    agents = _show(pair)
    for role in ("robot", "controller"):
        assert agents[role].get("version") == version, (role, agents)
        assert agents[role]["pending"] is None, (role, agents[role])
    assert agents["robot"]["since_step"] == agents["controller"]["since_step"]
    if since is not None:
        assert agents["robot"]["since_step"] == since
    return agents


def _settled(pair, version):
    """Until both agents run ``version`` with no change pending (a frozen agent, resumed, catches up)."""
    def settled(session):
        found = agents(session, pair.id)
        return len(found) == 2 and all(a.get("version") == version and a.get("pending") is None for a in found)

    with session_at(pair.endpoint) as session:
        until(lambda: settled(session), 60, f"version {version} in force on both agents")


@pytest.mark.long
def test_switches_take_effect_at_one_step_on_both_agents_and_come_per_phase(pair, tmp_path):
    p = pair("live")
    robot = p.robot()
    ctrl = p.controller("--scenario", single_run(tmp_path, T), "--json")
    wait_running(p.id, p.endpoint)
    steps = []
    for version, args in ((2, ["--mode", "sc"]), (3, ["--zeta", "0.8"]), (4, ["--netem-ca", "delay 100ms"])):
        r = _set(p, *args, "--json")
        assert r.returncode == 0, r.stderr
        result = json.loads(r.stdout)
        assert result["version"] == version
        agents = _in_force(p, version, result["step"])
        steps.append(result["step"])
        wait_running(p.id, p.endpoint, steps=result["step"] + 25)  # half a second of the new phase
    assert agents["robot"]["config"]["mode"] == agents["controller"]["config"]["mode"] == "sc"
    r = hil("status", "--json", "--connect", p.endpoint)  # peers: the robot agent answers for both
    listed = [a for a in json.loads(r.stdout)["agents"] if a["id"] == p.id]
    assert sorted(a["role"] for a in listed) == ["controller", "robot"] and {a["version"] for a in listed} == {4}
    assert agents["controller"]["config"]["netem_ca"] == "delay 100ms"

    # bad changes: exit 2 naming the value, nothing changes
    for args, named in ((["--zeta", "1.5"], "1.5"), (["--mode", "xx"], "xx"),
                        (["--netem-sc", "delay banana"], "banana")):
        r = _set(p, *args)
        assert r.returncode == 2 and named in r.stderr, (args, r.returncode, r.stderr)
    r = hil("channel", "set", "--id", "nope", "--connect", p.endpoint, "--mode", "tt")
    assert r.returncode == 2 and "nope" in r.stderr, r.stderr
    _in_force(p, 4, steps[-1])

    # a change while the controller agent is frozen fails, and neither agent applies it
    frozen = time.time()
    ctrl.send_signal(signal.SIGSTOP)
    try:
        r = _set(p, "--zeta", "0.6")
    finally:
        ctrl.send_signal(signal.SIGCONT)
    assert r.returncode == 1 and "failed" in r.stderr, r.stderr
    _settled(p, 4)
    _in_force(p, 4, steps[-1])

    # ... and so does one while the robot agent is frozen
    robot.send_signal(signal.SIGSTOP)
    try:
        r = _set(p, "--zeta", "0.6")
    finally:
        robot.send_signal(signal.SIGCONT)
    assert r.returncode == 1, r.stderr
    _settled(p, 4)
    _in_force(p, 4, steps[-1])

    # a change that reaches the robot agent after it expired (on the robot's clock) is refused
    assert "expired" in _expired_change(p)
    _in_force(p, 4, steps[-1])

    # after the failed attempts the next change goes through
    r = _set(p, "--zeta", "0.6", "--json")
    assert r.returncode == 0, r.stderr
    steps.append(json.loads(r.stdout)["step"])
    _in_force(p, 5, steps[-1])

    out, err = ctrl.communicate(timeout=T + 30)
    assert ctrl.returncode == 0, err[-3000:]
    (run,) = json.loads(out)["runs"]
    phases = run["phases"]
    assert [ph["version"] for ph in phases] == [1, 2, 3, 4, 5]
    assert [ph["start_step"] for ph in phases] == [0, *steps]
    assert [ph["end_step"] for ph in phases] == [*steps, int(T / 0.02)]
    assert [ph["mode"] for ph in phases] == ["ca", "sc", "sc", "sc", "sc"]
    assert [ph["zeta"] for ph in phases] == [0.4, 0.4, 0.8, 0.8, 0.6]
    assert [ph["delay_ca"] for ph in phases] == [0.0, 0.0, 0.0, 0.1, 0.1]
    assert sum(ph["tx_sensor"] for ph in phases) == run["tx_sensor"]
    assert sum(ph["tx_actuator"] for ph in phases) == run["tx_actuator"]
    # ca sends every sample; sc only events
    assert phases[0]["tx_sensor"] == phases[0]["end_step"]
    assert phases[1]["usage_sensor_pct"] < 50.0
    assert abs(phases[3]["netem"]["ca"]["delay_ms"]["p50"] - 100.0) < 1e-6
    # nothing malformed and no version unknown to the receiver; a state that arrived behind a newer one is
    # dropped as stale (seen once, after the freezes, in a full suite on 2 cores: 1 of 3000 states), which is
    # arrival order, not the switches
    for dropped in (run["dropped_commands"], run["dropped_states"]):
        assert set(dropped) <= {"stale sequence number"} and sum(dropped.values()) <= 3, dropped

    # the frozen controller made the robot halt within the safety timeout (+ 0.5 s), then resume
    (stop,) = run["safety_stops"]  # the robot agent's own freeze is no reason to halt
    assert "nothing from the controller" in stop["reason"] and stop["resumed"], stop
    robot.terminate()
    log = robot.communicate(timeout=20)[1]
    halted = [e for e in epochs(log, "safety stop") if e > frozen]
    assert halted and halted[0] - frozen <= SAFETY + 0.5, (halted, frozen)
    print(f"SIGSTOP of the controller -> zero velocity in {halted[0] - frozen:.3f} s")
    for ph in phases:
        print({k: ph[k] for k in ("version", "start_step", "mode", "zeta", "delay_ca", "tx_sensor", "tx_actuator",
                                  "usage_sensor_pct", "usage_actuator_pct", "max_err_second_half")})


@pytest.mark.long
def test_a_lockstep_run_switched_live_gives_the_simulator_s_figures_for_the_same_steps(pair, tmp_path):
    from hil import scenarios
    from hil.mobile import sim
    from tests.integration.conftest import assert_same_figures

    p = pair("lockswitch")
    p.robot()
    path = single_run(tmp_path, 200.0, name="long")  # long enough to be switched twice beside a loaded CPU
    ctrl = p.controller("--scenario", path, "--clock", "lockstep", "--json")
    wait_running(p.id, p.endpoint)
    changes = {}
    for args, change in ((["--mode", "sc"], {"mode": "sc"}), (["--zeta", "0.8", "--netem-sc", "loss 5%"],
                                                              {"zeta": 0.8, "netem_sc": "loss 5%"})):
        r = _set(p, *args, "--json")
        assert r.returncode == 0, r.stderr
        changes[json.loads(r.stdout)["step"]] = change
    out, err = ctrl.communicate(timeout=120)
    assert ctrl.returncode == 0, err[-3000:]
    desc = scenarios.load(path, [("clock", "lockstep")]).runs[0]
    expected = json.loads(json.dumps(sim.run(desc, changes).figures).replace("NaN", "null"))
    runs = json.loads(out)["runs"]
    assert len(runs[0]["phases"]) == 3
    assert_same_figures(runs, [expected])
