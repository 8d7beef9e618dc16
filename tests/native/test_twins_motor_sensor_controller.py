"""Differential tests of the C twins of Motor, Sensor and Controller and of the C noise
generator (components/native/motor.c, sensor.c, controller.c, qs_noise.h) against the Python
models, which are the reference.

The C files are compiled once per session with ``cc`` into a shared library in a temporary
folder, with the value-reference headers generated from the pythonfmu adapters' model
descriptions (``quadsim.fmus.native.write_headers``); the ``qs_model`` structs are read with
ctypes (no FMI wrapper involved). Each case drives the C twin and the Python ``Model`` with the
same parameters and the same seeded random input sequence, steps both, and compares every
output and every state (continuous and discrete) after every step, and the feedthrough outputs
after each new input.

Tolerances. Controller and sensor: exact equality (``==`` on every double). The C performs the
Python's operations in the Python's order (RK4 as base._RK4_TEMPLATE writes it, Python's float
modulo for the wrapping, the same libm sin/cos/atan2/exp in the same process, no fused
multiply-add), so nothing can differ. Two Python computations that went through BLAS/LAPACK
(whose summation order and fused multiply-adds are their own) are written out in plain float
arithmetic for this: the IMU's W-2/W-3 rotation product (sensor._rx_ry_rz) and the motor's
matrix exponential (components/expm.py). Motor, sensor and controller are then bit-equal on
every path, exact linear steps included. The motor's Lyapunov matrix with Ki_w > 0 (a 6x6
linear solve, motor.lyapunov_p and motor.c's ``ellipsoid``) only decides whether a whole span
is provably linear; :func:`test_motor_ellipsoid_data` bounds its difference.
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import shutil
import subprocess

import numpy as np
import pytest

from quadsim.components.catalogue import CATALOGUE, model_class
from quadsim.fmus.variables import start_number
from quadsim.components.noise import NoiseGenerator
from quadsim.fmus.native import NATIVE_SRC, variables, write_headers

pytestmark = pytest.mark.native

TWINS = ("Motor", "Sensor", "Controller")


# ---- building and loading ----------------------------------------------------------------
class QsModel(ctypes.Structure):
    """components/native/qs_model.h, field for field."""


INIT_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_double), ctypes.c_void_p,
                           ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t)
STEP_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_double), ctypes.c_void_p,
                           ctypes.c_double, ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t)
OUT_FN = ctypes.CFUNCTYPE(None, ctypes.POINTER(ctypes.c_double), ctypes.c_void_p,
                          ctypes.c_double)
QsModel._fields_ = [("name", ctypes.c_char_p), ("n_vars", ctypes.c_size_t),
                    ("extra_size", ctypes.c_size_t), ("initialize", INIT_FN),
                    ("step", STEP_FN), ("outputs", OUT_FN)]

SHIM = r"""
#include <stdint.h>
#include "qs_noise.h"
/* the C generator for the known-answer cross-check: n normals of `seed` into out */
void twin_b_normals(uint64_t seed, int n, double *out) {
    qs_noise g;
    qs_noise_seed(&g, seed);
    for (int j = 0; j < n; ++j) out[j] = qs_noise_normal(&g);
}
void twin_b_u64(uint64_t seed, int n, uint64_t *out) {
    qs_noise g;
    qs_noise_seed(&g, seed);
    for (int j = 0; j < n; ++j) out[j] = qs_noise_u64(&g);
}
double twin_b_log(double x) { return qs_log(x); }

