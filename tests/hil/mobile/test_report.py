"""The tables: a run whose channel was switched gets a row per phase; others add no phase table."""

from hil import scenarios
from hil.mobile import report, sim


def test_phases_are_tabulated_only_for_switched_runs():
    sc = scenarios.load("ch5-lemniscate", [("T", 4.0), ("delay_ca", 0.0)], mode="ca", zetas=[0.4])
    plain = [sim.run(s).figures for s in sc.runs]
    assert "start_s" not in report.table(sc, plain)
    switched = [plain[0], sim.run(sc.runs[1], {100: {"mode": "sc"}}).figures]
    lines = report.table(sc, switched).splitlines()
    header = next(i for i, line in enumerate(lines) if "start_s" in line)
    rows = [line.split() for line in lines[header + 2:header + 4]]
    assert [r[-13:-9] for r in rows] == [["1", "0", "2", "ca"], ["2", "2", "4", "sc"]]
