"""The C twin of the Wind component (components/native/wind.c) against its Python model.

Three layers. (1) The filter arithmetic alone: wind.c is compiled here with cc into a shared
library together with a small shim that calls its static functions, and the gust profile,
``f(r) = exp(2r) - 1 - 2r - 2r^2`` (series and closed branch), the exact sampled filters and the
low-altitude scales are compared with ``quadsim.components.wind`` over a dense grid of
arguments, the series boundary r = 1/2 and its neighbouring doubles included. (2) The native
Wind.fmu through fmpy against the pythonfmu adapter in-process (``native_helpers.run_pair``):
every output and every discrete state after initialisation and after every step, every switch
on and off, both gust shapes with communication points exactly at each gust's start, middle
and end, turbulence over thousands of samples at fixed and random step sizes (steps spanning
several sample periods, a start time off the sample grid), the steady wind changed mid-run
(fmi2SetReal/fmi2SetBoolean in stepComplete), an FMU state round trip and the parameter
refusals. (3) The closed loop: the wind scenarios with the native FMUs equal the in-process
Python flight (the compiled path's equality with the native one is in test_compiled.py).

Tolerance: none, the doubles must be equal. Why that holds: the C performs the Python's
floating-point operations in the Python's order (the same association of every sum and
product, the series summed from the same smallest term), it is compiled with ``-std=c99``
(GCC contracts no multiply-add; the source says ``FP_CONTRACT OFF`` for Clang), and the only
functions not correctly rounded by IEEE 754 (exp, expm1, pow, sin, cos) are the C library's,
the very functions Python's ``math`` module and ``float.__pow__`` call, loaded once in this
process (libm.so.6), so they return the same bits for the same argument; sqrt is correctly
rounded on both sides. The noise comes from the project's generator, implemented bit-equal in
both languages (qs_noise.h, components/noise.py; test_twins_motor_sensor_controller.py pins them together).
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from native_helpers import NativeInstance, PythonInstance, first_difference, run_pair, unzip
from quadsim.components import wind as W
from quadsim.fmus.variables import start_number
from quadsim.fmus.native import NATIVE_SRC, write_headers

pytestmark = pytest.mark.native

FMI2_ERROR = 3

# ---- (1) the arithmetic, through a shim ----------------------------------------------------
SHIM = r"""
#include "wind.c"
double wt_gust(double s, double a, double l, int shape) { return gust_profile(s, a, l, shape); }
int wt_f(double r, double *f) { return f_series(r, f); }
int wt_second(double T, double tau, double *out, char *msg, size_t len) {
    return second_order(T, tau, out, "v", msg, len);
}
/* initialize on a variable array; the extra block's constants copied out */
int wt_init(double *v, double t0, double *consts, char *msg, size_t len) {
    wind_extra ex;
    int rc = wind_initialize(v, &ex, t0, msg, len);
    if (rc) return rc;
    consts[0] = ex.sigma[0]; consts[1] = ex.sigma[1]; consts[2] = ex.sigma[2];
    consts[3] = ex.a_u; consts[4] = ex.b_u;
    for (int j = 0; j < 7; ++j) { consts[5 + j] = ex.fv[j]; consts[12 + j] = ex.fw[j]; }
    consts[19] = ex.cos_h; consts[20] = ex.sin_h;
    return 0;
}
"""

D = ctypes.c_double
PD = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module")
def lib(tmp_path_factory) -> ctypes.CDLL:
    cc = shutil.which("cc")
    assert cc is not None, "these tests need a C compiler (cc)"
    out = tmp_path_factory.mktemp("wind_twin")
    write_headers(out, ["Wind"])
    (out / "shim.c").write_text(SHIM)
    so = out / "wind_shim.so"
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-fPIC", "-shared",
           f"-I{out}", f"-I{NATIVE_SRC}", str(out / "shim.c"), "-o", str(so), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr, proc.stderr  # C99, -Wall -Wextra -pedantic clean
    lib = ctypes.CDLL(str(so))
    lib.wt_gust.argtypes = [D, D, D, ctypes.c_int]
    lib.wt_gust.restype = D
    lib.wt_f.argtypes = [D, PD]
    lib.wt_second.argtypes = [D, D, PD, ctypes.c_char_p, ctypes.c_size_t]
    lib.wt_init.argtypes = [PD, D, PD, ctypes.c_char_p, ctypes.c_size_t]
    return lib


def _r_grid() -> np.ndarray:
    """T/tau values: 3000 log-spaced over 1e-9 .. 300 (both branches of f), r = 1/2 and the
    doubles next to it, and the periods of the project's scenarios."""
    half = [0.5, math.nextafter(0.5, 0.0), math.nextafter(0.5, 1.0), 0.25, 1.0]
    return np.concatenate([np.logspace(-9.0, math.log10(300.0), 3000), half])


