"""Wind: a steady wind, discrete gusts and Dryden turbulence, as the air velocity in NED.

The thesis flies in still air. This component gives the plant the velocity of the air over the
ground, ``W = (wind_x, wind_y, wind_z)`` in m/s (NED: north, east, down), the sum of three parts,
each with its own switch (all off by default: W = 0)::

    W(t) = W_steady + W_gust(t) + W_turbulence(t)

Steady wind (``steady``): the constant ``(steady_x, steady_y, steady_z)``; tunable, so a run may
change it mid-flight.

Discrete gust (``gust``), per axis j = x, y, z with start ``gust_start_j`` (s), length
``gust_length_j`` (s) and amplitude ``gust_amplitude_j`` (m/s), with ``s = t - gust_start_j``:

- ``gust_shape = 0``, the 1-cosine pulse (the gust of FAR/CS-25 load cases)::

      W_gust,j = (A_j/2)*(1 - cos(2*pi*s/L_j))     for 0 <= s <= L_j, else 0

  (peak A_j at s = L_j/2, back to 0 at s = L_j);
- ``gust_shape = 1``, the discrete gust of MIL-F-8785C (3.7.2.5): a 1-cosine ramp held at the
  amplitude::

      W_gust,j = (A_j/2)*(1 - cos(pi*s/L_j))       for 0 <= s <= L_j
      W_gust,j = A_j                               for s > L_j, 0 before the start

The standard gives the length as a distance d_m flown through the gust; a hovering vehicle
flies no distance, so the length here is a time (L_j = d_m/V for a vehicle at airspeed V).

Dryden turbulence (``turbulence``; MIL-F-8785C 3.7.2.3 and MIL-HDBK-1797 appendix B, low
altitude, h < 1000 ft). With the height h (``turbulence_altitude``, in ft in the formulas, taken
as 10 ft below 10 ft, where the low-altitude forms start) and the wind speed at 20 ft W20
(``wind_speed_20ft``)::

    L_w = h,   L_u = L_v = h/(0.177 + 0.000823*h)^1.2            (ft; converted to m)
    sigma_w = 0.1*W20,   sigma_u = sigma_v = sigma_w/(0.177 + 0.000823*h)^0.4

(W20 = 15, 30, 45 knots for light, moderate and severe turbulence). The frozen field moves
past the vehicle at V (``turbulence_airspeed``: the airspeed, or in hover the mean wind speed,
Taylor's hypothesis), so the time constants are tau_j = L_j/V and the one-sided spectra, in
(m/s)^2 per rad/s, are::

    Phi_u(w) = sigma_u^2 * (2*tau_u/pi) / (1 + (tau_u*w)^2)
    Phi_v(w) = sigma_v^2 * (tau_v/pi) * (1 + 3*(tau_v*w)^2) / (1 + (tau_v*w)^2)^2     (w alike)

with the autocorrelations ``R_u(s) = sigma_u^2*exp(-s/tau_u)`` and ``R_v(s) =
sigma_v^2*exp(-s/tau_v)*(1 - s/(2*tau_v))``. (MIL-HDBK-1797 writes the v and w filters with
2*L_v and 2*L_w and halves those scale lengths at low altitude: the same spectra.) The
components are along the turbulence axes: u along ``turbulence_heading`` (rad from north towards
east, normally the mean wind's direction), v 90 degrees to its right, w down::

    wind_x += u*cos(heading) - v*sin(heading),  wind_y += u*sin(heading) + v*cos(heading),
    wind_z += w

Discretisation, exact at the fixed sample period T (``turbulence_period``, independent of the
communication step; the output holds each sample until the next). Each filter is written with
states of unit stationary variance, so that its sampled form is exact in distribution (the
samples have the Dryden autocorrelation at every lag kT, whatever T) with r = T/tau::

    u:     z' = a*z + sqrt(1 - a^2)*n0,      a = exp(-r),             u = sigma_u*z
    v, w:  z' = Phi*z + G*(n1, n2),          Phi = exp(-r)*[[1 + r, r], [-r, 1 - r]],
           v = sigma_v*(z1 + sqrt(3)*z2)/2

(the companion form of (1 + sqrt(3)*tau*s)/(1 + tau*s)^2 scaled by its stationary standard
deviations; ``G`` is the Cholesky factor of ``I - Phi*Phi^T``:
``G11 = exp(-r)*sqrt(f)``, ``G21 = 2*r^2*exp(-r)/sqrt(f)``, ``G22 = exp(-r)*sqrt(4*r + f -
4*r^4/f)`` with ``f = exp(2r) - 1 - 2r - 2r^2``, summed as its series for r <= 1/2). The five
standard normals per sample are drawn in the order n0 (u), n1, n2 (v), n1, n2 (w) from one
generator seeded with ``seed`` (the project's :class:`~.noise.NoiseGenerator`, as the IMU's: the
same numbers in Python and in C); the initial states are drawn from the stationary distribution
(the turbulence is statistically steady from the start).

Sample-and-hold timing as the IMU's noise: ``update`` at t_k = k*T makes sample k current for
[t_k, t_k+1) and computes sample k+1 ahead, so the output at an instant t_k whose update has not
run yet (the end of a step) shows sample k.

The wind has no inputs: its outputs depend on time (and the seeded generator) only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .base import Model, Port
from .noise import NoiseGenerator
from .units import ParameterError, check_params, choice, si, switch

__all__ = ["WindParams", "Wind", "dryden_low_altitude", "dryden_psd", "dryden_autocorrelation",
           "gust_profile", "discrete_filters", "KNOT", "FOOT", "GUST_PULSE", "GUST_RAMP", "R_MAX"]

KNOT = 1852.0 / 3600.0     # m/s per knot (exact)
FOOT = 0.3048              # m per foot (exact)
W20_LIGHT = 15.0 * KNOT    # m/s, MIL-F-8785C light turbulence (15 kt at 20 ft)
H_MIN_FT = 10.0            # ft, the low-altitude forms' lowest height
H_MAX_FT = 1000.0          # ft, their highest
GUST_PULSE = 0             # 1-cosine pulse, back to 0 after the length
GUST_RAMP = 1              # MIL-F-8785C: 1-cosine ramp, then held
SERIES_MAX_R = 0.5         # r = T/tau up to which f(r) is summed as its series
SERIES_TERMS = 24          # terms (2r)^k/k!, k = 3 .. 26: below 1e-17 relative for r <= 1/2
R_MAX = 350.0              # largest r = T/tau of a second-order filter: exp(2r) overflows a
                           # double beyond r = 354.89 (math.expm1 raises), and long before
                           # that the samples are independent (exp(-r) < 1e-17 for r > 40)
SQRT3 = math.sqrt(3.0)
SAMPLE_TOL = 1e-9          # fraction of the period, as base.Model
#: the refusals of Wind.validate_params (str.format templates; the C twin's are generated
#: from them by quadsim.fmus.native)
REFUSALS = {
    "turbulence_altitude": "parameter turbulence_altitude = {turbulence_altitude!r} m is above "
                           "the low-altitude model's 1000 ft ({limit!r} m)",
    "seed": "parameter seed = {seed!r} must be >= 0",
    "turbulence_period": "parameter turbulence_period = {T!r} s is too long for "
                         "turbulence_airspeed = {V!r} m/s at turbulence_altitude = {h!r} m: it "
                         "spans {r!r} time constants of the {axis} turbulence filter "
                         "(L_{axis}/V = {tau!r} s), more than the {r_max!r} its sampled form "
                         "can be computed for: use turbulence_period <= {t_max!r} s or a lower "
                         "turbulence_airspeed"}
AXES = ("x", "y", "z")
# discrete states: last committed sample, current filter states (5), next filter states (5)
D_K = 0
D_CUR = 1
D_NEXT = 6
N_Z = 5                    # filter states: u, v1, v2, w1, w2
DISCRETE_NAMES = (("last_sample",) + tuple(f"turb_{s}" for s in ("u", "v1", "v2", "w1", "w2"))
                  + tuple(f"turb_next_{s}" for s in ("u", "v1", "v2", "w1", "w2")))


@dataclass(frozen=True)
class WindParams:
    """Wind parameters (module docstring; MIL-F-8785C for the gust and the turbulence)."""

    steady: bool = switch(False, "steady wind on", source="wind model", tunable=True)
    steady_x: float = si(0.0, "m/s", "steady wind, north component (air velocity over the "
                         "ground)", source="wind model", tunable=True)
    steady_y: float = si(0.0, "m/s", "steady wind, east component", source="wind model",
                         tunable=True)
    steady_z: float = si(0.0, "m/s", "steady wind, down component", source="wind model",
                         tunable=True)
    gust: bool = switch(False, "discrete gusts on", source="MIL-F-8785C 3.7.2.5")
    gust_shape: int = choice(GUST_PULSE, "gust shape",
                             {GUST_PULSE: "1-cosine pulse (back to 0 after the length)",
                              GUST_RAMP: "MIL-F-8785C 1-cosine ramp, then held"},
                             source="MIL-F-8785C 3.7.2.5",
                             labels={GUST_PULSE: "pulse", GUST_RAMP: "ramp"})
    gust_start_x: float = si(10.0, "s", "gust start time, north", source="wind model")
    gust_length_x: float = si(2.0, "s", "gust length (time), north", positive=True,
                              min=1e-3, max=1e4, source="MIL-F-8785C 3.7.2.5")
    gust_amplitude_x: float = si(0.0, "m/s", "gust amplitude, north",
                                 source="MIL-F-8785C 3.7.2.5")
    gust_start_y: float = si(10.0, "s", "gust start time, east", source="wind model")
    gust_length_y: float = si(2.0, "s", "gust length (time), east", positive=True,
                              min=1e-3, max=1e4, source="MIL-F-8785C 3.7.2.5")
    gust_amplitude_y: float = si(0.0, "m/s", "gust amplitude, east",
                                 source="MIL-F-8785C 3.7.2.5")
    gust_start_z: float = si(10.0, "s", "gust start time, down", source="wind model")
    gust_length_z: float = si(2.0, "s", "gust length (time), down", positive=True,
                              min=1e-3, max=1e4, source="MIL-F-8785C 3.7.2.5")
    gust_amplitude_z: float = si(0.0, "m/s", "gust amplitude, down",
                                 source="MIL-F-8785C 3.7.2.5")
    turbulence: bool = switch(False, "Dryden turbulence on", source="MIL-F-8785C 3.7.2.3")
    wind_speed_20ft: float = si(W20_LIGHT, "m/s", "wind speed at 20 ft, W20 (15/30/45 kt: "
                                "light/moderate/severe)", positive=True, min=0.01, max=100.0,
                                source="MIL-F-8785C 3.7.2.3")
    turbulence_altitude: float = si(H_MIN_FT * FOOT, "m", "height above ground for the "
                                    "scales and intensities (10 ft to 1000 ft; below 10 ft the "
                                    "10 ft values)", nonnegative=True,
                                    source="MIL-F-8785C 3.7.2.3")
    turbulence_airspeed: float = si(W20_LIGHT, "m/s", "speed of the frozen turbulence past "
                                    "the vehicle (airspeed; in hover the mean wind speed)",
                                    positive=True, min=0.01, max=1e3,
                                    source="MIL-F-8785C 3.7.2.3")
    turbulence_heading: float = si(0.0, "rad", "direction of the longitudinal turbulence "
                                   "axis u, from north towards east", source="wind model")
    turbulence_period: float = si(0.01, "s", "sample period of the discretised turbulence "
                                  "filters", positive=True, min=1e-4, source="wind model")
    seed: int = choice(7, "seed of the turbulence generator", {}, source="wind model")


def dryden_low_altitude(altitude: float, w20: float) -> tuple[float, float, float, float, float,
                                                               float]:
    """Low-altitude Dryden scale lengths and intensities (MIL-F-8785C 3.7.2.3).

    Parameters
    ----------
    altitude : float
        height above ground, m (taken as 10 ft below 10 ft)
    w20 : float
        wind speed at 20 ft, m/s

    Returns
    -------
    L_u, L_v, L_w : float
        scale lengths, m
    sigma_u, sigma_v, sigma_w : float
        intensities (standard deviations), m/s
    """
    h = max(altitude / FOOT, H_MIN_FT)
    c = 0.177 + 0.000823 * h
    L_u = h / c ** 1.2 * FOOT
    L_w = h * FOOT
    sigma_w = 0.1 * w20
    sigma_u = sigma_w / c ** 0.4
    return L_u, L_u, L_w, sigma_u, sigma_u, sigma_w


def dryden_psd(omega: Any, sigma: float, tau: float, axis: str) -> Any:
    """One-sided Dryden spectrum in (m/s)^2 per rad/s at the angular frequencies ``omega``.

    Parameters
    ----------
    omega : float or array
        rad/s
    sigma : float
        intensity, m/s
    tau : float
        time constant L/V, s
    axis : {"u", "v", "w"}
        longitudinal (first order) or lateral/vertical (second order)
    """
    x = (tau * np.asarray(omega, dtype=float)) ** 2
    if axis == "u":
        return sigma ** 2 * (2.0 * tau / math.pi) / (1.0 + x)
    return sigma ** 2 * (tau / math.pi) * (1.0 + 3.0 * x) / (1.0 + x) ** 2


def dryden_autocorrelation(lag: Any, sigma: float, tau: float, axis: str) -> Any:
    """Dryden autocorrelation in (m/s)^2 at the time lags ``lag`` (s); see :func:`dryden_psd`."""
    s = np.abs(np.asarray(lag, dtype=float)) / tau
    if axis == "u":
        return sigma ** 2 * np.exp(-s)
    return sigma ** 2 * np.exp(-s) * (1.0 - 0.5 * s)


def gust_profile(s: float, amplitude: float, length: float, shape: int) -> float:
    """The discrete gust ``s`` seconds after its start (module docstring), m/s."""
    if s < 0.0:
        return 0.0
    if shape == GUST_RAMP:
        if s > length:
            return amplitude
        return 0.5 * amplitude * (1.0 - math.cos(math.pi * s / length))
    if s > length:
        return 0.0
    return 0.5 * amplitude * (1.0 - math.cos(2.0 * math.pi * s / length))


def _f_series(r: float) -> float:
    """``exp(2r) - 1 - 2r - 2r^2`` without cancellation (series for r <= 1/2)."""
    if r > SERIES_MAX_R:
        return math.expm1(2.0 * r) - 2.0 * r - 2.0 * r * r
    x = 2.0 * r
    term = x * x * x / 6.0  # (2r)^3/3!
    total = 0.0
    terms = [term]
    for k in range(4, 3 + SERIES_TERMS):
        term = term * x / k
        terms.append(term)
    for t in reversed(terms):  # smallest first
        total += t
    return total


def discrete_filters(T: float, tau_u: float, tau_v: float, tau_w: float) -> tuple:
    """The exact sampled filters (module docstring) at the period ``T``.

    Returns
    -------
    tuple
        ``(a_u, b_u, v, w)`` with ``v`` and ``w`` each ``(p11, p12, p21, p22, g11, g21, g22)``:
        ``z' = [[p11, p12], [p21, p22]] z + [[g11, 0], [g21, g22]] (n1, n2)``
    """
    r = T / tau_u
    a_u = math.exp(-r)
    b_u = math.sqrt(-math.expm1(-2.0 * r))

    def second(tau: float) -> tuple:
        r = T / tau
        e = math.exp(-r)
        f = _f_series(r)
        sf = math.sqrt(f)
        return (e * (1.0 + r), e * r, -e * r, e * (1.0 - r),
                e * sf, 2.0 * r * r * e / sf, e * math.sqrt(4.0 * r + f - 4.0 * r ** 4 / f))

    return a_u, b_u, second(tau_v), second(tau_w)


class Wind(Model):
    """Steady wind, discrete gusts and Dryden turbulence (instance ``wind``; module
    docstring). No inputs, no continuous states; the turbulence is the discrete part."""

    Params = WindParams
    inputs = ()
    outputs = (
        Port("wind_x", "m/s", "air velocity over the ground, north"),
        Port("wind_y", "m/s", "air velocity over the ground, east"),
        Port("wind_z", "m/s", "air velocity over the ground, down"),
    )
    feedthrough = {"wind_x": (), "wind_y": (), "wind_z": ()}
    discrete_names = DISCRETE_NAMES
    discrete_units = ("1",) * len(DISCRETE_NAMES)

    def __init__(self, params: Any = None, name: str = "wind") -> None:
        super().__init__(params, name)

    @property  # type: ignore[override]
    def sample_period(self) -> float | None:
        """Turbulence sample period, s (None when the turbulence is off: no sampled part)."""
        return self.p.turbulence_period if self.p.turbulence else None

    def validate_params(self, p: Any) -> None:
        """The low-altitude forms hold up to 1000 ft; the seed must be >= 0; the sample period
        spans at most :data:`R_MAX` time constants of the lateral and vertical filters (after
        ``units.check_params``: the ranges make every time constant positive and finite)."""
        if p.turbulence_altitude > H_MAX_FT * FOOT:
            raise ParameterError(f"{self.name}: " + REFUSALS["turbulence_altitude"].format(
                turbulence_altitude=p.turbulence_altitude, limit=H_MAX_FT * FOOT))
        if int(p.seed) < 0:
            raise ParameterError(f"{self.name}: " + REFUSALS["seed"].format(seed=p.seed))
        self._check_sampling(p)

    def _check_sampling(self, p: Any) -> None:
        """:class:`ParameterError` if r = T/tau of the v or w filter (tau = L/V, computed as in
        :meth:`reset`) exceeds :data:`R_MAX`: the exact sampled filters need exp(2r), which
        overflows a double beyond r = 354.9 (checked whether the turbulence is on or not, as
        the ranges are, since :meth:`reset` computes the filters in both cases)."""
        _, L_v, L_w, _, _, _ = dryden_low_altitude(p.turbulence_altitude, p.wind_speed_20ft)
        V, T = p.turbulence_airspeed, p.turbulence_period
        tau_v, tau_w = L_v / V, L_w / V
        # the filter with the shorter time constant (w below 1000 ft, where L_w < L_v) bounds T
        axis, tau = ("w", tau_w) if tau_w < tau_v else ("v", tau_v)
        r = T / tau
        if not r <= R_MAX:
            raise ParameterError(f"{self.name}: " + REFUSALS["turbulence_period"].format(
                T=T, V=V, h=p.turbulence_altitude, r=r, axis=axis, tau=tau, r_max=R_MAX,
                t_max=R_MAX * tau))

    def reset(self, t0: float = 0.0) -> None:
        """Initial state: the turbulence constants, a new generator, the stationary initial
        filter states and the sample after them. The parameters are checked first
        (``units.check_params`` and :meth:`validate_params`, as at construction, for a ``p``
        replaced since): an impossible combination is a :class:`ParameterError` naming the
        parameters, never an arithmetic error of the filters."""
        p = self.p
        check_params(p, self.name)
        self.validate_params(p)
        L_u, L_v, L_w, s_u, s_v, s_w = dryden_low_altitude(p.turbulence_altitude,
                                                           p.wind_speed_20ft)
        V = p.turbulence_airspeed
        self.scales = (L_u, L_v, L_w)
        self.sigmas = (s_u, s_v, s_w)
        self.taus = (L_u / V, L_v / V, L_w / V)
        self._filters = discrete_filters(p.turbulence_period, *self.taus)
        self._heading = (math.cos(p.turbulence_heading), math.sin(p.turbulence_heading))
        super().reset(t0)
        self.rng = NoiseGenerator(int(p.seed))
        self.d[D_K] = float(self._next_sample - 1)
        if p.turbulence:
            z0 = self._draw()  # stationary: every state has unit variance, no correlation
            self.d[D_CUR:D_CUR + N_Z] = z0
            self.d[D_NEXT:D_NEXT + N_Z] = self._advance(z0)

    def _draw(self) -> list[float]:
        """The next five standard normals (order n0, then v's n1 n2, then w's n1 n2)."""
        return self.rng.normals(N_Z)

    def _advance(self, z: Sequence[float]) -> list[float]:
        """The filter states one sample period after ``z``."""
        a_u, b_u, fv, fw = self._filters
        n0, n1, n2, n3, n4 = self._draw()
        p11, p12, p21, p22, g11, g21, g22 = fv
        q11, q12, q21, q22, h11, h21, h22 = fw
        return [a_u * z[0] + b_u * n0,
                p11 * z[1] + p12 * z[2] + g11 * n1,
                p21 * z[1] + p22 * z[2] + (g21 * n1 + g22 * n2),
                q11 * z[3] + q12 * z[4] + h11 * n3,
                q21 * z[3] + q22 * z[4] + (h21 * n3 + h22 * n4)]

    def update(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """Sample instant: the pre-computed sample becomes current, the next one is computed."""
        d = list(d)
        cur = d[D_NEXT:D_NEXT + N_Z]
        d[D_CUR:D_CUR + N_Z] = cur
        d[D_NEXT:D_NEXT + N_Z] = self._advance(cur)
        d[D_K] += 1.0
        return d

    def turbulence_uvw(self, z: Sequence[float]) -> tuple[float, float, float]:
        """(u, v, w) in m/s along the turbulence axes from the filter states ``z``."""
        s_u, s_v, s_w = self.sigmas
        return (s_u * z[0], s_v * (0.5 * z[1] + 0.5 * SQRT3 * z[2]),
                s_w * (0.5 * z[3] + 0.5 * SQRT3 * z[4]))

    def output(self, t: float, x: list, d: list, u: Sequence[float]) -> tuple:
        """(wind_x, wind_y, wind_z) at ``t``: steady + gust + turbulence (each if on)."""
        p = self.p
        wx = wy = wz = 0.0
        if p.steady:
            wx, wy, wz = p.steady_x, p.steady_y, p.steady_z
        if p.gust:
            shape = p.gust_shape
            wx += gust_profile(t - p.gust_start_x, p.gust_amplitude_x, p.gust_length_x, shape)
            wy += gust_profile(t - p.gust_start_y, p.gust_amplitude_y, p.gust_length_y, shape)
            wz += gust_profile(t - p.gust_start_z, p.gust_amplitude_z, p.gust_length_z, shape)
        if p.turbulence:
            Ts = p.turbulence_period
            if t >= (d[D_K] + 1.0) * Ts - SAMPLE_TOL * Ts:
                z = d[D_NEXT:D_NEXT + N_Z]  # the instant's sample, not yet committed
            else:
                z = d[D_CUR:D_CUR + N_Z]
            tu, tv, tw = self.turbulence_uvw(z)
            c, s = self._heading
            wx += tu * c - tv * s
            wy += tu * s + tv * c
            wz += tw
        return (wx, wy, wz)
