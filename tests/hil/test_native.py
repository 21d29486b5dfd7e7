"""The compiled hot modules (hil/native.py): used only while they match their sources, and they give
the numbers of pure Python bit for bit."""

import json
import os
import subprocess
import sys

import pytest

from hil import native

PURE = os.environ.get("HIL_PURE_PYTHON") == "1"


@pytest.mark.skipif(PURE, reason="HIL_PURE_PYTHON=1 asks for pure Python (a machine without a C compiler)")
def test_scripts_setup_compiled_every_hot_module_and_they_are_the_ones_imported():
    assert native.status() == "compiled"
    for name in native.MODULES:
        __import__(name)
        assert native.compiled(name) and not sys.modules[name].__spec__.origin.endswith(".py"), name


@pytest.fixture
def tree(tmp_path, monkeypatch):
    """A copy of the listed sources and of one unlisted one, a (dummy) compiled build beside each
    listed one, the build's (dummy) shared library, and their stamp."""
    suffix = native.importlib.machinery.EXTENSION_SUFFIXES[0]
    for name in (*native.MODULES, "hil.control.sampling"):
        path = tmp_path.joinpath(*name.split(".")).with_suffix(".py")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(native.source(name).read_bytes())
        if name in native.MODULES:
            path.with_suffix(suffix).write_bytes(b"")
    (tmp_path / "hil" / f"_native__mypyc{suffix}").write_bytes(b"")
    monkeypatch.setattr(native, "ROOT", tmp_path)
    monkeypatch.setattr(native, "STAMP", tmp_path / "stamp.json")
    monkeypatch.delenv("HIL_PURE_PYTHON", raising=False)
    native.STAMP.write_text(json.dumps(native._sources()))
    return tmp_path


def test_builds_that_match_their_stamped_sources_are_used(tree):
    assert native.status() == "compiled"


def test_an_edited_source_makes_the_builds_stale_and_names_it(tree):
    edited = native.source("hil.control.backstepping")
    edited.write_text(edited.read_text() + "\n# an edit\n")
    assert native.status() == "stale: hil.control.backstepping"


def test_an_edited_unlisted_source_makes_the_builds_stale_too(tree):
    edited = native.source("hil.control.sampling")  # the compiled code reads its annotations
    edited.write_text(edited.read_text() + "\n# an edit\n")
    assert native.status() == "stale: hil.control.sampling"


def test_a_rewritten_file_with_the_same_size_and_text_is_no_change(tree):
    path = native.source("hil.control.models")
    path.write_bytes(path.read_bytes())  # a new modification time (a checkout, say)
    assert native.status() == "compiled"


def test_a_missing_shared_library_makes_the_builds_stale(tree):
    next((tree / "hil").glob("_native__mypyc*")).unlink()
    assert native.status() == "stale: hil._native__mypyc"


def test_a_changed_recipe_makes_the_builds_stale(tree, monkeypatch):
    monkeypatch.setattr(native, "OPT_LEVEL", "3")
    assert native.status() == "stale: recipe"


def test_builds_without_a_stamp_or_with_one_missing_are_stale(tree):
    native.compiled("netem.channel").unlink()
    assert native.status() == "stale: netem.channel"
    native.STAMP.unlink()
    assert native.status() == "stale: " + ", ".join(
        [*sorted((*native.MODULES, "hil.control.sampling", "recipe")), "netem.channel"])


def test_a_build_of_a_module_not_listed_makes_the_builds_stale(tree):
    stray = tree / "hil" / "transport" / f"zenoh_link{native.importlib.machinery.EXTENSION_SUFFIXES[0]}"
    stray.write_bytes(b"")
    assert native.status() == "stale: hil.transport.zenoh_link"


def test_no_builds_or_the_environment_variable_mean_pure_python(tree, monkeypatch):
    monkeypatch.setenv("HIL_PURE_PYTHON", "1")
    assert native.status() == "pure"
    monkeypatch.delenv("HIL_PURE_PYTHON")
    for name in native.MODULES:
        native.compiled(name).unlink()
    assert native.status() == "pure"


def _sim(pure: bool, *args: str) -> tuple[dict, str]:
    env = {**os.environ, "HIL_PURE_PYTHON": "1" if pure else "0"}
    code = ("import sys, hil.control.models as m; from hil.cli import main; print(m.__file__, file=sys.stderr);"
            "sys.exit(main(['sim', *sys.argv[1:]]))")
    out = subprocess.run([sys.executable, "-c", code, *args, "--json", "-q"], env=env, capture_output=True,
                         text=True, check=True, timeout=300)
    return json.loads(out.stdout), out.stderr.splitlines()[0]


@pytest.mark.long
@pytest.mark.skipif(PURE, reason="HIL_PURE_PYTHON=1: nothing compiled to compare with")
@pytest.mark.parametrize("args", [
    ("ch5-lemniscate", "--zeta", "0.5", "--set", "T=30"),
    ("ch4-circle", "--mode", "sc", "--set", "T=30"),
    ("ch5-predictor-circle", "--netem-ca", "delay 100ms 20ms loss 5%", "--set", "T=20"),
    ("ch5-lemniscate-noisy", "--set", "T=20"),
    # the fleets' arrays and the strict-feedback loops take the compiled triggers, forms and sensing too
    ("ch6-formation", "--set", "T=20", "--set", "trigger_form=dynamic", "--set", "sensing=arcos"),
    ("ch3-cylindrical", "--set", "T=5"),
], ids=lambda a: a[0])
def test_compiled_and_pure_python_runs_give_the_same_numbers(args):
    pure, pure_file = _sim(True, *args)
    built, built_file = _sim(False, *args)
    assert pure_file.endswith(".py") and not built_file.endswith(".py")
    assert built == pure
