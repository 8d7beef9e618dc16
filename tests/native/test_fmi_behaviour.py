"""The generic wrapper (components/native/fmi2_wrapper.c) through fmpy: FMU state round trip and
serialization, refused states, input and parameter checks, the FMI 2.0 state machine.

Every refusal must return fmi2Error (fmpy raises FMICallException with status 3) and log a
message through the importer's logger naming what was wrong."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from native_helpers import NativeInstance, python_refusal

pytestmark = pytest.mark.native

FMI2_ERROR = 3
HEADER = 104  # bytes before the variable array in a serialised state


@pytest.fixture
def plant(native_fmus):
    fmu, unzipped = native_fmus["Plant"]
    inst = NativeInstance(fmu, unzipped, "plant")
    yield inst
    inst.close()


@pytest.fixture
def battery(native_fmus):
    fmu, unzipped = native_fmus["Battery"]
    inst = NativeInstance(fmu, unzipped, "battery")
    yield inst
    inst.close()


def _refused(inst, call, *args, expect):
    """``call(*args)`` returns fmi2Error and logs a message containing every ``expect``."""
    before = len(inst.messages)
    with pytest.raises(FMICallException) as info:
        call(*args)
    assert info.value.status == FMI2_ERROR
    logged = [m for s, c, m in inst.messages[before:] if s == FMI2_ERROR]
    assert logged, "nothing logged"
    for text in expect:
        assert text in logged[-1], logged[-1]
    return logged[-1]


def _omega(inst):
    return [inst.vr(f"omega_{i}") for i in range(1, 5)]


def _trajectory(inst, t, steps, rng_seed):
    """Outputs and locals after each of ``steps`` 1 ms steps with seeded rotor speeds."""
    rng = np.random.default_rng(rng_seed)
    vrs = [v.valueReference for v in inst.md.modelVariables
           if v.causality in ("output", "local")]
    rows = []
    for _ in range(steps):
        inst.set_reals(_omega(inst), rng.uniform(2000.0, 3000.0, 4))
        inst.step(t, 1e-3)
        t += 1e-3
        rows.append(inst.get_reals(vrs))
    return np.array(rows)


# ---- FMU state ---------------------------------------------------------------------------------


def test_state_round_trip_and_serialization(plant):
    plant.start({})
    _trajectory(plant, 0.0, 500, 1)
    fmu = plant.fmu
    state = fmu.getFMUstate()
    first = _trajectory(plant, 0.5, 300, 2)
    fmu.setFMUstate(state)  # back to t = 0.5 s
    again = _trajectory(plant, 0.5, 300, 2)
    assert np.array_equal(first, again)
    blob = fmu.serializeFMUstate(state)
    n_vars = len(plant.md.modelVariables)
    # header, the variables, the plant's extra block (16 doubles and 5 ints, padded to a
    # multiple of 8 bytes on x86-64), the checksum
    assert len(blob) == HEADER + 8 * n_vars + 152 + 8
    assert blob[:8] == b"QSFMUST\0" and struct.unpack("<I", blob[8:12]) == (1,)
    restored = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(restored)
    third = _trajectory(plant, 0.5, 300, 2)
    assert np.array_equal(first, third)
    # a state taken later, overwritten in place by getFMUstate, then freed
    later = fmu.getFMUstate()
    fmu.freeFMUstate(later)
    fmu.freeFMUstate(restored)
    fmu.freeFMUstate(state)


def test_state_restores_the_machine_state(plant):
    """A state taken before initialisation puts the instance back there (Python twin: its
    'initialized' flag), so it can be initialised again."""
    fmu = plant.fmu
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    early = fmu.getFMUstate()
    fmu.exitInitializationMode()
    plant.step(0.0, 1e-3)
    fmu.setFMUstate(early)
    fmu.exitInitializationMode()  # allowed again: the state was taken in initialisation mode
    plant.step(0.0, 1e-3)
    fmu.freeFMUstate(early)


def _blob(inst):
    inst.start({})
    inst.step(0.0, 1e-3)
    state = inst.fmu.getFMUstate()
    blob = inst.fmu.serializeFMUstate(state)
    inst.fmu.freeFMUstate(state)
    return blob


def _fnv1a(data: bytes) -> bytes:
    h = 14695981039346656037
    for b in data:
        h = ((h ^ b) * 1099511628211) % 2**64
    return struct.pack("<Q", h)


def test_tampered_corrupt_and_foreign_states_are_refused(plant, battery):
    blob = _blob(plant)
    fmu = plant.fmu
    # one bit of the payload flipped: checksum
    bad = bytearray(blob)
    bad[HEADER + 8 * 30] ^= 0x01
    _refused(plant, fmu.deSerializeFMUstate, bytes(bad), expect=["checksum"])
    # an edited value with its checksum recomputed passes only if the format is right: here
    # the version is changed (and the checksum recomputed)
    edited = bytearray(blob)
    edited[8:12] = struct.pack("<I", 2)
    edited[-8:] = _fnv1a(bytes(edited[:-8]))
    _refused(plant, fmu.deSerializeFMUstate, bytes(edited), expect=["version 2"])
    # a consistent block with an unknown machine state
    edited = bytearray(blob)
    edited[80:84] = struct.pack("<I", 9)
    edited[-8:] = _fnv1a(bytes(edited[:-8]))
    _refused(plant, fmu.deSerializeFMUstate, bytes(edited), expect=["machine state 9"])
    # truncated, and not a state at all
    _refused(plant, fmu.deSerializeFMUstate, blob[:-1], expect=["wrong size"])
    _refused(plant, fmu.deSerializeFMUstate, b"\0" * len(blob), expect=["not a quadsim"])
    # another FMU's state (the battery's): refused naming the GUID
    foreign = _blob(battery)
    _refused(plant, fmu.deSerializeFMUstate, foreign, expect=["another FMU", "GUID"])
    # the untouched block still works (after a reset: the refusals put it in the error state)
    fmu.reset()
    restored = fmu.deSerializeFMUstate(blob)
    fmu.setFMUstate(restored)
    plant.step(1e-3, 1e-3)
    fmu.freeFMUstate(restored)


# ---- inputs and parameters -----------------------------------------------------------------


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_input_is_refused(plant, value):
    plant.start({})
    text = _refused(plant, plant.set_reals, [plant.vr("omega_2")], [value],
                    expect=["plant: input omega_2 = ", repr(value), "not a finite number"])
    assert text == f"plant: input omega_2 = {value!r} is not a finite number"
    # the error state: no further step; fmi2Reset recovers
    _refused(plant, plant.step, 0.0, 1e-3, expect=["fmi2DoStep", "state error"])
    plant.fmu.reset()
    plant.start({})
    plant.step(0.0, 1e-3)


PARAMETER_REFUSALS = [
    ("Plant", {"m": -1.0}, "plant: parameter m = -1.0 must be > 0"),
    ("Plant", {"Ax": -0.5}, "plant: parameter Ax = -0.5 must be >= 0"),
    ("Plant", {"configuration": 3}, "plant: parameter configuration = 3 is not one of "
                                    "0 (x), 1 (+)"),
    ("Plant", {"accel_output": 2}, "plant: parameter accel_output = 2 is not one of "
                                   "0 (step average (velocity change / h)), 1 (instantaneous "
                                   "value at the step's end)"),
    ("Battery", {"soc0": 1.5}, "battery: parameter soc0 = 1.5 must be in [0, 1]"),
    ("Battery", {"Q": 0.0}, "battery: parameter Q = 0.0 must be > 0"),
    ("Pilot", {"profile": 42}, "pilot: parameter profile = 42 is not one of 0 (the demands of "
                               "the thesis's closed-loop flight"),
]


@pytest.mark.parametrize("name, params, message", PARAMETER_REFUSALS)
def test_bad_parameter_is_refused_at_exit_of_initialisation(name, params, message,
                                                            native_fmus):
    """The message is the Python twin's ParameterError text (units.check_params or the
    model's validate_params), prefixed with the instance name."""
    fmu, unzipped = native_fmus[name]
    inst = NativeInstance(fmu, unzipped, name.lower())
    try:
        fmu_ = inst.fmu
        fmu_.setupExperiment(startTime=0.0)
        fmu_.enterInitializationMode()
        for k, v in params.items():
            inst.set(k, v)
        text = _refused(inst, fmu_.exitInitializationMode, expect=[message])
    finally:
        inst.close()
    # the Python twin refuses with the same words
    assert text == python_refusal(name, name.lower(), params)


