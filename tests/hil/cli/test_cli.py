import json
import subprocess
import sys

import pytest

from hil import scenarios
from hil.cli import build_parser, main
from hil.errors import ConfigError
from hil.strict_feedback import benchmark


def _hil(*args):
    return subprocess.run([sys.executable, "-m", "hil.cli", *args], capture_output=True, text=True, timeout=120)


def test_sim_json_has_the_documented_keys():
    r = _hil("sim", "ch4-circle", "--mode", "ca", "--set", "T=4", "--json")
    assert r.returncode == 0, r.stderr
    runs = json.loads(r.stdout)["runs"]
    keys = {"scenario", "mode", "zeta", "uncertainty", "compensation", "T", "dt", "control_updates", "tx_sensor",
            "tx_actuator", "usage_sensor_pct", "usage_actuator_pct", "ise", "max_err_first_half",
            "max_err_second_half", "l2_u", "iet_min", "iet_mean", "iet_max", "j_positive_steps", "thesis"}
    assert [r["mode"] for r in runs] == ["tt", "tt", "ca", "ca"]
    for run in runs:
        assert keys <= set(run)
        assert run["T"] == 4 and run["control_updates"] == 200
    assert runs[0]["zeta"] is None and runs[2]["zeta"] == 0.8


def test_sim_prints_the_table_with_our_figures_beside_the_thesis():
    table = _hil("sim", "ch5-lemniscate", "--zeta", "0.8")
    figures = json.loads(_hil("sim", "ch5-lemniscate", "--zeta", "0.8", "--json").stdout)["runs"]
    assert table.returncode == 0, table.stderr
    lines = table.stdout.splitlines()
    assert any("T5.1: #Control update" in line for line in lines)
    ours = next(i for i, line in enumerate(lines) if line.startswith("5.3 controller-side"))
    assert str(figures[1]["tx_actuator"]) in lines[ours].split()
    assert lines[ours + 1].split()[:2] == ["thesis", "271"]


def test_changed_runs_lose_the_thesis_figures():
    runs = json.loads(_hil("sim", "ch5-lemniscate", "--zeta", "0.8", "--set", "T=6", "--json").stdout)["runs"]
    assert all(r["thesis"] == {} for r in runs)


@pytest.mark.parametrize("args, message", [
    (["sim", "ch4-circle", "--zeta", "1.2"], "zeta '1.2' must be in (0, 1)"),
    (["sim", "ch4-circle", "--zeta", "0"], "zeta '0' must be in (0, 1)"),
    (["sim", "ch4-circle", "--set", "dt=0"], "dt=0 must be > 0"),
    (["sim", "ch4-circle", "--set", "dt=-0.01"], "dt=-0.01 must be > 0"),
    (["sim", "nosuch"], "unknown scenario 'nosuch'"),
    (["sim", "ch4-circle", "--set", "colour=3"], "unknown run key 'colour'"),
    (["sim", "ch4-circle", "--set", "T"], "'T' is not of the form key=value"),
    (["sim", "ch4-circle", "--delay-ca", "-1"], "'-1' must be a finite number of seconds"),
    (["sim", "ch4-circle", "--mode", "xx"], "invalid choice: 'xx'"),
    (["sim", "ch5-predictor-circle", "--mode", "ca"], "has no run of mode 'ca'"),
    (["sim", "ch4-circle", "--set", "uncertainty=False"], "uncertainty must be true or false, got 'False'"),
    (["sim", "/tmp"], "scenario file '/tmp' is not a file"),
    (["sim", "ch2-manipulator", "--mode", "ca"], "--mode does not apply to 'ch2-manipulator', a strict-feedback"),
    (["sim", "ch2-manipulator", "--netem-ca", "loss 5%"], "--netem-ca does not apply"),
    (["sim", "ch2-manipulator", "--set", "gains.kapa1=2"], "unknown gain 'kapa1' (did you mean 'kappa1'?)"),
    (["sim", "ch3-cylindrical", "--set", "tau=0.0105"], "tau=0.0105 s must be a whole number"),
    (["sim", "ch6-consensus", "--netem-sc", "loss 5%"], "its links are set with --set netem=SPEC (every link)"),
    (["sim", "ch6-consensus", "--mode", "sc"], "has no run of mode 'sc'"),
    (["sim", "ch6-formation", "--set", "gains.kappa1=0.4"], "gains.kappa1=0.4 must be > 0.5"),
    (["sim", "ch6-formation", "--set", "netem=loss banana"], "netem"),
    (["sim", "ch5-lemniscate", "--set", "sensing=sonar"], "sensing='sonar' is not one of ideal, arcos"),
    (["sim", "ch5-lemniscate", "--set", "trigger_form=robust"], "trigger_form='robust' is not one of thesis, space"),
    (["sim", "ch5-lemniscate", "--set", "trigger_margin=-1"], "trigger_margin=-1 must be >= 0"),
    (["sim", "ch5-lemniscate", "--set", "trigger_margin=automatic"], 'trigger_margin must be "auto" or a number'),
    (["sim", "ch5-lemniscate", "--set", "sigma_modification=on"], 'sigma_modification must be "auto" or a number'),
    (["sim", "ch5-lemniscate", "--set", "dynamic_theta=0.01"], "dt (rate + 1/theta) must be at most 1"),
    (["sim", "ch5-lemniscate", "--set", "sip_period=0"], "sip_period=0 must be > 0"),
    (["sim", "ch5-lemniscate", "--set", "accel=[0.3,0.3,1.7]"], "accel must be a list of 4 numbers"),
    (["sim", "ch5-lemniscate", "--set", "odometry_drift=[0.01,-1]"], "odometry_drift[1]=-1 must be >= 0"),
    (["sim", "ch6-consensus", "--set", "sensing=gps"], "sensing='gps' is not one of ideal, arcos"),
    (["sim", "ch6-consensus", "--set", "sensor_noise=[0.1]"], "sensor_noise must be a list of 5 numbers"),
    (["sim", "ch2-manipulator", "--set", "trigger_form=fast"], "trigger_form='fast' is not one of"),
    (["sim", "ch2-manipulator", "--set", "sensor_noise=[0.1]"],
     "sensor_noise must list the 2 states of the manipulator, got [0.1]"),
])
def test_bad_input_exits_2_names_the_value_and_writes_nothing(tmp_path, capsys, args, message):
    plots = tmp_path / "plots"
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main([*args, "--plots", str(plots)]))
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not plots.exists()


