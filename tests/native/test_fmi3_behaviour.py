"""The FMI 3.0 wrapper (components/native/fmi3/fmi3_wrapper.c) through fmpy's FMU3Slave: the
FMI 3.0 state machine, fmi3DoStep's out-arguments, the typed getters and setters with their
nValues checks, FMU state round trips in the FMI 2.0 twins' format, refused states, logging.

Every refusal must return fmi3Error (fmpy raises FMICallException with status 3) and log a
message through the importer's callback naming the call, the variable or the value."""

from __future__ import annotations

import ctypes
import struct

import numpy as np
import pytest
from fmi3_helpers import Native3Instance
from fmpy.fmi1 import FMICallException
from native_helpers import NativeInstance

pytestmark = pytest.mark.native

FMI3_ERROR = 3
HEADER = 104  # bytes before the variable array in a serialised state


@pytest.fixture
def plant(native3_fmus):
    inst = Native3Instance(*native3_fmus["Plant"], "plant3")
    yield inst
    inst.close()


@pytest.fixture
def controller(native3_fmus):
    inst = Native3Instance(*native3_fmus["Controller"], "controller3")
    yield inst
    inst.close()


def _refused(inst, call, *args, expect):
    """``call(*args)`` returns fmi3Error and logs a message containing every ``expect``."""
    before = len(inst.messages)
    with pytest.raises(FMICallException) as info:
        call(*args)
    assert info.value.status == FMI3_ERROR
    logged = [m for s, c, m in inst.messages[before:] if s == FMI3_ERROR]
    assert logged, "nothing logged"
    for text in expect:
        assert text in logged[-1], logged[-1]
    return logged[-1]


def _omega(inst):
    return [inst.vr(f"omega_{i}") for i in range(1, 5)]


def _trajectory(inst, t, steps, rng_seed):
    """Outputs and locals after each of ``steps`` 1 ms steps with seeded rotor speeds."""
    rng = np.random.default_rng(rng_seed)
    vrs = inst.vrs(("output", "local"))
    rows = []
    for _ in range(steps):
        inst.set_reals(_omega(inst), rng.uniform(2000.0, 3000.0, 4))
        inst.step(t, 1e-3)
        t += 1e-3
        rows.append(inst.get_reals(vrs))
    return np.array(rows)


# ---- the state machine -------------------------------------------------------------------------