def test_non_finite_parameter_is_refused(plant):
    plant.fmu.setupExperiment(startTime=0.0)
    _refused(plant, plant.set, "b", float("nan"),
             expect=["plant: parameter b = nan is not a finite number"])


# ---- the state machine and the variable checks --------------------------------------------------


def test_calls_out_of_order_are_refused(plant):
    fmu = plant.fmu
    _refused(plant, plant.step, 0.0, 1e-3,
             expect=["fmi2DoStep is not allowed in state instantiated"])
    fmu.reset()
    _refused(plant, fmu.exitInitializationMode,
             expect=["fmi2ExitInitializationMode is not allowed in state instantiated"])
    fmu.reset()
    _refused(plant, fmu.getReal, [plant.vr("z")], expect=["fmi2GetReal", "instantiated"])
    fmu.reset()
    plant.start({})
    _refused(plant, fmu.setupExperiment, expect=["fmi2SetupExperiment", "stepComplete"])
    fmu.reset()
    plant.start({})
    _refused(plant, fmu.enterInitializationMode,
             expect=["fmi2EnterInitializationMode", "stepComplete"])
    fmu.reset()
    plant.start({})
    fmu.terminate()
    _refused(plant, plant.step, 0.0, 1e-3, expect=["fmi2DoStep", "terminated"])
    fmu.reset()
    plant.start({})
    fmu.terminate()
    _refused(plant, plant.set_reals, [plant.vr("omega_1")], [1.0],
             expect=["fmi2SetReal", "terminated"])
    assert fmu.getReal([plant.vr("z")]) == [0.0]  # getting is allowed after terminate