def test_f_series_and_filters_bit_equal(lib) -> None:
    f = D()
    out = (D * 7)()
    msg = ctypes.create_string_buffer(256)
    n_series = 0
    for r in _r_grid():
        r = float(r)
        assert lib.wt_f(r, ctypes.byref(f)) == 0
        assert f.value == W._f_series(r), r
        n_series += r <= W.SERIES_MAX_R
        # second(tau) at T = r*tau with tau = 1: r exactly
        assert lib.wt_second(r, 1.0, out, msg, len(msg)) == 0, msg.value
        _, _, fv, _ = W.discrete_filters(r, 1.0, 1.0, 1.0)
        assert list(out) == list(fv), r
    assert n_series > 2000 and len(_r_grid()) - n_series > 500  # both branches exercised


@pytest.mark.parametrize("shape", [W.GUST_PULSE, W.GUST_RAMP])
def test_gust_profile_bit_equal(lib, shape) -> None:
    rng = np.random.default_rng([12, shape])
    length, amp = 2.7, -3.3
    edges = [0.0, -0.0, length / 2.0, length, math.nextafter(length, 0.0),
             math.nextafter(length, 9.0), math.nextafter(0.0, -1.0), 5e-324]
    for s in [*edges, *rng.uniform(-1.0, 4.0, 4000)]:
        assert lib.wt_gust(float(s), amp, length, shape) == W.gust_profile(float(s), amp, length,
                                                                            shape), s


def _variable_array(params: dict) -> ctypes.Array:
    from quadsim.fmus.native import variables

    vs = variables("Wind")
    v = (D * len(vs))(*[start_number(x) for x in vs])
    for k, x in params.items():
        v[next(i.vr for i in vs if i.name == k)] = float(x)
    return v


@pytest.mark.parametrize("params", [
    {},
    {"turbulence_altitude": 0.0, "turbulence_period": 0.003},              # below 10 ft
    {"turbulence_altitude": 120.0, "wind_speed_20ft": 23.15, "turbulence_airspeed": 40.0,
     "turbulence_period": 0.02, "turbulence_heading": 2.1},
    {"turbulence_altitude": 304.8, "turbulence_period": 0.5, "turbulence_airspeed": 20.0,
     "turbulence_heading": -0.7},                                           # 1000 ft exactly
    {"turbulence_altitude": 3.048, "turbulence_period": 0.5, "turbulence_airspeed": 20.0},
])
def test_constants_bit_equal(lib, params) -> None:
    """The intensities, filter coefficients and heading of reset(): the same doubles."""
    py = W.Wind(W.WindParams(**params))
    consts = (D * 21)()
    msg = ctypes.create_string_buffer(256)
    assert lib.wt_init(_variable_array(params), 0.0, consts, msg, len(msg)) == 0, msg.value
    a_u, b_u, fv, fw = py._filters
    expected = [*py.sigmas, a_u, b_u, *fv, *fw, *py._heading]
    assert list(consts) == expected


OVERLONG_PERIODS = [  # (parameters, filter named): T/tau beyond wind.R_MAX = 350
    ({"turbulence_period": 400.0, "turbulence_airspeed": 100.0}, "w"),   # r = 13123 (10 ft)
    ({"turbulence_period": 10.0, "turbulence_airspeed": 1000.0}, "w"),   # r = 3281
    ({"turbulence_period": 1e6}, "w"),                  # the default airspeed, r = 2.5e6
    ({"turbulence_period": 1e300, "turbulence": True}, "w"),  # r = 1e300/tau_w = 2.5e300
    ({"turbulence_period": 4000.0, "turbulence_airspeed": 100.0,  # 1000 ft: L_v = L_w
      "turbulence_altitude": 304.8}, "v"),
]


