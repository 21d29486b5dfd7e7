import math
import re
from pathlib import Path

import pytest

from hil import scenarios
from hil.errors import ConfigError
from hil.protocol.descriptor import RunDescriptor

ROBOT_SCENARIOS = [n for n in scenarios.available() if scenarios.read(n)[1].get("kind") is None]


@pytest.mark.parametrize("name", ROBOT_SCENARIOS)
def test_shipped_scenarios_load_and_include_a_time_triggered_baseline(name):
    sc = scenarios.load(name)
    assert any(s.mode == "tt" for s in sc.runs)
    assert all(s.scenario == name for s in sc.runs)


def test_headings_are_read_in_degrees():
    sc = scenarios.load("ch4-circle")
    assert sc.runs[0].initial_pose == pytest.approx((0.0, 1.1, math.radians(10.0)))


def test_mode_keeps_that_mode_and_the_baseline():
    modes = [s.mode for s in scenarios.load("ch4-circle", mode="sc").runs]
    assert set(modes) == {"tt", "sc"} and modes.count("sc") == 2


def test_zetas_replace_the_trigger_parameter_and_keep_matching_thesis_figures():
    sc = scenarios.load("ch5-lemniscate", zetas=[0.6, 0.7])
    et = [(run, thesis) for run, thesis in zip(sc.runs, sc.thesis) if run.mode == "ca"]
    assert [run.zeta for run, _ in et] == [0.6, 0.7]
    assert et[0][1]["tx_actuator"] == 726 and et[1][1] == {}


def test_overrides_reach_nested_keys():
    sc = scenarios.load("ch5-lemniscate", [("T", 5.0), ("gains.c2", [3.0, 3.0]), ("plant.v_max", 1.0)])
    d = sc.runs[0]
    assert d.T == 5.0 and d.gain("c2") == [3.0, 3.0] and d.model().v_max == 1.0


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


GOOD = """
name = "mine"
[defaults]
T = 2.0
[defaults.plant]
model = "velocity"
[[runs]]
mode = "tt"
"""


def test_a_user_file_loads(tmp_path):
    sc = scenarios.load(_write(tmp_path, GOOD))
    assert sc.name == "mine" and sc.runs[0].steps == 100


@pytest.mark.parametrize("text, message", [
    (GOOD.replace("T = 2.0", "Tt = 2.0"), "unknown run key 'Tt' (did you mean 'T'?)"),
    (GOOD.replace("T = 2.0", "dt = 0.0"), "dt=0.0 must be > 0"),
    (GOOD.replace('mode = "tt"', 'mode = "ca"\nzeta = 1.5'), "zeta=1.5 must be in (0, 1)"),
    (GOOD.replace('model = "velocity"', 'model = "velocity"\nmass = 3'), "unknown plant key 'plant.mass'"),
    (GOOD.replace("[[runs]]", "[defaults.gains]\nc1 = [1, 2]\n[[runs]]"), "gains.c1 must be a list of 3 numbers"),
    (GOOD.replace("[[runs]]", "[defaults.reference]\nkind = \"spiral\"\n[[runs]]"), "reference.kind='spiral'"),
    (GOOD.replace("name =", "nmae ="), "unknown scenario key 'nmae' (did you mean 'name'?)"),
    (GOOD.replace("T = 2.0", "T = [2.0"), "is not valid TOML"),
    (GOOD.replace('mode = "tt"', 'mode = "tt"\nthesis = { ise_ = 1 }'), "unknown figure 'ise_'"),
    (GOOD.replace("T = 2.0", "delay_ca = -0.1"), "delay_ca=-0.1 must be >= 0"),
    (GOOD.replace("T = 2.0", 'uncertainty = "no"'), "uncertainty must be true or false, got 'no'"),
    (GOOD.replace("T = 2.0", "adaptation = 0"), "adaptation must be true or false, got 0"),
    (GOOD.replace("T = 2.0", "projection = 5"), "projection must be a list of 2 numbers, got 5"),
    (GOOD.replace("T = 2.0", "T = 1.0\ndt = 0.07"), "T=1.0 must be a whole number of sampling periods"),
    (GOOD.replace('mode = "tt"', 'mode = "tt"\nlabel = 3'), "label must be a string, got 3"),
    (GOOD.replace('mode = "tt"', 'mode = "tt"\nplant = "torque"'), "plant must be a table, got 'torque'"),
    (GOOD.replace('mode = "tt"', 'mode = "tt"\nthesis = 5'), "thesis must be a table of figures"),
    (GOOD.replace('mode = "tt"', 'mode = "tt"\nthesis = { ise = "abc" }'), "thesis.ise must be a number"),
    (GOOD.replace('model = "velocity"', 'model = "torque"\nm = 0'), "plant.m=0 must be > 0"),
    (GOOD.replace('model = "velocity"', 'model = "velocity"\nv_max = -1'), "plant.v_max=-1 must be > 0"),
    (GOOD.replace("[[runs]]", "[defaults.reference]\nkind = \"circle\"\nomega = 0\n[[runs]]"),
     "reference.omega=0 gives a standing reference"),
    (GOOD.replace("[[runs]]", "[defaults.reference]\nkind = \"circle\"\nradius = 0.0\n[[runs]]"),
     "reference.radius=0.0 must be > 0"),
    (GOOD.replace("[[runs]]",
                  "[defaults.reference]\nkind = \"circle\"\nthrough_start = true\ncentre = [1, 1]\n[[runs]]"),
     "through_start = true places the circle itself"),
])
def test_scenario_errors_name_the_offending_value(tmp_path, text, message):
    with pytest.raises(ConfigError) as exc:
        scenarios.load(_write(tmp_path, text))
    assert message in str(exc.value)