@pytest.mark.parametrize("args, message", [
    (["fleet", "host", "ch6-consensus", "--agents", "f1,robot7"], "'f1,robot7': agents are leader, f1, f2"),
    (["fleet", "run", "ch6-consensus", "--port", "99999"], "'99999' is not a port number"),
    (["fleet", "run", "ch6-consensus", "--processes", "0"], "'0'"),
    (["robot", "--robot", "roomba"], "'roomba': expected twin, arcos+tcp://HOST[:PORT]"),
    (["robot", "--robot", "arcos+tcp://host:70000"], "the port must be a number in 1-65535"),
    (["robot", "--robot", "arcos+serial:///dev/ttyS0?baud=300"], "baud '300' is not one of"),
    (["twin", "--listen", "8101"], "'8101' is not HOST:PORT"),
    (["twin", "--sip-cycle", "0"], "'0': the SIP cycle is 1-255 ms"),
    (["twin", "--watchdog", "-2"], "'-2' must be a finite number of seconds"),
    (["twin", "--max", "2200,0"], "'2200,0' is not two whole numbers 1-32767"),
    (["twin", "--noise", "0.001,0.001"], "'0.001,0.001' is not five standard deviations"),
    (["twin", "--noise", "0,0,nan,0,0"], "'0,0,nan,0,0'"),
    (["twin", "--seed", "-1"], "'-1' is not a whole number"),
])
def test_bad_robot_and_twin_arguments_exit_2_naming_the_value(capsys, args, message):
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["channel", "set", "--zeta", "1.5"], "zeta '1.5' must be in (0, 1)"),
    (["channel", "set", "--zeta", "0.3,0.5"], "zeta '0.3,0.5': give one value"),
    (["channel", "set", "--mode", "xx"], "invalid choice: 'xx'"),
    (["channel", "set", "--compensation", "smith"], "invalid choice: 'smith'"),
    (["channel", "set", "--netem-ca", "delay banana"], "'banana'"),
    (["channel", "set", "--delay-sc", "-1"], "'-1' must be a finite number of seconds"),
    (["channel", "show", "--id", "a/b"], "'a/b' is not a robot id"),
    (["estop", "--id", "*"], "'*' is not a robot id"),
    (["robot", "--safety-timeout", "0"], "'0' must be a number of seconds > 0"),
    (["router", "--zenoh-mode", "peer"], "unrecognized arguments"),
])
def test_bad_operator_arguments_exit_2_naming_the_value(capsys, args, message):
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_a_change_with_nothing_to_change_exits_2(capsys):
    assert main(["channel", "set", "--id", "r9"]) == 2
    assert "nothing to change" in capsys.readouterr().err


def test_a_plots_path_that_cannot_be_a_directory_exits_2_before_running(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["sim", "ch4-circle", "--plots", str(blocker / "sub")]) == 2
    err = capsys.readouterr()
    assert "--plots" in err.err and "cannot create the directory" in err.err and err.out == ""