@pytest.mark.parametrize("params, axis", OVERLONG_PERIODS)
def test_an_overlong_period_is_refused_like_the_python(lib, params, axis) -> None:
    """Where the sampled filters cannot be computed (exp(2 T/tau) overflows a double beyond
    T/tau = 354.9; R_MAX = 350), the Python model refuses with a ParameterError naming the
    period, the airspeed and the altitude (not the OverflowError of math.expm1), and the
    twin's initialise refuses with the same text: the same r, tau and largest period, as the
    same doubles."""
    from quadsim.components.units import ParameterError

    with pytest.raises(ParameterError) as info:
        W.Wind(W.WindParams(**params))
    text = str(info.value)
    assert text.startswith("wind: parameter turbulence_period = ")
    for name in ("turbulence_airspeed", "turbulence_altitude", f"the {axis} turbulence filter"):
        assert name in text, text
    msg = ctypes.create_string_buffer(1024)
    consts = (D * 21)()
    assert lib.wt_init(_variable_array(params), 0.0, consts, msg, len(msg)) == 1
    assert f"wind: {msg.value.decode()}" == text


def test_the_longest_period_is_allowed_in_both(lib) -> None:
    """The largest period the refusal suggests runs (in Python and in C, to the same
    constants); the next double refuses in both."""
    from quadsim.components.units import ParameterError

    base = {"turbulence_airspeed": 1000.0, "turbulence": True}
    with pytest.raises(ParameterError) as info:
        W.Wind(W.WindParams(turbulence_period=10.0, **base))
    longest = float(str(info.value).split("turbulence_period <= ")[1].split(" s")[0])
    assert longest == pytest.approx(W.R_MAX * W.FOOT * 10.0 / 1000.0, rel=1e-15)
    params = {"turbulence_period": longest, **base}
    py = W.Wind(W.WindParams(**params))
    consts = (D * 21)()
    msg = ctypes.create_string_buffer(1024)
    assert lib.wt_init(_variable_array(params), 0.0, consts, msg, len(msg)) == 0, msg.value
    a_u, b_u, fv, fw = py._filters
    assert list(consts) == [*py.sigmas, a_u, b_u, *fv, *fw, *py._heading]
    beyond = {**params, "turbulence_period": math.nextafter(longest, math.inf)}
    with pytest.raises(ParameterError):
        W.Wind(W.WindParams(**beyond))
    assert lib.wt_init(_variable_array(beyond), 0.0, consts, msg, len(msg)) == 1


# ---- (2) the native FMU against the pythonfmu adapter ----------------------------------------
GUST_AXES = {"x": (0.35, 0.8, 2.5), "y": (0.9, 1.25, -1.75), "z": (1.6, 0.5, 0.8)}
"""axis: (start s, length s, amplitude m/s) of the gust cases"""


def _gust_params(shape: int) -> dict:
    out = {"gust": True, "gust_shape": shape}
    for a, (t0, length, amp) in GUST_AXES.items():
        out.update({f"gust_start_{a}": t0, f"gust_length_{a}": length,
                    f"gust_amplitude_{a}": amp})
    return out


def _gust_times(rng: np.random.Generator) -> np.ndarray:
    """Communication points: random, plus each gust's start, middle and end exactly (and the
    doubles beside them), up to 3 s."""
    marks = {0.0, 3.0}
    for t0, length, _ in GUST_AXES.values():
        for t in (t0, t0 + length / 2.0, t0 + length):
            marks.update({t, math.nextafter(t, 0.0), math.nextafter(t, 9.0)})
    return np.array(sorted(marks | set(rng.uniform(0.0, 3.0, 600).tolist())))


def _run(native_fmus, params, steps, times=None, t0=0.0, changes=None):
    fmu, unzipped = native_fmus["Wind"]
    native = NativeInstance(fmu, unzipped, "wind")
    try:
        a, b, names = run_pair(native, PythonInstance("Wind", "wind"), params,
                               np.empty((len(steps), 0)), steps, t0=t0, times=times,
                               changes=changes)
    finally:
        native.close()
    assert np.array_equal(a, b), first_difference(a, b, names)
    return b, {n: j for j, n in enumerate(names)}