@pytest.mark.parametrize("h", [0.0, -1e-3, float("nan"), float("inf")])
def test_step_size_must_be_positive(plant, h):
    plant.start({})
    _refused(plant, plant.step, 0.0, h, expect=["fmi2DoStep(t=0.0, h=", "step size"])


def test_variable_checks(plant):
    fmu = plant.fmu
    plant.start({})
    _refused(plant, fmu.setReal, [9999], [1.0], expect=["unknown value reference 9999"])
    fmu.reset()
    plant.start({})
    _refused(plant, fmu.setInteger, [plant.vr("m")], [1],
             expect=["variable m (value reference 8) is Real, not Integer"])
    fmu.reset()
    plant.start({})
    _refused(plant, fmu.getReal, [plant.vr("z_up")], expect=["z_up", "Boolean, not Real"])
    fmu.reset()
    plant.start({})
    _refused(plant, fmu.setReal, [plant.vr("z")], [1.0],
             expect=["variable z is output", "cannot be set"])
    fmu.reset()
    plant.start({})
    _refused(plant, fmu.setReal, [plant.vr("state_z")], [1.0],
             expect=["variable state_z is local", "cannot be set"])
    fmu.reset()
    plant.start({})
    _refused(plant, fmu.setReal, [plant.vr("m")], [0.03],
             expect=["parameter m is fixed and cannot be set after initialisation"])
    fmu.reset()
    # a fixed parameter may be set before and during initialisation; Integer and Boolean
    # variables read back as set
    fmu.setupExperiment(startTime=0.0)
    fmu.setReal([plant.vr("m")], [0.03])
    fmu.enterInitializationMode()
    fmu.setInteger([plant.vr("configuration")], [1])
    fmu.setBoolean([plant.vr("wrap_psi")], [True])
    fmu.exitInitializationMode()
    assert fmu.getReal([plant.vr("m")]) == [0.03]
    assert fmu.getInteger([plant.vr("configuration")]) == [1]
    assert fmu.getBoolean([plant.vr("wrap_psi")]) == [True]


def test_outputs_follow_an_input_set_after_a_step(plant):
    """Direct feedthrough: U1 changes as soon as the rotor speeds change, before any step."""
    plant.start({"accel_output": 1})
    plant.step(0.0, 1e-3)
    u1 = plant.vr("U1")
    assert plant.get_reals([u1])[0] == 0.0
    plant.set_reals(_omega(plant), [2500.0] * 4)
    b = 1.144e-08  # the as-wired default of b
    assert plant.get_reals([u1])[0] == b * (4 * 2500.0 ** 2)
    # initialisation mode: the values read are those the FMU starts from, with the parameters
    # set so far
    plant.fmu.reset()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    plant.set("b", 2e-8)
    plant.set_reals(_omega(plant), [1000.0] * 4)
    assert plant.get_reals([u1])[0] == 2e-8 * (4 * 1000.0 ** 2)