/* the motor's twin is compiled here, so that its static helpers can be called too */
#include "motor.c"
void twin_b_expm(int n, const double *a, double *e) { expm(n, a, e); }
int twin_b_ellipsoid(const double *v, int regime, double *out) {
    double A[9], B[6];
    lti_matrices(v, regime, A, B);
    return ellipsoid(v, regime, A, B, out);
}
"""


@pytest.fixture(scope="session")
def lib(tmp_path_factory) -> ctypes.CDLL:
    """The three twins and the generator shim in one shared library (cc -std=c99 -O2)."""
    cc = shutil.which("cc")
    assert cc is not None, "these tests need a C compiler (cc)"
    out = tmp_path_factory.mktemp("twins_b")
    write_headers(out, TWINS)
    (out / "shim.c").write_text(SHIM)
    # motor.c is compiled through the shim (which includes it)
    sources = [str(NATIVE_SRC / f"{CATALOGUE[n].native}.c") for n in TWINS if n != "Motor"]
    so = out / "twins_b.so"
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-fPIC",
           "-shared", f"-I{out}", f"-I{NATIVE_SRC}", *sources, str(out / "shim.c"), "-o",
           str(so), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "warning" not in proc.stderr, proc.stderr  # C99, -Wall -Wextra -pedantic clean
    return ctypes.CDLL(str(so))


class Twin:
    """One C twin instance: its variable array and extra block, FMI-like calls."""

    def __init__(self, lib: ctypes.CDLL, fmu: str, params: dict) -> None:
        self.model = QsModel.in_dll(lib, f"QS_MODEL_{fmu.upper()}")
        self.vars = variables(fmu)
        self.vr = {v.name: v.vr for v in self.vars}
        assert self.model.n_vars == len(self.vars)
        assert self.model.name.decode() == fmu
        self.v = (ctypes.c_double * len(self.vars))(*[start_number(v) for v in self.vars])
        self.extra = ctypes.create_string_buffer(max(1, self.model.extra_size))
        self.msg = ctypes.create_string_buffer(512)
        for name, value in params.items():
            self.v[self.vr[name]] = float(value)

    def init(self, t0: float = 0.0) -> int:
        return self.model.initialize(self.v, self.extra, t0, self.msg, len(self.msg))

    def set_inputs(self, names: tuple, u: tuple, t: float) -> None:
        for n, x in zip(names, u):
            self.v[self.vr[n]] = x
        self.model.outputs(self.v, self.extra, t)

    def step(self, t: float, h: float) -> None:
        rc = self.model.step(self.v, self.extra, t, h, self.msg, len(self.msg))
        assert rc == 0, self.msg.value.decode()

    def get(self, names) -> list[float]:
        return [self.v[self.vr[n]] for n in names]


def state_names(cls) -> tuple[list[str], list[str]]:
    """FMU names of the continuous and discrete states (adapter naming: 'state.' prefix on a
    clash)."""
    taken = {f.name for f in dataclasses.fields(cls.Params)}
    taken |= {p.name for p in cls.inputs} | {p.name for p in cls.outputs}
    xs, ds = [], []
    for n in cls.state_names:
        xs.append("state." + n if n in taken else n)
        taken.add(xs[-1])
    for n in cls.discrete_names:
        ds.append("discrete." + n if n in taken else n)
        taken.add(ds[-1])
    return xs, ds


class Case:
    """A Python model and its C twin with the same parameters, compared step by step."""

    def __init__(self, lib, fmu: str, params: dict, t0: float = 0.0) -> None:
        self.cls = model_class(fmu)
        self.py = self.cls(self.cls.Params(**params))
        self.py.reset(t0)
        self.c = Twin(lib, fmu, params)
        rc = self.c.init(t0)
        assert rc == 0, self.c.msg.value.decode()
        self.in_names = tuple(p.name for p in self.cls.inputs)
        self.out_names = tuple(p.name for p in self.cls.outputs)
        self.x_names, self.d_names = state_names(self.cls)
        self.t = t0

    def set_inputs(self, u) -> None:
        u = tuple(float(a) for a in u)
        self.py.set_inputs(u)
        self.c.set_inputs(self.in_names, u, self.t)

    def step(self, h: float) -> None:
        self.py.step(self.t, h)
        self.c.step(self.t, h)
        self.t = self.t + h

    def set_param(self, name: str, value: float) -> None:
        """A tunable parameter changed mid-run (as the adapter does: a new Params)."""
        self.py.p = dataclasses.replace(self.py.p, **{name: value})
        self.c.v[self.c.vr[name]] = float(value)
        self.c.model.outputs(self.c.v, self.c.extra, self.t)

    def values(self) -> tuple[np.ndarray, np.ndarray]:
        """(Python, C): outputs, states, discrete states, in that order."""
        py = list(self.py.output(self.py.t, self.py.x, self.py.d, self.py.u))
        py += list(self.py.x) + list(self.py.d)
        c = self.c.get(self.out_names + tuple(self.x_names) + tuple(self.d_names))
        return np.array(py, dtype=float), np.array(c, dtype=float)

    @property
    def names(self) -> list[str]:
        return list(self.out_names) + self.x_names + self.d_names


def run_case(lib, fmu: str, params: dict, inputs: np.ndarray, h: float, *, t0: float = 0.0,
             hold: int = 1, tunes: dict | None = None, scale_tol=None) -> dict:
    """Drive both with ``inputs`` (one row per step; a new row every ``hold`` steps) and
    compare after each new input (feedthrough) and after each step. ``scale_tol(name)`` gives
    the allowed absolute difference relative to max(1, |value|) per variable (None: exact
    equality). ``tunes`` maps a step index to {parameter: value}. Returns the largest
    differences, per variable, as {name: (abs, rel)}."""
    case = Case(lib, fmu, params, t0)
    names = case.names
    worst = {n: (0.0, 0.0) for n in names}

    def compare(where: str) -> None:
        py, c = case.values()
        if np.array_equal(py, c, equal_nan=True):
            return
        for j, n in enumerate(names):
            a, b = py[j], c[j]
            if a == b or (math.isnan(a) and math.isnan(b)):
                continue
            d = abs(a - b)
            rel = d / max(abs(a), 1e-300)
            w = worst[n]
            worst[n] = (max(w[0], d), max(w[1], rel))
            if scale_tol is None or scale_tol(n) is None:
                raise AssertionError(f"{fmu} {params}: {n} at {where}: Python {a!r} != C {b!r}")
            tol = scale_tol(n) * max(1.0, abs(a))
            assert d <= tol, (f"{fmu} {params}: {n} at {where}: Python {a!r}, C {b!r}, "
                              f"difference {d:.3g} > {tol:.3g}")

    compare("t0")
    for k, u in enumerate(inputs):
        if tunes and k in tunes:
            for name, value in tunes[k].items():
                case.set_param(name, value)
            compare(f"tune at step {k}")
        if k % hold == 0:
            case.set_inputs(u)
            compare(f"inputs of step {k} (t = {case.t!r})")
        case.step(h)
        compare(f"step {k} (t = {case.t!r})")
    return worst


# ---- the generator -------------------------------------------------------------------------
def test_noise_generator_c_equals_python(lib) -> None:
    """qs_noise.h and noise.py give identical integers and normals (exact: integer arithmetic
    and correctly rounded operations only), for the IMU's seeds and extreme seeds; qs_log is
    the same function in both."""
    n = 5000
    lib.twin_b_normals.argtypes = [ctypes.c_uint64, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
    lib.twin_b_u64.argtypes = [ctypes.c_uint64, ctypes.c_int, ctypes.POINTER(ctypes.c_uint64)]
    lib.twin_b_log.argtypes = [ctypes.c_double]
    lib.twin_b_log.restype = ctypes.c_double
    for seed in (0, 1, 2, 3, 4, 5, 6, 7, 12345, 2**63, 2**64 - 1):
        out = (ctypes.c_double * n)()
        lib.twin_b_normals(seed, n, out)
        assert list(out) == NoiseGenerator(seed).normals(n), seed
        ints = (ctypes.c_uint64 * 8)()
        lib.twin_b_u64(seed, 8, ints)
        g = NoiseGenerator(seed)
        assert list(ints) == [g.next_u64() for _ in range(8)], seed
    # the known answers pinned in tests/components/test_noise.py, from the C side
    out = (ctypes.c_double * 6)()
    lib.twin_b_normals(1, 6, out)
    assert list(out) == [1.884396104787977, 0.18978089448693036, 1.302090250702661,
                         -1.9094343319583578, 0.43832091511541, -0.7923272422638171]
    ints = (ctypes.c_uint64 * 2)()
    lib.twin_b_u64(0, 2, ints)
    assert list(ints) == [0x99EC5F36CB75F2B4, 0xBF6E1F784956452A]
    from quadsim.components.noise import qs_log
    rng = np.random.default_rng(3)
    for x in np.concatenate([rng.random(2000), 2.0 ** rng.uniform(-1000, 1000, 2000)]):
        assert lib.twin_b_log(float(x)) == qs_log(float(x))


# ---- random input sequences ----------------------------------------------------------------
def random_inputs(seed: int, n: int, spec: list[tuple[float, float, float]]) -> np.ndarray:
    """n rows; column j a random walk around ``mean`` with step ``walk`` plus white noise of
    ``jitter`` (spec[j] = (mean, walk, jitter)), seeded."""
    rng = np.random.default_rng(seed)
    cols = []
    for mean, walk, jitter in spec:
        cols.append(mean + np.cumsum(rng.normal(0.0, walk, n)) + rng.normal(0.0, jitter, n))
    return np.column_stack(cols)


# ---- controller ----------------------------------------------------------------------------
def controller_inputs(seed: int, n: int) -> np.ndarray:
    """z_ddot_meas, rates, attitude, references, sticks: wide enough that phi_s and theta_s
    wrap (rates of several rad/s for seconds), z_s sits on its 0 limit (z_ddot > 0 phases),
    the sticks and the throttle saturate and the tilt division sees large angles."""
    u = random_inputs(seed, n, [
        (0.0, 0.3, 1.0),   # z_ddot_meas
        (3.0, 0.2, 1.0),   # phi_dot_meas: drifts, phi_s wraps
        (-4.0, 0.2, 1.0),  # theta_dot_meas
        (0.0, 0.1, 0.5),   # psi_dot_meas
        (0.0, 0.05, 0.2),  # phi_meas
        (0.0, 0.05, 0.2),  # theta_meas
        (-1.0, 0.05, 0.1),  # z_ref
        (0.0, 0.02, 0.05),  # phi_ref
        (0.0, 0.02, 0.05),  # theta_ref
        (0.0, 0.05, 0.2),  # psi_dot_ref
        (0.5, 0.1, 0.3),   # throttle: beyond [0, 1]
        (0.0, 0.1, 0.5),   # stick_roll: beyond [-1, 1]
        (0.0, 0.1, 0.5),   # stick_pitch
        (0.0, 0.1, 0.8),   # stick_yaw
    ])
    half = n // 2
    u[half:half + n // 5, 0] = 50.0  # vz_s > 0 pushes z_s onto its limit 0
    return u


CONTROLLER_CASES = [
    {},
    {"use_cf_attitude": True},
    {"Kd_psi": 0.05},
    {"mode": 1, "Ki_theta": 0.1},
    {"mode": 1, "use_cf_attitude": True, "Kd_psi": 0.02},
    {"mode": 1, "Ts": 2.5e-3},
    {"mode": 2},
    {"mode": 2, "rw_corrected": True, "use_cf_attitude": True},
    {"mode": 2, "Kd_psi": 0.1, "Ts": 4e-4},
    {"mode": 0, "Ts": 3e-3, "Kd_psi": 0.1, "b": 1.5e-5, "d": 2e-7, "l": 0.3},
]


@pytest.mark.parametrize("params", CONTROLLER_CASES, ids=lambda p: repr(p))
@pytest.mark.parametrize("h", [1e-3, 7e-4])
def test_controller_twin_bit_equal(lib, params: dict, h: float) -> None:
    """Every output, state and discrete state equal to the last bit, every step, after every
    input change and after retuning gains mid-run (3 s of random inputs held 1-3 steps)."""
    n = int(round(3.0 / h))
    u = controller_inputs(7 + len(params), n)
    tunes = {n // 3: {"Kp_phi": 3.0, "Ki_z": 0.7, "Kd_theta": 0.2}}
    run_case(lib, "Controller", params, u, h, hold=2, tunes=tunes)


def test_controller_twin_start_time_and_exits(lib) -> None:
    """A start time off the sample grid (t0 = 0.0123 s) and a bad parameter: the sample index
    starts as the Python's; Ts > 1 s and a negative gain are refused with a message."""
    u = controller_inputs(3, 800)
    run_case(lib, "Controller", {"mode": 1}, u, 1e-3, t0=0.0123)
    for bad, text in (({"Ts": 2.0}, "Ts"), ({"Kp_z": -1.0}, "Kp_z"), ({"mode": 3}, "mode")):
        twin = Twin(lib, "Controller", bad)
        assert twin.init(0.0) != 0
        assert text in twin.msg.value.decode()


