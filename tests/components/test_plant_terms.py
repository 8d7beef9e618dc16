"""Plant: every term of the right-hand side at a generic state (thesis eqs. 2.16-2.27, the
translational variants T-A and T-C, the gyroscopic term as wired).

The other plant tests start from rest, level or with one axis moving, where many terms vanish
(sin 0, a zero rate, equal inertias, no wind). Here every angle, rate, velocity, wind component,
inertia and drag coefficient is non-zero and distinct, so a flipped sign in any term changes the
answer by at least the size of that term (``tests/mutants.py plant`` checks it)."""

from __future__ import annotations

import math
import random

import pytest

from quadsim.components.mixer import flip_roll_pitch, mix
from quadsim.components.plant import ACCEL_STEP_AVERAGE, Plant, PlantParams

SPEEDS = (2530.0, 2470.0, 2515.0, 2440.0)  # rad/s: thrust, roll, pitch and yaw all non-zero
WIND = (1.5, -0.75, 0.4)                   # m/s, NED
# the same float operations in another order: rounding only (the largest term is ~10 m/s2,
# the smallest ~1e-3, so 1e-12 relative to the vector is far below any term)
RTOL = 1e-12


def generic_state(seed: int) -> list[float]:
    """x, y, z (airborne), velocities, angles and rates: all non-zero, seeded."""
    rng = random.Random(seed)
    x = [rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0), -rng.uniform(1.0, 3.0)]
    x += [rng.uniform(0.3, 1.5) * rng.choice((-1, 1)) for _ in range(3)]   # velocities
    x += [rng.uniform(0.1, 0.6) * rng.choice((-1, 1)) for _ in range(3)]   # phi, theta, psi
    x += [rng.uniform(0.2, 2.0) * rng.choice((-1, 1)) for _ in range(3)]   # body rates
    return x


def params(**kw) -> PlantParams:
    """Unequal inertias and distinct drag coefficients (the thesis set has Ax = Ay = Az = 0)."""
    base = dict(Ixx=0.0075, Iyy=0.0092, Izz=0.0141, Ax=0.10, Ay=0.16, Az=0.23,
                drag_z_uses_Az=True)
    base.update(kw)
    return PlantParams(**base)


def expected(p: PlantParams, x: list[float], z_up: bool) -> list[float]:
    """The thesis's equations written out term by term (T-A in NED with drag on the air-relative
    velocity; T-C with Z up and no drag; rotations eqs. 2.16-2.21 with +Jr as wired)."""
    U1, U2, U3, U4, Wr = mix(p.b, p.d, p.l, *SPEEDS)
    if z_up:
        U1, U2, U3, U4, Wr = flip_roll_pitch((U1, U2, U3, U4, Wr))
    _, _, _, xd, yd, zd, phi, th, psi, p_, q_, r_ = x
    a = U1 / p.m
    if z_up:
        xdd = a * (math.sin(phi) * math.sin(psi) + math.cos(phi) * math.cos(psi) * math.sin(th))
        ydd = a * (-math.sin(phi) * math.cos(psi) + math.cos(phi) * math.sin(psi) * math.sin(th))
        zdd = -p.g + a * math.cos(th) * math.cos(phi)
    else:
        xdd = (a * (math.sin(phi) * math.sin(psi) - math.cos(phi) * math.cos(psi) * math.sin(th))
               - p.Ax / p.m * (xd - WIND[0]))
        ydd = (a * (math.sin(phi) * math.cos(psi) + math.cos(phi) * math.sin(psi) * math.sin(th))
               - p.Ay / p.m * (yd - WIND[1]))
        zdd = p.g - a * math.cos(th) * math.cos(phi) - p.Az / p.m * (zd - WIND[2])
    pdd = (q_ * r_ * (p.Iyy - p.Izz) + p.Jr * q_ * Wr + p.l * U2) / p.Ixx
    qdd = (p_ * r_ * (p.Izz - p.Ixx) - p.Jr * p_ * Wr + p.l * U3) / p.Iyy
    rdd = (p_ * q_ * (p.Ixx - p.Iyy) + U4) / p.Izz
    return [xd, yd, zd, xdd, ydd, zdd, p_, q_, r_, pdd, qdd, rdd]


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("z_up", [False, True])
def test_right_hand_side_at_a_generic_state(seed: int, z_up: bool) -> None:
    p = params(z_up=z_up)
    if z_up:
        x = generic_state(seed)
        x[2] = -x[2]  # Z up: airborne means z > 0
    else:
        x = generic_state(seed)
    m = Plant(p)
    m.set_inputs(SPEEDS + WIND)
    dx = m.derivatives(0.0, x, [], m.u)
    want = expected(p, x, z_up)
    scale = max(abs(v) for v in want)
    assert dx == pytest.approx(want, rel=RTOL, abs=RTOL * scale)
    # each wind component reaches its own axis only (T-A), none in T-C
    for axis in range(3):
        wind = [0.0, 0.0, 0.0]
        wind[axis] = 1.0
        m.set_inputs(SPEEDS + tuple(wind))
        d2 = m.derivatives(0.0, x, [], m.u)
        m.set_inputs(SPEEDS + (0.0, 0.0, 0.0))
        d0 = m.derivatives(0.0, x, [], m.u)
        coeff = (p.Ax, p.Ay, p.Az)[axis] / p.m
        for j in range(3):
            change = d2[3 + j] - d0[3 + j]
            want_change = coeff if (j == axis and not z_up) else 0.0
            assert change == pytest.approx(want_change, rel=1e-9, abs=1e-12), (axis, j)


def test_step_average_acceleration_from_a_moving_state() -> None:
    """The published acceleration after a step is (v(t+h) - v(t))/h on each axis, also when the
    vehicle was already moving (the other test starts from rest, where v(t) = 0)."""
    h = 1e-3
    m = Plant(params(accel_output=ACCEL_STEP_AVERAGE))
    m.x = generic_state(7)
    m.set_inputs(SPEEDS + WIND)
    v0 = m.x[3:6]
    m.step(0.0, h)
    y = m.current_output()
    names = [port.name for port in Plant.outputs]
    acc = [y[names.index(n)] for n in ("x_ddot", "y_ddot", "z_ddot")]
    v1 = [y[names.index(n)] for n in ("x_dot", "y_dot", "z_dot")]
    # the same subtraction and division: equal to rounding of the inputs (1e-12 relative)
    assert acc == pytest.approx([(b - a) / h for a, b in zip(v0, v1)], rel=1e-12)
    assert all(abs(a) > 1e-2 for a in acc)  # the three axes do accelerate


@pytest.mark.parametrize("z_up", [False, True])
def test_ground_holds_only_what_pushes_into_it(z_up: bool) -> None:
    """On the ground (z = 0) the height's rate is 0 while the vertical velocity points into the
    ground (down: +z in NED, -z with Z up) and is the velocity when it points away (thesis
    section 2.3, Simulink's limited integrator), in both frames."""
    m = Plant(params(z_up=z_up))
    m.set_inputs(SPEEDS + WIND)
    down = 1.0 if not z_up else -1.0
    for vz, rate in ((0.5 * down, 0.0), (-0.5 * down, -0.5 * down)):
        x = [0.0] * 12
        x[5] = vz
        assert m.derivatives(0.0, x, [], m.u)[2] == rate, (vz, rate)
