"""Optimal PI-D tuning by Nelder-Mead on the thesis's quadratic cost (Optimal_PID, section 4.3).

Cost (OptPID.m): with the outputs sampled on a fixed 1 ms grid n = 1..N (N = 5001, t = 0..5 s),

    e_n = r_n - Z_n,   u_n = min(u_z,n, 0)  (the saturated thrust term, kgf, <= 0)
    f_n = Q*e_n^2 + R*u_n^2,      J = 0.01 * sum_{n=1}^{N-1} (f_n + f_{n+1})/2

(``trapz`` without a time vector, so unit spacing: J is 10 times the time integral on 1 ms.)

The 1-D altitude case is the altitude loop of thesis chapter 4 at zero tilt, closed around the
Optimal_PID plant (OC-A mixer, T-A, Z <= 0). The controller's estimator integrates the
measured Z_ddot, which the IMU passes through unchanged, so vz_s = Z_dot and z_s = Z exactly
(same initial value 0, same Z <= 0 limit). The controller's thrust is
U1 = -min(u_z, 0) kgf (mixer inversion followed by the mixer, the mixer round trip), hence

    Z_ddot = g + min(u_z, 0)/m,   u_z = Kp*(Z_d - Z) + Ki*integral(Z_d - Z) - Kd*Z_dot
    Z <= 0 (Simulink's integrator with limits: Z_dot keeps integrating on the ground)
    Z_d = -1 m, every state 0 at t = 0; classical RK4 at h = 1 ms, outputs at the grid points

Search: MATLAB ``fminsearch`` started at x0 = [1, 1, 1]: initial simplex x0 and x0 with one
coordinate scaled by 1.05 (0.00025 for a zero coordinate), TolX = TolFun = 1e-4, at most 200*n
iterations and evaluations, via ``scipy.optimize.minimize(method="Nelder-Mead")`` (whose
coefficients 1, 2, 0.5, 0.5 and stopping test are fminsearch's).
This reproduces the reference optima: J(x0) = 46.608 and the three optima of the table.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from quadsim.components import parameters as P
from quadsim.components.base import rk4

__all__ = [
    "TuneResult", "fminsearch_simplex", "tune", "cost", "altitude_1d", "cost_1d",
    "closed_loop_cost", "tune_altitude", "plot_response", "QR_CASES",
    "DT", "N_SAMPLES", "Z_REF", "X0",
]

logger = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

DT = 1e-3              # s, output grid and RK4 step (Optimal_PID)
N_SAMPLES = 5001       # samples on t = 0..5 s (StopTime 5 s, Optimal_PID)
Z_REF = -1.0           # m, constant altitude demand (NED, Optimal_PID)
X0 = (1.0, 1.0, 1.0)   # (Kp, Ki, Kd) start point of Optimal_PID's Controlled_model.m
COST_SCALE = 0.01      # the 0.01 factor of OptPID.m (Optimal_PID)
SIMPLEX_SCALE = 0.05   # fminsearch: each coordinate perturbed by 5 % ...
SIMPLEX_ZERO = 0.00025  # ... or set to 0.00025 when it is zero
TOL_X = 1e-4           # fminsearch default TolX
TOL_FUN = 1e-4         # fminsearch default TolFun
ITER_PER_DIM = 200     # fminsearch default MaxIter = MaxFunEvals = 200*n

#: the thesis's weightings (Figs 4.23 to 4.25); (1, 10) is the script as saved
QR_CASES: tuple[tuple[float, float], ...] = ((1.0, 1.0), (2.0, 1.0), (1.0, 10.0))

#: controller parameters the closed-loop variant overrides, in (Kp, Ki, Kd) order
DEFAULT_GAIN_NAMES = ("controller.Kp_z", "controller.Ki_z", "controller.Kd_z")


@dataclass(frozen=True)
class TuneResult:
    """Outcome of a Nelder-Mead tuning.

    Attributes
    ----------
    x : ndarray
        optimal gains, shape=(n,)
    fun : float
        cost at ``x``
    x0, fun0 : ndarray, float
        start point and its cost
    nfev, nit : int
        cost evaluations and iterations
    success : bool
        the tolerances were met within the evaluation budget
    """

    x: Array
    fun: float
    x0: Array
    fun0: float
    nfev: int
    nit: int
    success: bool


def fminsearch_simplex(x0: Sequence[float]) -> Array:
    """MATLAB fminsearch's initial simplex: x0, then x0 with coordinate i scaled by 1.05
    (set to 0.00025 if it is 0). Shape (n+1, n)."""
    x0 = np.asarray(x0, dtype=float)
    simplex = [x0.copy()]
    for i in range(x0.size):
        y = x0.copy()
        y[i] = (1.0 + SIMPLEX_SCALE) * y[i] if y[i] != 0 else SIMPLEX_ZERO
        simplex.append(y)
    return np.array(simplex)


def tune(cost_fn: Callable[[Array], float], x0: Sequence[float] = X0, *,
         xatol: float = TOL_X, fatol: float = TOL_FUN, max_iter: int | None = None,
         progress: Callable[[int, int, float], None] | None = None) -> TuneResult:
    """Minimise ``cost_fn`` from ``x0`` with Nelder-Mead started as fminsearch (module docstring).

    Parameters
    ----------
    cost_fn : callable
        gains (ndarray, shape=(n,)) -> cost
    x0 : sequence of float
        start point
    xatol, fatol : float
        TolX and TolFun
    max_iter : int, optional
        iterations and evaluations budget; default 200*n
    progress : callable, optional
        ``progress(evaluations, budget, best cost so far)`` after every evaluation
    """
    x0 = np.asarray(x0, dtype=float)
    budget = max_iter if max_iter is not None else ITER_PER_DIM * x0.size
    if progress is not None:
        inner, seen = cost_fn, {"n": 0, "best": math.inf}

        def cost_fn(x: Array) -> float:
            value = float(inner(x))
            seen["n"] += 1
            seen["best"] = min(seen["best"], value)
            progress(seen["n"], budget, seen["best"])
            return value
    res = minimize(cost_fn, x0, method="Nelder-Mead",
                   options={"initial_simplex": fminsearch_simplex(x0), "xatol": xatol,
                            "fatol": fatol, "maxiter": budget, "maxfev": budget})
    return TuneResult(np.asarray(res.x, dtype=float), float(res.fun), x0,
                      float(cost_fn(x0)), int(res.nfev), int(res.nit), bool(res.success))


def cost(e: Array, u: Array, Q: float, R: float) -> float:
    """OptPID.m's J = 0.01*trapz(Q*e^2 + R*u^2) with unit spacing (Optimal_PID).

    Parameters
    ----------
    e : ndarray
        tracking error r - Z on the 1 ms grid, m
    u : ndarray
        saturated thrust term min(u_z, 0), kgf
    """
    f = Q * np.asarray(e) ** 2 + R * np.asarray(u) ** 2
    return COST_SCALE * float(np.trapezoid(f))


def altitude_1d(gains: Sequence[float], *, n: int = N_SAMPLES, h: float = DT,
                z_ref: float = Z_REF, m: float = P.M_AS_WIRED,
                g: float = P.G) -> tuple[Array, Array, Array]:
    """Simulate the 1-D altitude loop (module docstring).

    Parameters
    ----------
    gains : (Kp, Ki, Kd)
        altitude PI-D gains (u_z in kgf per m, per m.s, per m/s)
    n : int
        samples, the first at t = 0
    h : float
        RK4 step and sample interval, s
    z_ref : float
        constant altitude demand, m (NED: negative is up)
    m, g : float
        mass as wired (weight/g) and gravity (units as wired in the thesis scripts)

    Returns
    -------
    t, z, u : ndarray
        time s, altitude m and saturated thrust term min(u_z, 0) kgf, shape=(n,)
    """
    Kp, Ki, Kd = (float(k) for k in gains)

    def thrust_term(x: list[float]) -> float:
        # u_z of thesis chapter 4 at zero tilt, saturated [-inf, 0]
        return min(Kp * (z_ref - x[0]) + Ki * x[2] - Kd * x[1], 0.0)

    def f(_t: float, x: list[float]) -> list[float]:
        z, vz, _ = x
        z_dot = 0.0 if (z >= 0.0 and vz > 0.0) else vz  # Z <= 0 integrator with limits
        return [z_dot, g + thrust_term(x) / m, z_ref - z]

    def constrain(x: list[float]) -> list[float]:
        if x[0] > 0.0:
            x[0] = 0.0
        return x

    x = [0.0, 0.0, 0.0]  # Z, Z_dot, integral of the error
    z = np.empty(n)
    u = np.empty(n)
    for k in range(n):
        z[k] = x[0]
        u[k] = thrust_term(x)
        if k < n - 1:
            x = rk4(f, k * h, x, h, constrain)
    return np.arange(n) * h, z, u


def cost_1d(gains: Sequence[float], Q: float = 1.0, R: float = 10.0, **kwargs: Any) -> float:
    """J of the 1-D altitude case for the given gains; ``kwargs`` go to
    :func:`altitude_1d`."""
    _, z, u = altitude_1d(gains, **kwargs)
    z_ref = kwargs.get("z_ref", Z_REF)
    return cost(z_ref - z, u, Q, R)


def closed_loop_cost(gains: Sequence[float], Q: float, R: float, *,
                     simulate: Callable[..., Any] | None = None,
                     scenario: str = "optimal_pid",
                     gain_names: Sequence[str] = DEFAULT_GAIN_NAMES,
                     overrides: Mapping[str, float] | None = None) -> float:
    """J evaluated through a simulation of the whole system.

    Parameters
    ----------
    gains : sequence of float
        values given to ``gain_names``
    Q, R : float
        weights of the cost
    simulate : callable, optional
        ``simulate(scenario, overrides=..., in_process=True)`` returning a structured array with
        the columns ``time``, ``plant.z``, ``pilot.z_ref`` and ``controller.thrust_cmd``
        (``quadsim.orchestrator.application.api.simulate``); if None, the 1-D model is used
    scenario : str
        scenario name passed to ``simulate``
    gain_names : sequence of str
        the ``"instance.variable"`` parameters the gains set
    overrides : mapping, optional
        further parameter overrides
    """
    if simulate is None:
        return cost_1d(gains, Q, R)
    if any(float(v) < 0.0 for v in gains):
        # the controller refuses negative gains (thesis chapter 4): an infeasible trial point costs
        # +inf, which Nelder-Mead ranks as its worst vertex and contracts away from
        return math.inf
    values = dict(overrides or {})
    values.update({name: float(v) for name, v in zip(gain_names, gains)})
    res = simulate(scenario, overrides=values, in_process=True)
    e = np.asarray(res["pilot.z_ref"]) - np.asarray(res["plant.z"])
    return cost(e, np.asarray(res["controller.thrust_cmd"]), Q, R)


def tune_altitude(Q: float = 1.0, R: float = 10.0, x0: Sequence[float] = X0, *,
                  simulate: Callable[..., Any] | None = None,
                  progress: Callable[[int, int, float], None] | None = None,
                  **kwargs: Any) -> TuneResult:
    """Tune the altitude PI-D for weights (Q, R): on the 1-D model by default, or through
    ``simulate`` (see :func:`closed_loop_cost`; ``kwargs`` go there); ``progress`` as
    :func:`tune`'s."""
    return tune(lambda x: closed_loop_cost(x, Q, R, simulate=simulate, **kwargs), x0,
                progress=progress)


