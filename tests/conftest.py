"""Fixtures of every test folder."""

from __future__ import annotations

import contextlib
import logging
import zipfile
from pathlib import Path

import pytest


@pytest.fixture(autouse=True)
def _drop_cli_log_handler():
    """``main`` installs a root stderr handler bound to this test's captured stream; remove it
    afterwards so later tests do not write to a closed stream."""
    root = logging.getLogger()
    level = root.level
    yield
    for h in [h for h in root.handlers if getattr(h, "_quadsim", False)]:
        root.removeHandler(h)
    root.setLevel(level)


@pytest.fixture
def exact_steps(monkeypatch):
    """Count the motor's exact steps: ``exact_steps(names, keep=None)`` wraps those methods of
    ``quadsim.components.motor._Linear`` (whole, substep, coast, clamped) and returns a dict,
    name -> how many calls returned a state (``keep(linear_data)`` True, if given)."""
    import quadsim.components.motor as motor_module

    def count(names, keep=None) -> dict:
        used = dict.fromkeys(names, 0)
        for name in names:
            original = getattr(motor_module._Linear, name)

            def counted(self, x, u, h, _o=original, _n=name):
                r = _o(self, x, u, h)
                used[_n] += r is not None and (keep is None or keep(self))
                return r
            monkeypatch.setattr(motor_module._Linear, name, counted)
        return used
    return count


@contextlib.contextmanager
def _counting_motor_rk4():
    """Within: every RK4 sub-step run a motor takes is noted in the yielded list as
    (start time, number of sub-steps) (quadsim.components.base.Model.rk4_substeps)."""
    from quadsim.components import base
    from quadsim.components.motor import Motor

    counts: list[tuple[float, int]] = []
    original = base.Model.rk4_substeps

    def counted(self, t, x, d, u, n, hs):
        if isinstance(self, Motor):
            counts.append((t, n))
        return original(self, t, x, d, u, n, hs)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(base.Model, "rk4_substeps", counted)
        yield counts


@pytest.fixture(scope="session")
def motor_rk4_counter():
    """``with motor_rk4_counter() as counts:`` counts the motors' RK4 sub-steps (any scope)."""
    return _counting_motor_rk4


