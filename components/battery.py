"""Battery: coulomb counter, burst-current limit, Shepherd/Tremblay voltage (thesis section 2.5).

(a) Coulomb counter and current limit (thesis section 2.5.2), sampled every ``counter_period``
(1 ms)::

    I_k     = i_total(t_k)                 sample and hold, i_total = current_1 + ... + current_4
    S_k     = S_{k-1} + I_k,  S_{-1} = 0   running total, A per sample (A.ms at 1 ms)
    Cap     = Amps*3600/counter_period     2 520 000 A.ms for 0.7 A.h
    Rem_k   = Cap - S_k
    I_avail = min(max(Cap - S_{k-1}, 0), PD*Amps)        84 A until depletion

The source solves the algebraic loop I_avail -> motor current -> I_k with Rem_k. Here the loop is
broken with the previous total S_{k-1}: I_avail is one sample of current (at most
I*1 ms, below 1e-4 of Cap) more generous than the source, which matters only in the last
millisecond before depletion. In a co-simulation at a 1 ms communication step the motors receive
this output one step later again. The output ``remaining`` is
Rem_k*counter_period (Cap - S_k in A.s, i.e. coulombs; the source logs Rem_k in A.ms as
``Aval_Current``), before the clamp.

(b) Terminal voltage, generic Lithium-ion model (Tremblay and Dessaint, thesis section 2.5), with
``it`` the extracted charge (A.h) and ``i_s`` the current the voltage source sees::

    discharge (i* >= 0): V = E0 - K*Q/(Q - it)*i* - K*Q/(Q - it)*it + A*exp(-B*it) - R_b*i_s
    charge    (i* <  0): V = E0 - K*Q/(it + 0.1*Q)*i* - K*Q/(Q - it)*it + A*exp(-B*it) - R_b*i_s
    i*' = (i_s - i*)/response_time,   it' = i_s/3600 (it limited to [0, Q]),
    SOC = min(max(1 - it/Q, 0), 1)

``i_s`` is the running mean of the 1 ms samples, S_k/(k + 1), with ``running_mean`` (Controller_
Plant X_config, Model_with_Battery_X, discrete), else the instantaneous total current
(Battery_Motor, Sensors). Before the first sample the mean is taken as the instantaneous
current. The block's current source draws ``i_s``, so the extracted charge integrates ``i_s``.
The parameters come from the data-sheet points (:func:`shepherd_parameters`)::

    A  = E_full - E_exp,   B = 3/Q_exp,
    K  = (E_full - E_nom + A*(exp(-B*Q_nom) - 1))*(Q - Q_nom)/Q_nom,
    E0 = E_full + K + R_b*i_nom - A

These make the static curve ``E0 - K*Q/(Q - it) + A*exp(-B*it) - R_b*i_nom`` pass through
(0, E_full) and (Q_nom, E_nom). With the repository's values (E_exp = E_full, Q_nom = Q) A = 0
and K = 0 (both guarded: no exponential, no division by Q - it), so V = E0 - R_b*i_s with
E0 = 11.777 V (11.806 V for the 11.75 V / 0.08 ohm set).

Faults (tunable parameters, so that a run may set them mid-flight; 0 by default, which leaves every
number as above to the bit):

- ``capacity_fade`` f (fraction of the rated capacity lost, 0 <= f < 1; ageing, a dead cell
  string): every charge of the data sheet, ``Amps``, ``Q``, ``Q_nom`` and ``Q_exp``, is multiplied
  by (1 - f). The voltage-versus-SOC curve keeps its shape (K and B*Q are unchanged) and a given
  current empties the counter and the voltage model in (1 - f) times the time. The burst limit
  PD*Amps stays the rated one. Set mid-flight, the charge already drawn stays: the SOC and the
  counter's remaining charge drop at once.
- ``resistance_rise`` r (fraction, >= 0): the internal resistance is R_b*(1 + r) in the terminal
  voltage; E0 stays that of the rated cell (the open-circuit voltage does not change with ageing),
  so the voltage under load sags by R_b*r*i_s.

Sign: a positive current discharges (thesis section 2.5). Defaults: Battery_Motor / Controller_Plant
X_config (thesis section 2.5 table) with the running mean on (X_config).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Sequence

from . import parameters as P
from .base import Model, Port
from .units import ParameterError, si, switch

__all__ = ["BatteryParams", "Battery", "shepherd_parameters", "terminal_voltage", "capacity",
           "faded"]

SECONDS_PER_HOUR = 3600.0
CHARGE_BRANCH_FRACTION = 0.1  # the 0.1*Q offset of the charge polarisation term
B_ZONE_FACTOR = 3.0           # B = 3/Q_exp: the exponential zone ends at ~exp(-3)
IT_GUARD = 1e-9               # relative margin keeping Q - it > 0 when K > 0
#: the refusals of Battery.validate_params (str.format templates; the C twin's are generated
#: from them by quadsim.fmus.native)
REFUSALS = {"soc0": "parameter soc0 = {soc0!r} must be in [0, 1]",
            "capacity_fade": "parameter capacity_fade = {capacity_fade!r} must be in [0, 1)"}
IS, IPREV, INUM = 0, 1, 2     # discrete state indices: S_k, S_{k-1}, number of samples
IIT, ISTAR = 0, 1             # continuous state indices: it (A.h), i* (A)


@dataclass(frozen=True)
class BatteryParams:
    """Battery parameters (thesis scripts and section 2.5; the Battery_Motor / X_config set)."""

    Amps: float = si(P.CAPACITY_AH, "A.h", "capacity the coulomb counter counts down from "
                     "(700 mAh)", positive=True, min=1e-4, max=1e3,
                     source="the thesis scripts; thesis section 2.5.2")
    PD: float = si(P.PEAK_C, "1/h", "peak (burst) discharge rating in C; the current allowed "
                   "is PD*Amps", nonnegative=True,
                   source="the thesis scripts; thesis section 2.5.2")
    E_full: float = si(11.7, "V", "fully charged voltage", positive=True, min=0.1, max=1e3,
                       source="thesis section 2.5")
    E_nom: float = si(11.1, "V", "nominal voltage", positive=True, min=0.1, max=1e3,
                      source="thesis section 2.5")
    E_exp: float = si(11.7, "V", "voltage at the end of the exponential zone", positive=True,
                      min=0.1, max=1e3, source="thesis section 2.5")
    Q_exp: float = si(0.5, "A.h", "charge at the end of the exponential zone", positive=True,
                      min=1e-4, max=1e3, source="thesis section 2.5")
    Q: float = si(0.7, "A.h", "maximum capacity", positive=True, min=1e-4, max=1e3,
                  source="thesis section 2.5")
    Q_nom: float = si(0.7, "A.h", "capacity at nominal voltage", positive=True, min=1e-4,
                      max=1e3, source="thesis section 2.5")
    R_b: float = si(0.11, "Ohm", "internal resistance (fitted to the thrust-stand log)",
                    positive=True, min=1e-6, max=100.0,
                    source="thesis section 2.5; the thrust-stand log")
    i_nom: float = si(0.7, "A", "nominal discharge current", nonnegative=True, max=1e4,
                      source="thesis section 2.5")
    soc0: float = si(1.0, "1", "initial state of charge (fraction, 1 = full; the model checks "
                     "it is in [0, 1])", nonnegative=True, source="thesis section 2.5")
    counter_period: float = si(P.COUNTER_PERIOD, "s", "period of the coulomb counter and of "
                               "the current samples the voltage averages (1 ms: 1000 Hz, "
                               "thesis section 2.5.2)", positive=True, min=1e-6, max=1.0,
                               source="thesis section 2.5.2")
    running_mean: bool = switch(True, "the voltage sees the running mean of the current "
                                "samples (the closed-loop model); off: the instantaneous "
                                "current", source="thesis section 2.5")
    response_time: float = si(1.0, "s", "time constant of the filtered current i*",
                              positive=True, min=1e-6, max=1e6, source="thesis section 2.5")
    capacity_fade: float = si(0.0, "1", "fault: fraction of the rated capacity lost (Amps, Q, "
                              "Q_nom, Q_exp times 1 - capacity_fade)", nonnegative=True,
                              max=0.99, source="fault model", tunable=True)
    resistance_rise: float = si(0.0, "1", "fault: fractional rise of the internal resistance "
                                "(R_b times 1 + resistance_rise)", nonnegative=True, max=1e3,
                                source="fault model", tunable=True)


def shepherd_parameters(p: BatteryParams) -> tuple[float, float, float, float]:
    """Tremblay/Shepherd parameters from the data-sheet points (thesis section 2.5).

    Parameters
    ----------
    p : BatteryParams
        battery parameters

    Returns
    -------
    A : float
        exponential-zone amplitude, V
    B : float
        exponential-zone inverse time constant, 1/(A.h)
    K : float
        polarisation constant, V/(A.h) (also the polarisation resistance, Ohm)
    E0 : float
        battery constant voltage, V
    """
    A = p.E_full - p.E_exp
    B = B_ZONE_FACTOR / p.Q_exp
    K = (p.E_full - p.E_nom + A * (math.exp(-B * p.Q_nom) - 1.0)) * (p.Q - p.Q_nom) / p.Q_nom
    E0 = p.E_full + K + p.R_b * p.i_nom - A
    return A, B, K, E0


def terminal_voltage(E0: float, K: float, A: float, B: float, Q: float, R_b: float, it: float,
                     i_star: float, i: float) -> float:
    """Generic lithium-ion terminal voltage (thesis section 2.5); K = 0 and A = 0 are guarded.

    Parameters
    ----------
    E0, K, A, B : float
        model constants from :func:`shepherd_parameters` (V, V/(A.h), V, 1/(A.h))
    Q : float
        maximum capacity, A.h
    R_b : float
        internal resistance, Ohm
    it : float
        extracted charge, A.h (in [0, Q])
    i_star : float
        filtered current, A (its sign selects the discharge or charge branch)
    i : float
        current through the internal resistance, A

    Returns
    -------
    float
        terminal voltage, V
    """
    v = E0 - R_b * i
    if K != 0.0:
        itc = min(it, Q * (1.0 - IT_GUARD))
        k_dis = K * Q / (Q - itc)
        pol = k_dis if i_star >= 0.0 else K * Q / (itc + CHARGE_BRANCH_FRACTION * Q)
        v -= pol * i_star + k_dis * itc
    if A != 0.0:
        v += A * math.exp(-B * it)
    return v


def capacity(p: BatteryParams) -> float:
    """Counter capacity Cap = Amps*(1 - capacity_fade)*3600/counter_period, in A per sample
    (2.52e6 A.ms)."""
    return p.Amps * (1.0 - p.capacity_fade) * SECONDS_PER_HOUR / p.counter_period


def faded(p: BatteryParams) -> BatteryParams:
    """``p`` with its charges (Amps, Q, Q_nom, Q_exp) times 1 - capacity_fade (the cell the
    voltage model sees); ``p`` itself when there is no fade."""
    if p.capacity_fade == 0.0:
        return p
    k = 1.0 - p.capacity_fade
    return dataclasses.replace(p, Amps=p.Amps * k, Q=p.Q * k, Q_nom=p.Q_nom * k,
                               Q_exp=p.Q_exp * k, capacity_fade=0.0)


class Battery(Model):
    """Battery with coulomb counter and Shepherd/Tremblay voltage (thesis section 2.5; instance
    ``battery``). Continuous states: it (A.h), i* (A). Discrete: S_k, S_{k-1}, sample count."""

    Params = BatteryParams
    inputs = tuple(Port(f"current_{i}", "A", f"current drawn by motor {i}") for i in range(1, 5))
    outputs = (
        Port("v_batt", "V", "terminal voltage"),
        Port("i_avail", "A", "current available to each motor"),
        Port("soc", "1", "state of charge (fraction)"),
        Port("i_total", "A", "total current drawn (instantaneous)"),
        Port("i_mean", "A", "running mean of the 1 ms current samples"),
        Port("remaining", "A.s", "counter charge left, Cap - S_k (before the clamp)"),
    )
    #: output -> inputs it depends on directly (thesis section 2.5): the voltage and the summed
    #: current follow the input; i_avail uses the previous total S_{k-1}, so it does not
    feedthrough = {
        **dict.fromkeys(("v_batt", "i_total", "i_mean"),
                        ("current_1", "current_2", "current_3", "current_4")),
        **dict.fromkeys(("i_avail", "soc", "remaining"), ()),
    }
    state_names = ("it", "i_star")
    state_units = ("A.h", "A")
    discrete_names = ("S", "S_prev", "n_samples")
    sample_period = P.COUNTER_PERIOD
    max_substep = 1e-3

    def validate_params(self, p: Any) -> None:
        """soc0 must be a fraction in [0, 1], capacity_fade in [0, 1)."""
        if not 0.0 <= p.soc0 <= 1.0:
            raise ParameterError(f"{self.name}: " + REFUSALS["soc0"].format(soc0=p.soc0))
        if not 0.0 <= p.capacity_fade < 1.0:
            raise ParameterError(f"{self.name}: " + REFUSALS["capacity_fade"].format(
                capacity_fade=p.capacity_fade))

    def reset(self, t0: float = 0.0) -> None:
        p = self.p
        self._constants(p)
        self.sample_period = p.counter_period  # the counter's Rate Transition period
        super().reset(t0)

    def _constants(self, p: BatteryParams) -> tuple:
        """Constants of the equations for the parameter set ``p`` (recomputed when a tunable
        fault replaces it): E0, K, A, B of the rated cell with the faded charges (K and E0 do
        not depend on the fade), the faded Q, the raised R_b, Cap and the burst limit."""
        A, B, K, E0 = shepherd_parameters(faded(p))
        self._c = (E0, K, A, B, faded(p).Q, p.R_b * (1.0 + p.resistance_rise), capacity(p),
                   p.PD * p.Amps)
        self._c_p = p
        return self._c

    def initial_state(self) -> list:
        """it = (1 - soc0)*Q (the faded Q), i* = 0."""
        return [(1.0 - self.p.soc0) * self._c[4], 0.0]

    # ---- equations ---------------------------------------------------------------------
    @staticmethod
    def _mean_current(d: Sequence[float], i_total: float) -> float:
        """Running mean S_k/(k + 1) of the samples, A; the present current before the first."""
        return d[IS] / d[INUM] if d[INUM] > 0.0 else i_total

    def _seen_current(self, d: Sequence[float], u: Sequence[float]) -> float:
        """Current the voltage source sees (and draws): running mean or instantaneous, A."""
        i_total = u[0] + u[1] + u[2] + u[3]
        return self._mean_current(d, i_total) if self.p.running_mean else i_total

    def derivatives(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """(d it/dt in A.h/s, d i*/dt in A/s), it limited to [0, Q] (Simulink semantics)."""
        i_s = self._seen_current(d, u)
        dit = i_s / SECONDS_PER_HOUR
        it = x[IIT]
        Q = (self._c if self._c_p is self.p else self._constants(self.p))[4]
        if (it >= Q and dit > 0.0) or (it <= 0.0 and dit < 0.0):
            dit = 0.0
        return [dit, (i_s - x[ISTAR]) / self.p.response_time]

    def constrain(self, x: list) -> list:
        """Extracted charge within [0, Q] (the block limits it, thesis section 2.5)."""
        Q = (self._c if self._c_p is self.p else self._constants(self.p))[4]
        x[IIT] = min(max(x[IIT], 0.0), Q)
        return x

    def update(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """Coulomb counter sample (thesis section 2.5.2): S_k = S_{k-1} + I_k."""
        i_k = u[0] + u[1] + u[2] + u[3]
        return [d[IS] + i_k, d[IS], d[INUM] + 1.0]

    def output(self, t: float, x: list, d: list, u: Sequence[float]) -> tuple:
        """(v_batt, i_avail, soc, i_total, i_mean, remaining)."""
        E0, K, A, B, Q, R_b, cap, i_max = self._c if self._c_p is self.p else self._constants(
            self.p)
        i_total = u[0] + u[1] + u[2] + u[3]
        i_mean = self._mean_current(d, i_total)
        i_s = i_mean if self.p.running_mean else i_total
        it = x[IIT]
        v = terminal_voltage(E0, K, A, B, Q, R_b, it, x[ISTAR], i_s)
        # Saturation Dynamic with the previous total
        i_avail = min(max(cap - d[IPREV], 0.0), i_max)
        soc = min(max(1.0 - it / Q, 0.0), 1.0)
        remaining = (cap - d[IS]) * self.p.counter_period
        return (v, i_avail, soc, i_total, i_mean, remaining)
