"""Parameter values shared by several components, each with its unit and source.

Defaults are the as-wired thesis scripts: they reproduce the thesis figures. The physically
consistent SI set (the SI fix of the kgf units) lives in ``ssp/quadcopter_si.ssv``; the values it
changes are derived here (``B_SI``, ``MASS``) so that the number is written once.

g = 9.81 m/s^2 is a parameter, as in the thesis scripts, not a constant.
"""

from __future__ import annotations

# --- vehicle (the thesis scripts) -----------------------------------------------------------------
G = 9.81                 # m/s2, gravity in every thesis script
WEIGHT = 0.284           # kg, vehicle mass read from a scale (`weight` in the thesis scripts)
M_AS_WIRED = WEIGHT / G  # 0.0289500509683996, `m = weight/g` as the thesis scripts use it
IXX = 7.5e-3             # kg.m2 (the thesis scripts)
IYY = 7.5e-3             # kg.m2 (the thesis scripts)
IZZ = 1.3e-2             # kg.m2 (the thesis scripts)
JR = 6.5e-7              # kg.m2, rotor inertia, also the motor's J (the thesis scripts)
B_THRUST = 1.144e-8      # kgf/(rad/s)^2 as wired (units as wired in the thesis scripts)
D_DRAG = 9.94e-10        # N.m/(rad/s)^2 (the thesis scripts)
ARM = 0.23               # m, rotor axis to centre (thesis scripts; 0.1 in the Roll and Yaw scripts)
ARM_ROLL_YAW = 0.1       # m, the Roll and Yaw basic scripts (the thesis scripts)
AIR_DRAG_THESIS = 0.1    # kg/s, thesis Table 2.3 (the scripts use 0)

# --- SI set (the SI fix of the kgf units) ---------------------------------------------------------
B_SI = G * B_THRUST      # N/(rad/s)^2
MASS = WEIGHT            # kg

# --- motor (the thesis scripts, Table 2.9) --------------------------------------------------------
B_M = 2.415e-6           # N.m.s/rad, viscous damping
R_MOTOR = 0.117          # Ohm
L_MOTOR = 0.001 * R_MOTOR  # H, `L = 0.001*R` = 1.17e-4
KEMF = 0.00255           # V.s/rad
KT = 0.00255             # N.m/A (= Kemf in every script but MotorDynamics.m)
# N.m/A, the thrust-stand log median (the thrust-stand log) that MotorDynamics.m uses
KT_LOG_MEDIAN = 2.3657307239e-3
V_MOTOR_MAX = 12.0       # V, the fixed supply of the vectorized model's motor

# --- battery (the thesis scripts; thesis section 2.5) ---------------------------------------------
CAPACITY_AH = 0.7        # A.h, `Amps = C/1000` with C = 700 mAh
PEAK_C = 120.0           # 1/h, burst discharge rating `PD`
CONT_C = 60.0            # 1/h, continuous rating `CD` (plot-only block parameter)
COUNTER_PERIOD = 1e-3    # s, the coulomb counter's Rate Transition (thesis section 2.5.2)

MACRO_STEP = 1e-3        # s, the thesis's logging and digital-controller period: the default
                         # co-simulation macro step and the FMUs' DefaultExperiment stepSize
