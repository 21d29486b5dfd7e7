"""The import direction of DESIGN.md section 2: the core and netem never import the agents."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ORCHESTRATION = {"hil/sim.py", "hil/plots.py", "hil/cli.py"}
CORE = [p for p in [*ROOT.glob("hil/**/*.py"), *ROOT.glob("netem/**/*.py")]
        if str(p.relative_to(ROOT)) not in ORCHESTRATION]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("path", CORE, ids=lambda p: str(p.relative_to(ROOT)))
def test_core_modules_do_not_import_the_agents(path):
    assert not _imports(path) & {"robot_agent", "controller_agent"}


def test_the_agents_do_not_import_each_other():
    for p in ROOT.glob("robot_agent/**/*.py"):
        assert "controller_agent" not in _imports(p), p
    for p in ROOT.glob("controller_agent/**/*.py"):
        assert "robot_agent" not in _imports(p), p