def plot_response(results: Mapping[tuple[float, float], TuneResult], out_dir: str | Path,
                  x0: Sequence[float] = X0) -> list[Path]:
    """Altitude and thrust-term responses of the 1-D model with x0 and with each optimum
    (thesis Figs 4.23 to 4.25). One PNG per (Q, R); returns the files."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    for (Q, R), res in results.items():
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for gains, style, label in ((x0, "--", "start"), (res.x, "-", "optimum")):
            t, z, u = altitude_1d(gains)
            text = ", ".join(f"{k:.4g}" for k in gains)
            ax1.plot(t, z, style, label=f"{label} [{text}]")
            ax2.plot(t, u, style, label=label)
        ax1.axhline(Z_REF, color="k", lw=0.8, label="Z_d")
        ax1.set_ylabel("Z [m] (NED)")
        ax1.set_title(f"optimal PI-D, Q = {Q:g}, R = {R:g}: J = {res.fun:.4f}")
        ax1.legend()
        ax2.set_ylabel("min(u_z, 0) [kgf]")
        ax2.set_xlabel("time [s]")
        fig.tight_layout()
        name = out / f"tune_Q{Q:g}_R{R:g}.png"
        fig.savefig(name, dpi=120)
        plt.close(fig)
        files.append(name)
    return files

