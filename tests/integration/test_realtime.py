"""Real time: the robot samples on the wall clock; the loop still does what the scheme does.

The margins hold on a 2-core machine while two CPU-bound processes run beside the three of the
demo (measured: docs/runtime.md, "Measured here"); the figures themselves are bench/latency.py's."""

import json

import pytest

from tests.integration.conftest import hil, sim_figures, single_run

T = 20.0


@pytest.mark.long
def test_realtime_run_keeps_time_and_does_what_the_scheme_does(tmp_path):
    path = single_run(tmp_path, T)  # one controller-side run of the lemniscate
    r = hil("demo", "--scenario", path, "--clock", "realtime", "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    (rt,) = json.loads(r.stdout)["runs"]
    (ls,) = sim_figures(path, "ca", [("clock", "lockstep")])
    dt_ms, steps = 1e3 * ls["dt"], round(T / ls["dt"])
    assert rt["clock"] == "realtime" and rt["safety_stops"] == []
    assert abs(rt["wall_time_s"] - T) <= 0.05 * T, rt["wall_time_s"]  # the robot's own span
    assert rt["sample_lateness_ms"]["p99"] < dt_ms  # no sample slips into the next period
    assert 0.0 < rt["command_age_ms"]["p50"] < dt_ms, rt["command_age_ms"]  # a command answers its own step
    # the controller steps once per period (a state delayed past the run's end may go untaken)
    assert ls["control_updates"] == steps and steps - 0.01 * steps <= rt["control_updates"] <= steps
    assert rt["max_err_second_half"] <= 0.05
    # event-triggered in real time as in lockstep: a few per cent of the steps
    assert 0 < rt["tx_actuator"] <= 0.1 * steps and ls["tx_actuator"] <= 0.1 * steps