def test_errors_are_logged_even_with_logging_off(native_fmus):
    """Errors reach the logger whatever fmi2SetDebugLogging says; unknown categories are
    refused."""
    fmu, unzipped = native_fmus["Pilot"]
    inst = NativeInstance(fmu, unzipped, "pilot", logging_on=False)
    try:
        _refused(inst, inst.step, 0.0, 1e-3, expect=["pilot: fmi2DoStep is not allowed"])
        inst.fmu.reset()
        _refused(inst, inst.fmu.setDebugLogging, True, ["noSuchCategory"],
                 expect=["unknown log category 'noSuchCategory'"])
        inst.fmu.reset()
        inst.fmu.setDebugLogging(True, ["logStatusError", "logAll"])
    finally:
        inst.close()


def test_initialisation_mode_reads(plant):
    """In initialisation mode a parameter reads back as set, even one that will be refused;
    an output is computed from the parameters, so then it cannot be (fmi2Error naming the
    parameter)."""
    fmu = plant.fmu
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    plant.set("m", -1.0)
    assert fmu.getReal([plant.vr("m")]) == [-1.0]
    _refused(plant, fmu.getReal, [plant.vr("z")],
             expect=["plant: fmi2GetReal: parameter m = -1.0 must be > 0"])


@pytest.mark.parametrize(("t", "what"), [(0.0, "a step back in time"),
                                         (0.5, "a jump ahead"),
                                         (2e-3 * (1 + 1e-8), "a jump ahead")])
def test_a_step_not_where_the_last_one_ended_is_refused(plant, t, what):
    """After steps to t = 2 ms, a communication point other than 2 ms (relative tolerance
    1e-9: masters computing t0 + k*h differ from the FMU's t + h by a few units in the last
    place, 2.2e-16 relative each) is refused, as other calls out of order are."""
    plant.start({})
    plant.step(0.0, 1e-3)
    plant.step(1e-3, 1e-3)
    _refused(plant, plant.step, t, 1e-3,
             expect=[f"fmi2DoStep(t={t!r}, h=0.001)", "not where the last step ended",
                     "(t = 0.002)", what])


def test_a_step_within_the_time_tolerance_is_accepted(plant):
    """A master stepping at t_k = k*h: after the step from 5*0.1 the FMU's time is
    5*0.1 + 0.1, one unit in the last place from 6*0.1, the next point: accepted."""
    plant.start({})
    for k in range(7):
        plant.step(k * 0.1, 0.1)
    assert 5 * 0.1 + 0.1 != 6 * 0.1
    assert plant.errors() == []


def test_a_huge_step_is_refused_and_the_instance_stays_usable(plant):
    plant.start({})
    _refused(plant, plant.step, 0.0, 1e300,
             expect=["plant: fmi2DoStep(t=0.0, h=1e+300) refused: a step of 1e+300 s needs "
                     "1e+303 inner sub-steps or samples of 0.001 s, more than the 1000000 one "
                     "step may take: the largest step that fits is 1000 s"])
    plant.step(0.0, 1e-3)  # not the error state: a step that fits goes on
    assert plant.fmu.getReal([plant.vr("z")])[0] == pytest.approx(0.0, abs=1e-6)


def test_a_freed_instance_and_state_are_refused_without_reading_them(native_fmus):
    """The registry of live pointers (qs_instance.h): freeing an instance or an FMU state a
    second time, or calling a freed instance, is refused without touching its memory (the
    sanitizer test, test_fuzz_sanitizers.py, would report a read of freed memory)."""
    import ctypes

    fmu, unzipped = native_fmus["Battery"]
    inst = NativeInstance(fmu, unzipped, "twice")
    inst.start({})
    state = inst.fmu.getFMUstate()
    address = state.value
    inst.fmu.freeFMUstate(state)  # (fmpy sets its copy to NULL)
    dll, c = inst.fmu.dll, inst.fmu.component
    again = ctypes.c_void_p(address)
    assert dll.fmi2FreeFMUstate(c, ctypes.byref(again)) == FMI2_ERROR
    assert "not a state of this FMU" in inst.errors()[-1]
    dll.fmi2FreeInstance(c)
    assert dll.fmi2DoStep(c, ctypes.c_double(0.0), ctypes.c_double(1e-3), 1) == FMI2_ERROR
    dll.fmi2FreeInstance(c)  # a second free: ignored
    from native_helpers import _LOGS
    _LOGS.pop("twice", None)
    inst.fmu.freeLibrary()
