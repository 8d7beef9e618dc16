"""Battery (thesis section 2.5): counter, current limit, depletion, voltage, SOC, running mean."""

from __future__ import annotations

import math

import pytest

from quadsim.components.battery import (Battery, BatteryParams, capacity, shepherd_parameters,
                                terminal_voltage)
from quadsim.components.units import ParameterError

H = 1e-3  # s, communication step = counter period
V_BATT, I_AVAIL, SOC, I_TOTAL, I_MEAN, REMAINING = range(6)
I_HOVER = 9.437  # A, four motors at hover (the battery's reference values)
SET_SENSORS = dict(E_full=11.75, E_exp=11.75, R_b=0.08)  # Model_with_Battery_X / Sensors set


def _steps(b: Battery, k0: int, k1: int) -> None:
    for k in range(k0, k1):
        b.step(k * H, H)


def test_initial_output_consistent() -> None:
    b = Battery()
    # t0, no current: V = E0 = 11.777 V, I_avail = PD*Amps = 84 A, full, Cap = 2520 A.s
    assert b.current_output() == pytest.approx((11.777, 84.0, 1.0, 0.0, 0.0, 2520.0),
                                               rel=1e-14)
    # with current before the first sample the mean is the present current
    b.set_inputs((1.0, 2.0, 3.0, 4.0))
    y = b.current_output()
    assert y[V_BATT] == pytest.approx(11.777 - 0.11 * 10.0, rel=1e-14)
    assert y[I_TOTAL] == 10.0 and y[I_MEAN] == 10.0


def test_capacity_and_parameters_spec_3_6() -> None:
    p = BatteryParams()
    # Cap = Amps*60*60*1000 = 2 520 000 A.ms (exact in binary to rounding)
    assert capacity(p) == pytest.approx(2.52e6, rel=1e-15)
    A, B, K, E0 = shepherd_parameters(p)
    # degenerate repository values: A = 0 and K = 0 exactly, B = 3/0.5, E0 = 11.7 + 0.11*0.7
    assert (A, K) == (0.0, 0.0)
    assert B == 6.0
    assert E0 == pytest.approx(11.777, rel=1e-15)
    assert shepherd_parameters(BatteryParams(**SET_SENSORS))[3] == pytest.approx(11.806,
                                                                                   rel=1e-15)


def test_depletion_at_hover_current() -> None:
    """Constant 9.437 A total: I_avail = 84 A until the counter nears Cap, a ramp over the last
    84 A.ms, then 0; depletion at 2520/I = 267.03 s (the battery's reference values). SOC falls
    linearly."""
    b = Battery()
    b.set_inputs((I_HOVER / 4,) * 4)
    cap = capacity(b.p)
    i_tot = sum((I_HOVER / 4,) * 4)
    j_zero_expected = math.ceil(cap / i_tot) + 1
    # jump to just before the ramp by stepping (the counter needs every sample)
    j_start = int((cap - 200.0) / i_tot)
    _steps(b, 0, j_start)
    y = b.current_output()
    assert y[I_AVAIL] == 84.0
    t = j_start * H
    # SOC = 1 - I*t/(0.7 A.h): RK4 on a constant rate, 267 000 steps of rounding (1e-11)
    assert y[SOC] == pytest.approx(1.0 - i_tot * t / 2520.0, abs=1e-11)
    # V = 11.777 - 0.11*i with the running mean = the constant current (the battery's reference
    # values)
    assert y[V_BATT] == pytest.approx(11.777 - 0.11 * i_tot, rel=1e-12)
    ramp = []
    j = j_start
    while True:
        b.step(j * H, H)
        j += 1
        ia = b.current_output()[I_AVAIL]
        if 0.0 < ia < 84.0:
            # output at t = j ms uses S_{k-1} = (j - 1)*I; 1e-4 A bounds the rounding of
            # 267 000 additions at 2.5e6 (0.5 ulp = 2.3e-10 each)
            assert ia == pytest.approx(cap - (j - 1) * i_tot, abs=1e-4)
            ramp.append(ia)
        if ia == 0.0:
            break
    # the ramp lasts 84/I = 8.9 samples; I_avail first reaches 0 when (j-1)*I >= Cap
    assert len(ramp) in (8, 9)
    assert j == j_zero_expected
    assert j * H == pytest.approx(2520.0 / I_HOVER, abs=2.5e-3)  # 267.0 s (2 samples of delay)
    assert j * H == pytest.approx(267.0, abs=0.05)
    # remaining = Cap - S_k (A.s), negative after depletion (before the clamp, as logged)
    _steps(b, j, j + 1000)
    y = b.current_output()
    assert y[I_AVAIL] == 0.0
    assert y[REMAINING] == pytest.approx((cap - (j + 1000) * i_tot) * H, abs=1e-7)
    # the extracted charge is limited at Q: SOC stays 0 (thesis section 2.5: clamp at 0)
    assert y[SOC] == 0.0


