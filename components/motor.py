"""Brushless motor as a DC motor, in a speed loop or open loop (spec 3.5).

Equations (spec 3.5.1 to 3.5.3)::

    L  di/dt = V - Kemf*w - R*i_out          i >= 0 (integrator limit, spec 1.3)
    Jr dw/dt = Kt*i_out - b_m*w               w >= 0 (integrator limit)

Commanded voltage ``V_c``:

- speed loop (``loop = 0``): ``V_c = Kp_w*(w_cmd - w) + Ki_w*e_int``, ``e_int' = w_cmd - w``.
  With the defaults (Kp_w = 1 V.s/rad, Ki_w = 0) this is the unity feedback of spec 3.5.1 (the
  speed error in rad/s applied directly as volts); Ki_w = 0.1 V/rad is the PI of loop 3 in
  spec 4.2. The integral has no anti-windup (as wired) and is only integrated when Ki_w > 0.
- open loop (``loop = 1``): ``V_c = v_cmd`` (the input), as in Motor_Model loops 1 and 6.

Applied voltage ``V`` (the ``supply`` choice):

- 0, battery (M-B, spec 3.5.1): ``V = min(max(V_c, 0), v_batt)`` (the motor cannot brake)
- 1, fixed (M-V, spec 3.5.2):  ``V = min(max(V_c, 0), v_max)`` (12 V)
- 2, unlimited (Motor_Model loop 2, Q20): ``V = V_c``

Reported current: ``i_out = min(max(i, 0), i_avail)`` with ``current_clamp`` (M-B, spec 3.5.1;
I_avail per motor, Q17), else ``i_out = max(i, 0)`` (M-V). The feedback terms R*i_out and
Kt*i_out use the *clamped* current, so the state i can wind up above i_avail (as wired).

Transfer function V -> w away from the limits (spec 3.5.3)::

    w/V = Kt / ( L*Jr*s^2 + (L*b_m + R*Jr)*s + (R*b_m + Kt*Kemf) )

Step size (spec 3.5.4): the closed speed loop rings at wn = 5798 rad/s (920 Hz, damping 0.087),
so RK4 needs h*wn well below 2.8. The internal step ``h_int`` (default 5e-5 s, 20 RK4
sub-steps per 1 ms communication step) meets every point of spec 10.2 to the tolerances its
tests state, except the loop-2 transient, which needs h_int = 1e-6 s to place the 0.565 ms peak.

Defaults: the thesis scripts (spec 2.1), Kt = Kemf = 0.00255 (MotorDynamics.m uses
Kt = 0.0023657, Q19).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

from . import parameters as P
from .base import Model, Port
from .units import ParameterError, choice, si, switch

__all__ = ["MotorParams", "Motor", "transfer_function", "dc_gain",
           "LOOP_SPEED", "LOOP_OPEN", "SUPPLY_BATTERY", "SUPPLY_FIXED", "SUPPLY_UNLIMITED"]

LOOP_SPEED = 0        # proportional (or PI) speed loop, spec 3.5.1 / 4.2 loop 3
LOOP_OPEN = 1         # applied voltage = v_cmd, spec 3.5.3
SUPPLY_BATTERY = 0    # V clamped to [0, v_batt], M-B
SUPPLY_FIXED = 1      # V clamped to [0, v_max], M-V
SUPPLY_UNLIMITED = 2  # no voltage limit, Motor_Model loop 2
V_BATT_START = 11.777  # V, E0 - R_b*0 of the X_config battery (spec 3.6(b)): the input's start
I_AVAIL_START = P.PEAK_C * P.CAPACITY_AH  # A, PD*Amps = 84 (spec 3.6(a))
H_INT_DEFAULT = 5e-5  # s, internal RK4 step (spec 3.5.4: <= 1e-4, 5e-5 better)


@dataclass(frozen=True)
class MotorParams:
    """Motor parameters (spec 2.1, Table 2.9; loop and supply variants of spec 3.5, 4.2)."""

    Jr: float = si(P.JR, "kg.m2", "rotor (motor + propeller) inertia", positive=True,
                   source="2.1")
    b_m: float = si(P.B_M, "N.m.s/rad", "viscous damping", positive=True, source="2.1")
    R: float = si(P.R_MOTOR, "Ohm", "winding resistance", positive=True, source="2.1")
    L: float = si(P.L_MOTOR, "H", "winding inductance", positive=True, source="2.1")
    Kemf: float = si(P.KEMF, "V.s/rad", "back-EMF constant", positive=True, source="2.1")
    Kt: float = si(P.KT, "N.m/A", "torque constant", positive=True, source="2.1, Q19")
    loop: int = choice(LOOP_SPEED, "voltage source", {LOOP_SPEED: "speed loop",
                                                      LOOP_OPEN: "open loop (v_cmd)"},
                       source="3.5.1, 3.5.3")
    Kp_w: float = si(1.0, "V.s/rad", "speed-loop proportional gain (unity feedback)",
                     nonnegative=True, source="3.5.1")
    Ki_w: float = si(0.0, "V/rad", "speed-loop integral gain (0.1 in Motor_Model loop 3)",
                     nonnegative=True, source="4.2")
    supply: int = choice(SUPPLY_BATTERY, "voltage limit",
                         {SUPPLY_BATTERY: "battery [0, v_batt]", SUPPLY_FIXED: "fixed [0, v_max]",
                          SUPPLY_UNLIMITED: "unlimited"}, source="3.5.1, 3.5.2, 4.2")
    v_max: float = si(P.V_MOTOR_MAX, "V", "fixed supply voltage (supply = 1)", positive=True,
                      source="3.5.2")
    current_clamp: bool = switch(True, "clamp the current to [0, i_avail] (M-B); off: >= 0 only",
                                 source="3.5.1, 3.5.2")
    h_int: float = si(H_INT_DEFAULT, "s", "internal RK4 step", positive=True, source="3.5.4")


def transfer_function(p: MotorParams) -> tuple[list[float], list[float]]:
    """Open-loop transfer function V -> w of spec 3.5.3, normalised to a monic denominator.

    Parameters
    ----------
    p : MotorParams
        motor parameters

    Returns
    -------
    num, den : list of float
        ``num = [Kt/(L*Jr)]`` in rad/(V.s^3), ``den = [1, (L*b_m + R*Jr)/(L*Jr),
        (R*b_m + Kt*Kemf)/(L*Jr)]`` (1/s and 1/s^2); with the defaults
        3.35306e7 / (s^2 + 1003.72 s + 89218.3)
    """
    lj = p.L * p.Jr
    return [p.Kt / lj], [1.0, (p.L * p.b_m + p.R * p.Jr) / lj, (p.R * p.b_m + p.Kt * p.Kemf) / lj]


def dc_gain(p: MotorParams) -> float:
    """Steady speed per volt, ``Kt/(R*b_m + Kt*Kemf)`` in (rad/s)/V (spec 2.2, 10.2)."""
    return p.Kt / (p.R * p.b_m + p.Kt * p.Kemf)


class Motor(Model):
    """DC motor with speed loop (spec 3.5; instances ``motor1`` .. ``motor4``).

    States: ``i`` (A), ``w`` (rad/s) and ``e_int`` (rad, the PI integral, constant 0 unless
    Ki_w > 0 in the speed loop). Outputs: ``omega``, ``current`` (i_out), ``voltage`` (V).
    """

    Params = MotorParams
    inputs = (
        Port("omega_cmd", "rad/s", "commanded rotor speed", 0.0),
        Port("v_batt", "V", "battery terminal voltage", V_BATT_START),
        Port("i_avail", "A", "current the battery allows (per motor)", I_AVAIL_START),
        Port("v_cmd", "V", "commanded voltage (open loop)", 0.0),
    )
    outputs = (
        Port("omega", "rad/s", "rotor speed"),
        Port("current", "A", "current drawn (after the clamp)"),
        Port("voltage", "V", "applied voltage"),
    )
    state_names = ("i", "w", "e_int")
    state_units = ("A", "rad/s", "rad")
    max_substep = H_INT_DEFAULT

    def validate_params(self, p: Any) -> None:
        """Check the internal step against the speed-loop ring (spec 3.5.4)."""
        if p.h_int > 1e-3:
            raise ParameterError(f"{self.name}: parameter h_int = {p.h_int!r} must be <= 1e-3 s "
                                 "(spec 3.5.4 recommends <= 1e-4 s)")

    def substep_for(self, p: Any) -> float:
        """The internal RK4 step is the parameter ``h_int``."""
        return p.h_int

    def reset(self, t0: float = 0.0) -> None:
        p = self.p
        # constants of the hot loop, computed once (the parameters are frozen)
        self._c = (1.0 / p.L, p.Kemf, p.R, 1.0 / p.Jr, p.Kt, p.b_m, p.loop == LOOP_OPEN,
                   p.Kp_w, p.Ki_w, p.Ki_w != 0.0, p.supply, p.v_max, p.current_clamp)
        super().reset(t0)

    def _drive(self, i: float, w: float, e: float, u: Sequence[float]) -> tuple[float, float]:
        """Applied voltage V (V) and reported current i_out (A): spec 3.5.1/3.5.2."""
        (_, _, _, _, _, _, open_loop, kp, ki, _, supply, v_max, clamp) = self._c
        if open_loop:
            v = u[3]
        else:
            v = kp * (u[0] - w) + ki * e
        if supply != SUPPLY_UNLIMITED:
            # Saturation Dynamic min(max(v, 0), up), up = v_batt (M-B) or v_max (M-V)
            up = u[1] if supply == SUPPLY_BATTERY else v_max
            if v < 0.0:
                v = 0.0
            if v > up:
                v = up
        i_out = i if i > 0.0 else 0.0
        if clamp and i_out > u[2]:
            i_out = u[2]  # Saturation Dynamic min(max(i, 0), i_avail)
        return v, i_out

    def derivatives(self, t: float, x: list, d: list, u: Sequence[float]) -> list:
        """(di/dt, dw/dt, de_int/dt) with the >= 0 integrator limits of spec 1.3."""
        inv_l, kemf, r, inv_j, kt, b_m, open_loop, _, _, has_int, _, _, _ = self._c
        i, w, e = x
        v, i_out = self._drive(i, w, e, u)
        di = (v - kemf * w - r * i_out) * inv_l
        if i <= 0.0 and di < 0.0:
            di = 0.0
        dw = (kt * i_out - b_m * w) * inv_j
        if w <= 0.0 and dw < 0.0:
            dw = 0.0
        de = (u[0] - w) if (has_int and not open_loop) else 0.0
        return [di, dw, de]

    def constrain(self, x: list) -> list:
        """i >= 0 and w >= 0 (integrator limits)."""
        if x[0] < 0.0:
            x[0] = 0.0
        if x[1] < 0.0:
            x[1] = 0.0
        return x

    def output(self, t: float, x: list, d: list, u: Sequence[float]) -> tuple:
        """(omega, current, voltage) at the current state and inputs."""
        v, i_out = self._drive(x[0], x[1], x[2], u)
        return (x[1], i_out, v)
