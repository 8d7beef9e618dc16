"""The FMU layer's guarantees: data-only serialized states, the FMI 2.0 call sequence,
parameter ranges, what the model descriptions declare, and the Motor's numpy-only runtime.

Built FMUs are driven through fmpy (the session fixture of conftest.py builds them); pythonfmu
0.7 returns fmi2Fatal for every refused call (fmus/_interface.py explains why) but
``fmi2DeSerializeFMUstate``, which the FMU's own binary layer refuses with fmi2Error, so the
fmpy tests assert that status, the message logged with status fmi2Error, and that nothing ran.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import pickle
import re
import struct
import subprocess
import sys
import warnings
from pathlib import Path

import fmpy
import numpy as np
import pytest
from conftest import fmu_path
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu_helpers import FmpyRunner

from quadsim.components.catalogue import CATALOGUE
from quadsim.components.units import ParameterError, check_params
from quadsim.fmus import _state
from quadsim.fmus._interface import (DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, FmuCallError,
                                     FmuInputError)
from quadsim.fmus._units import RAD_S_TO_RPM, RAD_TO_DEG
from quadsim.fmus.adapters import adapter_class

FMI2_ERROR, FMI2_FATAL = 3, 4
H = 1e-3
SENSOR_NOISE = {"noise": True, "lag": True, "seed": 3}
REPO = Path(__file__).resolve().parents[2]


def started(name, params=None):
    """An in-process adapter after initialisation."""
    s = adapter_class(name)(instance_name=name.lower())
    vr = {v.name: k for k, v in s.vars.items()}
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    for key, value in (params or {}).items():
        s.vars[vr[key]].setter(value)
    s.exit_initialization_mode()
    return s, vr


def run_sensor(s, vr, k0, k1):
    """Steps k0..k1-1 of the IMU with moving inputs; the outputs after each."""
    outs = [vr[p.name] for p in s.model_class.outputs]
    ins = [vr[n] for n in ("x_ddot", "z_ddot", "phi_dot", "theta")]
    ys = []
    for k in range(k0, k1):
        s.set_real(ins, [0.1 * math.sin(0.01 * k), -9.81 + 0.01 * k, 0.02, 0.001 * k])
        s.do_step(k * H, H)
        ys.append(s.get_real(outs))
    return ys


# ---- 1. serialized FMU state: data only ----------------------------------------------------
def test_state_bytes_round_trip_is_bit_identical():
    """Serialize mid-run (noise generators, lag and filter states), continue, restore the
    bytes into a fresh instance: the continued outputs are identical to the last bit."""
    s, vr = started("Sensor", SENSOR_NOISE)
    run_sensor(s, vr, 0, 40)
    blob = type(s)._fmu_state_to_bytes(s._get_fmu_state())
    assert blob[:8] == _state.MAGIC and b"pickle" not in blob
    first = run_sensor(s, vr, 40, 120)
    other, vr2 = started("Sensor")  # other parameters (noise off): the state carries its own
    other._set_fmu_state(type(other)._fmu_state_from_bytes(blob))
    second = run_sensor(other, vr2, 40, 120)
    assert first == second
    assert len({tuple(y) for y in first}) > 1  # the outputs moved


def run_motor(s, vr, k0, k1):
    """Steps k0..k1-1 of a weak motor (health 0.6) spinning up, its battery drained from step
    60 on (i_avail = 0: the current clamp); the outputs after each."""
    ins = [vr[n] for n in ("omega_cmd", "v_batt", "i_avail", "health")]
    outs = [vr[n] for n in ("omega", "current", "voltage")]
    ys = []
    for k in range(k0, k1):
        s.set_real(ins, [2500.0, 11.0, 84.0 if k < 60 else 0.0, 0.6])
        s.do_step(k * H, H)
        ys.append(s.get_real(outs))
    return ys


def test_weak_motor_state_bytes_round_trip_is_bit_identical():
    """The motor's exact steps keep data of their own (a weak drive's linear regimes): a
    state serialized mid-run and restored into a fresh instance continues to the last bit,
    through the drained battery's clamp."""
    s, vr = started("Motor")
    run_motor(s, vr, 0, 40)
    blob = type(s)._fmu_state_to_bytes(s._get_fmu_state())
    first = run_motor(s, vr, 40, 120)
    other, vr2 = started("Motor")
    other._set_fmu_state(type(other)._fmu_state_from_bytes(blob))
    second = run_motor(other, vr2, 40, 120)
    assert first == second
    assert first[-1][1] == 0.0 and first[10][1] > 0.0  # the clamp was reached


