"""Through a router: agents as Zenoh clients of ``hil router``; ``hil status`` sees both."""

import json

import pytest

from tests.integration.conftest import assert_same_figures, endpoint, hil, sim_figures, single_run, start, wait_running


@pytest.mark.long
def test_agents_run_through_a_router_and_status_lists_both(stop_all, tmp_path):
    ep = endpoint()
    client = ["--zenoh-mode", "client", "--connect", ep]
    router = start("router", "--listen", ep)
    stop_all.append(router)
    robot = start("robot", "--id", "via", *client)
    stop_all.append(robot)
    ctrl = start("controller", "--id", "via", "--scenario", single_run(tmp_path, 12.0), "--json", *client)
    stop_all.append(ctrl)
    wait_running("via", ep)
    # both views at once, while the run lasts (one after the other, a loaded machine once saw it end)
    as_json, as_table = start("status", "--json", "--connect", ep), start("status", "--connect", ep)
    (out, err), (table, _) = as_json.communicate(timeout=60), as_table.communicate(timeout=60)
    assert as_json.returncode == 0, err
    agents = {a["role"]: a for a in json.loads(out)["agents"] if a["id"] == "via"}
    assert set(agents) == {"robot", "controller"}
    for a in agents.values():
        assert a["state"] == "running" and a["version"] == 1 and a["clock"] == "realtime", a
    assert as_table.returncode == 0 and "via" in table and "controller" in table, table
    _out, err = ctrl.communicate(timeout=60)
    assert ctrl.returncode == 0, err[-2000:]

    r = hil("controller", "--id", "via", "--scenario", "ch4-circle", "--mode", "ca", "--set", "T=10", "--json",
            *client)
    assert r.returncode == 0, r.stderr[-2000:]
    assert_same_figures(json.loads(r.stdout)["runs"], sim_figures("ch4-circle", "ca", [("T", 10.0)]))
    r = hil("status", "--json", "--connect", ep)
    (robot_agent,) = [a for a in json.loads(r.stdout)["agents"] if a["role"] == "robot"]
    assert robot_agent["state"] == "idle" and robot_agent["last"]["tx_sensor"] > 0
    router.terminate()
    assert router.wait(timeout=10) == 128 + 15
