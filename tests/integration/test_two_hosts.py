"""Two hosts, for real: the robot agent and the controller agent in two network namespaces joined
by a veth pair, talking only over those two addresses (root; the namespaces are made here)."""

import json
import os
import subprocess
import sys
import time

import pytest

from hil.transport import security
from tests.integration.conftest import assert_same_figures, epochs, sim_figures, single_run
from tests.waiting import until

HIL = [sys.executable, "-m", "hil.cli"]
PORT = 7447
NO_SHM = ["--cfg", "transport/shared_memory/enabled:false"]  # large payloads must cross the veth too


class Hosts:
    """Namespaces ``a`` (the robot's host) and ``b`` (the controller's), 10.231.X.1 and .2."""

    def __init__(self):
        tag = os.getpid() % 100000
        self.a, self.b = f"hil{tag}a", f"hil{tag}b"
        self.veth_a, self.veth_b = f"hv{tag}a", f"hv{tag}b"
        net = 1 + os.getpid() % 250
        self.addr_a, self.addr_b = f"10.231.{net}.1", f"10.231.{net}.2"

    def up(self):
        for cmd in (["netns", "add", self.a], ["netns", "add", self.b],
                    ["link", "add", self.veth_a, "type", "veth", "peer", "name", self.veth_b],
                    ["link", "set", self.veth_a, "netns", self.a], ["link", "set", self.veth_b, "netns", self.b],
                    ["-n", self.a, "addr", "add", f"{self.addr_a}/24", "dev", self.veth_a],
                    ["-n", self.b, "addr", "add", f"{self.addr_b}/24", "dev", self.veth_b],
                    ["-n", self.a, "link", "set", self.veth_a, "up"], ["-n", self.b, "link", "set", self.veth_b, "up"],
                    ["-n", self.a, "link", "set", "lo", "up"], ["-n", self.b, "link", "set", "lo", "up"]):
            subprocess.run(["ip", *cmd], check=True, capture_output=True)

    def down(self):
        for ns in (self.a, self.b):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)

    def cut(self):
        subprocess.run(["ip", "-n", self.a, "link", "set", self.veth_a, "down"], check=True)

    def start(self, ns, *args):
        return subprocess.Popen(["ip", "netns", "exec", ns, *HIL, *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)


def _running(hosts, robot_id):
    """Both agents report a run in progress, asked from the controller's host."""
    show = hosts.start(hosts.b, "channel", "show", "--id", robot_id, "--connect", f"tcp/{hosts.addr_a}:{PORT}",
                       "--json", *NO_SHM)
    out, _ = show.communicate(timeout=60)
    found = json.loads(out)["agents"] if show.returncode == 0 else []
    return len(found) == 2 and all(a["state"] in ("running", "halted") and a.get("step", 0) > 50 for a in found)


@pytest.fixture
def hosts(stop_all):
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (CI runs as root)")
    h = Hosts()
    try:
        h.up()
    except (subprocess.CalledProcessError, FileNotFoundError) as exc:
        h.down()
        pytest.fail(f"cannot make the network namespaces: {exc}")
    yield h
    for p in stop_all:
        if p.poll() is None:
            p.terminate()
            p.wait(timeout=10)
    stop_all.clear()
    h.down()


def test_lockstep_across_two_hosts_secured_gives_the_simulator_figures(hosts, stop_all, tmp_path):
    """Mutual TLS with certificates naming the namespaces' addresses, the robot's access control on."""
    certs = str(tmp_path / "certs")
    security.init(certs, ["R"], hosts=[hosts.addr_a, hosts.addr_b])
    secure = ["--secure", certs, *NO_SHM]
    robot = hosts.start(hosts.a, "robot", "--id", "R", "--listen", f"tls/{hosts.addr_a}:{PORT}", *secure)
    stop_all.append(robot)
    ctrl = hosts.start(hosts.b, "controller", "--id", "R", "--scenario", "ch5-lemniscate", "--mode", "ca",
                       "--zeta", "0.8", "--clock", "lockstep", "--connect", f"tls/{hosts.addr_a}:{PORT}",
                       "--json", *secure)
    stop_all.append(ctrl)
    out, err = ctrl.communicate(timeout=240)
    assert ctrl.returncode == 0, err[-3000:]
    assert_same_figures(json.loads(out)["runs"], sim_figures("ch5-lemniscate", "ca", zetas=[0.8]))


@pytest.mark.serial
def test_cutting_the_link_stops_the_robot_within_the_lease(hosts, stop_all, tmp_path):
    lease = 1.0  # [s]; the safety timeout is longer, so the lease is what stops the robot
    zenoh = ["--cfg", f"transport/link/tx/lease:{int(lease * 1000)}", *NO_SHM]
    robot = hosts.start(hosts.a, "robot", "--id", "R", "--listen", f"tcp/{hosts.addr_a}:{PORT}", "--insecure",
                        "--safety-timeout", "5", *zenoh)
    stop_all.append(robot)
    ctrl = hosts.start(hosts.b, "controller", "--id", "R", "--scenario", single_run(tmp_path, 30.0),
                       "--connect", f"tcp/{hosts.addr_a}:{PORT}", *zenoh)
    stop_all.append(ctrl)
    until(lambda: _running(hosts, "R") or ctrl.poll() is not None, 90, "the run over the veth")
    assert ctrl.poll() is None, ctrl.communicate()[1][-2000:]
    cut = time.time()
    hosts.cut()
    _, err = ctrl.communicate(timeout=30)
    assert ctrl.returncode == 1 and "vanished" in err, err[-2000:]  # the controller reports the robot's loss
    robot.terminate()
    log = robot.communicate(timeout=20)[1]
    stopped = [e for e in epochs(log, "zero velocity commanded") if e > cut]
    assert stopped and stopped[0] - cut <= lease + 0.5, (stopped, cut, log[-2000:])
    print(f"veth cut -> zero velocity in {stopped[0] - cut:.3f} s (lease {lease:g} s)")


@pytest.mark.long
def test_a_fleet_split_over_two_hosts_through_a_router_gives_the_simulator_figures(hosts, stop_all):
    """Host a runs a hil router and the leader with followers 1-3, host b followers 4-6; each host
    puts its agents' states in one message per step, through the router (issue 19)."""
    run = ["ch6-formation", "--mode", "ca", "--set", "T=6", "--set", 'netem="loss 10%"', "--seed", "2"]
    router = hosts.start(hosts.a, "router", "--listen", f"tcp/{hosts.addr_a}:{PORT}", "--insecure", *NO_SHM)
    stop_all.append(router)
    client = ["--zenoh-mode", "client", "--connect", f"tcp/{hosts.addr_a}:{PORT}", "--json", *NO_SHM]
    groups = [(hosts.a, "leader,f1,f2,f3"), (hosts.b, "f4,f5,f6")]
    procs = [hosts.start(ns, "fleet", "host", *run, "--fleet", "F", "--agents", agents, "--timeout", "60", *client)
             for ns, agents in groups]
    stop_all.extend(procs)
    outputs = []
    for p in procs:
        out, err = p.communicate(timeout=240)
        assert p.returncode == 0, err[-3000:]
        outputs.append(json.loads(out)["runs"])
    sim = subprocess.run([*HIL, "sim", *run, "--json"], capture_output=True, text=True, timeout=240, check=True)
    for n, expected in enumerate(json.loads(sim.stdout)["runs"]):
        parts = [host[n] for host in outputs]
        assert [a for p in parts for a in p["agents"]] == expected["agents"]
        assert [x for p in parts for x in p["links"]] == expected["links"]
        assert all(p["dropped_messages"] == {} for p in parts)
        assert sum(link["dropped"] for link in expected["links"]) > 0  # netem's drops, counted at the receiver