@pytest.fixture(scope="session")
def pythonfmu_fmus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding the project's pythonfmu FMUs (every name of ``quadsim.fmus.build.FMUS``),
    built once per test run and shared by every test folder. An FMU that fails to build is
    missing from the folder; its error is in ``build_errors.txt`` beside the folder (its
    parent), so the tests of the other FMUs still run."""
    from quadsim.fmus.build import FMUS, build_one

    out = tmp_path_factory.mktemp("pythonfmu") / "fmus"
    errors = {}
    for name in FMUS:
        try:
            build_one(name, out)
        except Exception as exc:  # reported by the tests that need this FMU
            errors[name] = exc
    (out.parent / "build_errors.txt").write_text(
        "\n".join(f"{k}: {v}" for k, v in errors.items()), encoding="utf-8")
    return out


def _unpacked(paths: list[Path], into: Path) -> dict[str, tuple[Path, Path]]:
    """FMU name -> (the FMU, the folder ``into/<name>`` it is unpacked in)."""
    fmus = {}
    for path in paths:
        folder = into / path.stem
        folder.mkdir(parents=True)
        with zipfile.ZipFile(path) as zf:
            zf.extractall(folder)
        fmus[path.stem] = (path, folder)
    return fmus


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Path]]:
    """The native FMUs (every catalogue entry whose C twin exists, as ``build_native`` builds
    by default), built once per test run: FMU name -> (path of the FMU, the folder it is
    unpacked in). The FMUs lie in one folder, ``next(iter(native_fmus.values()))[0].parent``."""
    from quadsim.fmus.native import build_native

    out = tmp_path_factory.mktemp("native")
    return _unpacked(build_native(out / "fmus"), out / "unzipped")


@pytest.fixture(scope="session")
def native3_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Path]]:
    """The FMI 3.0 native FMUs (``quadsim build --native --fmi-version 3``), built once per
    test run: FMU name -> (path of the FMU, the folder it is unpacked in)."""
    from quadsim.fmus.native3 import build_native3

    out = tmp_path_factory.mktemp("native3")
    return _unpacked(build_native3(out / "fmus"), out / "unzipped")


# --------------------------------------------------------------------------------------------
# marks follow what a test does
# --------------------------------------------------------------------------------------------
#: fixture -> the mark of a test that uses it (it builds FMUs or compiles C)
FIXTURE_MARKS = {"pythonfmu_fmus": "integration", "fmu_dir": "integration",
                 "fmus_and_toy": "integration", "native_fmus": "native", "native3_fmus": "native",
                 "host_program": "native"}
COMPILERS = ("cc", "gcc", "clang")
ANY = ("integration", "native", "cluster")
#: (module, object path, marks of which one is needed, what the call does)
WATCHED = [
    ("multiprocessing.process", "BaseProcess.start", ("cluster",), "starts a process"),
    ("quadsim.orchestrator.cosim.compiled", "library", ("native",),
     "uses the compiled twins' library"),
    ("quadsim.orchestrator.application.batch", "library", ("native",),
     "uses the compiled twins' library"),
    ("quadsim.fmus.build", "build_one", ("integration",), "builds a pythonfmu FMU"),
    ("quadsim.fmus.build", "build_script", ("integration",), "builds a pythonfmu FMU"),
    ("fmpy.fmi1", "_FMU.__init__", ("integration", "native"), "loads an FMU through fmpy"),
]
_current: list = [None]                     # the test being set up, run or torn down
_done: dict[str, set[str]] = {}             # node id -> what it did without its mark


def _note(needs: tuple[str, ...], what: str) -> None:
    item = _current[0]
    if item is not None and not set(needs) & {m.name for m in item.iter_markers()}:
        _done.setdefault(item.nodeid, set()).add(f"{what} (mark: {' or '.join(needs)})")


def _watch(module: str, path: str, needs: tuple[str, ...], what: str) -> None:
    import importlib

    try:
        owner = importlib.import_module(module)
    except ImportError:
        return
    *parents, name = path.split(".")
    for p in parents:
        owner = getattr(owner, p)
    original = getattr(owner, name, None)
    if original is None:
        return

    def watched(*args, **kwargs):
        _note(needs, what)
        return original(*args, **kwargs)
    setattr(owner, name, watched)


_building_pythonfmu = [0]  # > 0 while fmus/build.py compiles a pythonfmu FMU's binary layer


def _watch_shim() -> None:
    from quadsim.fmus import build

    original = build.install_shim

    def install_shim(*args, **kwargs):
        _building_pythonfmu[0] += 1
        try:
            return original(*args, **kwargs)
        finally:
            _building_pythonfmu[0] -= 1
    build.install_shim = install_shim


def _watch_popen() -> None:
    import os
    import subprocess

    original = subprocess.Popen.__init__

    def init(self, args, *more, **kwargs):
        argv = [args] if isinstance(args, (str, bytes, os.PathLike)) else list(args)
        words = os.fsdecode(argv[0]).split() if argv else []
        prog = os.path.basename(words[0]) if words else ""
        if (prog in COMPILERS or prog.endswith(("-gcc", "-cc"))) and _building_pythonfmu[0]:
            # the binary layer of a pythonfmu FMU (fmus/build.py install_shim): part of
            # building that FMU, which is what the mark says
            _note(("integration",), "builds a pythonfmu FMU")
        elif prog in COMPILERS or prog.endswith(("-gcc", "-cc")):
            _note(("native",), f"runs the C compiler {prog}")
        else:
            _note(ANY, f"runs a subprocess ({prog})")
        original(self, args, *more, **kwargs)
    subprocess.Popen.__init__ = init


def pytest_configure(config: pytest.Config) -> None:
    """Watch what needs a mark (``WATCHED``): a subprocess (``integration``, or ``native`` for a
    compiled C program), the C compiler or the compiled twins' library (``native``), a new
    process (``cluster``: a Dask LocalCluster starts its workers so), a pythonfmu FMU built or
    any FMU loaded through fmpy (``integration``; ``native`` for the C twins'). A test that does
    one without the mark fails at its teardown."""
    _watch_popen()
    _watch_shim()
    for watched in WATCHED:
        _watch(*watched)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem):
    _current[0] = item
    yield
    _current[0] = None


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    """A test that uses a fixture of ``FIXTURE_MARKS`` without its mark fails before the
    fixture is set up."""
    marks = {m.name for m in item.iter_markers()}
    missing = [f"uses {f} (mark: {m})" for f, m in FIXTURE_MARKS.items()
               if f in getattr(item, "fixturenames", ()) and m not in marks]
    if missing:
        pytest.fail(f"{item.nodeid} without its mark: " + "; ".join(missing), pytrace=False)


@pytest.fixture(autouse=True)
def _marks_follow_what_the_test_does(request: pytest.FixtureRequest):
    """Fails a test that does what ``WATCHED`` lists (in its own code or in a fixture set up
    for it) without the mark that says so."""
    yield
    done = _done.pop(request.node.nodeid, set())
    if done:
        pytest.fail(f"{request.node.nodeid} without its mark: " + "; ".join(sorted(done)),
                    pytrace=False)