def test_plots_are_written(tmp_path):
    assert main(["sim", "ch5-predictor-circle", "--set", "T=3", "--plots", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [f"ch5-predictor-circle-{k}.png" for k in ("controls", "errors", "iet", "triggers", "xy")]
    assert all(p.stat().st_size > 5000 for p in tmp_path.iterdir())


def test_scenarios_lists_the_shipped_ones():
    r = _hil("scenarios", "--json")
    assert {s["name"] for s in json.loads(r.stdout)} >= {"ch4-circle", "ch5-lemniscate", "ch5-predictor-circle",
                                                          "ch2-manipulator", "ch3-cylindrical"}


@pytest.mark.parametrize("args", [["controller", "--scenario", "ch2-manipulator"],
                                  ["demo", "--scenario", "ch3-cylindrical"]])
def test_a_benchmark_cannot_run_over_zenoh(capsys, args):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "is a strict-feedback benchmark (chapters 2 and 3): it runs in-process, with hil sim" in err


@pytest.mark.parametrize("args, message", [
    (["fleet", "host", "ch6-consensus", "--agents", "f9"], "--agents: f9 not in the fleet of 'ch6-consensus'"),
    (["fleet", "run", "ch4-circle"], "scenario 'ch4-circle' is a robot scenario, not a fleet"),
    (["controller", "--scenario", "ch6-consensus"], "is a fleet (chapter 6): run it with hil sim, or over Zenoh"),
])
def test_a_fleet_command_on_the_wrong_scenario_exits_2(capsys, args, message):
    assert main(args) == 2
    assert message in capsys.readouterr().err


def test_sim_runs_a_benchmark_in_table_2_1_s_layout_and_as_json(tmp_path):
    table = _hil("sim", "ch2-manipulator")
    assert table.returncode == 0, table.stderr
    lines = table.stdout.splitlines()
    events = next(i for i, line in enumerate(lines) if line.startswith("#Events/transmissions"))
    first = benchmark.simulate_run(scenarios.load("ch2-manipulator").runs[0]).figures
    assert lines[events].split()[1] == str(first["events"]) and lines[events + 1].split()[:2] == ["thesis", "273"]
    runs = json.loads(_hil("sim", "ch2-manipulator", "--set", "T=2", "--json").stdout)["runs"]
    assert [r["scheme"] for r in runs] == ["etsmc", "xing-fixed", "xing-relative", "xing-switching"] + ["etac"] * 4
    assert runs[-1]["diverged"] is True and runs[-1]["stabilization_error"] > 100 and runs[0]["thesis"] == {}
    for name in ("ch2-manipulator", "ch3-cylindrical"):
        assert main(["sim", name, "--set", "T=1", "--plots", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        f"{name}-{k}.png" for name in ("ch2-manipulator", "ch3-cylindrical")
        for k in ("controls", "iet", "outputs", "triggers")]
    assert all(p.stat().st_size > 5000 for p in tmp_path.iterdir())


FLEET = """
name = "mine"
kind = "consensus"
[defaults]
T = 1.0
followers = [{ x = 0.0, y = 0.0 }, { x = 1.0, y = 0.0 }]
[[runs]]
mode = "ca"
"""


@pytest.mark.parametrize("graph, message", [
    ("A = [[0, 0], [0, 0]]\nB = [1, 0]", "follower 2 cannot be reached from the leader"),
    ("A = [[0, 0], [1, 1]]\nB = [1, 0]", "A[2][2] = 1 is a self-loop at follower 2"),
    ("A = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]\nB = [1, 0]", "A must be 2 x 2 (B lists 2 followers), got 3 rows"),
])
def test_a_bad_fleet_graph_exits_2_naming_it(tmp_path, capsys, graph, message):
    path = tmp_path / "mine.toml"
    path.write_text(FLEET.replace("[[runs]]", "[defaults.graph]\n" + graph + "\n[[runs]]"))
    assert main(["sim", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_sim_runs_a_fleet_in_table_6_1_s_layout_and_as_json(tmp_path):
    table = _hil("sim", "ch6-consensus")
    assert table.returncode == 0, table.stderr
    lines = table.stdout.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("Agent 1 (f1)"))
    assert lines[first + 1].split()[:2] == ["thesis", "44"] and "T6.1: Number of Events" in lines[first - 2]
    runs = json.loads(_hil("sim", "ch6-formation", "--mode", "ca", "--set", "T=4", "--json").stdout)["runs"]
    assert [r["mode"] for r in runs] == ["ca", "ca", "tt"]
    keys = {"id", "leader_linked", "events", "bandwidth_usage_pct", "iet_mean", "iet_max", "final_error",
            "max_err_second_half"}
    assert all(keys <= set(a) for r in runs for a in r["agents"]) and len(runs[0]["agents"]) == 6
    assert main(["sim", "ch6-consensus", "--set", "T=1", "--mode", "tt", "--plots", str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        f"ch6-consensus-run1-{k}.png" for k in ("controls", "errors", "iet", "triggers", "xy")]


def test_a_robot_agent_or_router_off_loopback_needs_secure_or_insecure(tmp_path, capsys):
    config = tmp_path / "zenoh.json5"
    config.write_text('{ listen: { endpoints: ["tcp/0.0.0.0:7447"] } }')
    for args in (["robot", "--listen", "tcp/0.0.0.0:7447"], ["router", "--listen", "tcp/10.1.2.3:7447"],
                 ["robot", "--cfg", "listen/endpoints:['tcp/0.0.0.0:7447']"],  # JSON5, as --cfg takes
                 ["robot", "--zenoh-config", str(config)]):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "--secure DIR" in err and "--insecure" in err and "'tcp/" in err, err


def test_secure_init_show_policy(tmp_path, capsys):
    certs = str(tmp_path / "certs")
    assert main(["secure", "init", certs, "--id", "r1", "--host", "10.0.0.2"]) == 0
    assert main(["secure", "init", certs, "--id", "r1"]) == 2 and "--force" in capsys.readouterr().err
    assert main(["secure", "show", certs, "--json"]) == 0
    shown = {c["role"]: c for c in json.loads(capsys.readouterr().out)["certificates"]}
    assert {"robot-r1", "controller-r1", "operator", "observer", "router"} <= set(shown)
    assert "10.0.0.2" in shown["robot-r1"]["hosts"] and not shown["robot-r1"]["expired"]
    assert main(["secure", "policy", certs]) == 0
    policy = json.loads(capsys.readouterr().out)
    assert policy["default_permission"] == "deny" and policy["enabled"] is True
    assert main(["robot", "--id", "r1", "--secure", certs, "--listen", "tcp/127.0.0.1:7447"]) == 2
    assert "with --secure every endpoint is tls/" in capsys.readouterr().err


def test_secure_passwords_and_the_auth_options(tmp_path, capsys):
    pw = str(tmp_path / "pw.txt")
    assert main(["secure", "passwords", pw, "--id", "r1"]) == 0 and "5 roles" in capsys.readouterr().out
    assert main(["secure", "passwords", pw, "--id", "r1"]) == 2 and "--force" in capsys.readouterr().err
    assert main(["secure", "policy", "--auth", pw]) == 0
    policy = json.loads(capsys.readouterr().out)
    assert {s["usernames"][0] for s in policy["subjects"]} == {"robot-r1", "controller-r1", "operator", "observer"}
    assert main(["secure", "policy"]) == 2 and "give DIR" in capsys.readouterr().err
    assert main(["secure", "policy", "--auth", pw, "--fleet-host", "fleet:leader,f1", "--fleet-host", "fleet:f2"]) == 0
    assert "robot-fleet-f2" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_:
        main(["router", "--fleet-host", "fleet:f0", "--auth", pw])
    assert exit_.value.code == 2 and "'f0'" in capsys.readouterr().err
    certs = str(tmp_path / "certs")
    assert main(["secure", "init", certs, "--id", "r1"]) == 0
    assert main(["robot", "--id", "r1", "--secure", certs, "--auth", pw, "--listen", "tls/127.0.0.1:7447"]) == 2
    assert "give one" in capsys.readouterr().err


def test_auth_satisfies_the_off_loopback_guard_and_logs_in_as_the_role(tmp_path):
    from hil.transport import zenoh_session

    pw = str(tmp_path / "pw.txt")
    assert main(["secure", "passwords", pw, "--id", "r1"]) == 0
    args = build_parser().parse_args(["robot", "--id", "r1", "--auth", pw, "--listen", "tcp/0.0.0.0:7447"])
    conf = zenoh_session.config(args)
    assert json.loads(conf.get_json("transport/auth/usrpwd/user")) == "robot-r1"
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"
    args = build_parser().parse_args(["controller", "--id", "r1", "--auth", pw, "--scenario", "ch4-circle"])
    assert json.loads(zenoh_session.config(args).get_json("transport/auth/usrpwd/user")) == "controller-r1"
    args = build_parser().parse_args(["fleet", "host", "ch6-consensus", "--agents", "f2,f3", "--auth", pw])
    with pytest.raises(ConfigError, match="'robot-fleet-f2': no line"):  # a fleet host logs in as its first agent
        zenoh_session.config(args)


def test_a_reader_that_goes_away_ends_the_output_quietly():
    sweep = ["sweep", "ch5-lemniscate", "--mode", "ca", "--zeta", "0.1:0.9:60", "--set", "T=1", "--jobs", "1"]
    p = subprocess.Popen([sys.executable, "-m", "hil.cli", *sweep, "--json"],  # far more than a pipe holds
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "{"
    p.stdout.close()  # as `| head -1` does
    err = p.stderr.read()
    assert p.wait(timeout=60) == 141 and "Traceback" not in err, err