def test_still_air_and_steady_wind(native_fmus) -> None:
    h = np.full(500, 1e-3)
    b, col = _run(native_fmus, {}, h)
    assert not b[:, [col["wind_x"], col["wind_y"], col["wind_z"]]].any()  # defaults: W = 0
    assert (b[:, col["last_sample"]] == -1.0).all()  # no sampled part
    b, col = _run(native_fmus, {"steady": True, "steady_x": 4.0, "steady_y": -1.5,
                                "steady_z": 0.25}, h)
    assert (b[:, col["wind_x"]] == 4.0).all() and (b[:, col["wind_z"]] == 0.25).all()


@pytest.mark.parametrize("shape", [W.GUST_PULSE, W.GUST_RAMP])
def test_gusts_bit_equal_at_their_edges(native_fmus, shape) -> None:
    rng = np.random.default_rng([12, 1, shape])
    times = _gust_times(rng)
    params = {**_gust_params(shape), "steady": True, "steady_y": 0.5}
    b, col = _run(native_fmus, params, np.diff(times), times=times)
    t = times
    for a, (t0, length, amp) in GUST_AXES.items():
        y = b[:, col[f"wind_{a}"]] - (0.5 if a == "y" else 0.0)
        s = t - t0
        assert (y[s < 0.0] == 0.0).all() and y[t == t0] == 0.0  # 0 up to and at the start
        peak = t == t0 + length / 2.0
        after = s > length
        if shape == W.GUST_PULSE:
            assert abs(y[peak][0] - amp) <= 1e-15 * abs(amp)  # (A/2)(1 - cos(pi))
            assert (y[after] == 0.0).all()
        else:
            assert abs(y[peak][0] - amp / 2.0) <= 1e-15 * abs(amp)
            assert (y[after] == amp).all() and y[t == t0 + length][0] == amp
        inside = (s > 0.0) & (s < length)
        # blowing in between (zero only a rounding away from the ends: cos(s) = 1 there)
        assert inside.sum() > 30 and (np.abs(y[inside]) > 1e-3 * abs(amp)).mean() > 0.9


TURBULENCE_CASES = {
    # (parameters, steps: "1ms" or "variable", start time, steps)
    "default_light": ({"turbulence": True}, "1ms", 0.0, 20000),
    "moderate_heading": ({"turbulence": True, "wind_speed_20ft": 30 * W.KNOT,
                          "turbulence_airspeed": 30 * W.KNOT, "turbulence_heading": 0.9,
                          "seed": 3}, "1ms", 0.0, 12000),
    "variable_steps_offgrid_start": ({"turbulence": True, "turbulence_period": 0.004,
                                      "turbulence_altitude": 60.0, "seed": 11,
                                      "turbulence_heading": -2.5}, "variable", 0.3713, 6000),
    "both_filter_branches": ({"turbulence": True, "turbulence_period": 0.5,
                              "turbulence_airspeed": 20.0, "turbulence_altitude": 3.048},
                             "variable", 0.0, 3000),
    "fine_period": ({"turbulence": True, "turbulence_period": 1e-3, "seed": 0}, "1ms", 0.0,
                    5000),
}


@pytest.mark.parametrize("case", sorted(TURBULENCE_CASES))
def test_turbulence_bit_equal(native_fmus, case) -> None:
    params, steps, t0, n = TURBULENCE_CASES[case]
    rng = np.random.default_rng([12, 2, sorted(TURBULENCE_CASES).index(case)])
    T = params.get("turbulence_period", 0.01)
    h = np.full(n, 1e-3) if steps == "1ms" else rng.uniform(1e-4, 3.2 * T, n)
    b, col = _run(native_fmus, params, h, t0=t0)
    t = t0 + np.concatenate([[0.0], np.cumsum(h)])
    k = b[:, col["last_sample"]]
    # the sample counter is the last instant k*T at or before t (the update ran up to there)
    assert k[0] == math.ceil(t0 / T - 1e-9) - 1
    assert np.abs(k[1:] - np.floor(t[1:] / T + 1e-9)).max() <= 1.0
    samples = k[-1] - k[0]
    assert samples >= n // 10 if steps == "1ms" else samples > 1000
    w = b[:, [col["wind_x"], col["wind_y"], col["wind_z"]]]
    assert np.isfinite(w).all() and (np.std(w, axis=0) > 0.0).all()
    if steps == "variable":  # steps over several sample periods happened
        assert (np.diff(k) >= 2).any()


