"""IMU: world-to-body rotation, accelerometer and gyro channels, complementary filter (thesis
section 3.1; the Sensors models; X_config; thesis section 3.3).

IMU angles (thesis section 3.1): integrals of the plant's true Euler rates, phi_i and theta_i
wrapped to [-pi, pi), psi_i not wrapped, all starting at 0 (``angles_from_plant`` uses the plant's
phi, theta, psi inputs instead). They serve only the frame rotation ``a_body = inverse(M) a_world``:

    rotation 1, W-1 (closed loop, un-biased Sensors):  a_body = R_WB(phi, theta, psi)^T a_W
    rotation 2, W-2 (biased Sensors):                  a_body = (Rx(phi) Ry(theta) Rz(psi))^T a_W
    rotation 3, W-3 (vectorized IMU):                  a_body = Rx(phi) Ry(theta) Rz(psi) a_W

(the three agree at zero angles). Channels (thesis section 3.1; the Sensors models), j = x, y, z
and phi, theta, psi::

    accel_j = Accel_bias + n_j + LP(a_body_j) [- <J>_dot_dot_bias]
    gyro_j  = Gyro_bias  + n_j + LP(rate_j)   [- <J>_dot_bias]
    accel_z additionally [- Grav_bias] as wired (gravity removed twice; reads -9.81 at rest),
            or [+ Grav_bias] with ``fix_gravity`` (reads +9.81 at rest, as the thesis describes)

where the bracketed terms apply with ``subtract`` (the un-biased Sensors model). ``LP`` is the lag
``lag_pole/(s + lag_pole)`` (x' = lag_pole*(u - x), x(0) = 0) with ``lag``, the identity otherwise
(the closed loop comments it through). ``n_j`` is Gaussian noise with variance ``noise_variance``,
drawn every ``noise_period`` and held (Simulink's Random Number) with ``noise``, 0 otherwise.
Channel j's generator is the project's :class:`~.noise.NoiseGenerator` seeded with ``seed_j + seed``
(the Sensors models' seeds accel x, y, z = 1, 2, 3 and gyro phi, theta, psi = 4, 5, 6), defined
operation by operation in :mod:`.noise` so that the C twin draws the same numbers.

Sample-and-hold timing. ``update`` runs at the start of each interval (base.Model.step): at
``t_k = k*noise_period`` it makes sample k the held value for [t_k, t_k+1) and draws sample k+1
ahead. The output at an instant t_k whose update has not run yet (the end of a step) shows
sample k, so the output at ``t = k*noise_period`` is the sample drawn for that instant, as a
Simulink log at 1 ms reads it; the integrals over [t_k, t_k+1) see sample k.

``z_ddot_ned`` is the plant's NED z_ddot passed through (``z_pass_through``, as wired), or
the accel_z channel. ``x_sensor`` and ``y_sensor`` are double integrals of accel_x and accel_y
(the "sensor position" of Controller_Plant X_config).

Faults (tunable parameters, so that a run may switch them mid-flight; all off by default), per
channel c = accel_x, accel_y, accel_z, gyro_phi_dot, gyro_theta_dot, gyro_psi_dot, applied to
the channel after its bias and noise, so the filter, the sensor positions and z_ddot_ned (when it
is the accel_z channel) see them::

    c = c + bias_step_c                 a bias that appears when the run sets it (m/s2, rad/s)
    c = stuck_value_c   if stuck_c      the channel frozen at a value
    c = 0               if dropout_c    the signal lost (reads 0; overrides the other two)

With every fault off the channels are not touched (bit for bit the fault-free model).

Complementary filter (thesis section 3.3), T = ``cf_T`` (cut-off 1/T = 0.5 rad/s), one state per
axis::

    phi_acc   = atan2(v_y, v_z),      theta_acc = atan2(-v_x, v_z)     (nose up gives theta > 0)
    phi_cf'   = (phi_acc   + T*gyro_phi   - phi_cf)/T
    theta_cf' = (theta_acc + T*gyro_theta - theta_cf)/T

with v the accelerometer channels (the law of thesis section 3.3, Figure 3.11; at rest the model's
accelerometer reads the body-frame (0, 0, g)). With ``cf_specific_force``, v = R^T (0, 0, g) - accel
(the gravity direction a real accelerometer senses: in flight the model's accelerometer reads the
kinematic acceleration, about 0 in hover). Since a_body = R^T (0, 0, g) at rest, phi_acc = phi and
theta_acc = atan(tan(theta)/cos(phi)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from . import parameters as P
from .base import Model, Port
from .frames import Rx, Ry, Rz, world_to_body_zyx, wrap
from .noise import NoiseGenerator
from .units import ParameterError, choice, si, switch

__all__ = ["SensorParams", "Sensor", "world_to_body", "record_at_rest", "bias_procedure",
           "CHANNEL_SEEDS", "BIAS_NAMES", "FAULT_CHANNELS", "channel_faults", "apply_faults"]

ROTATIONS = {1: "W-1: R_WB^T (Rz Ry Rx, closed loop)", 2: "W-2: (Rx Ry Rz)^T (biased Sensors)",
             3: "W-3: Rx Ry Rz (vectorized IMU)"}
CHANNEL_SEEDS = (1, 2, 3, 4, 5, 6)  # accel x, y, z, gyro phi, theta, psi (thesis section 3.1)
BIAS_NAMES = ("X_dot_dot_bias", "Y_dot_dot_bias", "Z_dot_dot_bias", "Phi_dot_bias",
              "Theta_dot_bias", "Psi_dot_bias")
LAG_POLE = 200.0          # 1/s, the 200/(s+200) lag (thesis section 3.1)
NOISE_VARIANCE = 1e-4     # (unit of the channel)^2, sigma 0.01 (thesis section 3.1)
NOISE_PERIOD = 1e-3       # s (thesis section 3.1)
CF_T = 2.0                # s, complementary filter, cut-off 0.5 rad/s (thesis section 3.3)
LAG_STEP_PRODUCT = 0.2    # max h*lag_pole for the RK4 sub-step (1 ms at 200/s)
SAMPLE_TOL = 1e-9         # fraction of the period, as base.Model
#: the refusals of Sensor.validate_params (str.format templates; the C twin's are generated
#: from them by quadsim.fmus.native)
REFUSALS = {"seed": "parameter seed = {seed!r} must be >= 0"}
NO_LAG = (0.0,) * 6       # the lag states' derivatives with the lag off
# biased model of the bias procedure (step 1 of the Sensors script)
PROC_GYRO_BIAS = 0.6      # rad/s
PROC_ACCEL_BIAS = 1.0     # m/s2
PROC_ROTATION = 2         # W-2

# continuous states
(S_PHI, S_TH, S_PSI, S_LAX, S_LAY, S_LAZ, S_LGP, S_LGT, S_LGS, S_CFPHI, S_CFTH, S_VX, S_X, S_VY,
 S_Y) = range(15)
STATE_NAMES = ("state_phi_imu", "state_theta_imu", "state_psi_imu", "state_lag_accel_x",
               "state_lag_accel_y", "state_lag_accel_z", "state_lag_gyro_phi",
               "state_lag_gyro_theta", "state_lag_gyro_psi", "state_phi_cf", "state_theta_cf",
               "state_vx_sensor", "state_x_sensor", "state_vy_sensor", "state_y_sensor")
STATE_UNITS = ("rad", "rad", "rad", "m/s2", "m/s2", "m/s2", "rad/s", "rad/s", "rad/s", "rad",
               "rad", "m/s", "m", "m/s", "m")
# discrete states: last committed sample, held noise (6), next noise sample (6)
D_K = 0
D_CUR = 1
D_NEXT = 7
DISCRETE_NAMES = (("last_sample",) + tuple(f"noise_{c}" for c in ("ax", "ay", "az", "gp", "gt",
                                                                     "gs"))
                  + tuple(f"noise_next_{c}" for c in ("ax", "ay", "az", "gp", "gt", "gs")))


def world_to_body(rotation: int, phi: float, theta: float, psi: float,
                  a: Sequence[float]) -> tuple[float, float, float]:
    """Rotate a world (NED) vector into the IMU body frame, variant W-1, W-2 or W-3 (section 3.1).

    Parameters
    ----------
    rotation : int
        1 (W-1), 2 (W-2) or 3 (W-3)
    phi, theta, psi : float
        IMU angles, rad
    a : sequence of 3 float
        world-frame vector (m/s2 for the accelerations)

    Returns
    -------
    tuple of 3 float
        body-frame vector

    Raises
    ------
    ValueError
        for an unknown rotation variant
    """
    if phi == 0.0 and theta == 0.0 and psi == 0.0:
        # every variant is the identity at zero angles (cos 0 = 1, sin 0 = 0 exactly)
        return float(a[0]), float(a[1]), float(a[2])
    if rotation == 1:
        return world_to_body_zyx(phi, theta, psi, a)
    if rotation not in (2, 3):
        raise ValueError(f"world_to_body: unknown rotation {rotation!r}; expected {ROTATIONS}")
    M = _rx_ry_rz(phi, theta, psi)
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    if rotation == 2:  # (Rx Ry Rz)^T a
        return (M[0][0] * a0 + M[1][0] * a1 + M[2][0] * a2,
                M[0][1] * a0 + M[1][1] * a1 + M[2][1] * a2,
                M[0][2] * a0 + M[1][2] * a1 + M[2][2] * a2)
    return (M[0][0] * a0 + M[0][1] * a1 + M[0][2] * a2,   # Rx Ry Rz a
            M[1][0] * a0 + M[1][1] * a1 + M[1][2] * a2,
            M[2][0] * a0 + M[2][1] * a1 + M[2][2] * a2)


def _rx_ry_rz(phi: float, theta: float, psi: float) -> list[list[float]]:
    """``Rx(phi) @ Ry(theta) @ Rz(psi)`` (frames.Rx, Ry, Rz) as plain float sums,
    ``(Rx Ry) Rz`` with each entry summed over k = 0, 1, 2 in order. Written out rather than
    left to numpy, whose matrix product (BLAS) has its own summation order and fused
    multiply-adds: this way the C twin (components/native/sensor.c) computes the same bits."""
    X = Rx(phi).tolist()
    Y = Ry(theta).tolist()
    Z = Rz(psi).tolist()
    XY = [[X[i][0] * Y[0][j] + X[i][1] * Y[1][j] + X[i][2] * Y[2][j] for j in range(3)]
          for i in range(3)]
    return [[XY[i][0] * Z[0][j] + XY[i][1] * Z[1][j] + XY[i][2] * Z[2][j] for j in range(3)]
            for i in range(3)]


# ---- channel faults (module docstring) ---------------------------------------------------------
FAULT_CHANNELS = ("accel_x", "accel_y", "accel_z", "gyro_phi_dot", "gyro_theta_dot",
                  "gyro_psi_dot")  # the six channels, in output order


def _fault_bias(channel: str, unit: str) -> Any:
    return si(0.0, unit, f"fault: bias step added to {channel}", source="fault model",
              tunable=True)


def _fault_switch(channel: str, text: str) -> Any:
    return switch(False, f"fault: {channel} {text}", source="fault model", tunable=True)


def _fault_value(channel: str, unit: str) -> Any:
    return si(0.0, unit, f"fault: the value a stuck {channel} reads", source="fault model",
              tunable=True)


def channel_faults(p: Any) -> tuple | None:
    """Per channel ``(bias_step, stuck, stuck_value, dropout)`` of the parameters ``p``, or
    None when no fault is set (the channels are then left untouched)."""
    faults = tuple((getattr(p, f"bias_step_{c}"), getattr(p, f"stuck_{c}"),
                    getattr(p, f"stuck_value_{c}"), getattr(p, f"dropout_{c}"))
                   for c in FAULT_CHANNELS)
    if all(b == 0.0 and not s and not d for b, s, _, d in faults):
        return None
    return faults


def apply_faults(ch: tuple, faults: tuple) -> tuple:
    """The six channels with their faults (module docstring)."""
    out = []
    for value, (bias, stuck, stuck_value, dropout) in zip(ch, faults):
        value = value + bias
        if stuck:
            value = stuck_value
        if dropout:
            value = 0.0
        out.append(value)
    return tuple(out)


@dataclass(frozen=True)
class SensorParams:
    """IMU parameters (thesis section 3.1; the Sensors models; thesis section 3.3; switches of its
    as-wired quirks)."""

    rotation: int = choice(1, "how the world-frame acceleration is rotated into the body "
                           "frame",
                           {1: "transpose of R_WB, Z-Y-X Euler angles (the closed loop)",
                            2: "transpose of Rx Ry Rz (the thesis's biased sensor study)",
                            3: "Rx Ry Rz (the vectorized model)"},
                           source="thesis section 3.1; rotation orders",
                           labels={1: "zyx_transposed", 2: "xyz_transposed", 3: "xyz"})
    noise: bool = switch(False, "Gaussian noise on the channels (off in the thesis's closed "
                         "loop)", source="thesis section 3.1")
    lag: bool = switch(False, "first-order lag lag_pole/(s + lag_pole) on each channel (off "
                       "in the thesis's closed loop)", source="thesis section 3.1")
    lag_pole: float = si(LAG_POLE, "1/s", "pole of the channel lag", positive=True, min=1e-3,
                         max=1e5, source="thesis section 3.1")
    noise_variance: float = si(NOISE_VARIANCE, "1", "noise variance (in the channel's unit "
                               "squared)", nonnegative=True, max=1e4, source="thesis section 3.1")
    noise_period: float = si(NOISE_PERIOD, "s", "time between noise samples (each is held "
                             "until the next)", positive=True, min=1e-6, max=10.0,
                             source="thesis section 3.1")
    seed: int = choice(0, "added to the channel seeds 1 to 6 of the six noise generators", {},
                       source="thesis section 3.1", min=0)
    Accel_bias: float = si(0.0, "m/s2", "bias added to every accelerometer channel (1 in the "
                           "thesis's sensor study)", min=-1e3, max=1e3,
                           source="the thesis scripts; the Sensors models")
    Gyro_bias: float = si(0.0, "rad/s", "bias added to every gyro channel (0.6 in the thesis's "
                          "sensor study)", min=-1e3, max=1e3,
                          source="the thesis scripts; the Sensors models")
    subtract: bool = switch(False, "the un-biased model: subtract the measured biases below "
                            "and Grav_bias", source="the Sensors models")
    X_dot_dot_bias: float = si(0.0, "m/s2", "accelerometer X bias to subtract", min=-1e3,
                               max=1e3, source="the Sensors models")
    Y_dot_dot_bias: float = si(0.0, "m/s2", "accelerometer Y bias to subtract", min=-1e3,
                               max=1e3, source="the Sensors models")
    Z_dot_dot_bias: float = si(0.0, "m/s2", "accelerometer Z bias to subtract", min=-1e3,
                               max=1e3, source="the Sensors models")
    Phi_dot_bias: float = si(0.0, "rad/s", "gyro roll-rate bias to subtract", min=-1e3,
                             max=1e3, source="the Sensors models")
    Theta_dot_bias: float = si(0.0, "rad/s", "gyro pitch-rate bias to subtract", min=-1e3,
                               max=1e3, source="the Sensors models")
    Psi_dot_bias: float = si(0.0, "rad/s", "gyro yaw-rate bias to subtract", min=-1e3,
                             max=1e3, source="the Sensors models")
    Grav_bias: float = si(P.G, "m/s2", "gravity to subtract from accelerometer Z", min=-1e3,
                          max=1e3, source="the thesis scripts; the Sensors models")
    fix_gravity: bool = switch(False, "correction, with subtract: add Grav_bias back instead of "
                               "removing gravity twice as the thesis model does",
                               source="as wired: gravity removed twice")
    z_pass_through: bool = switch(True, "z_ddot_ned is the plant's NED z_ddot, as the thesis "
                                  "model is wired; off: the accelerometer Z channel",
                                  source="X_config; as wired: Z pass-through")
    angles_from_plant: bool = switch(False, "rotate with the plant's phi, theta, psi instead of "
                                     "the IMU's integrated angles",
                                     source="thesis section 3.1; as wired: Z pass-through")
    cf_T: float = si(CF_T, "s", "complementary filter time constant (1/cut-off frequency)",
                     positive=True, min=1e-3, max=1e6, source="thesis section 3.3")
    cf_specific_force: bool = switch(False, "complementary filter on the sensed gravity "
                                     "direction R^T(0,0,g) - accel instead of the "
                                     "accelerometer channels", source="thesis section 3.3")
    g: float = si(P.G, "m/s2", "gravitational acceleration (used with cf_specific_force)",
                  positive=True, min=0.1, max=100.0, source="units as wired in the thesis scripts")
    # ---- faults (module docstring; tunable: a run switches them mid-flight) ----------------
    bias_step_accel_x: float = _fault_bias("accel_x", "m/s2")
    bias_step_accel_y: float = _fault_bias("accel_y", "m/s2")
    bias_step_accel_z: float = _fault_bias("accel_z", "m/s2")
    bias_step_gyro_phi_dot: float = _fault_bias("gyro_phi_dot", "rad/s")
    bias_step_gyro_theta_dot: float = _fault_bias("gyro_theta_dot", "rad/s")
    bias_step_gyro_psi_dot: float = _fault_bias("gyro_psi_dot", "rad/s")
    stuck_accel_x: bool = _fault_switch("accel_x", "stuck at stuck_value_accel_x")
    stuck_accel_y: bool = _fault_switch("accel_y", "stuck at stuck_value_accel_y")
    stuck_accel_z: bool = _fault_switch("accel_z", "stuck at stuck_value_accel_z")
    stuck_gyro_phi_dot: bool = _fault_switch("gyro_phi_dot", "stuck at stuck_value_gyro_phi_dot")
    stuck_gyro_theta_dot: bool = _fault_switch("gyro_theta_dot",
                                               "stuck at stuck_value_gyro_theta_dot")
    stuck_gyro_psi_dot: bool = _fault_switch("gyro_psi_dot", "stuck at stuck_value_gyro_psi_dot")
    stuck_value_accel_x: float = _fault_value("accel_x", "m/s2")
    stuck_value_accel_y: float = _fault_value("accel_y", "m/s2")
    stuck_value_accel_z: float = _fault_value("accel_z", "m/s2")
    stuck_value_gyro_phi_dot: float = _fault_value("gyro_phi_dot", "rad/s")
    stuck_value_gyro_theta_dot: float = _fault_value("gyro_theta_dot", "rad/s")
    stuck_value_gyro_psi_dot: float = _fault_value("gyro_psi_dot", "rad/s")
    dropout_accel_x: bool = _fault_switch("accel_x", "drops out (reads 0)")
    dropout_accel_y: bool = _fault_switch("accel_y", "drops out (reads 0)")
    dropout_accel_z: bool = _fault_switch("accel_z", "drops out (reads 0)")
    dropout_gyro_phi_dot: bool = _fault_switch("gyro_phi_dot", "drops out (reads 0)")
    dropout_gyro_theta_dot: bool = _fault_switch("gyro_theta_dot", "drops out (reads 0)")
    dropout_gyro_psi_dot: bool = _fault_switch("gyro_psi_dot", "drops out (reads 0)")


class Sensor(Model):
    """IMU (instance ``imu``; thesis sections 3.1 and 3.3; the Sensors models; X_config)."""

    Params = SensorParams
    inputs = (
        Port("x_ddot", "m/s2", "plant acceleration X (NED)"),
        Port("y_ddot", "m/s2", "plant acceleration Y (NED)"),
        Port("z_ddot", "m/s2", "plant acceleration Z (NED)"),
        Port("phi_dot", "rad/s", "plant roll rate"),
        Port("theta_dot", "rad/s", "plant pitch rate"),
        Port("psi_dot", "rad/s", "plant yaw rate"),
        Port("phi", "rad", "plant roll angle"),
        Port("theta", "rad", "plant pitch angle"),
        Port("psi", "rad", "plant yaw angle"),
    )
    outputs = (
        Port("accel_x", "m/s2", "accelerometer X (body)"),
        Port("accel_y", "m/s2", "accelerometer Y (body)"),
        Port("accel_z", "m/s2", "accelerometer Z (body)"),
        Port("gyro_phi_dot", "rad/s", "gyro roll rate"),
        Port("gyro_theta_dot", "rad/s", "gyro pitch rate"),
        Port("gyro_psi_dot", "rad/s", "gyro yaw rate"),
        Port("z_ddot_ned", "m/s2", "vertical acceleration to the altitude loop"),
        Port("phi_cf", "rad", "complementary-filter roll"),
        Port("theta_cf", "rad", "complementary-filter pitch"),
        Port("x_sensor", "m", "double integral of accel_x"),
        Port("y_sensor", "m", "double integral of accel_y"),
    )
    state_names = STATE_NAMES
    state_units = STATE_UNITS
    discrete_names = DISCRETE_NAMES
    discrete_units = ("1",) + (("m/s2",) * 3 + ("rad/s",) * 3) * 2
    # direct feedthrough (lag off; a conservative superset with it on); the filter and the
    # sensor positions are states
    _ACC_IN = ("x_ddot", "y_ddot", "z_ddot", "phi", "theta", "psi")
    feedthrough = {
        "accel_x": _ACC_IN, "accel_y": _ACC_IN, "accel_z": _ACC_IN,
        "gyro_phi_dot": ("phi_dot",), "gyro_theta_dot": ("theta_dot",),
        "gyro_psi_dot": ("psi_dot",), "z_ddot_ned": _ACC_IN,
        "phi_cf": (), "theta_cf": (), "x_sensor": (), "y_sensor": (),
    }
    max_substep = 1e-3
    _faults_p: Any = None  # the parameter set self._faults was computed for
    _faults: tuple | None = None

    def __init__(self, params: Any = None, name: str = "imu") -> None:
        super().__init__(params, name)

    @property  # type: ignore[override]
    def sample_period(self) -> float | None:
        """Noise sample period, s (None when the noise is off: no sampled part)."""
        return self.p.noise_period if self.p.noise else None

    def validate_params(self, p: Any) -> None:
        """The seed must give non-negative generator seeds."""
        if int(p.seed) < 0:
            raise ParameterError(f"{self.name}: " + REFUSALS["seed"].format(seed=p.seed))

    def substep_for(self, p: Any) -> float:
        """RK4 sub-step: at most 1 ms, and h*lag_pole <= 0.2 with the lag on."""
        if p.lag:
            return min(self.max_substep, LAG_STEP_PRODUCT / p.lag_pole)
        return self.max_substep

    def reset(self, t0: float = 0.0) -> None:
        """Initial state; new generators (seed_j + seed) and the first noise sample drawn."""
        super().reset(t0)
        p = self.p
        self.rngs = [NoiseGenerator(s + int(p.seed)) for s in CHANNEL_SEEDS]
        self.d[D_K] = float(self._next_sample - 1)
        if p.noise:
            self.d[D_NEXT:D_NEXT + 6] = self._draw()

    def _draw(self) -> list[float]:
        """One noise sample per channel, N(0, noise_variance)."""
        sigma = math.sqrt(self.p.noise_variance)
        return [sigma * rng.normal() for rng in self.rngs]

    # ---- the channels (written once) -----------------------------------------------------
    def _channels(self, x: Sequence[float], noise: Sequence[float], u: Sequence[float]
                  ) -> tuple[tuple[float, ...], tuple[float, float, float]]:
        """(six channels, the rotation's angles: the IMU's integrals, or the plant's)."""
        p = self.p
        if p.angles_from_plant:
            phi, th, psi = u[6], u[7], u[8]
        else:
            phi, th, psi = x[S_PHI], x[S_TH], x[S_PSI]
        if p.lag:
            r0, r1, r2 = x[S_LAX], x[S_LAY], x[S_LAZ]
            r3, r4, r5 = x[S_LGP], x[S_LGT], x[S_LGS]
        else:
            r0, r1, r2 = world_to_body(p.rotation, phi, th, psi, (u[0], u[1], u[2]))
            r3, r4, r5 = u[3], u[4], u[5]
        ab, gb = p.Accel_bias, p.Gyro_bias
        ax = ab + noise[0] + r0
        ay = ab + noise[1] + r1
        az = ab + noise[2] + r2
        gp = gb + noise[3] + r3
        gt = gb + noise[4] + r4
        gs = gb + noise[5] + r5
        if p.subtract:
            ax -= p.X_dot_dot_bias
            ay -= p.Y_dot_dot_bias
            az -= p.Z_dot_dot_bias
            az = az + p.Grav_bias if p.fix_gravity else az - p.Grav_bias
            gp -= p.Phi_dot_bias
            gt -= p.Theta_dot_bias
            gs -= p.Psi_dot_bias
        if self._faults_p is not p:  # the fault set of these parameters (tunable: may change)
            self._faults = channel_faults(p)
            self._faults_p = p
        if self._faults is not None:
            return apply_faults((ax, ay, az, gp, gt, gs), self._faults), (phi, th, psi)
        return (ax, ay, az, gp, gt, gs), (phi, th, psi)

    def _cf_rates(self, x: Sequence[float], ch: Sequence[float],
                  angles: tuple[float, float, float]) -> tuple[float, float]:
        """Complementary-filter derivatives (thesis section 3.3)."""
        p = self.p
        vx, vy, vz = ch[0], ch[1], ch[2]
        if p.cf_specific_force:
            gx, gy, gz = world_to_body(p.rotation, angles[0], angles[1], angles[2],
                                       (0.0, 0.0, p.g))
            vx, vy, vz = gx - vx, gy - vy, gz - vz
        T = p.cf_T
        phi_acc = math.atan2(vy, vz)
        th_acc = math.atan2(-vx, vz)
        return ((phi_acc + T * ch[3] - x[S_CFPHI]) / T, (th_acc + T * ch[4] - x[S_CFTH]) / T)

    # ---- model functions ------------------------------------------------------------------
    def derivatives(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """IMU angles, lags, complementary filter and the sensor-position double integrals."""
        p = self.p
        ch, angles = self._channels(x, d[D_CUR:D_CUR + 6], u)
        if p.lag:
            k = p.lag_pole
            a_b = world_to_body(p.rotation, angles[0], angles[1], angles[2], (u[0], u[1], u[2]))
            lag: Sequence[float] = (
                k * (a_b[0] - x[S_LAX]), k * (a_b[1] - x[S_LAY]), k * (a_b[2] - x[S_LAZ]),
                k * (u[3] - x[S_LGP]), k * (u[4] - x[S_LGT]), k * (u[5] - x[S_LGS]))
        else:
            lag = NO_LAG
        dcf_phi, dcf_th = self._cf_rates(x, ch, angles)
        return [u[3], u[4], u[5], *lag, dcf_phi, dcf_th, ch[0], x[S_VX], ch[1], x[S_VY]]

    def constrain(self, x: list) -> list:
        """Wrap the IMU's phi and theta to [-pi, pi) (psi is not wrapped; thesis section 3.1)."""
        x[S_PHI] = wrap(x[S_PHI])
        x[S_TH] = wrap(x[S_TH])
        return x

    def update(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """Sample instant: hold the pre-drawn sample, draw the next one."""
        d = list(d)
        d[D_CUR:D_CUR + 6] = d[D_NEXT:D_NEXT + 6]
        d[D_NEXT:D_NEXT + 6] = self._draw()
        d[D_K] += 1.0
        return d

    def output(self, t: float, x: list, d: list, u: Sequence[float]) -> tuple:
        """Channels (with the noise sample of the instant ``t``), z_ddot_ned, CF, positions."""
        Ts = self.sample_period
        if Ts is not None and t >= (d[D_K] + 1.0) * Ts - SAMPLE_TOL * Ts:
            noise = d[D_NEXT:D_NEXT + 6]  # the instant's sample, not yet committed
        else:
            noise = d[D_CUR:D_CUR + 6]
        ch, _ = self._channels(x, noise, u)
        z_out = u[2] if self.p.z_pass_through else ch[2]
        return ch + (z_out, x[S_CFPHI], x[S_CFTH], x[S_X], x[S_Y])


def record_at_rest(model: Sensor, duration: float, h: float = 1e-3, g: float = P.G
                   ) -> npt.NDArray[np.float64]:
    """Run a sensor at rest (accelerations (0, 0, g), rates and angles 0; the plant of
    the Sensors models) and record the six channels at t = k*h, k = 0 .. round(duration/h).

    Parameters
    ----------
    model : Sensor
        the sensor, reset to t = 0 here
    duration : float
        run length, s
    h : float
        step and logging period, s
    g : float
        gravity, m/s2

    Returns
    -------
    numpy.ndarray
        channels accel x, y, z (m/s2), gyro phi, theta, psi (rad/s); shape (N, 6),
        N = round(duration/h) + 1 (the sample at t = 0 included)
    """
    n = int(round(duration / h))
    model.reset(0.0)
    model.set_inputs((0.0, 0.0, g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
    out = np.empty((n + 1, 6))
    for k in range(n):
        out[k] = model.current_output()[:6]
        model.step(k * h, h)
    out[n] = model.current_output()[:6]
    return out


def bias_procedure(duration: float = 50.0, h: float = 1e-3, seed: int = 0) -> dict[str, float]:
    """The script's bias initialisation (steps 1 to 3 of the Sensors script): run the biased model
    (W-2, Gyro_bias 0.6 rad/s, Accel_bias 1 m/s2, noise and lag on) at rest and average every logged
    sample, including t = 0.

    Parameters
    ----------
    duration : float
        run length, s (50 s: 50 001 samples)
    h : float
        logging period, s
    seed : int
        added to the channel seeds 1..6

    Returns
    -------
    dict
        ``X_dot_dot_bias``, ``Y_dot_dot_bias``, ``Z_dot_dot_bias`` (m/s2), ``Phi_dot_bias``,
        ``Theta_dot_bias``, ``Psi_dot_bias`` (rad/s): the :class:`SensorParams` fields of the
        un-biased model
    """
    params = SensorParams(rotation=PROC_ROTATION, noise=True, lag=True, seed=seed,
                          Gyro_bias=PROC_GYRO_BIAS, Accel_bias=PROC_ACCEL_BIAS)
    samples = record_at_rest(Sensor(params), duration, h)
    means = samples.mean(axis=0)
    return {name: float(v) for name, v in zip(BIAS_NAMES, means)}
