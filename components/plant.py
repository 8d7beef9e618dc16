"""Rigid-body quadcopter plant: mixer, translational and rotational dynamics, 12 integrators.

Equations (thesis sections 2.2 and 2.3, with the units as wired in the thesis scripts)
----------------------------------------------------------------
Mixer (:func:`quadsim.components.mixer.mix`): OC-A for the 'x' configuration, the thesis '+' form
otherwise; with ``z_up`` the OC-C sign flip of U2 and U3 (``Model_with_Battery_X``)::

    (U1, U2, U3, U4, Wr) = mix(b, d, l, w1, w2, w3, w4)

Translational dynamics, variant T-A (NED, Z down; thesis eqs. 2.22-2.27)::

    X_ddot = (U1/m)*( sin(phi)*sin(psi) - cos(phi)*cos(psi)*sin(theta) ) - (Ax/m)*(X_dot - W_x)
    Y_ddot = (U1/m)*( sin(phi)*cos(psi) + cos(phi)*sin(psi)*sin(theta) ) - (Ay/m)*(Y_dot - W_y)
    Z_ddot = g - (U1/m)*cos(theta)*cos(phi)                              - (Ay/m)*(Z_dot - W_z)

(the Z drag uses Ay as wired; ``drag_z_uses_Az`` uses Az). ``W = (wind_x, wind_y, wind_z)`` is the
velocity of the air over the ground (NED, m/s; the Wind component's outputs): the linear drag acts
on the air-relative velocity ``v - W``. The thesis has no wind (W = 0, the inputs' start values),
and ``v - 0.0`` is ``v`` to the bit, so a run without wind is unchanged. With the thesis's zero drag
coefficients the wind has no effect: set Ax, Ay (Az) to study it. Variant T-C (``z_up``, Z up, no
drag)::

    X_ddot = (U1/m)*(  sin(phi)*sin(psi) + cos(phi)*cos(psi)*sin(theta) )
    Y_ddot = (U1/m)*( -sin(phi)*cos(psi) + cos(phi)*sin(psi)*sin(theta) )
    Z_ddot = -g + (U1/m)*cos(theta)*cos(phi)

(no drag, so the wind inputs do not enter T-C)

Rotational dynamics (thesis eqs. 2.16-2.21), with ``s_g = +1`` as wired and ``s_g = -1`` for
the textbook (vectorized-plant) gyroscopic signs (``gyro_textbook``)::

    phi_ddot   = ( theta_dot*psi_dot*(Iyy - Izz) + s_g*Jr*theta_dot*Wr + l*U2 ) / Ixx
    theta_ddot = ( phi_dot*psi_dot*(Izz - Ixx)   - s_g*Jr*phi_dot*Wr   + l*U3 ) / Iyy
    psi_ddot   = ( phi_dot*theta_dot*(Ixx - Iyy)                       + U4   ) / Izz

Integrators (Simulink semantics; thesis section 2.3): every state starts at 0. phi and theta are
wrapped to [-pi, pi); psi only with ``wrap_psi``. The position Z is limited to Z <= 0 (NED; Z >= 0
with ``z_up``): while Z sits on the ground and Z_dot pushes outward, Z' = 0. Z_dot itself is not
limited (the ground-contact windup, as wired); ``limit_z_dot`` stops that windup: on the ground
Z_dot' = 0 while the acceleration pushes into the ground and Z_dot is not already moving away from
it, and an impact velocity into the ground is zeroed.

Outputs: the states and accelerations, then U1..U4. By default (``accel_output`` = step average)
the accelerations after a step are the step average (v(t+h) - v(t))/h, and 0 at t0 (the vehicle
rests before the start), which the downstream dead-reckoning integrators need (see
:meth:`Plant.step`); with ``accel_output`` = instantaneous they are the right-hand side at the
current state and inputs (direct feedthrough from omega_i). The reported z_ddot is the
derivative of the Z_dot state as integrated (with ``limit_z_dot`` it is 0 while the windup is
suppressed).

Stepping: classical RK4 with ``max_substep`` = 1 ms (the basic plants' reference table is met to
better than 1e-7 relative at h = 1 ms; the plant has no stiff dynamics).

Defaults: the as-wired thesis scripts: m = weight/g, b in kgf/(rad/s)^2, l = 0.23 m
(0.1 in the Roll and Yaw basic scripts), drag 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from . import parameters as P
from .base import Model, Port
from .frames import wrap
from .mixer import CONFIG_PLUS, CONFIG_X, CONFIGURATIONS, flip_roll_pitch, mix
from .units import choice, si, switch

__all__ = ["PlantParams", "Plant", "STATE_NAMES"]

# state indices (order of Plant.state_names)
IX, IY, IZ, IXD, IYD, IZD, IPHI, ITH, IPSI, IPHID, ITHD, IPSID = range(12)

STATE_NAMES = ("state_x", "state_y", "state_z", "state_x_dot", "state_y_dot", "state_z_dot",
               "state_phi", "state_theta", "state_psi", "state_phi_dot", "state_theta_dot",
               "state_psi_dot")
GROUND = 0.0  # m, the ground level Z = 0 (thesis section 2.1)
ACCEL_STEP_AVERAGE = 0  # accelerations published as (v(t+h) - v(t))/h
ACCEL_INSTANT = 1       # accelerations published as the right-hand side at t+h
IWX = 4  # input index of wind_x (wind_y, wind_z follow)


@dataclass(frozen=True)
class PlantParams:
    """Plant parameters (the thesis scripts; switches of the thesis models' quirks)."""

    Ixx: float = si(P.IXX, "kg.m2", "moment of inertia about the body X (roll) axis",
                    positive=True, min=1e-6, max=1e3, source="the thesis scripts")
    Iyy: float = si(P.IYY, "kg.m2", "moment of inertia about the body Y (pitch) axis",
                    positive=True, min=1e-6, max=1e3, source="the thesis scripts")
    Izz: float = si(P.IZZ, "kg.m2", "moment of inertia about the body Z (yaw) axis",
                    positive=True, min=1e-6, max=1e3, source="the thesis scripts")
    Jr: float = si(P.JR, "kg.m2", "rotor inertia, motor and propeller (gyroscopic term)",
                   nonnegative=True, max=1.0, source="the thesis scripts")
    b: float = si(P.B_THRUST, "kgf/(rad/s)2", "thrust coefficient: rotor thrust per squared "
                  "speed; the thesis scripts identified it from thrust in grams-force, so it is "
                  "in kgf (the SI parameter set gives it in N)", positive=True, min=1e-12,
                  max=1e-3, source="units as wired in the thesis scripts; the thesis scripts")
    d: float = si(P.D_DRAG, "N.m/(rad/s)2", "drag coefficient: rotor yaw torque per squared "
                  "speed", nonnegative=True, max=1e-3, source="the thesis scripts")
    l: float = si(P.ARM, "m", "distance from the rotor axis to the centre of the vehicle",
                  positive=True, min=1e-3, max=10.0,
                  source="the thesis scripts; Roll and Yaw scripts")
    g: float = si(P.G, "m/s2", "gravitational acceleration", positive=True, min=0.1, max=100.0,
                  source="units as wired in the thesis scripts; the scripts' g")
    m: float = si(P.M_AS_WIRED, "kg", "mass as the thesis scripts use it: weight/g = "
                  "0.284/9.81, which makes the kgf thrust give the right acceleration (the SI "
                  "set uses 0.284 kg with b in N)", positive=True, min=1e-4, max=1e4,
                  source="units as wired in the thesis scripts")
    Ax: float = si(0.0, "kg/s", "linear air drag along X", nonnegative=True, max=1e3,
                   source="the thesis scripts; the scripts' zero drag")
    Ay: float = si(0.0, "kg/s", "linear air drag along Y (the thesis model also applies it "
                   "along Z)", nonnegative=True, max=1e3,
                   source="the thesis scripts; as wired: Z drag uses Ay")
    Az: float = si(0.0, "kg/s", "linear air drag along Z (used when drag_z_uses_Az is on)",
                   nonnegative=True, max=1e3, source="the thesis scripts; as wired: Z drag uses Ay")
    configuration: int = choice(CONFIG_X, "rotor configuration: x (the thesis scripts) or + "
                                "(thesis section 2.1)", CONFIGURATIONS,
                                source="thesis eqs. 2.8-2.11; Optimal_PID",
                                labels={CONFIG_X: "x", CONFIG_PLUS: "plus"})
    z_up: bool = switch(False, "the variant with Z pointing up (Model_with_Battery_X): "
                        "opposite roll and pitch mixer signs, Z >= 0 above the ground",
                        source="thesis eqs. 2.8-2.11 and 2.22-2.27; Model_with_Battery_X")
    wrap_psi: bool = switch(False, "wrap the yaw angle psi to [-pi, pi) as the thesis text "
                            "does; off: psi is not wrapped, as in the closed-loop model",
                            source="thesis section 2.3; as wired: psi not wrapped")
    drag_z_uses_Az: bool = switch(False, "correction: the Z air drag uses Az; off: it uses Ay "
                                  "as the thesis model is wired", source="as wired: Z drag uses Ay")
    limit_z_dot: bool = switch(False, "correction: no downward velocity builds up while the "
                               "vehicle rests on the ground; off: as the thesis model "
                               "(the velocity winds up)", source="as wired: ground-contact windup")
    gyro_textbook: bool = switch(False, "textbook gyroscopic signs (-Jr in roll, +Jr in "
                                 "pitch); off: the signs of the thesis model",
                                 source="thesis eqs. 2.16-2.21; as wired: gyroscopic signs")
    accel_output: int = choice(ACCEL_STEP_AVERAGE, "what the acceleration outputs carry after a "
                               "step", {ACCEL_STEP_AVERAGE: "step average (velocity change / h)",
                                        ACCEL_INSTANT: "instantaneous value at the step's end"},
                               source="co-simulation coupling (README, the X_config closed loop)",
                               labels={ACCEL_STEP_AVERAGE: "step_average",
                                       ACCEL_INSTANT: "instantaneous"})


def _port(name: str, unit: str, text: str) -> Port:
    return Port(name, unit, text)


class Plant(Model):
    """Quadcopter rigid-body plant (thesis sections 2.2 and 2.3; instance ``plant``)."""

    Params = PlantParams
    inputs = (tuple(_port(f"omega_{i}", "rad/s", f"rotor {i} speed") for i in range(1, 5))
              + (_port("wind_x", "m/s", "air velocity X (north) over the ground (NED)"),
                 _port("wind_y", "m/s", "air velocity Y (east) over the ground (NED)"),
                 _port("wind_z", "m/s", "air velocity Z (down) over the ground (NED)")))
    outputs = (
        _port("x", "m", "position X (north)"),
        _port("y", "m", "position Y (east)"),
        _port("z", "m", "position Z (down; up with z_up)"),
        _port("x_dot", "m/s", "velocity X"),
        _port("y_dot", "m/s", "velocity Y"),
        _port("z_dot", "m/s", "velocity Z"),
        _port("x_ddot", "m/s2", "acceleration X"),
        _port("y_ddot", "m/s2", "acceleration Y"),
        _port("z_ddot", "m/s2", "acceleration Z"),
        _port("phi", "rad", "roll angle"),
        _port("theta", "rad", "pitch angle"),
        _port("psi", "rad", "yaw angle"),
        _port("phi_dot", "rad/s", "roll rate"),
        _port("theta_dot", "rad/s", "pitch rate"),
        _port("psi_dot", "rad/s", "yaw rate"),
        _port("U1", "kgf", "total thrust (as wired)"),
        _port("U2", "kgf", "roll input (torque l*U2)"),
        _port("U3", "kgf", "pitch input (torque l*U3)"),
        _port("U4", "N.m", "yaw torque"),
    )
    state_names = STATE_NAMES
    state_units = ("m", "m", "m", "m/s", "m/s", "m/s", "rad", "rad", "rad", "rad/s", "rad/s",
                   "rad/s")
    #: output -> the inputs it depends on directly (the FMU's ModelStructure, the ground truth's
    #: evaluation order): the states do not, the accelerations and the mixer outputs do
    feedthrough = {
        **dict.fromkeys(("x", "y", "z", "x_dot", "y_dot", "z_dot", "phi", "theta", "psi",
                         "phi_dot", "theta_dot", "psi_dot"), ()),
        **dict.fromkeys(("U1", "U2", "U3", "U4"), ("omega_1", "omega_2", "omega_3", "omega_4")),
        # the drag acts on the air-relative velocity (v - v_wind): axis j sees wind_j
        **{f"{a}_ddot": ("omega_1", "omega_2", "omega_3", "omega_4", f"wind_{a}")
           for a in ("x", "y", "z")},
    }
    discrete_names = ("accel_avg_x", "accel_avg_y", "accel_avg_z", "accel_avg_valid")
    discrete_units = ("m/s2", "m/s2", "m/s2", "1")
    max_substep = 1e-3

    # ---- co-simulation coupling --------------------------------------------------------
    def initial_discrete(self) -> list:
        """The published step-average acceleration at t0: the vehicle rests before the start
        (every velocity is 0 for t < t0), so the mean over the step before t0 is 0. This keeps a
        downstream dead-reckoning integrator that reads the t0 value over an exchange delay (Jacobi,
        libcosim) from integrating g for the delay (thesis chapter 4's altitude estimator)."""
        if self.p.accel_output == ACCEL_STEP_AVERAGE:
            return [0.0, 0.0, 0.0, 1.0]
        return [0.0, 0.0, 0.0, 0.0]


    def step(self, t: float, h: float) -> None:
        """Advance one communication step; with ``accel_output`` = step average, remember the
        mean acceleration over the step, (v(t+h) - v(t))/h.

        Why: the controller's altitude estimator (thesis chapter 4) integrates the passed-through
        Z_ddot twice with no correction, so any error in the integral of the exchanged
        acceleration becomes a drift of the estimated altitude. A held instantaneous sample is a
        rectangle rule (error ~ h/2 times the change of Z_ddot, 5 mm/s after the spin-up at
        h = 1 ms); the step average makes the held input integrate to the plant's velocity
        exactly, so the estimate only lags by the exchange delay.
        """
        x0 = self.x
        vx, vy, vz = x0[IXD], x0[IYD], x0[IZD]
        super().step(t, h)
        if self.p.accel_output == ACCEL_STEP_AVERAGE and h > 0.0:
            x = self.x
            self.d = [(x[IXD] - vx) / h, (x[IYD] - vy) / h, (x[IZD] - vz) / h, 1.0]

    # ---- equations ---------------------------------------------------------------------
    _c_p: PlantParams | None = None  # the parameter set the constants _c were computed for

    def _constants(self, p: PlantParams) -> tuple:
        """Parameter-derived constants of the right-hand side, computed once per parameter set
        (the parameters are frozen; a tunable change replaces ``p``, and the check in
        :meth:`_rates` recomputes them). Each is the very subexpression the equations would
        form (``Ax/m``, ``Iyy - Izz``, ...), so the results are the same to the bit."""
        az = p.Az if p.drag_z_uses_Az else p.Ay  # the Z drag uses Ay as wired
        m = p.m
        self._c = (p.z_up, m, p.g, p.Ax / m, p.Ay / m, az / m, p.limit_z_dot,
                   -p.Jr if p.gyro_textbook else p.Jr,  # gyroscopic sign
                   p.l, p.Iyy - p.Izz, p.Izz - p.Ixx, p.Ixx - p.Iyy, p.Ixx, p.Iyy, p.Izz)
        self._c_p = p
        return self._c

    _mixed: tuple = (None, None, None)  # (inputs, parameters, mixer result) of the last mix

    def _mixer(self, u: Sequence[float]) -> tuple:
        """(U1, U2, U3, U4, Wr) from the rotor speeds (thesis eqs. 2.8-2.11; OC-C with z_up).

        The mixer depends on the inputs and the parameters only, and the inputs are held over a
        step: the result is kept for the input object it was computed from (the same tuple in
        the four RK4 stages of a step), so it is computed once per step. Only a tuple is kept
        (immutable: the same object has the same values)."""
        p = self.p
        u_last, p_last, U = self._mixed
        if u is u_last and p is p_last:
            return U
        U = mix(p.b, p.d, p.l, u[0], u[1], u[2], u[3], p.configuration)
        if p.z_up:
            U = flip_roll_pitch(U)
        if type(u) is tuple:
            self._mixed = (u, p, U)
        return U

    def _rates(self, x: Sequence[float], u: Sequence[float]) -> tuple:
        """(dx as a list, U1, U2, U3, U4): the whole right-hand side, written once."""
        p = self.p
        (z_up, m, g, ax_m, ay_m, az_m, limit_z_dot, jr, l, Iyy_Izz, Izz_Ixx, Ixx_Iyy,
         Ixx, Iyy, Izz) = self._c if self._c_p is p else self._constants(p)
        U1, U2, U3, U4, Wr = self._mixer(u)
        xd, yd, zd = x[IXD], x[IYD], x[IZD]
        if len(u) > IWX:  # the wind inputs (a direct call may pass the rotor speeds only)
            wx, wy, wz = u[IWX], u[IWX + 1], u[IWX + 2]
        else:
            wx = wy = wz = 0.0
        phi, th, psi = x[IPHI], x[ITH], x[IPSI]
        phid, thd, psid = x[IPHID], x[ITHD], x[IPSID]
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(th), math.cos(th)
        sp, cp = math.sin(psi), math.cos(psi)
        a = U1 / m  # specific thrust, m/s2 (kgf*g/kg, units as wired in the thesis scripts)
        z = x[IZ]
        if z_up:
            # T-C (thesis eqs. 2.22-2.27): Z up, no drag
            xdd = a * (sf * sp + cf * cp * st)
            ydd = a * (-sf * cp + cf * sp * st)
            zdd = -g + a * ct * cf
            on_ground = z <= GROUND
            outward = -1.0  # leaving the admissible set means moving down (Z_dot < 0)
        else:
            # T-A (thesis eqs. 2.22-2.27): NED, linear drag (Z uses Ay as wired: az_m) on the
            # air-relative velocity; v - 0.0 is v exactly, so no wind changes no bit
            xdd = a * (sf * sp - cf * cp * st) - ax_m * (xd - wx)
            ydd = a * (sf * cp + cf * sp * st) - ay_m * (yd - wy)
            zdd = g - a * ct * cf - az_m * (zd - wz)
            on_ground = z >= GROUND
            outward = 1.0   # moving down (Z_dot > 0) pushes into the ground
        # Z integrator limit (Simulink semantics): on the ground with Z_dot pushing outward, Z' = 0
        z_rate = 0.0 if (on_ground and zd * outward > 0.0) else zd
        # windup fix: no windup of Z_dot while resting on the ground
        if limit_z_dot and on_ground and zdd * outward > 0.0 and zd * outward >= 0.0:
            zdd = 0.0
        # rotational dynamics (thesis eqs. 2.16-2.21), gyroscopic sign (jr)
        phidd = (thd * psid * Iyy_Izz + jr * thd * Wr + l * U2) / Ixx
        thdd = (phid * psid * Izz_Ixx - jr * phid * Wr + l * U3) / Iyy
        psidd = (phid * thd * Ixx_Iyy + U4) / Izz
        dx = [xd, yd, z_rate, xdd, ydd, zdd, phid, thd, psid, phidd, thdd, psidd]
        return dx, U1, U2, U3, U4

    def derivatives(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """State derivatives (thesis eqs. 2.22-2.27; thesis eqs. 2.16-2.21, with the limits of
        thesis section 2.3)."""
        return self._rates(x, u)[0]

    def constrain(self, x: list) -> list:
        """Ground limit on Z, wrapping of phi, theta (psi with ``wrap_psi``); thesis section 2.3."""
        p = self.p
        z = x[IZ]
        if p.z_up:
            if z < GROUND:
                x[IZ] = GROUND
                z = GROUND
            if p.limit_z_dot and z <= GROUND and x[IZD] < 0.0:
                x[IZD] = 0.0  # windup fix: an impact velocity is absorbed by the ground
        else:
            if z > GROUND:
                x[IZ] = GROUND
                z = GROUND
            if p.limit_z_dot and z >= GROUND and x[IZD] > 0.0:
                x[IZD] = 0.0
        x[IPHI] = wrap(x[IPHI])
        x[ITH] = wrap(x[ITH])
        if p.wrap_psi:
            x[IPSI] = wrap(x[IPSI])
        return x

    def output(self, t: float, x: list, d: list, u: Sequence[float]) -> tuple:
        """Outputs in the order of :attr:`outputs` (accelerations with direct feedthrough)."""
        if d[3]:  # step average of the last step (accel_output = 0; 0 at t0: at rest before)
            U1, U2, U3, U4, _ = self._mixer(u)
            axx, ayy, azz = d[0], d[1], d[2]
        else:
            dx, U1, U2, U3, U4 = self._rates(x, u)
            axx, ayy, azz = dx[IXD], dx[IYD], dx[IZD]
        return (x[IX], x[IY], x[IZ], x[IXD], x[IYD], x[IZD], axx, ayy, azz,
                x[IPHI], x[ITH], x[IPSI], x[IPHID], x[ITHD], x[IPSID], U1, U2, U3, U4)
