"""The C twins of Plant, Battery and Pilot against their Python models, step by step.

Each case drives the native FMU (through fmpy) and the pythonfmu adapter (in-process, the
Python model itself) with the same parameters, the same seeded random input sequence and the
same communication steps, then compares every output and every local (the continuous and
discrete states) after initialisation and after every step.

Tolerance: none, the values must be equal to the bit. Why that holds: the C code performs the
Python model's floating-point operations in the same order on IEEE-754 doubles with
round-to-nearest (x86-64 SSE2 arithmetic, no extended precision); it is compiled with
``-std=c99``, under which GCC contracts no ``a*b + c`` into a fused multiply-add (and the
sources say ``FP_CONTRACT OFF`` for Clang); sin, cos, exp and fmod are the same C library
functions Python's ``math`` module calls in this process; the base class's integer sample
indices, sub-step counts (``ceil(span/substep - 1e-9)``) and Python's ``%``, ``min`` and
``max`` are reproduced exactly (``components/native/qs_base.h``).

Each case also asserts that the regime it is there for actually occurs (ground contact and
the Z_dot windup, angle wrapping, the burst-current limit, depletion, charging, every pilot
profile), so a change of the inputs cannot quietly stop testing it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from native_helpers import NativeInstance, PythonInstance, first_difference, run_pair

pytestmark = pytest.mark.native

# ---- plant -----------------------------------------------------------------------------------


def plant_inputs(rng: np.random.Generator, n: int) -> np.ndarray:
    """Rotor speeds (rad/s) over n steps of 1 ms: on the ground with negative speeds among
    them (saturation), lift-off, a descent back to the ground, then tumbling in roll, then in
    pitch and yaw (the hover speed of the as-wired plant is about 2490 rad/s); then the wind
    (m/s, uniform in [-3, 3] per axis and step: it acts through the linear drag)."""
    u = np.empty((n, 7))
    u[:, 4:] = rng.uniform(-3.0, 3.0, (n, 3))
    phases = [  # (fraction of n, low, high, per-rotor offset)
        (0.03, -300.0, 1500.0, (0, 0, 0, 0)),         # on the ground, speeds saturated at 0
        (0.15, 3200.0, 3500.0, (0, 0, 0, 0)),         # unwinding Z_dot, lift-off, climb
        (0.32, 1200.0, 1800.0, (0, 0, 0, 0)),         # falling back to the ground
        (0.20, -100.0, 100.0, (3000, 1000, 1000, 3000)),  # rolling over
        (0.30, -100.0, 100.0, (3500, 500, 3500, 500)),    # yawing
    ]
    k = 0
    for i, (frac, lo, hi, offset) in enumerate(phases):
        m = n - k if i == len(phases) - 1 else int(frac * n)
        u[k:k + m, :4] = rng.uniform(lo, hi, (m, 4)) + np.array(offset, dtype=float)
        k += m
    return u


PLANT_CASES = {
    "as_wired": {},
    "switches": {"configuration": 1, "limit_z_dot": True, "wrap_psi": True, "accel_output": 1,
                 "Ax": 0.05, "Ay": 0.02, "Az": 0.03, "drag_z_uses_Az": True},
    "z_up": {"z_up": True, "gyro_textbook": True, "limit_z_dot": True, "wrap_psi": True},
    "z_up_windup": {"z_up": True, "accel_output": 1, "Ax": 0.01},
    "other_parameters": {"Ixx": 0.006, "Iyy": 0.009, "Izz": 0.02, "Jr": 2e-5, "b": 1.3e-8,
                         "d": 2e-9, "l": 0.3, "g": 9.80665, "m": 0.033, "Ay": 0.04},
}


@pytest.mark.parametrize("case", sorted(PLANT_CASES))
@pytest.mark.parametrize("steps", ["1ms", "variable"])
def test_plant_is_bit_equal(case, steps, native_fmus):
    params = PLANT_CASES[case]
    rng = np.random.default_rng([1, sorted(PLANT_CASES).index(case), int(steps == "variable")])
    n = 8000
    inputs = plant_inputs(rng, n)
    h = np.full(n, 1e-3) if steps == "1ms" else rng.uniform(2e-4, 3.5e-3, n)
    fmu, unzipped = native_fmus["Plant"]
    native = NativeInstance(fmu, unzipped, "plant")
    try:
        a, b, names = run_pair(native, PythonInstance("Plant", "plant"), params, inputs, h)
    finally:
        native.close()
    assert np.array_equal(a, b), first_difference(a, b, names)
    col = {name: j for j, name in enumerate(names)}
    z, z_dot = b[:, col["z"]], b[:, col["z_dot"]]
    outward = -1.0 if params.get("z_up") else 1.0  # into the ground: Z_dot > 0 (NED)
    # ground contact: resting on Z = 0, airborne, on the ground again after the descent
    on_ground = z == 0.0
    assert on_ground[:n // 40].all() and not on_ground.all() and on_ground[n // 2:].any()
    if params.get("limit_z_dot"):  # no windup: never moving into the ground while on it
        assert (z_dot[on_ground] * outward <= 0.0).all()
    else:  # the as-wired windup: Z_dot grows into the ground while Z is held at 0
        assert (z_dot[on_ground] * outward > 0.0).any()
    # angle wrapping: roll or pitch jumps by about 2 pi somewhere and stays in [-pi, pi)
    angles = b[:, [col["phi"], col["theta"]]]
    assert (np.abs(np.diff(angles, axis=0)) > math.pi).any()
    assert (angles >= -math.pi).all() and (angles < math.pi).all()
    psi = b[:, col["psi"]]
    if params.get("wrap_psi"):
        assert (np.abs(np.diff(psi)) > math.pi).any() and (np.abs(psi) <= math.pi).all()
    else:
        assert (np.abs(psi) > math.pi).any()


# ---- battery ---------------------------------------------------------------------------------

# (parameters, current range per motor in A, steps: "1ms" or "variable", start time)
BATTERY_CASES = {
    "as_wired": ({}, (0.0, 25.0), "1ms", 0.0),
    "depletion": ({"Amps": 2e-4, "PD": 1e6, "Q": 3e-4, "Q_nom": 2e-4, "Q_exp": 1e-4,
                   "E_full": 12.0, "E_exp": 11.9, "E_nom": 11.1},
                  (5.0, 15.0), "1ms", 0.0),
    "depletion_variable_steps": ({"Amps": 3e-4, "PD": 3e5, "Q": 2e-4, "Q_nom": 1.5e-4,
                                  "counter_period": 7e-4, "running_mean": False},
                                 (2.0, 12.0), "variable", 0.25),
    "charging": ({"soc0": 0.9999, "running_mean": False, "E_exp": 11.8, "Q_nom": 0.5,
                  "response_time": 0.01, "counter_period": 2e-3},
                 (-20.0, 5.0), "variable", 0.0),
}


@pytest.mark.parametrize("case", sorted(BATTERY_CASES))
def test_battery_is_bit_equal(case, native_fmus):
    params, (lo, hi), steps, t0 = BATTERY_CASES[case]
    rng = np.random.default_rng([2, sorted(BATTERY_CASES).index(case)])
    n = 4000
    inputs = rng.uniform(lo, hi, (n, 4))
    h = np.full(n, 1e-3) if steps == "1ms" else rng.uniform(1e-4, 2.5e-3, n)
    fmu, unzipped = native_fmus["Battery"]
    native = NativeInstance(fmu, unzipped, "battery")
    try:
        a, b, names = run_pair(native, PythonInstance("Battery", "battery"), params, inputs, h,
                               t0)
    finally:
        native.close()
    assert np.array_equal(a, b), first_difference(a, b, names)
    col = {name: j for j, name in enumerate(names)}
    i_avail, soc, remaining = b[:, col["i_avail"]], b[:, col["soc"]], b[:, col["remaining"]]
    amps = params.get("Amps", 0.7)
    i_max = params.get("PD", 120.0) * amps
    if case == "as_wired":
        assert (i_avail == i_max).all()  # the burst-current limit binds throughout
    elif case.startswith("depletion"):
        assert i_avail[0] == i_max                                # the burst limit first,
        assert ((i_avail > 0.0) & (i_avail < i_max)).any()        # then the charge left,
        assert i_avail[-1] == 0.0 and remaining[-1] < 0.0         # then depleted
        assert soc[-1] == 0.0 and b[-1, col["it"]] == params["Q"]  # it clamped at Q
    else:  # charging: it reaches 0 (clamped), i* < 0 selects the charge branch
        assert soc[-1] == 1.0 and b[-1, col["it"]] == 0.0
        assert (b[:, col["i_star"]] < 0.0).any()


def test_battery_faults_set_mid_flight(native_fmus):
    """The tunable faults: a capacity fade and a resistance rise from the start, changed twice
    during the run (fmi2SetReal in stepComplete); the C twin recomputes its constants as the
    Python model does for its new parameter set, the states carry on."""
    params = {"capacity_fade": 0.3, "resistance_rise": 0.5, "Amps": 3e-4, "PD": 1e6,
              "Q": 0.02, "Q_nom": 0.015, "Q_exp": 0.005, "E_exp": 11.6}
    changes = {800: {"capacity_fade": 0.6, "resistance_rise": 0.25},
               2000: {"capacity_fade": 0.0, "resistance_rise": 0.0}}
    rng = np.random.default_rng([2, 99])
    n = 3000
    inputs = rng.uniform(0.0, 8.0, (n, 4))
    h = rng.uniform(2e-4, 2e-3, n)
    fmu, unzipped = native_fmus["Battery"]
    native = NativeInstance(fmu, unzipped, "battery")
    try:
        a, b, names = run_pair(native, PythonInstance("Battery", "battery"), params, inputs, h,
                               changes=changes)
    finally:
        native.close()
    assert np.array_equal(a, b), first_difference(a, b, names)
    soc = b[:, names.index("soc")]
    v = b[:, names.index("v_batt")]
    # the SOC drops at once when more capacity fades, and rises when the fade is removed (row
    # k is read after step k's changes, before the step)
    assert soc[800] < soc[799] - 0.05 and soc[2000] > soc[1999] + 0.05
    assert v[800] != v[799]


# ---- pilot -----------------------------------------------------------------------------------


@pytest.mark.parametrize("profile", range(9))
def test_pilot_is_bit_equal(profile, native_fmus):
    """Every profile, at random step sizes over 0 .. 160 s (past the last breakpoint: the
    extrapolation), and at every breakpoint time itself (the jumps are right-continuous)."""
    from quadsim.components.pilot import PROFILE_NAMES, PROFILES

    rng = np.random.default_rng([3, profile])
    params = {"profile": profile, "z_const": -1.5, "phi_const": 0.05, "theta_const": -0.02,
              "psi_dot_const": 0.1, "t_step": 2.5, "throttle_const": 0.25,
              "stick_roll_const": -0.5, "stick_pitch_const": 0.125, "stick_yaw_const": 1.0}
    random_times = np.concatenate([[0.0], np.cumsum(rng.uniform(1e-3, 0.4, 800))])
    breakpoints = {0.0, 2.5}  # every breakpoint time (and t_step), then past the last one
    for channel in PROFILES.get(PROFILE_NAMES[profile], ()):
        breakpoints.update(float(t) for t, _ in channel)
    breakpoint_times = np.array(sorted(breakpoints | {161.0}))
    fmu, unzipped = native_fmus["Pilot"]
    for times in (random_times, breakpoint_times):
        steps = np.diff(times)
        native = NativeInstance(fmu, unzipped, "pilot")
        try:
            a, b, names = run_pair(native, PythonInstance("Pilot", "pilot"), params,
                                   np.empty((len(steps), 0)), steps, times=times)
        finally:
            native.close()
        assert np.array_equal(a, b), first_difference(a, b, names)
        assert b[:, names.index("throttle")].tolist() == [0.25] * len(b)
