"""The native FMUs refuse a parameter outside its [min, max] where the Python FMU does, with the
Python FMU's words.

The ranges are declared once, in the ``Params`` field metadata (``units.si(min=, max=)``,
``units.choice(min=)``); ``units.check_params`` enforces them in Python, the model description
declares them, and the native build writes them into the glue (``qs_fmu_glue.c``) that the
generic wrapper checks. Here: the glue's tables equal the metadata and the built FMU's model
description; through fmpy, each real built native FMU stores a value out of range (fmi2SetReal
returns fmi2OK before and during initialisation, as the pythonfmu FMU's setter stores it) and
refuses it at fmi2ExitInitializationMode with fmi2Error and one logged message, the
ParameterError text of the Python FMU; a tunable parameter set out of range after
initialisation is refused by that fmi2SetReal, as the Python setter refuses it; the bounds
themselves are allowed (the ranges are inclusive); and ``quadsim run --native`` reports the
same as ``quadsim run --in-process`` (exit 1, the component, the parameter and its range).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from native_helpers import NativeInstance, python_refusal, twin_names
from quadsim.components.catalogue import CATALOGUE
from quadsim.components.units import ParameterError, range_text
from quadsim.fmus import native
from quadsim.fmus.adapters import adapter_class

pytestmark = pytest.mark.native

FMI2_ERROR = 3


def _field(fmu: str, name: str) -> dataclasses.Field:
    params = CATALOGUE[fmu].model_class().Params
    return next(f for f in dataclasses.fields(params) if f.name == name)


def _table(text: str, name: str) -> list[str]:
    """The entries of the glue's ``static const ... NAME[...] = { ... };`` table."""
    m = re.search(rf"{name}\[\w+\] = {{\n(.*?)\n}};", text, re.DOTALL)
    assert m, name
    return [e.strip() for e in m[1].split(",\n")]


def _c_value(entry: str) -> float:
    return {"INFINITY": math.inf, "-INFINITY": -math.inf}.get(entry) or float(entry)


@pytest.mark.parametrize("fmu", twin_names())
def test_glue_ranges_are_the_parameter_metadata(fmu, native_fmus):
    """Every parameter's range in the check tables (``<native>_data.h``, which the glue and
    the twin use) is its ``Params`` field's (min, max), exactly (the
    doubles written with repr, which strtod reads back to the same double), with the words of
    ``units.range_text``; a parameter without a range has none; and the built FMU's model
    description declares the same bounds."""
    text = native.data_header_text(fmu)  # the tables the glue and the twin check with
    lows, highs = _table(text, "MINIMUM"), _table(text, "MAXIMUM")
    texts = _table(text, "RANGE_TEXT")
    names = [v.name for v in native.variables(fmu)]
    causality = {v.name: v.causality for v in native.variables(fmu)}
    md = {v.name: v for v in read_model_description(str(native_fmus[fmu][0])).modelVariables}
    fields = {f.name: f for f in dataclasses.fields(CATALOGUE[fmu].model_class().Params)}
    n_ranges = 0
    for i, name in enumerate(names):
        f = fields.get(name) if causality[name] == "parameter" else None
        lo, hi = (None, None) if f is None else (f.metadata.get("min"), f.metadata.get("max"))
        if lo is None and hi is None:
            assert (lows[i], highs[i], texts[i]) == ("-INFINITY", "INFINITY", "NULL"), name
            continue
        n_ranges += 1
        assert _c_value(lows[i]) == (-math.inf if lo is None else lo), name
        assert _c_value(highs[i]) == (math.inf if hi is None else hi), name
        assert texts[i] == native._c_string(range_text(f)), name
        if lo is not None:
            assert float(md[name].min) == lo, name
        if hi is not None:
            assert float(md[name].max) == hi, name
    assert n_ranges > 0


# (FMU, parameter, value): below a minimum, above a maximum, a unitless range, an integer one
OUT_OF_RANGE = [
    ("Plant", "Ixx", 1e-300), ("Plant", "m", 2e4), ("Plant", "Jr", 1.5),
    ("Motor", "L", 1e-300), ("Battery", "R_b", 1e-9), ("Pilot", "throttle_const", 1.5),
    ("Sensor", "seed", -1), ("Controller", "Ts", 2.0), ("Wind", "turbulence_airspeed", 1e-3),
]


def _python_refusal(fmu: str, instance: str, params: dict) -> str:
    """The pythonfmu adapter's ParameterError text at fmi2ExitInitializationMode."""
    return python_refusal(fmu, instance, params)


@pytest.mark.parametrize("fmu, name, value", OUT_OF_RANGE)
def test_out_of_range_is_refused_at_exit_of_initialisation(fmu, name, value, native_fmus):
    """Set before and during initialisation, the value is stored (fmi2OK); the FMU refuses it
    at fmi2ExitInitializationMode with fmi2Error and one message, the Python FMU's, naming the
    instance, the variable, the value and the range; the instance is then in the error state
    (no step) until fmi2Reset."""
    path, unzipped = native_fmus[fmu]
    inst = NativeInstance(path, unzipped, fmu.lower())
    expected = f"{fmu.lower()}: parameter {name} = {value!r}{range_text(_field(fmu, name))}"
    try:
        inst.fmu.setupExperiment(startTime=0.0)
        inst.set(name, value)  # instantiated: stored, not checked yet
        inst.fmu.enterInitializationMode()
        inst.set(name, value)  # initialisation mode: the same
        with pytest.raises(FMICallException) as info:
            inst.fmu.exitInitializationMode()
        assert info.value.status == FMI2_ERROR
        assert inst.errors() == [expected]
        with pytest.raises(FMICallException):
            inst.step(0.0, 1e-3)
        inst.fmu.reset()
        inst.start({})  # the defaults lie inside every range
        inst.step(0.0, 1e-3)
    finally:
        inst.close()
    assert _python_refusal(fmu, fmu.lower(), {name: value}) == expected


