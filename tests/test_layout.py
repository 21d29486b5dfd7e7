"""The layers of the tree (DEVELOPERS.md, "Layout"): every package imports only packages of lower
layers, never a package of its own layer, and nothing of ours imports from a higher one."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# lowest first; packages within a layer do not import each other
LAYERS = [
    ["hil.native"],
    ["netem"],
    ["hil.errors", "hil.tables"],
    ["hil.control"],
    ["hil.protocol"],
    ["hil.transport"],
    ["robot_agent", "controller_agent"],
    ["hil.mobile", "hil.strict_feedback", "hil.consensus"],
    ["hil.scenarios"],
    ["hil.recording"],
    ["hil.cli"],
]
LAYER = {package: i for i, layer in enumerate(LAYERS) for package in layer}
SOURCES = sorted(p for top in ("hil", "netem", "robot_agent", "controller_agent") for p in (ROOT / top).rglob("*.py"))


def _package(module: str) -> str | None:
    """The layered package a module belongs to (the longest match), None if it is not ours."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in LAYER:
            return ".".join(parts[:n])
    return None


def _module(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def _imports(path: Path) -> set[str]:
    """The modules imported at run time (imports under ``if TYPE_CHECKING:`` are for annotations)."""
    tree = ast.parse(path.read_text())
    skip = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
            for n in ast.walk(node)}
    names = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return names


def test_every_source_file_belongs_to_a_layer():
    assert all(_package(_module(p)) for p in SOURCES if _module(p) != "hil")


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down_the_layers(path):
    own = _package(_module(path))
    if own is None:  # hil/__init__.py
        return
    for name in _imports(path):
        other = _package(name)
        if other is None or other == own:
            continue
        assert LAYER[other] < LAYER[own], \
            f"{_module(path)} ({own}, layer {LAYER[own]}) imports {name} (layer {LAYER[other]})"


def test_at_most_six_modules_directly_under_hil():
    assert len(list((ROOT / "hil").glob("*.py"))) <= 6