def test_counter_scales_with_capacity() -> None:
    """t_dep = 2520*Amps/0.7/I: a 0.007 A.h counter at 25.2 A depletes in 1 s (+2 samples)."""
    b = Battery(BatteryParams(Amps=0.007))
    b.set_inputs((6.3,) * 4)
    j = 0
    while b.current_output()[I_AVAIL] > 0.0:
        b.step(j * H, H)
        j += 1
    # Cap = 25 200 A.ms reached after 1000 samples; first zero output at j = 1000 + 1
    assert j == 1001


@pytest.mark.parametrize("params, e0, r_b", [({}, 11.777, 0.11), (SET_SENSORS, 11.806, 0.08)])
def test_voltage_law_instantaneous(params: dict, e0: float, r_b: float) -> None:
    b = Battery(BatteryParams(running_mean=False, **params))
    for i in (0.0, 1.0, 9.437, 42.0, 84.0):
        b.set_inputs((i / 4,) * 4)
        # V = E0 - R_b*i exactly for these degenerate parameters (the battery's reference values)
        assert b.current_output()[V_BATT] == pytest.approx(e0 - r_b * i, rel=1e-14)
    # and it does not depend on the state of charge
    _steps(b, 0, 2000)
    assert b.current_output()[V_BATT] == pytest.approx(e0 - r_b * 84.0, rel=1e-14)


def test_running_mean() -> None:
    """10 A for 1 s (samples 0..999 ms), then 0: the mean at t = j ms is 10 000/j A."""
    b = Battery()
    inst = Battery(BatteryParams(running_mean=False))
    for m in (b, inst):
        m.set_inputs((2.5,) * 4)
        _steps(m, 0, 1000)
        m.set_inputs((0.0,) * 4)
        _steps(m, 1000, 2000)
    y = b.current_output()
    assert y[I_MEAN] == pytest.approx(5.0, rel=1e-14)
    # the voltage follows the mean (thesis section 2.5): 11.777 - 0.11*5
    assert y[V_BATT] == pytest.approx(11.777 - 0.55, rel=1e-14)
    assert inst.current_output()[V_BATT] == pytest.approx(11.777, rel=1e-15)
    # the source draws the mean, so the charge integrates it:
    # 10 A*1 s, then 1 ms*sum over j = 1000..1999 of 10 000/(j + 1) A
    drawn = 10.0 + H * math.fsum(10000.0 / (j + 1) for j in range(1000, 2000))
    assert y[SOC] == pytest.approx(1.0 - drawn / 2520.0, rel=1e-13)
    # the instantaneous battery integrates the present current: 10 A.s
    assert inst.current_output()[SOC] == pytest.approx(1.0 - 10.0 / 2520.0, rel=1e-13)
    # the counter is the same in both (the sum of samples): 10 000 A.ms
    assert y[REMAINING] == pytest.approx(2520.0 - 10.0, rel=1e-14)