def test_the_words_of_one_refusal():
    """The message in full, once (the others are built from ``units.range_text``)."""
    assert range_text(_field("Plant", "Ixx")) == (
        " kg.m2 is out of range: it must be in [1e-06, 1000.0] kg.m2, the range in which the "
        "model is physically meaningful")
    assert range_text(_field("Sensor", "seed")) == (
        " is out of range: it must be >= 0, the range in which the model is physically "
        "meaningful")


@pytest.mark.parametrize("fmu, name", [("Plant", "Ixx"), ("Plant", "m"), ("Wind",
                                                                         "turbulence_period")])
def test_the_bounds_are_allowed_and_the_next_doubles_are_not(fmu, name, native_fmus):
    """[min, max] is inclusive in both FMUs: the bound runs, the next double beyond it is
    refused (so the C comparison is the Python one, to the last bit)."""
    f = _field(fmu, name)
    path, unzipped = native_fmus[fmu]
    for bound, beyond in ((f.metadata["min"], -math.inf), (f.metadata["max"], math.inf)):
        if bound is None:
            continue
        inst = NativeInstance(path, unzipped, "bounds")
        try:
            inst.start({name: bound})
            inst.fmu.reset()
            outside = float(np.nextafter(bound, beyond))
            inst.fmu.setupExperiment(startTime=0.0)
            inst.fmu.enterInitializationMode()
            inst.set(name, outside)
            with pytest.raises(FMICallException):
                inst.fmu.exitInitializationMode()
            assert inst.errors() == [f"bounds: parameter {name} = {outside!r}{range_text(f)}"]
        finally:
            inst.close()
        assert _python_refusal(fmu, "bounds", {name: outside}) == inst.errors()[0]


def test_a_tunable_parameter_out_of_range_is_refused_when_set(native_fmus):
    """A controller gain (tunable) set above its maximum after initialisation: the Python
    setter raises the ParameterError there; the native fmi2SetReal returns fmi2Error with the
    same text (after the call's name), and a value inside the range is accepted."""
    path, unzipped = native_fmus["Controller"]
    f = _field("Controller", "Kp_z")
    value = f.metadata["max"] * 2
    expected = f"controller: parameter Kp_z = {value!r}{range_text(f)}"
    inst = NativeInstance(path, unzipped, "controller")
    try:
        inst.start({})
        inst.set("Kp_z", 5.0)
        with pytest.raises(FMICallException) as info:
            inst.set("Kp_z", value)
        assert info.value.status == FMI2_ERROR
        assert inst.errors() == [f"controller: fmi2SetReal: {expected[len('controller: '):]}"]
    finally:
        inst.close()
    py = adapter_class("Controller")(instance_name="controller")
    py.setup_experiment(0.0)
    py.enter_initialization_mode()
    py.exit_initialization_mode()
    vr = next(v.value_reference for v in py.vars.values() if v.name == "Kp_z")
    py.set_real([vr], [5.0])
    with pytest.raises(ParameterError) as err:
        py.set_real([vr], [value])
    assert str(err.value) == expected


def _cli(args: list[str], capsys) -> tuple[int, list[str]]:
    from quadsim.orchestrator.cli import main

    status = main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err and "RuntimeWarning" not in err, err
    return status, [line for line in err.splitlines() if line.startswith("quadsim:")]


def test_the_cli_says_the_same_on_every_path(native_fmus, tmp_path, capsys):
    """``quadsim run closed_loop --set motor1.L=1e-300``: the native FMUs (built by the
    session's fixture with build_native, what ``quadsim build --native`` runs) and the
    in-process models both stop at t = 0 before the first row, exit 1, and say it in one
    line naming motor1, the parameter, the value and the range, in the same words."""
    fmu_dir = native_fmus["Motor"][0].parent
    common = ["run", "closed_loop", "--stop-time", "0.1", "--set", "motor1.L=1e-300",
              "--no-plots"]
    why = f"motor1: parameter L = 1e-300{range_text(_field('Motor', 'L'))}"
    status_n, lines_n = _cli([*common, "--native", "--fmu-dir", str(fmu_dir), "--output",
                              str(tmp_path / "n" / "x.csv")], capsys)
    status_p, lines_p = _cli([*common, "--in-process", "--output",
                              str(tmp_path / "p" / "x.csv")], capsys)
    assert status_n == status_p == 1
    assert len(lines_n) == 1 and len(lines_p) == 1, (lines_n, lines_p)
    assert lines_n[0] == ("quadsim: error: component motor1 failed at t=0 s: Motor.fmu: "
                          f"fmi2ExitInitializationMode returned error: [error] {why}")
    assert lines_p[0] == ("quadsim: error: component motor1 failed at t=0 s: Motor: "
                          f"exit_initialization_mode raised ParameterError: {why}")  # once
    assert not (tmp_path / "n" / "x.csv").exists() and not (tmp_path / "p" / "x.csv").exists()
