"""Battery faults (thesis section 2.5 with the project's ageing parameters): a capacity fade
shrinks the counter and the charges, a resistance rise steepens the voltage drop.

The other battery tests run the rated cell (both fault parameters 0), where the fade's factor
``1 - f`` and the resistance's ``1 + r`` are 1 whatever their sign (``tests/mutants.py battery``
checks that these tests tell them apart)."""

from __future__ import annotations

import pytest

from quadsim.components.battery import Battery, BatteryParams, capacity, faded

V_BATT, I_AVAIL, SOC = 0, 1, 2


def test_capacity_fade_scales_the_counter_and_the_charges() -> None:
    """f = 0.25: Cap = 0.75*Amps*3600/counter_period; Amps, Q, Q_nom, Q_exp times 0.75."""
    p = BatteryParams(capacity_fade=0.25)
    rated = BatteryParams()
    # one product and one division more or less: 1e-15 relative
    assert capacity(p) == pytest.approx(0.75 * capacity(rated), rel=1e-15)
    f = faded(p)
    for name in ("Amps", "Q", "Q_nom", "Q_exp"):
        assert getattr(f, name) == pytest.approx(0.75 * getattr(rated, name), rel=1e-15), name
    assert f.capacity_fade == 0.0


def test_faded_cell_empties_its_state_of_charge_sooner() -> None:
    """The same current for the same time takes a 4/3 larger fraction of a cell faded by 1/4:
    1 - soc = it/Q with Q times 0.75 (RK4 integrates the constant current exactly: 1e-12)."""
    drop = {}
    for f in (0.0, 0.25):
        b = Battery(BatteryParams(capacity_fade=f, running_mean=False))
        b.set_inputs((5.0,) * 4)
        for k in range(500):
            b.step(k * 1e-3, 1e-3)
        drop[f] = 1.0 - b.current_output()[SOC]
    assert drop[0.25] == pytest.approx(drop[0.0] / 0.75, rel=1e-12)


def test_resistance_rise_steepens_the_voltage_drop() -> None:
    """r = 0.5: V = E0 - R_b*(1 + r)*i for the degenerate thesis cell (A = K = 0), i.e. the drop
    at 20 A is 1.5 times the rated drop (1e-14: two products)."""
    i = 20.0
    v = {}
    for r in (0.0, 0.5):
        b = Battery(BatteryParams(resistance_rise=r, running_mean=False))
        b.set_inputs((i / 4,) * 4)
        v[r] = b.current_output()[V_BATT]
    e0 = 11.777  # the rated cell's no-load voltage (thesis section 2.5)
    assert e0 - v[0.0] == pytest.approx(0.11 * i, rel=1e-13)
    assert e0 - v[0.5] == pytest.approx(1.5 * 0.11 * i, rel=1e-13)