def test_everything_with_mid_run_steady_changes(native_fmus) -> None:
    """Steady wind, gusts and turbulence together; the steady wind switched on, changed and
    switched off again mid-run (tunable: fmi2SetReal/fmi2SetBoolean in stepComplete)."""
    params = {**_gust_params(W.GUST_RAMP), "turbulence": True, "turbulence_heading": 0.4,
              "turbulence_altitude": 30.0, "seed": 5}
    changes = {400: {"steady": True, "steady_x": 3.0, "steady_y": -2.0},
               1200: {"steady_x": -1.0, "steady_z": 0.75},
               2100: {"steady": False},
               2600: {"steady": True, "steady_y": 4.5}}
    h = np.full(3000, 1e-3)
    b, col = _run(native_fmus, params, h, changes=changes)
    # row k is read after step k's changes (before the step): the wind jumps by the change
    wx = b[:, col["wind_x"]]
    assert wx[400] - wx[399] == pytest.approx(3.0, abs=0.5)
    assert wx[1200] - wx[1199] == pytest.approx(-4.0, abs=0.5)


def test_state_round_trip(native_fmus, tmp_path) -> None:
    """getFMUstate mid-run, more steps, setFMUstate: the same continuation, bit for bit, as
    the straight Python run; a serialised state continues the same in a fresh instance (of
    a second unpacked copy: fmpy unmaps a library at the first freeLibrary of its path, so two
    instances of one unpacked FMU could not be freed one after the other)."""
    params = {"turbulence": True, "gust": True, "gust_amplitude_x": 2.0, "gust_start_x": 0.1,
              "gust_length_x": 0.5, "seed": 9, "turbulence_period": 0.003}
    fmu, unzipped = native_fmus["Wind"]
    py = PythonInstance("Wind", "wind")
    native = NativeInstance(fmu, unzipped, "wind")
    other = NativeInstance(fmu, unzip(fmu, tmp_path / "copy"), "wind_b")
    try:
        vrs = [v.valueReference for v in native.md.modelVariables
               if v.causality in ("output", "local")]
        py.start(params)
        native.start(params)
        other.start({"seed": 1})
        t, h = 0.0, 1e-3
        for _ in range(200):
            native.step(t, h)
            py.step(t, h)
            t += h
        state = native.fmu.getFMUstate()
        blob = native.fmu.serializeFMUstate(state)
        t_mid = t

        def continue_(inst, t):
            rows = []
            for _ in range(300):
                inst.step(t, h)
                t += h
                rows.append(inst.get_reals(vrs))
            return np.array(rows)

        reference = continue_(py, t_mid)
        first = continue_(native, t_mid)
        native.fmu.setFMUstate(state)
        again = continue_(native, t_mid)
        restored = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(restored)
        moved = continue_(other, t_mid)
        for got in (first, again, moved):
            assert np.array_equal(got, reference)
        other.fmu.freeFMUstate(restored)
        native.fmu.freeFMUstate(state)
    finally:
        native.close()
        other.close()


REFUSALS = [
    ({"turbulence_altitude": 400.0}, ("wind: parameter turbulence_altitude = 400.0 m is above "
                                      "the low-altitude model's 1000 ft (304.8 m)")),
    ({"seed": -3}, "wind: parameter seed = -3 must be >= 0"),
    ({"turbulence_period": 0.0}, "wind: parameter turbulence_period = 0.0 must be > 0"),
    ({"gust_shape": 2}, "wind: parameter gust_shape = 2 is not one of 0 (1-cosine pulse"),
    ({"turbulence_altitude": -1.0}, "wind: parameter turbulence_altitude = -1.0 must be >= 0"),
    ({"turbulence_period": 10.0, "turbulence_airspeed": 1000.0},
     ("wind: parameter turbulence_period = 10.0 s is too long for turbulence_airspeed = 1000.0 "
      "m/s at turbulence_altitude = 3.048 m: it spans 3280.8398950131236 time constants of the "
      "w turbulence filter (L_w/V = 0.003048 s), more than the 350.0 its sampled form can be "
      "computed for: use turbulence_period <= 1.0668 s or a lower turbulence_airspeed")),
]


