"""The hot modules compiled to C with mypyc, and the rule that they are used only while they match.

``scripts/setup`` compiles the modules of ``MODULES`` in place (``native.build()``): each gets a
compiled build beside its source (``*.cpython-311-*.so``), and ``hil/_native.json`` records the hash of
every source it was compiled from. The arithmetic is the same, term for term: a compiled run gives
the numbers of a pure-Python run bit for bit (tests/hil/test_native.py), only faster
(docs/performance.md).

Rules
-----
- Importing any of the project's packages first calls ``use()``. It keeps the compiled builds only if
  every source of ours still has the hash it had when the compiler read it (the unlisted ones too:
  compiled code relies on their annotations and may inline their constants), every listed module
  and the build's shared library are built, and the compiler's options are those it was compiled
  with. Otherwise, and whenever ``HIL_PURE_PYTHON=1`` is set, every module
  of ours is loaded from its source: a compiled module
  calls the others of its build directly, so they are used as one build or not at all, and a build
  left by a module since taken off ``MODULES`` makes the builds stale too. An edited source is
  therefore never shadowed by a stale build: it runs as Python, with one warning on stderr, until
  ``scripts/setup`` compiles again.
- A build that fails (no C compiler, say) leaves the modules pure Python; ``scripts/setup`` says so
  and goes on (the tests then need ``HIL_PURE_PYTHON=1``). ``status()`` tells which case holds,
  and the benchmarks print it.
- What compiled code asks of these modules (mypyc enforces the annotations at run time): a class's
  methods cannot be replaced on an instance, nor its instances deep-copied; a dataclass field with
  ``init=False`` is set in ``__post_init__``; a ``sum`` of floats starts at ``0.0``; an argument
  has its annotated type (numpy arrays go only where the annotation admits them).
- Profiling with cProfile needs ``HIL_PURE_PYTHON=1``: compiled functions are not Python frames.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
STAMP = ROOT / "hil" / "_native.json"
GROUP = "hil._native"  # the compiled build's shared library: hil/_native__mypyc.*.so
OPT_LEVEL, DEBUG_LEVEL = "1", "0"  # mypycify's options (level 1: docs/performance.md, "Tried")
PACKAGES = ("hil", "netem", "robot_agent", "controller_agent")
MODULES = (
    "hil.control.models",
    "hil.control.references",
    "hil.control.backstepping",
    "hil.control.compensator",
    "hil.control.regularisation",
    "hil.control.triggers",
    "hil.control.patrolbot",
    "hil.protocol.exact",
    "hil.transport.base",
    "hil.transport.lockstep",
    "netem.channel",
    "robot_agent.agent",
    "robot_agent.adapters.twin",
    "controller_agent.agent",
)


def source(module: str) -> Path:
    """Where the Python source of our (non-package) module ``module`` is, or would be."""
    return ROOT.joinpath(*module.split(".")).with_suffix(".py")


def compiled(module: str) -> Path | None:
    """The compiled build of our module ``module`` beside its source, if there is one."""
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = source(module).with_suffix(suffix)
        if path.exists():
            return path
    return None


def _sources(stamp: dict | None = None) -> dict[str, dict]:
    """The state of every source of ours but this module's (the compiler reads the unlisted ones too:
    their annotations, their constants): ``hashes``, with the build's options' as ``recipe``, and
    ``stat`` (size and modification time). A file whose stat is the one in ``stamp`` keeps the hash
    the stamp gives it, unread."""
    known_stat, known_hash = (stamp["stat"], stamp["hashes"]) if stamp else ({}, {})
    hashes, stats = {}, {}
    for package in PACKAGES:
        for path in sorted(ROOT.joinpath(package).rglob("*.py")):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            if name == __name__:
                continue
            st = path.stat()
            stats[name] = [st.st_size, st.st_mtime_ns]
            same = known_stat.get(name) == stats[name] and name in known_hash
            hashes[name] = known_hash[name] if same else hashlib.sha256(path.read_bytes()).hexdigest()
    hashes["recipe"] = hashlib.sha256(f"{GROUP} {OPT_LEVEL} {DEBUG_LEVEL}".encode()).hexdigest()
    return {"hashes": hashes, "stat": stats}


def _built() -> set[str]:
    """Our modules with a compiled build on disk, the build's shared library (``GROUP``) included."""
    out = set()
    for package in PACKAGES:
        for path in ROOT.joinpath(package).rglob("*.so"):
            suffix = next(x for x in importlib.machinery.EXTENSION_SUFFIXES if path.name.endswith(x))
            out.add(".".join(path.relative_to(ROOT).parts).removesuffix(suffix))
    return out


def status() -> str:
    """``compiled`` (the builds are used), ``pure`` (none built, or ``HIL_PURE_PYTHON=1``) or
    ``stale: <modules>`` (built from sources that have changed since, or not built with the rest;
    everything runs as Python)."""
    built, lib = _built(), f"{GROUP}__mypyc"
    if os.environ.get("HIL_PURE_PYTHON") == "1" or built <= {lib}:
        return "pure"
    try:
        stamp = json.loads(STAMP.read_text())
    except (OSError, ValueError):
        stamp = None
    if not (isinstance(stamp, dict) and all(isinstance(stamp.get(k), dict) for k in ("hashes", "stat"))):
        stamp = None  # a stamp of another shape is no stamp
    stamped = stamp["hashes"] if stamp else {}
    hashes = _sources(stamp)["hashes"]
    changed = sorted(m for m in hashes.keys() | stamped.keys() if stamped.get(m) != hashes.get(m))
    changed += sorted((set(MODULES) | {lib}) - built) + sorted(built - set(MODULES) - {lib})
    return f"stale: {', '.join(changed)}" if changed else "compiled"


class _Sources:  # a meta path finder (no importlib.abc: it would cost every process 18 ms)
    """Finds our modules' Python sources ahead of any compiled build beside them (a module since
    taken off ``MODULES`` may have left one)."""

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] not in PACKAGES:
            return None
        if source(name).is_file():
            return importlib.util.spec_from_file_location(name, source(name))
        if compiled(name):
            raise ModuleNotFoundError(f"{name}: its source is gone, and its compiled build is stale")
        return None


@functools.cache
def use() -> None:
    """Decide once per process whether the compiled builds are used (the rules above)."""
    state = status()
    if state == "compiled":
        return
    sys.meta_path.insert(0, _Sources())
    if state.startswith("stale"):
        names = state[7:].split(", ")
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        print(f"hil: running pure Python: the compiled builds do not match their sources ({shown}); "
              "scripts/setup compiles them again", file=sys.stderr)


def build() -> None:
    """Compile ``MODULES`` in place with mypyc and stamp their sources' hashes, unless the builds
    there already match their sources."""
    from mypyc.build import mypycify
    from setuptools import setup

    if status() == "compiled":
        return
    stamp = _sources()  # of the sources as the compiler reads them, not as they are after
    STAMP.unlink(missing_ok=True)
    for old in (p for package in PACKAGES for p in ROOT.joinpath(package).rglob("*.so")):
        old.unlink()
    os.chdir(ROOT)
    paths = [str(source(m).relative_to(ROOT)) for m in MODULES]
    setup(name="zenoh-hil-native", ext_modules=mypycify(paths, group_name=GROUP, opt_level=OPT_LEVEL,
                                                        debug_level=DEBUG_LEVEL),
          script_args=["--quiet", "build_ext", "--inplace"])
    STAMP.write_text(json.dumps(stamp, indent=1) + "\n")

