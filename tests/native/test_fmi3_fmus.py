"""The FMI 3.0 native FMUs (quadsim.fmus.native3) against their FMI 2.0 twins: each passes
fmpy's validation (schema, variable names, ModelStructure, buildDescription.xml), declares the
FMI 2.0 twin's variables with the same names, value references, units and ranges, and,
simulated alone by fmpy.simulate_fmu for 1 s, gives every output bit for bit as the FMI 2.0
FMU does, with the inputs held at their start values and with every input changing."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from native_helpers import twin_names

from quadsim.components.catalogue import model_class

pytestmark = [pytest.mark.integration, pytest.mark.native]

NAMES = twin_names()
#: FMI 2.0 type -> FMI 3.0 type
TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String",
         "Enumeration": "Enumeration"}
#: a typical magnitude of an input of each unit (the inputs' signals are these times a ramp)
SCALE = {"rad/s": 300.0, "V": 11.0, "m": -1.0, "rad": 0.05, "m/s": 1.0, "m/s2": 0.5,
         "1": 0.3, "A": 2.0, "N": 5.0, "N.m": 0.01}


@pytest.mark.parametrize("name", NAMES)
def test_validation_clean(native3_fmus, name):
    fmu, _ = native3_fmus[name]
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu), validate=True)
    assert md.fmiVersion == "3.0"
    assert md.guid.startswith("{") and md.guid.endswith("}")
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate  # fmpy's FMI 2.0 spelling
    assert cs.canHandleVariableCommunicationStepSize
    (config,) = md.buildConfigurations
    assert config.modelIdentifier == name
    assert {"fmi3_wrapper.c", "qs_fmu_glue.c", f"{name.lower()}.c"} <= set(
        config.sourceFileSets[0].sourceFiles)


@pytest.mark.parametrize("name", NAMES)
def test_same_variables_as_the_fmi2_twin(native_fmus, native3_fmus, name):
    md2 = read_model_description(str(native_fmus[name][0]))
    md3 = read_model_description(str(native3_fmus[name][0]))
    v3 = {v.name: v for v in md3.modelVariables}
    (time,) = [v for v in md3.modelVariables if v.causality == "independent"]
    assert (time.name, time.type, time.valueReference) == ("time", "Float64",
                                                           len(md2.modelVariables))
    assert len(md3.modelVariables) == len(md2.modelVariables) + 1
    for a in md2.modelVariables:
        b = v3[a.name]
        assert b.type == TYPES[a.type], a.name
        for attr in ("valueReference", "description", "causality", "variability", "initial",
                     "unit", "displayUnit", "min", "max"):
            assert getattr(b, attr) == getattr(a, attr), (a.name, attr)
        if a.start is not None:
            assert str(b.start).lower() == str(a.start).lower(), a.name
        if a.type == "Enumeration":
            assert [i.name for i in b.declaredType.items] == [
                i.name for i in a.declaredType.items]
    units2 = {u.name: [(d.name, d.factor) for d in u.displayUnits] for u in md2.unitDefinitions}
    units3 = {u.name: [(d.name, d.factor) for d in u.displayUnits] for u in md3.unitDefinitions}
    assert units3 == {**units2, "s": units2.get("s", [])}  # the unit of time added if missing
    deps2 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md2.outputs}
    deps3 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md3.outputs}
    assert deps3 == deps2
    assert sorted(u.variable.name for u in md3.initialUnknowns) == sorted(
        u.variable.name for u in md2.initialUnknowns)
    e2, e3 = md2.defaultExperiment, md3.defaultExperiment
    assert (e3.startTime, e3.stopTime, e3.stepSize) == (e2.startTime, e2.stopTime, e2.stepSize)


def _input_signal(md) -> np.ndarray | None:
    """Every input of ``md`` changing over the second: ramps, a step at 0.4 s and 0.7 s (so
    the step size varies at the input events), around each unit's typical magnitude."""
    inputs = [v for v in md.modelVariables if v.causality == "input"]
    if not inputs:
        return None
    t = np.array([0.0, 0.25, 0.4, 0.4, 0.7, 0.7, 1.0])
    shape = np.array([0.0, 0.5, 0.8, 0.2, 0.6, 1.0, 0.9])
    dtype = [("time", np.float64)] + [(v.name, np.float64) for v in inputs]
    signal = np.zeros(len(t), dtype=dtype)
    signal["time"] = t
    for k, v in enumerate(inputs):
        base = float(v.start or 0.0)
        signal[v.name] = base + SCALE.get(v.unit, 0.1) * shape * (1.0 + 0.1 * k)
    return signal


def _simulate(fmu, outputs, signal):
    return simulate_fmu(str(fmu), stop_time=1.0, output_interval=1e-3, output=outputs,
                        input=signal)


#: (FMU, inputs changing): every FMU with its inputs held, and those that have inputs with
#: them changing (Pilot and Wind have none)
CASES = [(n, False) for n in NAMES] + [(n, True) for n in NAMES if model_class(n).inputs]


@pytest.mark.parametrize("name, changing", CASES,
                         ids=[f"{n}-{'inputs changing' if c else 'inputs held'}" for n, c in CASES])
def test_simulation_equals_the_fmi2_twin(native_fmus, native3_fmus, name, changing):
    md2 = read_model_description(str(native_fmus[name][0]))
    outputs = [v.name for v in md2.modelVariables if v.causality == "output"]
    signal = _input_signal(md2) if changing else None
    assert (signal is not None) == changing, f"{name}: inputs as the catalogue declares them"
    r2 = _simulate(native_fmus[name][0], outputs, signal)
    r3 = _simulate(native3_fmus[name][0], outputs, signal)
    assert len(r2) == len(r3) > 1000 - 1
    assert r3["time"].tobytes() == r2["time"].tobytes()
    for column in outputs:
        a, b = np.asarray(r2[column], dtype=float), np.asarray(r3[column], dtype=float)
        assert b.tobytes() == a.tobytes(), f"{name}.{column} differs"
    if changing:  # the inputs reached the model
        held = _simulate(native3_fmus[name][0], outputs, None)
        assert any(held[c].tobytes() != r3[c].tobytes() for c in outputs)


def test_sources_compile_from_the_build_description(native3_fmus, tmp_path):
    """What an importer on another platform does: compile the buildDescription's source files
    with its include directories and libraries; the binary simulates as the shipped one."""
    import shutil
    import subprocess

    from fmpy.model_description import read_build_description

    fmu, unzipped = native3_fmus["Motor"]
    (config,) = read_build_description(str(fmu))
    (files,) = config.sourceFileSets
    assert files.language == "C99"
    copy = shutil.copytree(unzipped, tmp_path / "Motor")
    src = copy / "sources"
    so = next((copy / "binaries").glob("*/Motor.so"))
    so.unlink()
    cc = shutil.which("cc") or shutil.which("gcc")
    cmd = [cc, "-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
           *[f"-I{src / d}" for d in files.includeDirectories],
           *[str(src / f) for f in files.sourceFiles], "-o", str(so), "-lm"]
    proc = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    md = read_model_description(str(fmu))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    signal = _input_signal(md)
    shipped = _simulate(fmu, outputs, signal)
    rebuilt = simulate_fmu(str(copy), stop_time=1.0, output_interval=1e-3, output=outputs,
                           input=signal)
    for column in outputs:
        assert rebuilt[column].tobytes() == shipped[column].tobytes(), column