def test_extraction_non_degenerate() -> None:
    """E_exp = 12.0, Q_nom = 0.6: A != 0, K != 0. The extraction puts the static curve
    E0 - K*Q/(Q - it) + A*exp(-B*it) - R_b*i_nom through (0, E_full) and (Q_nom, E_nom); the
    dynamic equation at it = 0, i* = i = i_nom gives E_full + K*(1 - i_nom) (its polarisation
    term is K*i*, not K)."""
    p = BatteryParams(E_exp=12.0, Q_nom=0.6)
    A, B, K, E0 = shepherd_parameters(p)
    assert A == pytest.approx(-0.3, rel=1e-13)
    assert B == 6.0
    # closed form K = (E_full - E_nom + A*(exp(-B*Q_nom) - 1))*(Q - Q_nom)/Q_nom
    assert K == pytest.approx((0.6 - 0.3 * (math.exp(-3.6) - 1.0)) / 6.0, rel=1e-13)
    assert K > 0.0

    def static(it: float) -> float:
        return E0 - K * p.Q / (p.Q - it) + A * math.exp(-B * it) - p.R_b * p.i_nom

    # both data-sheet points to rounding
    assert static(0.0) == pytest.approx(p.E_full, rel=1e-14)
    assert static(p.Q_nom) == pytest.approx(p.E_nom, rel=1e-14)
    v0 = terminal_voltage(E0, K, A, B, p.Q, p.R_b, 0.0, p.i_nom, p.i_nom)
    assert v0 == pytest.approx(p.E_full + K * (1.0 - p.i_nom), rel=1e-14)
    # charge branch at it = 0: V = E0 - K/0.1*i* + A - R_b*i
    v_ch = terminal_voltage(E0, K, A, B, p.Q, p.R_b, 0.0, -1.0, -1.0)
    assert v_ch == pytest.approx(E0 + K / 0.1 + A + p.R_b, rel=1e-14)
    # at it -> Q the discharge term is guarded (finite)
    assert math.isfinite(terminal_voltage(E0, K, A, B, p.Q, p.R_b, p.Q, 1.0, 1.0))


def test_filtered_current_and_model_voltage_non_degenerate() -> None:
    p = BatteryParams(E_exp=12.0, Q_nom=0.6, running_mean=False)
    b = Battery(p)
    b.set_inputs((0.25,) * 4)  # 1 A
    _steps(b, 0, 1000)
    it, i_star = b.x
    # i* = 1 - exp(-t/1 s) and it = 1 A*1 s/3600: RK4 at 1 ms, error < 1e-12
    assert i_star == pytest.approx(1.0 - math.exp(-1.0), rel=1e-10)
    assert it == pytest.approx(1.0 / 3600.0, rel=1e-12)
    A, B, K, E0 = shepherd_parameters(p)
    assert b.current_output()[V_BATT] == pytest.approx(
        E0 - K * p.Q / (p.Q - it) * (i_star + it) + A * math.exp(-B * it) - p.R_b, rel=1e-12)


def test_charging_limits() -> None:
    # soc0 = 0.5: 0.35 A.h extracted; charging at 10 A reduces it at 10/3600 A.h per s
    b = Battery(BatteryParams(soc0=0.5, running_mean=False))
    b.set_inputs((-2.5,) * 4)
    _steps(b, 0, 1000)
    assert b.x[0] == pytest.approx(0.35 - 10.0 / 3600.0, rel=1e-12)
    # near full, charging stops at it = 0 (SOC 1), and the counter simply sums negative samples
    b = Battery(BatteryParams(soc0=0.999, running_mean=False))
    b.set_inputs((-2.5,) * 4)
    _steps(b, 0, 1000)
    assert b.x[0] == 0.0 and b.current_output()[SOC] == 1.0
    assert b.current_output()[I_AVAIL] == 84.0


def test_parameter_constraints() -> None:
    with pytest.raises(ParameterError):
        Battery(BatteryParams(R_b=0.0))
    with pytest.raises(ParameterError):
        Battery(BatteryParams(soc0=1.5))
    with pytest.raises(ParameterError):
        Battery(BatteryParams(Amps=-0.7))


def test_state_save_restore_is_exact() -> None:
    b = Battery()
    b.set_inputs((3.0,) * 4)
    _steps(b, 0, 10)
    saved = b.get_state()
    _steps(b, 10, 20)
    first = (list(b.x), list(b.d), b.current_output())
    b.set_state(saved)
    _steps(b, 10, 20)
    assert (list(b.x), list(b.d), b.current_output()) == first
