"""Real time: the robot samples on the wall clock; the loop still does what the scheme does."""

import json

from tests.integration.conftest import hil, sim_figures

T = 20.0


def test_realtime_run_keeps_time_and_matches_lockstep():
    r = hil("demo", "--scenario", "ch5-lemniscate", "--mode", "ca", "--zeta", "0.8", "--clock", "realtime",
            "--set", f"T={T}", "--json")
    assert r.returncode == 0, r.stderr[-3000:]
    runs = json.loads(r.stdout)["runs"]
    lockstep = sim_figures("ch5-lemniscate", "ca", [("T", T)], zetas=[0.8])
    for rt, ls in zip(runs, lockstep):
        assert rt["clock"] == "realtime"
        assert abs(rt["wall_time_s"] - T) <= 0.02 * T, rt["wall_time_s"]  # the robot's own span
        assert rt["sample_lateness_ms"]["p99"] < 0.5 * 1e3 * ls["dt"]  # samples are taken on time
        # each command answers its own step: it arrives after its sample, within half a period
        assert 0.0 < rt["command_age_ms"]["p50"] < 0.5 * 1e3 * ls["dt"], rt["command_age_ms"]
        assert abs(rt["control_updates"] - ls["control_updates"]) <= 0.01 * ls["control_updates"]
        assert rt["max_err_second_half"] <= 0.05
        for key in ("tx_sensor", "tx_actuator"):
            assert abs(rt[key] - ls[key]) <= 0.1 * ls[key], (rt["label"], key, rt[key], ls[key])