# ---- sensor --------------------------------------------------------------------------------
def sensor_inputs(seed: int, n: int) -> np.ndarray:
    """Accelerations around (0, 0, g), rates drifting by several rad/s (the IMU's phi and theta
    wrap, psi does not), plant angles beyond +-pi."""
    return random_inputs(seed, n, [
        (0.0, 0.2, 1.0), (0.0, 0.2, 1.0), (9.81, 0.2, 1.0),
        (4.0, 0.1, 0.5), (-3.0, 0.1, 0.5), (2.0, 0.1, 0.5),
        (0.0, 0.2, 0.3), (1.0, 0.2, 0.3), (-2.0, 0.2, 0.3)])


SENSOR_CASES = [
    {},
    {"noise": True},
    {"noise": True, "lag": True, "seed": 17},
    {"noise": True, "noise_period": 2.5e-3, "noise_variance": 0.04},
    {"noise": True, "noise_period": 4e-4, "lag": True, "lag_pole": 1000.0},
    {"lag": True, "subtract": True, "X_dot_dot_bias": 0.1, "Y_dot_dot_bias": -0.2,
     "Z_dot_dot_bias": 10.8, "Phi_dot_bias": 0.6, "Theta_dot_bias": 0.59,
     "Psi_dot_bias": 0.61, "Accel_bias": 1.0, "Gyro_bias": 0.6},
    {"subtract": True, "fix_gravity": True, "noise": True, "Z_dot_dot_bias": 1.0},
    {"z_pass_through": False, "angles_from_plant": True, "noise": True},
    {"cf_specific_force": True, "g": 9.7, "cf_T": 0.5},
    {"angles_from_plant": True, "cf_specific_force": True, "lag": True},
]
ROTATIONS = [1, 2, 3]