def test_unknown_scenario_and_unknown_set_key():
    with pytest.raises(ConfigError, match="unknown scenario 'ch5-lemniscat'.*did you mean 'ch5-lemniscate'"):
        scenarios.load("ch5-lemniscat")
    with pytest.raises(ConfigError, match="unknown run key 'zetta'"):
        scenarios.load("ch4-circle", [("zetta", 0.5)])
    with pytest.raises(ConfigError, match="unknown gain 'gains.c3'"):
        scenarios.load("ch4-circle", [("gains.c3", [1, 1])])


def test_descriptor_round_trips_through_plain_data():
    d = scenarios.load("ch5-predictor-circle").runs[1]
    assert RunDescriptor.from_dict(d.to_dict()) == d


def test_a_channel_change_is_the_next_version_and_is_validated():
    from hil.errors import ConfigError

    desc = scenarios.load("ch5-lemniscate", mode="ca").runs[1]
    new = desc.changed({"mode": "sc", "netem_ca": "loss 1%"})
    assert (new.version, new.mode, new.netem_ca, new.T) == (2, "sc", "loss 1%", desc.T)
    assert new.channel("ca").seed != desc.channel("ca").seed  # each phase draws its own streams
    for changes, named in (({"zeta": 1.5}, "1.5"), ({"mode": "xx"}, "xx"), ({"T": 5.0}, "'T'"),
                           ({"netem_sc": "delay banana"}, "banana")):
        with pytest.raises(ConfigError, match=named):
            desc.changed(changes)


DOC = Path(__file__).resolve().parents[2] / "docs" / "scenarios.md"
BLOCK = re.compile(r"(<!-- run keys: (?P<name>[^(>]+?)(?: \(.*?\))? -->\n)(?P<table>.*?)(\n<!-- end of run keys -->)",
                   re.S)


def _with_tables(text):
    tables = scenarios.key_tables()
    return BLOCK.sub(lambda m: m.group(1) + tables[m.group("name")] + m.group(4), text)


def test_the_documented_run_keys_are_the_models():
    """docs/scenarios.md's key tables are generated from the models (run this file to rewrite them)."""
    text = DOC.read_text()
    documented = {m.group("name") for m in BLOCK.finditer(text)}
    assert documented == set(scenarios.key_tables()), "docs/scenarios.md lacks or has extra key tables"
    assert _with_tables(text) == text, "docs/scenarios.md differs from the models: python tests/hil/test_scenarios.py"


if __name__ == "__main__":
    DOC.write_text(_with_tables(DOC.read_text()))
