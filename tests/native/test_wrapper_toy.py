"""The generic wrapper over a toy model (tests/native/toy.c): the paths the project's twins do
not exercise, a tunable parameter (checked on a scratch copy, the live state untouched), a
model that refuses a tunable value, direct feedthrough, a failing step and the rollback out of
the error state with fmi2SetFMUstate."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from native_helpers import NativeInstance

pytestmark = pytest.mark.native

HERE = Path(__file__).resolve().parent
K, C, U, Y, X, MODE, FLAG = range(7)


@pytest.fixture(scope="module")
def toy_dir(tmp_path_factory) -> Path:
    from quadsim.fmus.native import NATIVE_SRC, fmi_headers

    root = tmp_path_factory.mktemp("toy")
    lib = root / "binaries" / "linux64" / "Toy.so"
    lib.parent.mkdir(parents=True)
    cc = shutil.which("cc") or shutil.which("gcc")
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
           "-I", str(NATIVE_SRC), "-I", str(fmi_headers()), str(NATIVE_SRC / "fmi2_wrapper.c"),
           str(HERE / "toy.c"), "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return root


@pytest.fixture
def toy(toy_dir):
    inst = NativeInstance(None, toy_dir, "toy", guid="toy-guid", identifier="Toy")
    yield inst
    inst.close()


def _start(toy, **params):
    f = toy.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    for vr, value in params.items():
        f.setReal([{"k": K, "c": C}[vr]], [value])
    f.exitInitializationMode()


def _error(toy, call, *args):
    before = len(toy.messages)
    with pytest.raises(FMICallException) as info:
        call(*args)
    assert info.value.status == 3
    return toy.messages[before:][-1][2]


def test_tunable_parameter_changes_the_outputs_at_once(toy):
    f = toy.fmu
    _start(toy)
    f.setReal([U], [3.0])
    assert f.getReal([Y]) == [2.0 * 3.0]  # feedthrough, before any step
    f.doStep(0.0, 0.5)
    x = f.getReal([X])[0]
    assert x == 0.0 + 0.5 * (1.0 * (3.0 - 0.0))
    f.setReal([K], [4.0])  # tunable: accepted in stepComplete, the state kept
    assert f.getReal([X, Y]) == [x, 4.0 * 3.0 + x]
    f.doStep(0.5, 0.5)
    assert f.getReal([X])[0] == x + 0.5 * (3.0 - x)


def test_refused_tunable_value_leaves_the_state_alone(toy):
    f = toy.fmu
    _start(toy)
    f.setReal([U], [1.0])
    f.doStep(0.0, 0.25)
    before = f.getReal([K, C, U, Y, X])
    text = _error(toy, f.setReal, [K], [500.0])
    assert text == "toy: fmi2SetReal: parameter k = 500 must be <= 100"  # the model's check
    assert f.getReal([K, C, U, Y, X]) == before  # nothing stored, initialize ran on a copy
    f.reset()
    _start(toy)
    assert _error(toy, f.setReal, [K], [-1.0]) == \
        "toy: fmi2SetReal: parameter k = -1.0 must be > 0"  # the generic check
    f.reset()
    _start(toy)
    assert "parameter c is fixed" in _error(toy, f.setReal, [C], [2.0])


def test_model_refusal_at_initialisation_and_choices(toy):
    f = toy.fmu
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setReal([K], [101.0])
    assert _error(toy, f.exitInitializationMode) == "toy: parameter k = 101 must be <= 100"
    f.reset()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setInteger([MODE], [5])
    assert _error(toy, f.exitInitializationMode) == \
        "toy: parameter mode = 5 is not one of 0 (off), 1 (on)"
    f.reset()
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.setInteger([MODE], [1])
    f.setBoolean([FLAG], [True])
    f.exitInitializationMode()
    assert f.getReal([Y]) == [1000.0]
    assert f.getBoolean([FLAG]) == [True]


def test_failed_step_then_rollback(toy):
    f = toy.fmu
    _start(toy)
    f.setReal([U], [2.0])
    f.doStep(0.0, 0.1)
    saved = f.getFMUstate()
    x = f.getReal([X])
    f.setReal([U], [1e7])
    text = _error(toy, f.doStep, 0.1, 0.1)
    assert text == "toy: doStep(t=0.1, h=0.1) failed: input u = 1e+07 is out of range"
    assert "state error" in _error(toy, f.doStep, 0.1, 0.1)
    assert f.getReal([X]) == x  # inspecting is allowed in the error state
    f.setFMUstate(saved)  # the rollback leaves the error state
    f.doStep(0.1, 0.1)
    assert f.getReal([X]) == [x[0] + 0.1 * (2.0 - x[0])]
    f.freeFMUstate(saved)