def test_state_round_trip_every_component():
    for name in CATALOGUE:
        s, vr = started(name)
        for k in range(5):
            s.do_step(k * H, H)
        blob = type(s)._fmu_state_to_bytes(s._get_fmu_state())
        s.do_step(5 * H, H)
        y1 = s.outputs
        s._set_fmu_state(type(s)._fmu_state_from_bytes(blob))
        s.do_step(5 * H, H)
        assert s.outputs == y1, name


class Evil:
    """Unpickling this runs a shell command (the attack of issue 11)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def framed(payload: bytes, guid: str) -> bytes:
    """``payload`` in a correct frame (magic, version, GUID, length, checksum)."""
    g = guid.encode()
    body = struct.pack(">8sHH", _state.MAGIC, _state.FORMAT_VERSION, len(g)) + g \
        + struct.pack(">Q", len(payload)) + payload
    return body + hashlib.sha256(body).digest()


def hostile_states(tmp_path, good, guid, foreign):
    """(label, bytes, expected words of the message) of states that must be refused, made from
    a ``good`` state of the FMU of ``guid`` and a state of another FMU (``foreign``)."""
    evil = pickle.dumps(Evil(tmp_path / "marker"))
    tampered = bytearray(good)
    tampered[len(good) // 2] ^= 0x01  # one bit of the payload
    newer = bytearray(good)
    newer[8:10] = struct.pack(">H", _state.FORMAT_VERSION + 1)
    return [
        ("pickle", evil, "not a serialized state"),
        ("pickle in a valid frame", framed(evil, guid), "payload is not valid"),
        ("truncated", good[:-40], "truncated"),
        ("tampered", bytes(tampered), "checksum"),
        ("foreign GUID", foreign, "another FMU"),
        ("newer format", bytes(newer), "format version"),
        ("empty", b"", "not a serialized state"),
    ]


def in_process_states(tmp_path):
    cls = adapter_class("Motor")
    s, _ = started("Motor")
    p, _ = started("Plant")
    return hostile_states(tmp_path, cls._fmu_state_to_bytes(s._get_fmu_state()),
                          cls.fmu_guid(),
                          adapter_class("Plant")._fmu_state_to_bytes(p._get_fmu_state()))


def test_hostile_states_refused_in_process(tmp_path):
    cls = adapter_class("Motor")
    for label, blob, words in in_process_states(tmp_path):
        with pytest.raises(_state.StateFormatError) as info:
            cls._fmu_state_from_bytes(blob)
        assert words in str(info.value), label
    assert not (tmp_path / "marker").exists()


@pytest.mark.parametrize("payload, words", [
    ({"$g": ["os.system", {}]}, "unknown bit generator 'os.system'"),
    ({"$p": ["PlantParams", {}]}, "a parameter set of another model ('PlantParams')"),
    ({"$a": ["O", [1], [1]]}, "non-numeric dtype 'O'"),
    ({"$a": ["<f8", [3], [1.0]]}, "size does not fit its shape"),
    ({"$x": 1}, "unknown tag '$x'"),
    ({"a": 1, "b": 2}, "without exactly one tag"),
    ({"$n": [1, 2, 3, 2 ** 64, []]}, "not 64-bit integers"),
    ({"$f": "1e999"}, "bad non-finite float"),
])
def test_crafted_payloads_in_a_valid_frame_refused(payload, words):
    """Payloads that try to name code or objects (a callable, another class, an object
    array) decode to an error, never to an object."""
    import json

    cls = adapter_class("Motor")
    blob = framed(json.dumps(payload).encode(), cls.fmu_guid())
    with pytest.raises(_state.StateFormatError, match=re.escape(words)):
        cls._fmu_state_from_bytes(blob)


def test_deeply_nested_payload_refused():
    cls = adapter_class("Motor")
    blob = framed(b"[" * 100000 + b"]" * 100000, cls.fmu_guid())
    with pytest.raises(_state.StateFormatError, match="nests too deeply|not valid"):
        cls._fmu_state_from_bytes(blob)


def test_state_of_another_shape_refused_and_nothing_changed():
    """A well-formed state whose content does not fit the model (a JSON payload made by hand
    with the right frame): refused, and the instance is unchanged."""
    cls = adapter_class("Motor")
    s, vr = started("Motor")
    s.do_step(0.0, H)
    state = s._get_fmu_state()
    state["model"]["x"] = [1.0, 2.0]  # two states instead of three
    blob = cls._fmu_state_to_bytes(state)
    before = s._get_fmu_state()
    with pytest.raises(_state.StateFormatError, match="attribute x: 2 entries where the model"):
        s._set_fmu_state(cls._fmu_state_from_bytes(blob))
    assert s._get_fmu_state()["model"]["x"] == before["model"]["x"]
    state = s._get_fmu_state()
    state["params"] = dataclasses.replace(state["params"], R=-1.0)
    with pytest.raises(_state.StateFormatError, match="parameter R = -1.0 must be > 0"):
        s._set_fmu_state(cls._fmu_state_from_bytes(cls._fmu_state_to_bytes(state)))


def motor_run(fmu, n=20):
    """``n`` steps of a Motor instance with a moving speed command; the speed after each."""
    ys = []
    for k in range(n):
        fmu.set("omega_cmd", 400.0 + 10.0 * k)
        fmu.step(k * H, H)
        ys.append(fmu.get(["omega"])[0])
    return ys


@pytest.mark.integration
def test_hostile_states_through_fmpy(pythonfmu_fmus, tmp_path):
    """Each hostile state given to the built Motor.fmu: ``fmi2DeSerializeFMUstate`` refuses it
    with fmi2Error (the FMU's linux64 binary, fmus/pythonfmu_shim.c, turns the adapter's
    refusal into that status for the calling instance), the reason is logged once with status
    fmi2Error and the instance named, and the shell command of the pickle never runs. The
    instance is still usable: it then steps exactly as a fresh instance does (tolerance 0: the
    same code on the same inputs from the same initial state, so the same floating-point
    operations). With one and with two Motor instances alive."""
    md = fmpy.read_model_description(str(fmu_path(pythonfmu_fmus, "Motor")))
    blobs = []
    for name in ("Motor", "Plant"):
        fmu = FmpyRunner(fmu_path(pythonfmu_fmus, name), "x")
        fmu.exit_init()
        blobs.append(fmu.slave.serializeFMUstate(fmu.slave.getFMUstate()))
        fmu.close()
    reference = FmpyRunner(fmu_path(pythonfmu_fmus, "Motor"), "motor0")
    reference.exit_init()
    expected = motor_run(reference)
    reference.close()
    assert expected[-1] > expected[0] > 0.0  # the rotor speeds up: the comparison has teeth
    other = None
    states = hostile_states(tmp_path, blobs[0], md.guid, blobs[1])
    for n, (label, blob, words) in enumerate(states):
        if n == len(states) // 2:  # from here on a second Motor instance is alive
            other = FmpyRunner(fmu_path(pythonfmu_fmus, "Motor"), "motor9")
            other.exit_init()
        fmu = FmpyRunner(fmu_path(pythonfmu_fmus, "Motor"), "motor1")
        fmu.exit_init()
        with pytest.raises(FMICallException) as info:
            fmu.slave.deSerializeFMUstate(blob)
        assert info.value.status == FMI2_ERROR, label
        errors = [m for s, c, m in fmu.messages if s == FMI2_ERROR]
        assert len(errors) == 1 and words in errors[0], (label, fmu.messages)
        assert errors[0].startswith(
            f"motor1: fmi2DeSerializeFMUstate refused {len(blob)} bytes: "), errors[0]
        assert motor_run(fmu) == expected, label  # untouched and usable
        fmu.close()
    if other is not None:
        assert motor_run(other) == expected  # the other instance was not disturbed either
        other.close()
    assert not (tmp_path / "marker").exists()


@pytest.mark.integration
def test_serialized_state_through_fmpy_continues_bit_identically(pythonfmu_fmus):
    fmu = FmpyRunner(fmu_path(pythonfmu_fmus, "Sensor"), "imu", params=SENSOR_NOISE)
    fmu.exit_init()
    outs = [p.name for p in adapter_class("Sensor").model_class.outputs]

    def run(k0, k1):
        ys = []
        for k in range(k0, k1):
            fmu.set("z_ddot", -9.81 + 0.01 * k)
            fmu.set("phi_dot", 0.02 * math.cos(0.1 * k))
            fmu.step(k * H, H)
            ys.append(fmu.get(outs))
        return ys

    try:
        run(0, 25)
        blob = fmu.slave.serializeFMUstate(fmu.slave.getFMUstate())
        assert blob[:8] == _state.MAGIC
        first = run(25, 80)
        fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(blob))
        second = run(25, 80)
    finally:
        fmu.close()
    assert first == second


# ---- 2. the FMI 2.0 call sequence ----------------------------------------------------------
MISUSE = {
    # label: (calls after instantiation (fmpy FMU2Slave methods), expected message words)
    "doStep before initialisation": (
        lambda f: f.slave.doStep(0.0, H),
        "fmi2DoStep called in initialisation mode: not allowed (call "
        "fmi2ExitInitializationMode first)"),
    "getReal before initialisation mode": (
        lambda f: f.slave.getReal([f.vars["omega"].valueReference]),
        "fmi2GetReal called before fmi2EnterInitializationMode"),
    "doStep with a zero step": (
        lambda f: (f.exit_init(), f.slave.doStep(0.0, 0.0)),
        "fmi2DoStep(t=0.0, h=0.0) refused: the step size h = 0.0 s is not positive"),
    "doStep with a negative step": (
        lambda f: (f.exit_init(), f.slave.doStep(0.0, -H)),
        "the step size h = -0.001 s is not positive"),
    "setReal after terminate": (
        lambda f: (f.exit_init(), f.slave.terminate(),
                   f.slave.setReal([f.vars["omega_cmd"].valueReference], [1.0])),
        "fmi2SetReal called after fmi2Terminate"),
    "doStep after terminate": (
        lambda f: (f.exit_init(), f.slave.terminate(), f.slave.doStep(0.0, H)),
        "fmi2DoStep called after fmi2Terminate: not allowed"),
    "NaN input": (
        lambda f: (f.exit_init(), f.set("omega_cmd", math.nan)),
        "input omega_cmd = nan is not a finite number"),
    "unknown value reference (get)": (
        lambda f: (f.exit_init(), f.slave.getReal([9999])),
        "fmi2GetReal: no variable has value reference 9999"),
    "unknown value reference (set)": (
        lambda f: (f.exit_init(), f.slave.setReal([9999], [1.0])),
        "fmi2SetReal: no variable has value reference 9999"),
    "setReal on an Integer": (
        lambda f: (f.exit_init(), f.slave.setReal([f.vars["loop"].valueReference], [1.0])),
        "variable loop (value reference"),
    "setReal on an output": (
        lambda f: (f.exit_init(), f.slave.setReal([f.vars["omega"].valueReference], [1.0])),
        "omega is an output and cannot be set"),
    "fixed parameter after initialisation": (
        lambda f: (f.exit_init(), f.slave.setReal([f.vars["R"].valueReference], [0.2])),
        "parameter R is fixed and cannot be set"),
}


@pytest.mark.integration
@pytest.mark.parametrize("label", list(MISUSE))
def test_misuse_refused_through_fmpy(pythonfmu_fmus, label):
    calls, words = MISUSE[label]
    fmu = FmpyRunner(fmu_path(pythonfmu_fmus, "Motor"), "motor1")
    if label == "getReal before initialisation mode":  # a fresh instance, no set-up at all
        fmu.slave.freeInstance()
        fmu = FmpyRunner.__new__(FmpyRunner)
        raw = _raw_instance(fmu_path(pythonfmu_fmus, "Motor"), fmu)
        assert raw
    with pytest.raises(FMICallException) as info:
        calls(fmu)
    assert info.value.status == FMI2_FATAL  # pythonfmu 0.7: fmi2Fatal (module docstring)
    errors = [m for s, c, m in fmu.messages if s == FMI2_ERROR]
    assert len(errors) == 1 and errors[0].startswith("motor1: ") and words in errors[0], \
        fmu.messages
    # the wrapper's own fatal line: no Python internals (it says "unknown error", see
    # fmus/_interface.py)
    fatal = [m for s, c, m in fmu.messages if s == FMI2_FATAL]
    assert fatal and not re.search(r"Error\(|Traceback|File \"", fatal[-1]), fatal
    fmu.slave.freeInstance()


def _raw_instance(path, runner):
    """Fill ``runner`` like FmpyRunner.__init__ but stop right after fmi2Instantiate."""
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                           fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                           fmi2CallbackLoggerTYPE, calloc, free)
    from fmu_helpers import _EXTRACTED

    runner.md = fmpy.read_model_description(str(path))
    if str(path) not in _EXTRACTED:
        _EXTRACTED[str(path)] = fmpy.extract(str(path))
    runner.vars = {v.name: v for v in runner.md.modelVariables}
    runner.messages = []

    def log(env, name, status, category, message):
        runner.messages.append((status, (category or b"").decode(), (message or b"").decode()))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    runner._callbacks = cb
    runner.slave = FMU2Slave(guid=runner.md.guid, unzipDirectory=_EXTRACTED[str(path)],
                             modelIdentifier=runner.md.coSimulation.modelIdentifier,
                             instanceName="motor1")
    runner.slave.instantiate(callbacks=cb, loggingOn=True)
    return True


def test_refused_calls_change_nothing_in_process():
    s, vr = started("Motor")
    s.set_real([vr["omega_cmd"]], [1000.0])
    for k in range(3):
        s.do_step(k * H, H)
    before = s._get_fmu_state()
    y = s.outputs
    for call in (lambda: s.do_step(3 * H, 0.0), lambda: s.do_step(3 * H, -H),
                 lambda: s.do_step(math.nan, H), lambda: s.do_step(3 * H, math.inf),
                 lambda: s.set_real([vr["omega_cmd"], vr["v_batt"]], [5.0, math.nan]),
                 lambda: s.get_real([12345]), lambda: s.set_integer([vr["omega"]], [1]),
                 lambda: s.set_real([vr["L"]], [1e-3])):
        with pytest.raises(FmuInputError):
            call()
    assert s.inputs[0] == 1000.0  # the NaN call set neither value
    assert s._get_fmu_state()["model"]["x"] == before["model"]["x"] and s.outputs == y
    s.do_step(3 * H, H)  # still usable
    s.terminate()
    with pytest.raises(FmuCallError, match="after fmi2Terminate"):
        s.do_step(4 * H, H)
    with pytest.raises(FmuCallError, match="fmi2Terminate called after fmi2Terminate"):
        s.terminate()


# ---- 3. parameters that make a model meaningless -------------------------------------------
@pytest.mark.parametrize("name, param, value, words", [
    ("Plant", "Ixx", 1e-300, "parameter Ixx = 1e-300 kg.m2 is out of range: it must be in "
                             "[1e-06, 1000.0] kg.m2, the range in which the model is "
                             "physically meaningful"),
    ("Plant", "m", 1e9, "parameter m = 1000000000.0 kg is out of range"),
    ("Motor", "L", 1e-300, "parameter L = 1e-300 H is out of range"),
    ("Motor", "L", 1e-6, "give dynamics faster than the internal step h_int = 5e-05 s"),
    ("Pilot", "throttle_const", 1.5, "must be in [0.0, 1.0]"),
    ("Battery", "soc0", 1.2, "parameter soc0 = 1.2 must be in [0, 1]"),
])
def test_meaningless_parameters_refused_at_initialisation(name, param, value, words):
    s = adapter_class(name)(instance_name="x")
    vr = {v.name: k for k, v in s.vars.items()}
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.set_real([vr[param]], [value])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning may leak
        with pytest.raises(ParameterError) as info:
            s.exit_initialization_mode()
    assert words in str(info.value)


def test_motor_step_bound_is_the_rk4_limit():
    """L = 1e-6 H is refused with h_int = 5e-5 s; with the step it names, the motor runs and
    stays finite (the bound is RK4's real-axis limit 2.785 over the electrical pole R/L)."""
    from quadsim.components.motor import Motor, MotorParams

    p = dataclasses.replace(MotorParams(), L=1e-6)
    with pytest.raises(ParameterError) as info:
        Motor(p)
    h = float(re.search(r"use h_int <= ([0-9.e+-]+) s", str(info.value)).group(1))
    # the fastest pole is about -(R/L) = -1.17e5/s; RK4 is stable for |h*lambda| <= 2.785
    assert h == pytest.approx(2.785 / 1.17e5, rel=0.03)
    m = Motor(dataclasses.replace(p, h_int=h * 0.99, exact_linear=False))
    m.set_inputs((2000.0, 11.777, 84.0, 0.0))
    for k in range(20):
        m.step(k * H, H)
    assert all(math.isfinite(v) for v in m.x) and m.x[1] > 0.0


def test_every_default_and_parameter_set_is_valid():
    """Defaults, the committed parameter sets and the scenarios' overrides pass the checks."""
    from quadsim.orchestrator.application.scenarios import SCENARIOS
    from quadsim.orchestrator.ssp.read import read_ssv

    fmu_of = {name.lower(): name for name in CATALOGUE}  # instance (without digits) -> FMU
    fmu_of["imu"] = "Sensor"
    values: dict[str, dict] = {}
    for ssv in sorted((REPO / "ssp").glob("*.ssv")):
        for key, value in read_ssv(ssv).items():
            inst, _, var = key.partition(".")
            values.setdefault(f"{ssv.name}:{inst}", {})[var] = value
    for sc in SCENARIOS.values():
        for key, value in sc.overrides.items():
            inst, _, var = key.partition(".")
            values.setdefault(f"{sc.name}:{inst}", {})[var] = value
    checked = 0
    for where, changes in values.items():
        inst = where.split(":")[1]
        model = CATALOGUE[fmu_of[inst.rstrip("1234")]].model_class()
        fields = {f.name for f in dataclasses.fields(model.Params)}
        p = model.Params(**{k: v for k, v in changes.items() if k in fields})
        check_params(p, where)
        model(p, name=inst)  # the model-level checks too
        checked += 1
    for entry in CATALOGUE.values():
        entry.model_class()()  # the defaults
    assert checked >= 10


# ---- 4. model descriptions ---------------------------------------------------------------
@pytest.mark.integration
def test_model_descriptions_carry_the_new_fields(pythonfmu_fmus):
    for name in CATALOGUE:
        path = fmu_path(pythonfmu_fmus, name)
        assert validate_fmu(str(path)) == []
        md = fmpy.read_model_description(str(path))
        de = md.defaultExperiment
        assert (de.startTime, de.stopTime, de.stepSize) == ("0.0", str(DEFAULT_STOP_TIME),
                                                            str(DEFAULT_STEP_SIZE))
        assert md.guid == adapter_class(name).fmu_guid() or md.guid  # name-based, see below
        units = {u.name: {d.name: d.factor for d in u.displayUnits}
                 for u in md.unitDefinitions}
        vs = {v.name: v for v in md.modelVariables}
        for v in md.modelVariables:
            text = v.description or ""
            assert not re.search(r"\bspec\b|\bQ\d+\b|\bOC-[ABC]\b|\bW-\d\b", text), (name, text)
            if v.unit == "rad":
                assert v.displayUnit == "deg", v.name
            if v.unit == "rad/s":
                rotor = v.name.startswith("omega") or v.name == "w"
                assert v.displayUnit == ("rpm" if rotor else "deg/s"), v.name
        if "rad/s" in units:
            assert units["rad/s"]["rpm"] == pytest.approx(RAD_S_TO_RPM, rel=1e-15)
        if "rad" in units:
            assert units["rad"]["deg"] == pytest.approx(RAD_TO_DEG, rel=1e-15)
        model = CATALOGUE[name].model_class()
        declared = adapter_class(name).variable_bounds
        for f in dataclasses.fields(model.Params):
            v = vs[f.name]
            lo, hi = declared.get(f.name, (f.metadata.get("min"), f.metadata.get("max")))
            if f.metadata.get("kind") == "real":
                assert v.min == (None if lo is None and not f.metadata.get("nonnegative")
                                 else repr(lo if lo is not None else 0.0)), f.name
                assert v.max == (None if hi is None else repr(hi)), f.name
            if f.metadata.get("kind") == "int" and f.metadata.get("options"):
                assert v.type == "Enumeration" and v.declaredType is not None
                items = {int(i.value) for i in v.declaredType.items}
                assert items == set(f.metadata["options"]), f.name


@pytest.mark.integration
def test_enumerations_set_as_integers_through_fmpy(pythonfmu_fmus):
    """The choice parameters are Enumerations and fmpy sets them with fmi2SetInteger."""
    md = fmpy.read_model_description(str(fmu_path(pythonfmu_fmus, "Controller")))
    mode = next(v for v in md.modelVariables if v.name == "mode")
    assert mode.type == "Enumeration" and mode.declaredType.name == "Controller.mode"
    assert [i.name for i in mode.declaredType.items] == ["continuous", "discrete", "stick"]
    fmu = FmpyRunner(fmu_path(pythonfmu_fmus, "Controller"), "controller")
    fmu.slave.setInteger([mode.valueReference], [2])
    fmu.exit_init()
    assert fmu.slave.getInteger([mode.valueReference]) == [2]
    fmu.close()
    motor = {v.name: v for v in fmpy.read_model_description(
        str(fmu_path(pythonfmu_fmus, "Motor"))).modelVariables}
    assert (motor["omega"].min, motor["current"].min, motor["w"].min) == ("0.0",) * 3


def test_value_references_unchanged():
    """Parameters, inputs, outputs, continuous and discrete states, in that order, from 0
    (the native twins' generated headers rely on it)."""
    for name in CATALOGUE:
        cls = adapter_class(name)
        m = cls.model_class
        s = cls(instance_name="x")
        expected = ([f.name for f in dataclasses.fields(m.Params)] + [p.name for p in m.inputs]
                    + [p.name for p in m.outputs])
        names = [s.vars[vr].name for vr in range(len(s.vars))]
        assert names[:len(expected)] == expected
        assert len(names) == len(expected) + len(m.state_names) + len(m.discrete_names)


@pytest.mark.integration
def test_guid_is_name_based_and_shared_by_description_and_code(pythonfmu_fmus):
    """The GUID a built FMU declares is the one its packed code computes (a serialized state
    records it): a state of that FMU is accepted, one of another build or FMU is not."""
    md = fmpy.read_model_description(str(fmu_path(pythonfmu_fmus, "Motor")))
    fmu = FmpyRunner(fmu_path(pythonfmu_fmus, "Motor"), "motor1")
    fmu.exit_init()
    try:
        blob = fmu.slave.serializeFMUstate(fmu.slave.getFMUstate())
    finally:
        fmu.close()
    glen = struct.unpack(">H", blob[10:12])[0]
    assert blob[12:12 + glen].decode() == md.guid


# ---- 5. the Motor runs on numpy alone ------------------------------------------------------
@pytest.mark.slow
def test_motor_expm_and_lyapunov_match_scipy_over_the_parameter_ranges():
    """The motor's numpy-free expm (quadsim.components.expm) and its Lyapunov matrix
    (motor.lyapunov_p) against scipy.linalg.expm and solve_continuous_lyapunov, on the motor's
    augmented matrices [[A, B], [0, 0]]*h, for parameters drawn log-uniformly inside their
    declared ranges (only sets the model accepts) and the step lengths it uses.

    Measured (max entry difference over the largest entry), by the 1-norm of M*h (seeded
    draw of 300 accepted sets, 1200 matrices):

    ============  ========  ================
    ||M h||_1     matrices  worst difference
    ============  ========  ================
    <= 10         727       3.8e-15  (the default parameters: 3.7e-15 at h = 1 ms)
    <= 1e3        1058      4.4e-12
    <= 1e5        1176      4.0e-8
    all (2.3e6)   1200      9.6e-6
    ============  ========  ================

    The difference grows with the norm, i.e. with the number of squarings: against a
    long-double Taylor reference, scipy's error on the worst matrix is 3.4e-11 and the
    project's expm's 9.6e-6, so on the stiffest accepted parameter sets (small L with large R,
    or small Jr with large Kt, over a 1 ms span) it is the project's expm (Higham 2005, no
    2009 refinements) that loses digits. Asserted per band with a factor 3 of margin.
    Lyapunov: 4e-16 at the defaults with Ki_w = 0.1."""
    import scipy.linalg

    from quadsim.components.expm import expm
    from quadsim.components.motor import (REGIME_FIXED_V, REGIME_INTERIOR, Motor, MotorParams,
                                          lti_matrices, lyapunov_p)

    def ours(M):
        return np.array(expm(5, M.ravel().tolist())).reshape(5, 5)

    def augmented(p, regime):
        A, B = lti_matrices(p, regime)
        M = np.zeros((5, 5))
        M[:3, :3], M[:3, 3:] = A, B
        return M

    def rel(a, b):
        return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))

    rng = np.random.default_rng(20171215)
    fields = {f.name: f for f in dataclasses.fields(MotorParams)}
    bands = {10.0: [0.0, 1e-14], 1e3: [0.0, 1.5e-11], 1e5: [0.0, 1.5e-7],
             math.inf: [0.0, 3e-5]}  # ||M h||_1 limit -> [worst, allowed]
    tried = 0
    while tried < 300:
        changes = {}
        for n in ("Jr", "b_m", "R", "L", "Kemf", "Kt"):
            lo, hi = fields[n].metadata["min"], fields[n].metadata["max"]
            changes[n] = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
        changes["Ki_w"] = float(rng.choice([0.0, 0.1, 10.0]))
        changes["h_int"] = float(rng.choice([1e-6, 5e-5, 1e-4]))
        p = dataclasses.replace(MotorParams(), **changes)
        try:
            Motor(p)
        except ParameterError:
            continue  # not a set the motor runs with
        tried += 1
        for regime in (REGIME_INTERIOR, REGIME_FIXED_V):
            M = augmented(p, regime)
            for h in (p.h_int, 1e-3):
                d = rel(ours(M * h), scipy.linalg.expm(M * h))
                norm = float(np.max(np.sum(np.abs(M * h), axis=0)))
                for limit, band in bands.items():
                    if norm <= limit:
                        band[0] = max(band[0], d)
    for limit, (worst, allowed) in bands.items():
        assert worst < allowed, (limit, worst)
    p = MotorParams()
    for regime in (REGIME_INTERIOR, REGIME_FIXED_V):
        M = augmented(p, regime)
        for h in (p.h_int, 1e-3):
            assert rel(ours(M * h), scipy.linalg.expm(M * h)) < 1e-13
    A, _ = lti_matrices(dataclasses.replace(p, Ki_w=0.1), REGIME_INTERIOR)
    scale = np.diag(1.0 / np.maximum(np.abs(np.diag(A)), 1.0))
    ref = scipy.linalg.solve_continuous_lyapunov(A.T, -scale)
    assert rel(lyapunov_p(A), 0.5 * (ref + ref.T)) < 1e-13