@pytest.mark.parametrize("params, message", REFUSALS)
def test_parameter_refusals_are_the_pythons(native_fmus, params, message) -> None:
    from quadsim.components.units import ParameterError

    fmu, unzipped = native_fmus["Wind"]
    inst = NativeInstance(fmu, unzipped, "wind")
    try:
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        for k, v in params.items():
            inst.set(k, v)
        with pytest.raises(FMICallException) as info:
            inst.fmu.exitInitializationMode()
        assert info.value.status == FMI2_ERROR
        text = inst.errors()[-1]
    finally:
        inst.close()
    assert message in text
    py = PythonInstance("Wind", "wind")
    py.slave.setup_experiment(0.0)
    py.slave.enter_initialization_mode()
    for k, v in params.items():
        py.set(k, v)
    with pytest.raises(ParameterError) as perr:
        py.slave.exit_initialization_mode()
    assert text == str(perr.value)


def test_a_bad_steady_wind_mid_run_is_refused(native_fmus) -> None:
    fmu, unzipped = native_fmus["Wind"]
    inst = NativeInstance(fmu, unzipped, "wind")
    try:
        inst.start({"steady": True, "steady_x": 1.0})
        inst.step(0.0, 1e-3)
        with pytest.raises(FMICallException):
            inst.set("steady_x", float("inf"))
        # the Python adapter's words (units.check_params on the new parameter set)
        assert inst.errors()[-1] == "wind: parameter steady_x = inf is not a finite number"
    finally:
        inst.close()


def test_fixed_parameters_cannot_change_mid_run(native_fmus) -> None:
    fmu, unzipped = native_fmus["Wind"]
    inst = NativeInstance(fmu, unzipped, "wind")
    try:
        inst.start({})
        inst.step(0.0, 1e-3)
        with pytest.raises(FMICallException):
            inst.set("turbulence_period", 0.02)
        assert "turbulence_period is fixed" in inst.errors()[-1]
    finally:
        inst.close()


# ---- (3) the closed loop ----------------------------------------------------------------------
#: the gust scenario with its gusts moved into the first seconds (they start at 13 s and later)
EARLY_GUSTS = {"wind.gust_start_x": 0.3, "wind.gust_start_y": 0.6, "wind.gust_start_z": 0.9,
               "wind.gust_length_x": 1.0, "wind.gust_length_y": 1.0, "wind.gust_length_z": 0.8}


@pytest.mark.integration
@pytest.mark.parametrize("scenario, overrides", [("wind_gust", EARLY_GUSTS),
                                                 ("wind_turbulence_moderate", {})])
def test_native_wind_flight_bit_equal_to_python(native_fmus, scenario, overrides) -> None:
    """The wind scenarios through the native FMUs (every component, Wind included) under the
    fmpy master equal the in-process Python flight on every column (2 s, 1 ms)."""
    from quadsim.orchestrator.application.api import simulate

    assert "Wind" in native_fmus
    folder = next(iter(native_fmus.values()))[0].parent
    actions = [(1.2, "wind.steady", True), (1.2, "wind.steady_y", -2.0)]
    nat = simulate(scenario, stop_time=2.0, native=True, fmu_dir=folder, overrides=overrides,
                   actions=actions)
    py = simulate(scenario, stop_time=2.0, in_process=True, overrides=overrides,
                  actions=actions)
    assert nat.dtype.names == py.dtype.names and len(nat) == len(py) == 2001
    differing = [n for n in py.dtype.names if not np.array_equal(nat[n], py[n])]
    assert differing == []
    assert np.ptp(py["wind.wind_x"]) > 0.1 and np.ptp(py["wind.wind_z"]) > 0.1  # it blew
    assert (py["wind.wind_y"][py["time"] > 1.2] <= -0.5).any()  # the steady wind came in

