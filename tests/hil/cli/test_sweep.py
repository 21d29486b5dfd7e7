"""hil sweep: the grid, the runs' figures (those of hil sim for the same values), the summary over seeds,
and the outputs (table, JSON, CSV, the trade-off figure)."""

import argparse
import csv
import json
import statistics

import pytest

from hil.cli import main
from hil.cli.sweep import seed_range, swept_assignment, zeta_grid
from hil.mobile import sweep


def _json(capsys, *args):
    assert main(list(args)) == 0
    return json.loads(capsys.readouterr().out)["runs"]


def test_the_grids_options():
    assert zeta_grid("0.2:0.9:8") == [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert zeta_grid("0.4,0.6") == [0.4, 0.6] and zeta_grid("0.5:0.5:1") == [0.5]
    assert seed_range("3:5") == [3, 4, 5] and seed_range("7,9") == [7, 9]
    assert swept_assignment("T=10,20") == ("T", [10, 20])
    assert swept_assignment('netem_ca="loss 1%","loss 5%"') == ("netem_ca", ["loss 1%", "loss 5%"])
    assert swept_assignment("gains.c2=[4,4],[8,8]") == ("gains.c2", [[4, 4], [8, 8]])
    assert swept_assignment("mode=ca,sc") == ("mode", ["ca", "sc"])
    for parse, text, match in ((zeta_grid, "0.2:0.9", "A:B:N"), (zeta_grid, "0.2:1.2:3", "must be in"),
                               (zeta_grid, "0.2:0.4:1", "N = 1 only"), (seed_range, "5:3", "A <= B"),
                               (swept_assignment, "T", "KEY=V1")):
        with pytest.raises(argparse.ArgumentTypeError, match=match):
            parse(text)


def test_points_are_the_cartesian_product_in_order():
    grid = sweep.points([1, 2], [("T", [5, 10]), ("zeta", [0.5])])
    assert [p.swept() for p in grid] == [{"T": 5, "zeta": 0.5, "seed": 1}, {"T": 10, "zeta": 0.5, "seed": 1},
                                         {"T": 5, "zeta": 0.5, "seed": 2}, {"T": 10, "zeta": 0.5, "seed": 2}]
    assert sweep.points(None, []) == [sweep.Point(None)]


def test_each_run_of_a_parallel_sweep_has_the_figures_hil_sim_gives_for_its_zeta(capsys):
    zetas = [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    runs = _json(capsys, "sweep", "ch5-lemniscate", "--zeta", "0.2:0.9:8", "--set", "T=6", "--jobs", "2", "--json",
                 "-q")
    assert [(r["mode"], r["swept"].get("zeta")) for r in runs] == [("tt", None)] + [("ca", z) for z in zetas]
    sim = _json(capsys, "sim", "ch5-lemniscate", "--zeta", ",".join(map(str, zetas)), "--set", "T=6", "--json")
    for run, alone in zip(runs, sim):
        assert {k: v for k, v in run.items() if k not in ("swept", "events")} == alone
        assert run["events"] == run["tx_actuator"]
    serial = _json(capsys, "sweep", "ch5-lemniscate", "--zeta", "0.2:0.9:8", "--set", "T=6", "--jobs", "1", "--json")
    assert serial == runs


def test_over_seeds_the_summary_gives_the_mean_and_spread_and_the_outputs_are_written(tmp_path, capsys):
    args = ["sweep", "ch5-lemniscate-noisy", "--mode", "ca", "--zeta", "0.6", "--seeds", "0:2", "--set", "T=4",
            "--jobs", "2"]
    runs = _json(capsys, *args, "--json")
    assert [r["swept"]["seed"] for r in runs] == [s for s in (0, 1, 2) for _ in range(3)]  # tt and two ca each
    groups = sweep.summary(runs)
    for g in groups:
        members = [r for r in runs if r["mode"] == g["mode"] and r["label"] == g["label"]
                   and {k: v for k, v in r["swept"].items() if k != "seed"} == g["swept"]]
        assert g["seeds"] == len(members) == 3
        ise = [m["ise"] for m in members]
        assert g["ise"]["mean"] == pytest.approx(statistics.fmean(ise))
        assert g["ise"]["std"] == pytest.approx(statistics.stdev(ise))
    assert any(g["ise"]["std"] > 0 for g in groups)  # noisy sensing: the seed matters
    out = tmp_path / "sweep.csv"
    assert main([*args, "--csv", str(out), "--plots", str(tmp_path / "plots")]) == 0
    table = capsys.readouterr().out
    assert "mean ± standard deviation over the seeds" in table and "(3 seeds)" in table
    with open(out) as f:
        lines = list(csv.DictReader(f))
    assert len(lines) == len(runs) and lines[0]["swept.seed"] == "0" and float(lines[0]["ise"]) == runs[0]["ise"]
    assert (tmp_path / "plots" / "ch5-lemniscate-noisy-tradeoff.png").stat().st_size > 10_000


def test_bad_sweeps_exit_2_naming_the_value(capsys):
    for args, named in ((["ch6-consensus"], "ch6-consensus"), (["ch5-lemniscate", "--set", "T=5,-1"], "T"),
                        (["ch5-lemniscate", "--seeds", "0:1", "--set", "seed=3"], "--seeds"),
                        (["ch5-lemniscate", "--set", "zeta=0.3,0.5"], "--zeta"),
                        (["ch5-lemniscate", "--mode", "sc"], "no run of mode 'sc'"),
                        (["ch5-lemniscate", "--set", "T=5", "--set", "T=6"], "T"),
                        (["ch5-lemniscate", "--csv", "/nonexistent/dir/x.csv"], "/nonexistent/dir/x.csv")):
        assert main(["sweep", *args, "-q"]) == 2
        assert named in capsys.readouterr().err


def test_without_zeta_each_run_keeps_its_own_and_runs_that_differ_by_it_are_not_averaged(capsys):
    runs = _json(capsys, "sweep", "ch5-lemniscate", "--seeds", "1:2", "--set", "T=1", "--json", "--jobs", "1")
    assert [r["swept"].get("zeta") for r in runs] == [None, 0.4, 0.6, 0.8] * 2  # the scenario's own
    groups = sweep.summary(runs)
    assert [(g["mode"], g["swept"].get("zeta"), g["seeds"]) for g in groups] == [
        ("tt", None, 2), ("ca", 0.4, 2), ("ca", 0.6, 2), ("ca", 0.8, 2)]
