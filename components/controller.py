"""Flight controller: PI-D loops with tilt compensation and mixer inversion (thesis chapter 4,
Digital_Controller_Plant, RW_Simulink_Controller).

Mode 0, continuous (thesis chapter 4; Controller_Plant X_config, Optimal_PID)
-----------------------------------------------------------------------------
Estimators (continuous states, start 0)::

    phi_s   = wrap( integral of phi_dot_meas )        theta_s = wrap( integral of theta_dot_meas )
    vz_s    = integral of z_ddot_meas                 z_s     = integral of vz_s,  z_s <= 0

(the limit is Simulink's "integrator with limits": on z_s = 0 with vz_s > 0, z_s' = 0).
With ``use_cf_attitude`` the attitude is the complementary-filter input (phi_meas, theta_meas)
instead of phi_s, theta_s. Loops, D on the measurement (roll, pitch, altitude) and on the error
(yaw rate, gain 0 as wired)::

    u_z   = Kp_z*(z_ref - z_s) + Ki_z*I_z - Kd_z*vz_s                  I_z'   = z_ref - z_s
    u_phi = Kp_phi*e_phi + Ki_phi*I_phi - Kd_phi*phi_dot_meas           e_phi  = phi_ref - phi_s
    u_th  = Kp_theta*e_th + Ki_theta*I_th - Kd_theta*theta_dot_meas     e_th   = theta_ref - theta_s
    u_psi = Kp_psi*e_psi + Ki_psi*I_psi + Kd_psi*De_psi                 e_psi  = psi_dot_ref
                                                                                 - psi_dot_meas

The yaw D term (a Simulink Derivative with gain 0) is realised as the backward difference of the
error sampled every ``Ts``: ``De_psi = (e_psi[k] - e_psi[k-1])/Ts``, held between samples.

Tilt compensation and thrust (thesis chapter 4)::

    u_z_c = u_z / (cos(phi_s)*cos(theta_s)),   T = min(u_z_c, 0) / (-4*b)     (rad/s)^2
    thrust_cmd = min(u_z_c, 0)   (kgf, <= 0: the 5th output of the Optimal_PID controller)

and the speed commands are ``mixer.invert(b, d, l, T, u_phi, u_th, u_psi)`` (signedSqrt).

Mode 1, discrete (Digital_Controller_Plant)
-------------------------------------------
The altitude loop is continuous as in mode 0. Roll and pitch angles come from Forward-Euler
integrators at Ts with no wrapping, ``phi_s[k+1] = phi_s[k] + Ts*phi_dot_meas[k]`` (with
``use_cf_attitude``: ``phi_s[k] = phi_meas[k]``), and the three attitude loops are incremental
PIDs with every past sample 0 at start::

    u[k] = u[k-1] + (Kd/Ts)*(s[k] - 2*s[k-1] + s[k-2]) + Kp*(e[k] - e[k-1]) + Ki*Ts*e[k]

with ``s = -phi_s`` (roll), ``s = -theta_s`` (pitch), ``s = e`` (yaw). The gains are the
parameters (the as-wired discrete pitch Ki is 0.1: the discrete scenario sets Ki_theta = 0.1).
The tilt division uses the discrete angles.

Mode 2, stick (RW_Simulink_Controller)
--------------------------------------
::

    T      = 0.7*sat01(throttle)/(-4*b)          as wired (negative for any throttle > 0)
    T      = 0.7*sat01(throttle)/(+4*b)          with rw_corrected
    phi_r  = (pi/8)*sat(stick_roll),  theta_r = (pi/8)*sat(stick_pitch)
    e_psi  = stick_yaw - (pi/4)*sat(psi_dot_meas)      as wired (scaling on the gyro)
    e_psi  = (pi/4)*sat(stick_yaw) - psi_dot_meas      with rw_corrected

and the roll, pitch and yaw loops of mode 0 on phi_r, theta_r, e_psi. ``thrust_cmd = -4*b*T``.

Sampling and timing
-------------------
``update`` runs at every ``t = k*Ts`` (base.Model.step: at the start of each interval) and
commits sample k. ``output`` at an instant ``k*Ts`` whose sample is not committed yet (the end of
a step) evaluates sample k from the present inputs without committing it, so the commands are
those the discrete blocks output at that instant (Simulink's Zero-Order Hold semantics); between
samples it returns the held values. The outputs depend on the present inputs (P terms, D on the
measured rates): direct feedthrough.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

from . import parameters as P
from .base import Model, Port
from .frames import wrap
from .mixer import invert_with, mixer_constants
from .units import ParameterError, choice, si, switch

__all__ = ["ControllerParams", "Controller", "pid_increment", "MODES", "CONTINUOUS", "DISCRETE",
           "STICK"]

CONTINUOUS, DISCRETE, STICK = 0, 1, 2
MODES = {CONTINUOUS: "continuous PI-D loops on the reference profiles",
         DISCRETE: "attitude loops as 1 ms discrete PIDs (the digital controller)",
         STICK: "stick inputs: throttle, roll, pitch and yaw sticks (the real-world controller)"}

# stick mapping (RW_Simulink_Controller)
THROTTLE_FULL_THRUST = 0.7        # kgf, total thrust at full throttle
STICK_ANGLE = math.pi / 8.0       # rad, roll/pitch demand at full stick
STICK_YAW_RATE = math.pi / 4.0    # rad/s, yaw-rate demand at full stick
TS_MAX = 1.0                      # s, the longest sample period accepted (a typo guard)
TS_DISCRETE = 1e-3                # s, the digital controller's period (Digital_Controller_Plant)
#: the refusals of Controller.validate_params (str.format templates; the C twin's are
#: generated from them by quadsim.fmus.native)
REFUSALS = {"Ts": "parameter Ts = {Ts!r} s is longer than 1 s"}

# continuous state indices
S_PHI, S_TH, S_VZ, S_Z, S_IZ, S_IPHI, S_ITH, S_IPSI = range(8)
STATE_NAMES = ("state_phi_s", "state_theta_s", "state_vz_s", "state_z_s", "state_int_z",
               "state_int_phi", "state_int_theta", "state_int_psi")
STATE_UNITS = ("rad", "rad", "m/s", "m", "m.s", "rad.s", "rad.s", "rad")
# discrete state indices
(D_K, D_PHI_NEXT, D_PHI_K, D_PHI_KM1, D_TH_NEXT, D_TH_K, D_TH_KM1, D_EPHI, D_ETH, D_EPSI,
 D_EPSI_KM1, D_UPHI, D_UTH, D_UPSI) = range(14)
DISCRETE_NAMES = ("last_sample", "phi_next", "phi_k", "phi_km1", "theta_next", "theta_k",
                  "theta_km1", "e_phi_k", "e_theta_k", "e_psi_k", "e_psi_km1", "u_phi_k",
                  "u_theta_k", "u_psi_k")
DISCRETE_UNITS = ("1", "rad", "rad", "rad", "rad", "rad", "rad", "rad", "rad", "rad/s", "rad/s",
                  "kgf.m", "kgf.m", "N.m")
# input indices
(U_ZDD, U_PHID, U_THD, U_PSID, U_PHIM, U_THM, U_ZREF, U_PHIREF, U_THREF, U_PSIDREF, U_THR,
 U_SR, U_SP, U_SY) = range(14)
SAMPLE_TOL = 1e-9  # fraction of Ts: an instant within it counts as a sample (as base.Model)


def _sat(v: float, lo: float, hi: float) -> float:
    """Saturation [lo, hi] (Simulink semantics)."""
    return lo if v < lo else hi if v > hi else v


def pid_increment(u_prev: float, s_k: float, s_km1: float, s_km2: float, e_k: float,
                  e_km1: float, Kp: float, Ki: float, Kd: float, Ts: float) -> float:
    """Incremental (velocity-form) PID step of Digital_Controller_Plant.

    ``u[k] = u[k-1] + (Kd/Ts)*(s[k] - 2 s[k-1] + s[k-2]) + Kp*(e[k] - e[k-1]) + Ki*Ts*e[k]``

    Parameters
    ----------
    u_prev : float
        u[k-1] (unit of the loop output)
    s_k, s_km1, s_km2 : float
        the derivative's signal at k, k-1, k-2 (minus the measured angle in roll/pitch, rad; the
        error in yaw, rad/s)
    e_k, e_km1 : float
        the error at k and k-1
    Kp, Ki, Kd : float
        gains
    Ts : float
        sample period, s

    Returns
    -------
    float
        u[k]
    """
    return (u_prev + (Kd / Ts) * (s_k - 2.0 * s_km1 + s_km2) + Kp * (e_k - e_km1)
            + Ki * Ts * e_k)


def _gain(default: float, text: str) -> Any:
    return si(default, "1", text, nonnegative=True, max=1e6,
              source="thesis chapter 4, Tables 4.2 and 4.3")


@dataclass(frozen=True)
class ControllerParams:
    """Controller gains, mixer constants, mode and switches (thesis chapter 4;
    Digital_Controller_Plant; RW_Simulink_Controller)."""

    Kp_z: float = _gain(5.8, "altitude proportional gain")
    Ki_z: float = _gain(0.5, "altitude integral gain")
    Kd_z: float = _gain(2.0, "altitude derivative gain (on the estimated vertical velocity)")
    Kp_phi: float = _gain(2.0, "roll proportional gain")
    Ki_phi: float = _gain(2.0, "roll integral gain")
    Kd_phi: float = _gain(0.1, "roll derivative gain (on the measured rate)")
    Kp_theta: float = _gain(2.0, "pitch proportional gain")
    Ki_theta: float = _gain(2.0, "pitch integral gain (0.1 in the thesis's discrete model)")
    Kd_theta: float = _gain(0.1, "pitch derivative gain (on the measured rate)")
    Kp_psi: float = _gain(0.1, "yaw-rate proportional gain")
    Ki_psi: float = _gain(0.1, "yaw-rate integral gain")
    Kd_psi: float = _gain(0.0, "yaw-rate derivative gain (on the error)")
    b: float = si(P.B_THRUST, "kgf/(rad/s)2", "thrust coefficient of the inverse mixer; in kgf "
                  "as the thesis scripts identified it (the SI parameter set gives it in N)",
                  positive=True, min=1e-12, max=1e-3,
                  source="units as wired in the thesis scripts; the thesis scripts")
    d: float = si(P.D_DRAG, "N.m/(rad/s)2", "drag coefficient of the inverse mixer: rotor yaw "
                  "torque per squared speed", positive=True, min=1e-15, max=1e-3,
                  source="the thesis scripts")
    l: float = si(P.ARM, "m", "distance from the rotor axis to the centre of the vehicle",
                  positive=True, min=1e-3, max=10.0, source="the thesis scripts")
    mode: int = choice(CONTINUOUS, "controller structure", MODES,
                       source="thesis chapter 4; Digital_Controller_Plant; RW_Simulink_Controller",
                       labels={CONTINUOUS: "continuous", DISCRETE: "discrete",
                               STICK: "stick"})
    Ts: float = si(TS_DISCRETE, "s", "sample period of the discrete controller",
                   positive=True, min=1e-6, max=1.0, source="Digital_Controller_Plant")
    use_cf_attitude: bool = switch(False, "attitude from phi_meas/theta_meas (complementary "
                                   "filter) instead of the integrated gyro rates",
                                   source="thesis section 3.3")
    rw_corrected: bool = switch(False, "correction of the stick mode: positive thrust for a "
                                "positive throttle and the yaw scaling applied to the stick; "
                                "off: as the thesis model",
                                source="RW_Simulink_Controller; as wired: yaw scaling")


def _port(name: str, unit: str, text: str) -> Port:
    return Port(name, unit, text)


class Controller(Model):
    """Flight controller (instance ``controller``; thesis chapter 4; Digital_Controller_Plant;
    RW_Simulink_Controller)."""

    Params = ControllerParams
    inputs = (
        _port("z_ddot_meas", "m/s2", "vertical acceleration (NED, IMU pass-through)"),
        _port("phi_dot_meas", "rad/s", "gyro roll rate"),
        _port("theta_dot_meas", "rad/s", "gyro pitch rate"),
        _port("psi_dot_meas", "rad/s", "gyro yaw rate"),
        _port("phi_meas", "rad", "roll angle estimate (complementary filter)"),
        _port("theta_meas", "rad", "pitch angle estimate (complementary filter)"),
        _port("z_ref", "m", "altitude demand (NED)"),
        _port("phi_ref", "rad", "roll demand"),
        _port("theta_ref", "rad", "pitch demand"),
        _port("psi_dot_ref", "rad/s", "yaw-rate demand"),
        _port("throttle", "1", "throttle stick (stick mode)"),
        _port("stick_roll", "1", "roll stick (stick mode)"),
        _port("stick_pitch", "1", "pitch stick (stick mode)"),
        _port("stick_yaw", "1", "yaw stick (stick mode)"),
    )
    outputs = (
        _port("omega_cmd_1", "rad/s", "rotor 1 speed command"),
        _port("omega_cmd_2", "rad/s", "rotor 2 speed command"),
        _port("omega_cmd_3", "rad/s", "rotor 3 speed command"),
        _port("omega_cmd_4", "rad/s", "rotor 4 speed command"),
        _port("thrust_cmd", "kgf", "saturated thrust term min(u_z_c, 0) (<= 0; -4*b*T)"),
    )
    state_names = STATE_NAMES
    state_units = STATE_UNITS
    discrete_names = DISCRETE_NAMES
    discrete_units = DISCRETE_UNITS
    # direct feedthrough (every mode): z_ddot_meas acts through the estimator states only
    feedthrough = {
        **dict.fromkeys(("omega_cmd_1", "omega_cmd_2", "omega_cmd_3", "omega_cmd_4"),
                        tuple(port.name for port in inputs[1:])),
        "thrust_cmd": ("phi_meas", "theta_meas", "z_ref", "throttle"),
    }
    max_substep = 1e-3

    def __init__(self, params: Any = None, name: str = "controller") -> None:
        super().__init__(params, name)

    @property  # type: ignore[override]
    def sample_period(self) -> float:
        """Period of :meth:`update`, s (the ``Ts`` parameter)."""
        return self.p.Ts

    def validate_params(self, p: Any) -> None:
        """The mode must be known (checked by units); Ts must not exceed 1 s (a typo guard)."""
        if p.Ts > TS_MAX:
            raise ParameterError(f"{self.name}: " + REFUSALS["Ts"].format(Ts=p.Ts))

    def initial_discrete(self) -> list:
        d = [0.0] * len(DISCRETE_NAMES)
        d[D_K] = -1.0
        return d

    def reset(self, t0: float = 0.0) -> None:
        """Initial state at ``t0``; the last committed sample is the one before ``t0``."""
        super().reset(t0)
        self.d[D_K] = float(self._next_sample - 1)

    # ---- helpers (each equation once) ---------------------------------------------------
    def _yaw_error(self, u: Sequence[float]) -> float:
        """Yaw-rate error e_psi: demand minus measurement, per mode (thesis chapter 4;
        RW_Simulink_Controller)."""
        p = self.p
        if p.mode == STICK:
            if p.rw_corrected:
                return STICK_YAW_RATE * _sat(u[U_SY], -1.0, 1.0) - u[U_PSID]
            return u[U_SY] - STICK_YAW_RATE * _sat(u[U_PSID], -1.0, 1.0)
        return u[U_PSIDREF] - u[U_PSID]

    def _angle_refs(self, u: Sequence[float]) -> tuple[float, float]:
        """Roll and pitch demands (the stick mapping in stick mode)."""
        if self.p.mode == STICK:
            return (STICK_ANGLE * _sat(u[U_SR], -1.0, 1.0),
                    STICK_ANGLE * _sat(u[U_SP], -1.0, 1.0))
        return u[U_PHIREF], u[U_THREF]

    def _attitude(self, x: Sequence[float], u: Sequence[float]) -> tuple[float, float]:
        """Continuous attitude estimate used by modes 0 and 2."""
        if self.p.use_cf_attitude:
            return u[U_PHIM], u[U_THM]
        return x[S_PHI], x[S_TH]

    def _discrete_sample(self, d: Sequence[float], u: Sequence[float]) -> tuple:
        """Sample k = last_sample + 1 of the discrete attitude loops (Digital_Controller_Plant),
        from the committed state ``d`` and the present inputs; nothing is committed here.

        Returns (phi_k, theta_k, e_phi, e_th, e_psi, u_phi, u_th, u_psi)."""
        p = self.p
        Ts = p.Ts
        if p.use_cf_attitude:
            phi_k, th_k = u[U_PHIM], u[U_THM]
        else:
            phi_k, th_k = d[D_PHI_NEXT], d[D_TH_NEXT]
        phi_ref, th_ref = self._angle_refs(u)
        e_phi = phi_ref - phi_k
        e_th = th_ref - th_k
        e_psi = self._yaw_error(u)
        u_phi = pid_increment(d[D_UPHI], -phi_k, -d[D_PHI_K], -d[D_PHI_KM1], e_phi, d[D_EPHI],
                              p.Kp_phi, p.Ki_phi, p.Kd_phi, Ts)
        u_th = pid_increment(d[D_UTH], -th_k, -d[D_TH_K], -d[D_TH_KM1], e_th, d[D_ETH],
                             p.Kp_theta, p.Ki_theta, p.Kd_theta, Ts)
        u_psi = pid_increment(d[D_UPSI], e_psi, d[D_EPSI], d[D_EPSI_KM1], e_psi, d[D_EPSI],
                              p.Kp_psi, p.Ki_psi, p.Kd_psi, Ts)
        return phi_k, th_k, e_phi, e_th, e_psi, u_phi, u_th, u_psi

    def _pending(self, t: float, d: Sequence[float]) -> bool:
        """True when ``t`` is a sample instant whose sample is not committed yet."""
        Ts = self.p.Ts
        return t >= (d[D_K] + 1.0) * Ts - SAMPLE_TOL * Ts

    # ---- model functions ------------------------------------------------------------------
    def derivatives(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """Estimator and PI-integral derivatives (thesis chapter 4; the z_s <= 0 limit)."""
        p = self.p
        vz, z = x[S_VZ], x[S_Z]
        # z_s integrator with limit z_s <= 0: frozen on the limit while vz_s pushes outward
        z_rate = 0.0 if (z >= 0.0 and vz > 0.0) else vz
        dI_z = u[U_ZREF] - z
        if p.mode == DISCRETE:
            return [u[U_PHID], u[U_THD], u[U_ZDD], z_rate, dI_z, 0.0, 0.0, 0.0]
        phi_a, th_a = self._attitude(x, u)
        phi_ref, th_ref = self._angle_refs(u)
        return [u[U_PHID], u[U_THD], u[U_ZDD], z_rate, dI_z, phi_ref - phi_a, th_ref - th_a,
                self._yaw_error(u)]

    def constrain(self, x: list) -> list:
        """Wrap phi_s and theta_s to [-pi, pi); clamp z_s <= 0 (Simulink's limited integrator)."""
        x[S_PHI] = wrap(x[S_PHI])
        x[S_TH] = wrap(x[S_TH])
        if x[S_Z] > 0.0:
            x[S_Z] = 0.0
        return x

    def update(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """Commit sample k = last_sample + 1 (the discrete loops; the yaw error history)."""
        p = self.p
        d = list(d)
        if p.mode == DISCRETE:
            phi_k, th_k, e_phi, e_th, e_psi, u_phi, u_th, u_psi = self._discrete_sample(d, u)
            Ts = p.Ts
            d[D_PHI_KM1], d[D_PHI_K] = d[D_PHI_K], phi_k
            d[D_TH_KM1], d[D_TH_K] = d[D_TH_K], th_k
            # Forward Euler: phi_s[k+1] = phi_s[k] + Ts*phi_dot[k] (no wrapping)
            d[D_PHI_NEXT] = phi_k + Ts * u[U_PHID]
            d[D_TH_NEXT] = th_k + Ts * u[U_THD]
            d[D_EPHI], d[D_ETH] = e_phi, e_th
            d[D_UPHI], d[D_UTH], d[D_UPSI] = u_phi, u_th, u_psi
        else:
            e_psi = self._yaw_error(u)
        d[D_EPSI_KM1], d[D_EPSI] = d[D_EPSI], e_psi
        d[D_K] += 1.0
        return d

    _c_p: ControllerParams | None = None  # the parameter set the constants _c belong to

    def _mixer_constants(self, p: ControllerParams) -> tuple[float, float, float]:
        """:func:`mixer.mixer_constants` of ``p`` (4*b, 4*b*sin(pi/4)*l, 4*d), computed once per
        parameter set (a tunable gain set after initialisation replaces ``p``)."""
        self._c = mixer_constants(p.b, p.d, p.l)
        self._c_p = p
        return self._c

    def output(self, t: float, x: list, d: list, u: Sequence[float]) -> tuple:
        """Speed commands (mixer inversion) and the saturated thrust term."""
        p = self.p
        four_b, k_pq, k_y = self._c if self._c_p is p else self._mixer_constants(p)
        if p.mode == DISCRETE:
            if self._pending(t, d):
                phi_a, th_a, _, _, _, u_phi, u_th, u_psi = self._discrete_sample(d, u)
            else:
                phi_a, th_a = d[D_PHI_K], d[D_TH_K]
                u_phi, u_th, u_psi = d[D_UPHI], d[D_UTH], d[D_UPSI]
        else:
            phi_a, th_a = self._attitude(x, u)
            phi_ref, th_ref = self._angle_refs(u)
            u_phi = (p.Kp_phi * (phi_ref - phi_a) + p.Ki_phi * x[S_IPHI]
                     - p.Kd_phi * u[U_PHID])
            u_th = (p.Kp_theta * (th_ref - th_a) + p.Ki_theta * x[S_ITH]
                    - p.Kd_theta * u[U_THD])
            u_psi = p.Kp_psi * self._yaw_error(u) + p.Ki_psi * x[S_IPSI]
            if p.Kd_psi != 0.0:
                u_psi += p.Kd_psi * (d[D_EPSI] - d[D_EPSI_KM1]) / p.Ts
        if p.mode == STICK:
            thrust = THROTTLE_FULL_THRUST * _sat(u[U_THR], 0.0, 1.0)
            if p.rw_corrected:
                T = thrust / four_b
            else:
                T = thrust / (-four_b)  # as wired: negative for any throttle > 0
            thrust_cmd = -four_b * T
        else:
            # altitude PI-D, D on the vz_s estimate (thesis chapter 4)
            u_z = (p.Kp_z * (u[U_ZREF] - x[S_Z]) + p.Ki_z * x[S_IZ] - p.Kd_z * x[S_VZ])
            u_z_c = u_z / (math.cos(phi_a) * math.cos(th_a))  # tilt compensation
            thrust_cmd = u_z_c if u_z_c < 0.0 else 0.0          # Saturation [-inf, 0]
            T = thrust_cmd / (-four_b)
        w = invert_with(k_pq, k_y, T, u_phi, u_th, u_psi)  # mixer.invert (thesis chapter 4)
        return (w[0], w[1], w[2], w[3], thrust_cmd)