def test_calls_out_of_order_are_refused(plant):
    fmu = plant.fmu
    z = [plant.vr("z")]
    _refused(plant, plant.step, 0.0, 1e-3,
             expect=["fmi3DoStep is not allowed in state Instantiated"])
    _refused(plant, fmu.doStep, 0.0, 1e-3,  # and now in the error state the refusal left
             expect=["fmi3DoStep is not allowed in state error", "fmi3Reset"])
    fmu.reset()
    _refused(plant, fmu.exitInitializationMode,
             expect=["fmi3ExitInitializationMode is not allowed in state Instantiated"])
    fmu.reset()
    _refused(plant, fmu.getFloat64, z, expect=["fmi3GetFloat64", "Instantiated"])
    fmu.reset()
    _refused(plant, fmu.terminate, expect=["fmi3Terminate", "Instantiated"])
    fmu.reset()
    fmu.enterInitializationMode()
    _refused(plant, fmu.enterInitializationMode,
             expect=["fmi3EnterInitializationMode", "InitializationMode"])
    fmu.reset()
    fmu.enterInitializationMode()
    _refused(plant, plant.step, 0.0, 1e-3, expect=["fmi3DoStep", "InitializationMode"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.enterInitializationMode, expect=["fmi3EnterInitializationMode",
                                                         "StepMode"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.enterEventMode, expect=["fmi3EnterEventMode", "hasEventMode"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.enterStepMode, expect=["fmi3EnterStepMode", "not provided"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.updateDiscreteStates, expect=["fmi3UpdateDiscreteStates"])
    fmu.reset()
    plant.start()
    fmu.terminate()
    _refused(plant, plant.step, 0.0, 1e-3, expect=["fmi3DoStep", "Terminated"])
    fmu.reset()
    plant.start()
    fmu.terminate()
    _refused(plant, plant.set_reals, _omega(plant)[:1], [1.0],
             expect=["fmi3SetFloat64", "Terminated"])
    assert fmu.getFloat64(z) == [0.0]  # getting is allowed in the error state


def test_reset_and_a_full_run_again(plant):
    plant.start()
    first = _trajectory(plant, 0.0, 50, 3)
    plant.fmu.terminate()
    plant.fmu.reset()  # back to Instantiated with the start values
    plant.start()
    assert np.array_equal(_trajectory(plant, 0.0, 50, 3), first)


def test_do_step_out_arguments_and_time(plant):
    plant.fmu.enterInitializationMode(startTime=0.25)
    plant.fmu.exitInitializationMode()
    time = [plant.vr("time")]
    assert plant.fmu.getFloat64(time) == [0.25]
    assert plant.step(0.25, 1e-3) == (False, False, False, 0.25 + 1e-3)
    assert plant.fmu.getFloat64(time) == [0.25 + 1e-3]
    _refused(plant, plant.set_reals, time, [1.0], expect=["time is the independent variable"])


@pytest.mark.parametrize("h", [0.0, -1e-3, float("nan"), float("inf")])
def test_step_size_must_be_positive(plant, h):
    plant.start()
    _refused(plant, plant.step, 0.0, h, expect=["fmi3DoStep(t=0.0, h=", "step size"])


@pytest.mark.parametrize("kwargs, expect", [
    ({"token": "{not-this-one}"}, "instantiationToken {not-this-one} does not match"),
    ({"event_mode": True}, "eventModeUsed is true but Plant.fmu has no Event Mode"),
    ({"instance": ""}, "the instance name is empty"),
])
def test_instantiation_refusals(native3_fmus, kwargs, expect):
    """A refused instantiation returns NULL (fmpy: 'Failed to instantiate') and says why."""
    fmu, unzipped = native3_fmus["Plant"]
    logged = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        Native3Instance(fmu, unzipped, **{"instance": "refused", **kwargs}, sink=logged)
    assert any(s == FMI3_ERROR and expect in m for s, _, m in logged), logged


def test_debug_logging_categories(plant):
    plant.fmu.setDebugLogging(True, ["logStatusWarning", "logAll"])
    _refused(plant, plant.fmu.setDebugLogging, True, ["noSuchCategory"],
             expect=["fmi3SetDebugLogging: unknown log category 'noSuchCategory'"])


# ---- getters and setters -------------------------------------------------------------------------


def test_variable_checks(plant):
    fmu = plant.fmu
    m = plant.vr("m")
    plant.start()
    _refused(plant, fmu.setFloat64, [9999], [1.0], expect=["unknown value reference 9999"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.getInt32, [m],
             expect=["fmi3GetInt32: variable m (value reference 8) is Float64, not Int32"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.getFloat32, [m], expect=["is Float64, not Float32"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.getInt64, [m], expect=["is Float64, not Int64 or Enumeration"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.getString, [m], expect=["fmi3GetString", "is Float64, not String"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.setFloat64, [m], [0.1],
             expect=["parameter m is fixed and cannot be set after initialisation"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.setFloat64, [plant.vr("z")], [1.0],
             expect=["variable z is output", "cannot be set"])
    fmu.reset()
    plant.start()
    _refused(plant, fmu.setFloat64, _omega(plant)[:1], [float("nan")],
             expect=["input omega_1 = nan is not a finite number"])


def test_n_values_must_match(plant):
    fmu = plant.fmu
    plant.start()
    vrs = _omega(plant)
    _refused(plant, fmu.getFloat64, vrs, 3, expect=["fmi3GetFloat64: nValues = 3", "4 value"])
    fmu.reset()
    plant.start()
    refs = (ctypes.c_uint32 * 4)(*vrs)
    values = (ctypes.c_double * 4)(1.0, 2.0, 3.0, 4.0)
    _refused(plant, fmu.fmi3SetFloat64, fmu.component, refs, 4, values, 5,
             expect=["fmi3SetFloat64: nValues = 5"])


def test_typed_access(native3_fmus, controller):
    fmu = controller.fmu
    mode, cf = controller.vr("mode"), controller.vr("use_cf_attitude")
    fmu.enterInitializationMode()
    assert fmu.getInt64([mode]) == [0] and fmu.getBoolean([cf]) == [False]
    fmu.setInt64([mode], [1])  # an Enumeration through fmi3SetInt64
    fmu.setBoolean([cf], [True])
    assert fmu.getInt64([mode]) == [1] and fmu.getBoolean([cf]) == [True]
    fmu.exitInitializationMode()
    fmu.reset()
    fmu.enterInitializationMode()
    fmu.setInt64([mode], [7])
    _refused(controller, fmu.exitInitializationMode, expect=["parameter mode = 7 is not one of"])
    sensor = Native3Instance(*native3_fmus["Sensor"], "sensor3")
    try:
        seed = sensor.vr("seed")
        sensor.fmu.enterInitializationMode()
        sensor.fmu.setInt32([seed], [42])  # an Int32
        assert sensor.fmu.getInt32([seed]) == [42]
        _refused(sensor, sensor.fmu.setInt64, [seed], [1], expect=["is Int32, not Int64"])
    finally:
        sensor.close()


def test_tunable_parameter_in_step_mode(controller):
    fmu = controller.fmu
    controller.start()
    controller.step(0.0, 1e-3)
    fmu.setFloat64([controller.vr("Kp_z")], [3.0])  # tunable: allowed, checked
    _refused(controller, fmu.setFloat64, [controller.vr("Kp_z")], [-1.0],
             expect=["parameter Kp_z = -1.0"])


def test_errors_are_logged_even_with_logging_off(native3_fmus):
    inst = Native3Instance(*native3_fmus["Battery"], "quiet3", logging_on=False)
    try:
        with pytest.raises(FMICallException):
            inst.step(0.0, 1e-3)
        assert inst.errors() and "fmi3DoStep" in inst.errors()[-1]
        assert inst.messages[-1][1] == "logStatusError"
    finally:
        inst.close()


# ---- FMU state ---------------------------------------------------------------------------------


def test_state_round_trip_and_serialization(plant):
    plant.start()
    _trajectory(plant, 0.0, 300, 1)
    fmu = plant.fmu
    state = fmu.getFMUState()
    first = _trajectory(plant, 0.3, 200, 2)
    fmu.setFMUState(state)  # back to t = 0.3 s
    assert np.array_equal(_trajectory(plant, 0.3, 200, 2), first)
    blob = fmu.serializeFMUState(state)
    assert blob[:8] == b"QSFMUST\0" and struct.unpack("<I", blob[8:12]) == (1,)
    assert blob[16:16 + len(plant.md.guid)].decode() == plant.md.guid
    restored = fmu.deserializeFMUState(blob)
    fmu.setFMUState(restored)
    assert np.array_equal(_trajectory(plant, 0.3, 200, 2), first)
    fmu.freeFMUState(restored)
    fmu.freeFMUState(state)


def test_state_is_the_fmi2_twins_format(plant, native_fmus):
    """The same steps in the FMI 2.0 and 3.0 Plant give the same state block but for the
    GUID / instantiation-token field and the checksum."""
    twin = NativeInstance(*native_fmus["Plant"], "plant2_format")
    try:
        twin.start({})
        plant.start()
        rng = np.random.default_rng(5)
        for k in range(20):
            omega = rng.uniform(2000.0, 3000.0, 4)
            twin.set_reals([twin.vr(f"omega_{i}") for i in range(1, 5)], omega)
            plant.set_reals(_omega(plant), omega)
            twin.step(k * 1e-3, 1e-3)
            plant.step(k * 1e-3, 1e-3)
        s2 = twin.fmu.getFMUstate()
        s3 = plant.fmu.getFMUState()
        b2, b3 = twin.fmu.serializeFMUstate(s2), plant.fmu.serializeFMUState(s3)
        assert len(b2) == len(b3)
        assert b2[:16] == b3[:16] and b2[64:-8] == b3[64:-8]
        twin.fmu.freeFMUstate(s2)
        plant.fmu.freeFMUState(s3)
        # and a state of the FMI 2.0 twin is foreign to the FMI 3.0 FMU
        _refused(plant, plant.fmu.deserializeFMUState, b2,
                 expect=["belongs to another FMU", "instantiation token"])
    finally:
        twin.close()


def test_state_restores_the_machine_state(plant):
    fmu = plant.fmu
    fmu.enterInitializationMode()
    early = fmu.getFMUState()
    fmu.exitInitializationMode()
    plant.step(0.0, 1e-3)
    fmu.setFMUState(early)
    fmu.exitInitializationMode()  # allowed again: the state was taken in InitializationMode
    plant.step(0.0, 1e-3)
    fmu.freeFMUState(early)


def _blob(inst):
    inst.start()
    inst.step(0.0, 1e-3)
    state = inst.fmu.getFMUState()
    blob = inst.fmu.serializeFMUState(state)
    inst.fmu.freeFMUState(state)
    return blob


def _fnv1a(data: bytes) -> bytes:
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) % 2**64
    return struct.pack("<Q", h)


def test_tampered_truncated_and_foreign_states_are_refused(plant, native3_fmus):
    blob = _blob(plant)
    fmu = plant.fmu
    bad = bytearray(blob)
    bad[HEADER + 8 * 30] ^= 0x01  # one bit of the payload flipped
    _refused(plant, fmu.deserializeFMUState, bytes(bad), expect=["checksum"])
    edited = bytearray(blob)
    edited[80:84] = struct.pack("<I", 9)  # consistent checksum, unknown machine state
    edited[-8:] = _fnv1a(bytes(edited[:-8]))
    _refused(plant, fmu.deserializeFMUState, bytes(edited), expect=["machine state 9"])
    edited = bytearray(blob)
    edited[8:12] = struct.pack("<I", 2)
    edited[-8:] = _fnv1a(bytes(edited[:-8]))
    _refused(plant, fmu.deserializeFMUState, bytes(edited), expect=["version 2"])
    _refused(plant, fmu.deserializeFMUState, blob[:-1], expect=["wrong size"])
    _refused(plant, fmu.deserializeFMUState, blob[:50], expect=["not a quadsim"])
    _refused(plant, fmu.deserializeFMUState, b"\0" * len(blob), expect=["not a quadsim"])
    battery = Native3Instance(*native3_fmus["Battery"], "battery3")
    try:
        foreign = _blob(battery)
    finally:
        battery.close()
    _refused(plant, fmu.deserializeFMUState, foreign, expect=["another FMU"])
    fmu.reset()  # the refusals left the error state; the untouched block still works
    restored = fmu.deserializeFMUState(blob)
    fmu.setFMUState(restored)
    plant.step(1e-3, 1e-3)
    fmu.freeFMUState(restored)