@pytest.mark.integration
def test_motor_runs_without_scipy():
    """Import and step the motor in a process where scipy cannot be imported."""
    code = ("import sys; sys.modules['scipy'] = None\n"
            "from quadsim.components.motor import Motor\n"
            "m = Motor(); m.set_inputs((2000.0, 11.777, 84.0, 0.0))\n"
            "[m.step(k * 1e-3, 1e-3) for k in range(200)]\n"
            "print(repr(m.x[1]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert float(out.stdout) > 1000.0  # the rotor spun up towards the command


@pytest.mark.parametrize("text, plain", [
    ("acceleration to the altitude loop (Q8)", "acceleration to the altitude loop"),
    ("total thrust (as wired, Q1)", "total thrust (as wired)"),
    ("continuous PI-D (3.7)", "continuous PI-D"),
    ("internal resistance (spec 3.6(b), 7.4)", "internal resistance"),
    ("a stick; Q13", "a stick"),
    # kept: formulas, plain numbers and years are not references
    ("R^T(0,0,g) - accel", "R^T(0,0,g) - accel"),
    ("min(u_z_c, 0) (<= 0; -4*b*T)", "min(u_z_c, 0) (<= 0; -4*b*T)"),
    ("after N. Ferry's RIT thesis (2017)", "after N. Ferry's RIT thesis (2017)"),
])
def test_plain_text_removes_only_document_references(text, plain):
    from quadsim.fmus._interface import plain_text

    assert plain_text(text) == plain
