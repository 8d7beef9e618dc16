"""Inertia from geometry and propeller momentum theory: closed forms and symmetry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadsim.analysis import inertia as I
from quadsim.analysis import propeller as Pr
from quadsim.components import parameters as P


def test_primitives_closed_forms():
    c = np.asarray(I.cylinder("c", 2.0, 0.1, 0.3, (0, 0, 0)).inertia)
    # float arithmetic on the textbook formulas: 1e-15 relative
    np.testing.assert_allclose(np.diag(c), [2 * (3 * 0.01 + 0.09) / 12] * 2 + [2 * 0.01 / 2],
                               rtol=1e-14)
    b = np.asarray(I.cuboid("b", 3.0, 0.2, 0.4, 0.6, (0, 0, 0)).inertia)
    np.testing.assert_allclose(np.diag(b), [3 * (0.16 + 0.36) / 12, 3 * (0.04 + 0.36) / 12,
                                            3 * (0.04 + 0.16) / 12], rtol=1e-14)
    r = np.asarray(I.rod("r", 1.5, 0.8, (1, 0, 0), (0, 0, 0)).inertia)
    np.testing.assert_allclose(r, np.diag([0.0, 1.5 * 0.64 / 12, 1.5 * 0.64 / 12]), atol=1e-15)
    # a rod about its end: m L^2/3 by the parallel-axis theorem (exact up to rounding)
    end = I.inertia_tensor([I.rod("r", 1.5, 0.8, (1, 0, 0), (0.4, 0, 0))], about=(0, 0, 0))
    assert end[1, 1] == pytest.approx(1.5 * 0.64 / 3, rel=1e-14)


def test_yawed_cuboid_is_rotated():
    # a square-plan cuboid is invariant under yaw; a long one at 90 deg swaps Ixx and Iyy
    b0 = np.asarray(I.cuboid("b", 1.0, 0.3, 0.1, 0.05, (0, 0, 0)).inertia)
    b90 = np.asarray(I.cuboid("b", 1.0, 0.3, 0.1, 0.05, (0, 0, 0), yaw=math.pi / 2).inertia)
    np.testing.assert_allclose(np.diag(b90), np.diag(b0)[[1, 0, 2]], rtol=1e-12, atol=1e-18)


def test_default_vehicle_symmetry_and_mass():
    parts = I.default_components()
    # the component list adds up to the scales' 0.284 kg (the thesis scripts), float rounding only
    assert I.total_mass(parts) == pytest.approx(P.WEIGHT, abs=1e-12)
    J = I.inertia_tensor(parts)
    # 'x' layout with a square body: Ixx = Iyy and no products of inertia (rounding only)
    assert J[0, 0] == pytest.approx(J[1, 1], rel=1e-12)
    np.testing.assert_allclose(J - np.diag(np.diag(J)), 0.0, atol=1e-15)
    # nearly flat vehicle: Izz close to Ixx + Iyy (thickness terms ~1 %: 2 % allowed)
    assert J[2, 2] == pytest.approx(J[0, 0] + J[1, 1], rel=0.02)


def test_perpendicular_axis_theorem():
    # a planar set of rods and point masses in z = 0: Izz = Ixx + Iyy exactly (rounding only)
    parts = [I.rod("a", 0.1, 0.3, (1, 2, 0), (0.05, -0.02, 0)),
             I.rod("b", 0.2, 0.2, (1, -1, 0), (-0.1, 0.03, 0)),
             I.point("p", 0.05, (0.2, 0.1, 0))]
    J = I.inertia_tensor(parts)
    assert J[2, 2] == pytest.approx(J[0, 0] + J[1, 1], rel=1e-12)


def test_compare_with_scripts():
    c = I.compare_with_scripts()
    # ratios are the estimate over the thesis scripts' values, by definition (rounding only)
    assert c["Ixx_ratio"] == pytest.approx(c["Ixx"] / P.IXX, rel=1e-15)
    # the assumed geometry gives about half the scripts' values (3.62e-3, 7.19e-3 measured)
    assert c["Ixx"] == pytest.approx(3.6155e-3, rel=1e-3)
    assert c["Izz"] == pytest.approx(7.1949e-3, rel=1e-3)


def test_induced_power_at_hover():
    T = Pr.hover_thrust_per_rotor()
    # derived from the thesis scripts: 0.071 kgf per rotor; converted with g = 9.81 (exact
    # arithmetic)
    assert T == pytest.approx(0.071 * P.G, rel=1e-12)
    A = math.pi * (5 * 0.0254) ** 2 / 4
    expected = T**1.5 / math.sqrt(2 * 1.225 * A)
    # closed form; 3.300 W for the 5-inch disc
    assert float(Pr.induced_power(T)) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(3.300, abs=1e-3)


def test_scaling_laws():
    # P ~ T^1.5, T ~ rpm^2 D^4: exact power laws (rounding only)
    assert float(Pr.induced_power(2.0) / Pr.induced_power(1.0)) == pytest.approx(2**1.5, rel=1e-12)
    t1 = float(Pr.thrust_ct(10000.0, D=0.1, C_T=0.1))
    assert float(Pr.thrust_ct(20000.0, D=0.1, C_T=0.1)) == pytest.approx(4 * t1, rel=1e-12)
    assert float(Pr.thrust_ct(10000.0, D=0.2, C_T=0.1)) == pytest.approx(16 * t1, rel=1e-12)
    # Staples' static thrust: T ~ rpm^2 D^3.5 p^0.5
    s = float(Pr.static_thrust_staples(10000.0, 5.0, 4.0))
    assert float(Pr.static_thrust_staples(10000.0, 5.0, 16.0)) == pytest.approx(2 * s, rel=1e-12)
    assert float(Pr.static_thrust_staples(10000.0, 10.0, 4.0)) == pytest.approx(2**3.5 * s,
                                                                                rel=1e-12)


def test_thrust_coefficient_reproduces_b():
    # C_T built from b gives back T = b*omega^2 kgf at the hover speed 2491.2434 rad/s (derived from
    # the thesis scripts)
    rpm = 2491.2434 * 60 / (2 * math.pi)
    assert float(Pr.thrust_ct(rpm)) / P.G == pytest.approx(0.071, rel=1e-6)


def test_plots(tmp_path):
    files = Pr.plot_all(tmp_path)
    assert len(files) == 3 and all(f.stat().st_size > 1000 for f in files)


def test_group_shares_add_up_to_the_inertia_tensor(tmp_path):
    """The body, arm, ESC and motor shares about the vehicle's centre of mass sum to the
    diagonal of the whole tensor (the parallel-axis sum is linear: rounding only)."""
    parts = I.default_components()
    total = sum(I.group_inertia(parts).values())
    np.testing.assert_allclose(total, np.diag(I.inertia_tensor(parts)), rtol=1e-13)
    assert [p.name for p in I.plot_all(tmp_path)] == ["inertia.png"]