@pytest.mark.parametrize("rotation", ROTATIONS)
@pytest.mark.parametrize("params", SENSOR_CASES, ids=lambda p: repr(p))
def test_sensor_twin(lib, params: dict, rotation: int) -> None:
    """Every output, state and discrete state (held noise samples included) equal to the last
    bit each step over 1.5 s of random inputs at h = 1 ms and h = 0.7 ms (noise instants inside the steps)."""
    p = {**params, "rotation": rotation}
    for h in (1e-3, 7e-4):
        n = int(round(1.5 / h))
        run_case(lib, "Sensor", p, sensor_inputs(5 + rotation, n), h, hold=3)


def test_sensor_twin_start_time_and_errors(lib) -> None:
    """A start time off the noise grid gives the Python's sample index and draws; a negative
    seed and an unknown rotation are refused with a message."""
    run_case(lib, "Sensor", {"noise": True, "lag": True}, sensor_inputs(1, 500), 1e-3,
             t0=0.0104)
    for bad, text in (({"seed": -1}, "seed"), ({"rotation": 4}, "rotation"),
                      ({"lag_pole": 0.0}, "lag_pole")):
        twin = Twin(lib, "Sensor", bad)
        assert twin.init(0.0) != 0
        assert text in twin.msg.value.decode()


# ---- motor ---------------------------------------------------------------------------------
def motor_inputs(seed: int, n: int, open_loop: bool = False) -> np.ndarray:
    """omega_cmd around 2500 rad/s with jumps of +-1500 rad/s every 60 steps (the voltage
    clamps at 0 and at v_batt, coasting at i = 0), v_batt around 10.7 V, i_avail 84 A with
    windows of 2 A, and of 1.5 A or 0 A (a drained battery) in the second half of each high
    command (the current clamp, the state i winding up above it), v_cmd around 6 V
    with excursions below 0 and above the supply (open loop)."""
    rng = np.random.default_rng(seed)
    u = random_inputs(seed, n, [(2500.0, 3.0, 1.0), (10.7, 0.01, 0.01), (84.0, 0.0, 0.0),
                                (6.0, 0.05, 0.5)])
    for k in range(n):
        block = k // 60
        if block % 3 == 1:
            u[k, 0] += 1500.0
            u[k, 3] += 9.0
        elif block % 3 == 2:
            u[k, 0] -= 2400.0 if rng.random() < 0.5 else 1500.0
            u[k, 3] -= 8.0
        if (k // 45) % 4 == 3:
            u[k, 2] = 2.0
        if block % 3 == 1 and k % 60 >= 30:  # a drained (0 A) or nearly drained battery
            u[k, 2] = 0.0 if (block // 3) % 2 else 1.5
    if open_loop:
        u[:, 0] = 0.0
    return u


MOTOR_CASES = [
    {},
    {"Ki_w": 0.1},
    {"loop": 1, "supply": 1},
    {"loop": 1, "supply": 0, "current_clamp": False},
    {"supply": 2},
    {"supply": 1, "v_max": 9.0, "Kp_w": 0.5},
    {"current_clamp": False, "h_int": 1e-4},
    {"Ki_w": 0.1, "supply": 2, "h_int": 2e-5},
    {"Kemf": 0.0023657, "Kt": 0.0023657, "R": 0.2, "L": 2e-4, "Jr": 1e-6, "b_m": 3e-6},
]


def motor_run(lib, params: dict, h: float, n: int, scale_tol=None) -> dict:
    u = motor_inputs(11 + len(params), n, open_loop=params.get("loop") == 1)
    tunes = {n // 2: {"Kp_w": params.get("Kp_w", 1.0) * 1.3, "Ki_w": 0.05}}
    return run_case(lib, "Motor", params, u, h, tunes=tunes, scale_tol=scale_tol)


@pytest.mark.parametrize("params", MOTOR_CASES, ids=lambda p: repr(p))
@pytest.mark.parametrize("h", [1e-3, 7e-4])
def test_motor_rk4_path_bit_equal(lib, params: dict, h: float) -> None:
    """exact_linear off: every sub-step is RK4, the same operations in the same order: every
    output and state equal to the last bit, every step, clamps and limits included, the gains
    retuned mid-run."""
    motor_run(lib, {**params, "exact_linear": False}, h, 600)


@pytest.mark.parametrize("params", MOTOR_CASES, ids=lambda p: repr(p))
@pytest.mark.parametrize("h", [1e-3, 7e-4])
def test_motor_exact_linear_bit_equal(lib, params: dict, h: float, exact_steps) -> None:
    """exact_linear on (the default): whole-span exact steps, exact sub-steps, coasting, exact
    steps on the current clamp and RK4 sub-steps where a clamp switches, all equal to the last bit, every step (3 s: the
    voltage clamps, the current clamp, coasting at i = 0, retuned gains). Bit-equal because
    the Python's matrix exponential is components/expm.py, the C's operation for operation,
    and S = -Ad^-1 Bd comes out identical (checked in test_motor_ellipsoid_data). Every exact
    path is exercised (counted on the Python side)."""
    used = exact_steps(("whole", "substep", "coast", "clamped"))
    motor_run(lib, params, h, int(round(3.0 / h)))
    assert used["substep"] > 0, used
    if not params.get("Ki_w"):  # (with the integral, coasting does not apply)
        assert used["whole"] + used["coast"] > 0, used
        if params.get("supply") != 2 and params.get("loop") != 1:
            assert used["coast"] > 0 and used["whole"] > 0, used
        if params.get("current_clamp", True):  # the 2 A windows of i_avail: i winds up above
            assert used["clamped"] > 0, used


def _cexpm(lib, a: np.ndarray) -> np.ndarray:
    n = a.shape[0]
    lib.twin_b_expm.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_double),
                                ctypes.POINTER(ctypes.c_double)]
    src = (ctypes.c_double * (n * n))(*a.ravel().tolist())
    out = (ctypes.c_double * (n * n))()
    lib.twin_b_expm(n, src, out)
    return np.array(out[:]).reshape(n, n)


def test_expm_c_equals_python(lib) -> None:
    """motor.c's expm and components/expm.py: identical doubles on random matrices of every
    Pade degree and with scaling (1-norms 1e-3 to 60, n = 1..6) and on the motor's augmented
    matrices; and within 5e-14*max(1, ||A||_1) of scipy.linalg.expm relative to the result's
    largest entry (the rounding errors of scaling and squaring grow with the norm and the
    number of squarings, differently in the two: measured 4e-16 up to ||A||_1 = 2, 8e-14 at 5,
    1.3e-12 at 60)."""
    import scipy.linalg

    from quadsim.components.expm import expm as py_expm
    from quadsim.components.motor import MotorParams, lti_matrices

    rng = np.random.default_rng(2024)
    mats = []
    for n in range(1, 7):
        for scale in (1e-3, 1e-2, 0.2, 0.8, 2.0, 5.0, 30.0, 60.0):
            a = rng.normal(size=(n, n))
            mats.append(a * scale / max(np.abs(a).sum(axis=0).max(), 1e-300))
    for p in (MotorParams(), MotorParams(Ki_w=0.1), MotorParams(loop=1)):
        for regime in (0, 1):
            A, B = lti_matrices(p, regime)
            M = np.zeros((5, 5))
            M[:3, :3] = A
            M[:3, 3:] = B
            for h in (1e-3, 7e-4, 5e-5, 3.3333e-5, 2e-6):
                mats.append(M * h)
    for a in mats:
        n = a.shape[0]
        c = _cexpm(lib, a)
        py = np.array(py_expm(n, a.ravel().tolist())).reshape(n, n)
        assert np.array_equal(c, py), a
        ref = scipy.linalg.expm(a)
        norm = max(1.0, float(np.abs(a).sum(axis=0).max()))
        assert np.max(np.abs(py - ref)) <= 5e-14 * norm * np.max(np.abs(ref)), a


def test_motor_ellipsoid_data(lib) -> None:
    """The whole-span check's data (motor._ellipsoid) in C: the equilibrium map S identical
    (it enters the state), the Lyapunov matrix P and the gains identical where P is the
    closed form diag(Ad[1,0], -Ad[0,1]) (Ki_w = 0 or open loop); with Ki_w > 0 P comes from
    the 6x6 linear solve of motor.lyapunov_p, written out in the same order in C (bound 1e-11
    relative on P and 1e-12 on the gains). P and the gains only decide
    whether a whole span is provably inside the regime; a decision that differed would move
    the result by rounding only (the sub-steps are exact there too). None in both where the
    regime has no check (integral with a saturated voltage)."""
    from quadsim.components.motor import MotorParams, _ellipsoid

    vs = variables("Motor")
    vr = {v.name: v.vr for v in vs}
    for params in MOTOR_CASES + [{"Ki_w": 0.3, "Kp_w": 2.0}, {"Ki_w": 1.0}, {"Ki_w": 1e-4}]:
        p = MotorParams(**params)
        v = (ctypes.c_double * len(vs))(*[start_number(x) for x in vs])
        for k, x in params.items():
            v[vr[k]] = float(x)
        for regime in (0, 1):
            out = (ctypes.c_double * 16)()
            ok = lib.twin_b_ellipsoid(v, regime, out)
            ref = _ellipsoid(p, regime)
            assert bool(ok) == (ref is not None), (params, regime)
            if ref is None:
                continue
            c, e = np.array(out[:]), np.array(ref, dtype=float)
            assert np.array_equal(c[:7], e[:7]), (params, regime)
            if p.Ki_w == 0.0 or p.loop == 1:
                assert np.array_equal(c, e), (params, regime)
            else:
                np.testing.assert_allclose(c[7:13], e[7:13], rtol=1e-11, atol=0)
                np.testing.assert_allclose(c[13:], e[13:], rtol=1e-12, atol=0)


def test_motor_twin_errors(lib) -> None:
    """Bad parameters are refused with a message naming them (h_int > 1 ms as the Python)."""
    for bad, text in (({"h_int": 2e-3}, "h_int"), ({"L": 0.0}, "L"), ({"supply": 3}, "supply"),
                      ({"Ki_w": -0.1}, "Ki_w"), ({"Jr": math.nan}, "Jr")):
        twin = Twin(lib, "Motor", bad)
        assert twin.init(0.0) != 0
        assert text in twin.msg.value.decode()


def motor_health_inputs(seed: int, n: int) -> np.ndarray:
    """The motor inputs with the fault input health: nominal 1.0, then windows of a weak drive
    (0.6), a dead one (0), out-of-range values (clamped to [0, 1]: -0.3 and 1.4) and a
    recovery."""
    u = motor_inputs(seed, n)
    health = np.ones(n)
    pattern = (1.0, 0.6, 1.0, 0.0, 1.0, -0.3, 0.95, 1.4, 1.0)
    for k in range(n):
        health[k] = pattern[(k // 70) % len(pattern)]
    return np.column_stack([u, health])


@pytest.mark.parametrize("params", [{}, {"exact_linear": False}, {"Ki_w": 0.1},
                                    {"loop": 1, "supply": 1}, {"supply": 2}],
                         ids=lambda p: repr(p))
def test_motor_health_bit_equal(lib, params: dict, exact_steps) -> None:
    """The health input (a weak, dead, clamped and recovered drive): every output and state
    equal to the last bit, every step; a weak drive steps exactly as the nominal motor with
    its gains, voltage limit and commanded voltages scaled by health (counted: exact
    sub-steps of the weak drive's linear data are taken)."""
    weak = exact_steps(("substep",), keep=lambda lin: lin.v_max != params.get("v_max", 12.0))
    n = 2000
    u = motor_health_inputs(5, n)
    if params.get("loop") == 1:
        u[:, 0] = 0.0
    run_case(lib, "Motor", params, u, 1e-3, tunes={n // 2: {"Kp_w": 1.2}})
    if params.get("exact_linear", True):
        assert weak["substep"] > 0


def test_sensor_faults_bit_equal(lib) -> None:
    """The channel faults (tunable): set at the start and switched mid-run (bias steps, stuck
    channels, dropouts, cleared again), with noise, lag and the accel_z channel as z_ddot_ned;
    every output and state equal to the last bit."""
    n = 1500
    u = sensor_inputs(9, n)
    start = {"noise": True, "lag": True, "z_pass_through": False, "bias_step_gyro_psi_dot": 0.2,
             "stuck_accel_y": True, "stuck_value_accel_y": -0.4}
    tunes = {
        300: {"bias_step_accel_x": 0.5, "stuck_gyro_phi_dot": True,
              "stuck_value_gyro_phi_dot": 0.1, "stuck_accel_y": False},
        700: {"dropout_accel_z": True, "dropout_gyro_theta_dot": True,
              "bias_step_accel_z": -1.0},
        1100: {"bias_step_accel_x": 0.0, "stuck_gyro_phi_dot": False, "dropout_accel_z": False,
               "dropout_gyro_theta_dot": False, "bias_step_accel_z": 0.0,
               "bias_step_gyro_psi_dot": 0.0},
    }
    for rotation in (1, 2):
        run_case(lib, "Sensor", {**start, "rotation": rotation}, u, 1e-3, hold=2, tunes=tunes)


# ---- the six native FMUs in the closed loop ------------------------------------------------
@pytest.mark.parametrize("scenario", ["closed_loop", "closed_loop_cf"])
def test_native_flight_bit_equal_to_python(native_fmus, scenario: str) -> None:
    """The thesis flight (and its noisy complementary-filter variant) through the six native
    FMUs under the fmpy master equals the in-process Python flight on every recorded column,
    to the last bit (2 s here; measured over the full 150 s of both scenarios: 0 of 61 columns
    differ). Every twin is bit-equal to its model and the master exchanges the same doubles,
    so any difference would be a twin that drifted from its model."""
    from quadsim.orchestrator.application.api import simulate

    assert {"Plant", "Motor", "Battery", "Sensor", "Controller", "Pilot"} <= set(native_fmus)
    folder = next(iter(native_fmus.values()))[0].parent
    nat = simulate(scenario, stop_time=2.0, fmu_dir=folder)
    py = simulate(scenario, stop_time=2.0, in_process=True)
    assert nat.dtype.names == py.dtype.names and len(nat) == len(py) == 2001
    for name in py.dtype.names:
        assert np.array_equal(np.asarray(nat[name]), np.asarray(py[name])), name
