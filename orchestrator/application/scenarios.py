"""The thesis scenarios: which system, which parameters, which inputs, which plots.

Each :class:`Scenario` names a system of ``quadsim.orchestrator.application.systems.SYSTEMS`` (its ``ssp/<system>.ssd``),
optional extra parameter sets (``.ssv`` in ``ssp/``), parameter and start-value overrides keyed
``"instance.variable"``, scheduled input changes (``events``: the signal-builder and From-Workspace
blocks of the thesis models that are not FMUs), the stop time, and the plots to write.
``quadsim scenarios`` lists them; ``quadsim run NAME`` runs one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

from quadsim.components import parameters as P
from quadsim.components.sensor import CF_T

Events = Callable[[], list[tuple[float, str, float]]]


@dataclass(frozen=True)
class Scenario:
    """One runnable scenario.

    Attributes
    ----------
    name : str
        command-line name
    description : str
        one line, with the thesis model or section
    figures : str
        the thesis figures it reproduces
    system : str
        key of ``sspgen.SYSTEMS`` (file ``ssp/<system>.ssd``)
    parameter_sets : tuple of str
        extra ``.ssv`` files in ``ssp/`` applied after the system's own binding
    overrides : dict
        ``"instance.variable" -> value`` for parameters and input start values
    stop_time : float
        s
    events : callable or None
        returns ``[(t, "instance.input", value), ...]``: inputs set at the step starting at t
    plots : tuple of str
        plot kinds of ``quadsim.orchestrator.application.plots``
    post : str or None
        name of a follow-up procedure in ``quadsim.orchestrator.application.api`` (e.g. the bias procedure)
    actions : tuple of (t, "instance.variable", value)
        values changed during the run (faults): a tunable parameter or an undriven input takes
        ``value`` at the first communication point >= t (``--at`` adds more)
    """

    name: str
    description: str
    figures: str
    system: str
    stop_time: float
    overrides: dict[str, Any] = field(default_factory=dict)
    parameter_sets: tuple[str, ...] = ()
    events: Events | None = None
    plots: tuple[str, ...] = ()
    post: str | None = None
    actions: tuple[tuple[float, str, Any], ...] = ()


def _basic(case: str, speeds: tuple[float, float, float, float], arm: float, fig: str
           ) -> Scenario:
    ov: dict[str, Any] = {f"plant.omega_{i}": w for i, w in zip((1, 2, 3, 4), speeds)}
    ov["plant.l"] = arm
    return Scenario(
        name=f"basic_{case}", system="plant", stop_time=30.0, overrides=ov, plots=("plant",),
        description=f"Basic open-loop {case} model, constant rotor speeds {speeds} rad/s, "
                    f"l = {arm} m (thesis Basic_Simulink_Model/{case.capitalize()})",
        figures=fig)


def _motor_pi_events() -> list[tuple[float, str, float]]:
    # Loop 3 of Motor_Dynamics.slx: the command steps from 1000 to 500 rad/s at t = 2 s
    return [(2.0, "motor.omega_cmd", 500.0)]


def replay_rows(times) -> "list[int]":
    """0-based rows of the thrust-stand log that Battery_Motor.slx replays at ``times``:
    a Ramp 1 + 100*t drives an Index Vector into elements 2..N of the row vector, so the
    1-based row is fix(1 + 100*t) + 2: one logged row per 10 ms, starting at row 3."""
    return [int(math.floor(1 + 100 * t + 1e-9)) + 2 - 1 for t in times]


REPLAY_STOP = 50.0  # s, Battery_Motor.slx StopTime
REPLAY_PERIOD = 0.01  # s, one log row per 10 ms of simulated time


def _battery_replay_events() -> list[tuple[float, str, float]]:
    """Battery_Motor.slx: the motor command and the battery's current replay the
    thrust-stand log rows 1..5661 (up to the current peak)."""
    from quadsim.orchestrator.application.thrust_stand import read_log
    log = read_log()
    peak = int(log.current.argmax())  # 0-based row of the max current (1-based row 5661)
    times = [k * REPLAY_PERIOD for k in range(int(round(REPLAY_STOP / REPLAY_PERIOD)) + 1)]
    events = []
    for t, row in zip(times, replay_rows(times)):
        if row > peak:
            break
        events.append((t, "motor.omega_cmd", float(log.rpm[row]) * 2 * math.pi / 60))
        events.append((t, "battery.current_1", float(log.current[row])))
    return events


def _chirp_events() -> list[tuple[float, str, float]]:
    """Complementary-filter chirp (thesis section 3.3, thesis Fig 3.13): a roll chirp from 0.05 to 5
    rad/s over 60 s, amplitude 0.2 rad; the IMU sees the gravity vector rotated by the roll."""
    out = []
    amp, w0, w1, dur = 0.2, 0.05, 5.0, 60.0
    rate = (w1 - w0) / dur
    for k in range(int(dur / 0.001) + 1):
        t = k * 0.001
        phase = w0 * t + 0.5 * rate * t * t
        phi = amp * math.sin(phase)
        phi_dot = amp * math.cos(phase) * (w0 + rate * t)
        # the IMU integrates the true rate into its own roll angle and rotates the plant's
        # acceleration (0, 0, g) at rest into the body frame: a_by/a_bz = tan(phi)
        # (thesis section 3.1)
        out.append((t, "imu.phi_dot", phi_dot))
        out.append((t, "imu.phi", phi))
    return out


SCENARIOS: dict[str, Scenario] = {}


def _add(s: Scenario) -> None:
    SCENARIOS[s.name] = s


_FLIGHT_PLOTS = ("flight",)
#: the complementary filter (thesis section 3.3, reconstructed) is fed the specific force a real
#: accelerometer senses (gravity minus the kinematic acceleration, in the body frame); with the
#: as-wired IMU channel alone its angles are meaningless in hover, where that channel reads ~0.
#: It only changes the imu.phi_cf/theta_cf outputs; the controller uses them only with
#: controller.use_cf_attitude.
_CF = {"imu.cf_specific_force": True}

_add(Scenario(
    name="closed_loop", system="quadcopter", stop_time=150.0, plots=_FLIGHT_PLOTS, overrides=_CF,
    description="Closed loop of the thesis's Controller_Plant X_config model with its "
                "'Input Signals' profile: the default",
    figures="Figs 4.11-4.19"))
_add(Scenario(
    name="circle", system="quadcopter", stop_time=150.0, plots=_FLIGHT_PLOTS,
    overrides={"pilot.profile": 1, **_CF},
    description="Closed loop X_config flying the 'Circle' profile (the negative-altitude "
                "circle of the discrete and vectorized models)", figures="Fig 4.30"))
_add(Scenario(
    name="closed_loop_cf", system="quadcopter", stop_time=150.0, plots=_FLIGHT_PLOTS,
    overrides={**_CF, "controller.use_cf_attitude": True, "imu.noise": True, "imu.seed": 0},
    description="Default flight with the controller's attitude from the complementary filter "
                "(0.5 rad/s) on noisy sensors instead of the integrated gyro (thesis section 3.3)",
    figures="thesis section 3.3 (no figure)"))
_add(Scenario(
    name="closed_loop_si", system="quadcopter", stop_time=150.0, plots=_FLIGHT_PLOTS,
    parameter_sets=("quadcopter_si.ssv",), overrides=_CF,
    description="Default flight with the physically consistent SI set (the thesis scripts give "
                "b in kgf/(rad/s)^2 and m = weight/g; this set uses N and the real mass) and "
                "0.1 kg/s drag",
    figures="Figs 4.11-4.19 (SI variant)"))
_add(Scenario(
    name="discrete", system="quadcopter", stop_time=150.0, plots=_FLIGHT_PLOTS,
    overrides={"controller.mode": 1, "controller.Ki_theta": 0.1, "pilot.profile": 1, **_CF},
    description="Digital controller (Digital_Controller_Plant): 1 ms incremental roll/pitch/yaw "
                "PIDs, Circle profile, pitch Ki = 0.1 as in its script", figures="Fig 5.5"))
_add(Scenario(
    name="optimal_pid", system="ideal_loop", stop_time=5.0, plots=("altitude",),
    overrides={"pilot.profile": 7, "pilot.z_const": -1.0, "controller.Kp_z": 0.6003,
               "controller.Ki_z": 0.6642, "controller.Kd_z": 0.1963},
    description="Optimal_PID plant (no motors, no battery) at the (Q, R) = (1, 10) optimum of "
                "OptPID.m's cost on the 1-D altitude loop; `quadsim tune` finds the gains",
    figures="Figs 4.23-4.25"))
_add(Scenario(
    name="stick", system="stick", stop_time=20.0, plots=("commands",),
    overrides={"controller.mode": 2, "pilot.throttle_const": 0.25},
    description="Real-world stick controller, throttle 0.25, as wired: -1955.58 rad/s on every "
                "rotor (RW_Simulink_Controller: a positive throttle gives negative speeds, and "
                "the yaw-stick scaling acts on the gyro rate)",
    figures="RW_Simulink_Controller scope"))
_add(Scenario(
    name="stick_corrected", system="stick", stop_time=20.0, plots=("commands",),
    overrides={"controller.mode": 2, "pilot.throttle_const": 0.25, "controller.rw_corrected": True},
    description="Real-world stick controller with the throttle sign and the yaw-stick scaling "
                "corrected: +1955.58 rad/s (RW_Simulink_Controller)",
    figures="RW_Simulink_Controller scope (corrected)"))
_add(_basic("thrust", (2500.0, 2500.0, 2500.0, 2500.0), P.ARM, "Fig 2.31"))
_add(_basic("roll", (2500.1, 2500.0, 2500.0, 2500.1), P.ARM_ROLL_YAW, "Fig 2.32"))
_add(_basic("pitch", (2500.0, 2500.0, 2500.1, 2500.1), P.ARM, "Fig 2.33"))
_add(_basic("yaw", (2525.0, 2500.0, 2525.0, 2500.0), P.ARM_ROLL_YAW, "Fig 2.34"))
_add(Scenario(
    name="motor_open_loop", system="motor", stop_time=0.2, plots=("motor",),
    overrides={"motor.loop": 1, "motor.v_cmd": 1.0, "motor.Kt": P.KT_LOG_MEDIAN},
    description="Open-loop motor, 1 V step, Kt = 0.0023657 (Motor_Dynamics.slx loop 1)",
    figures="Fig 2.39"))
_add(Scenario(
    name="motor_speed_loop", system="motor", stop_time=0.05, plots=("motor",),
    overrides={"motor.supply": 2, "motor.omega_cmd": 1000.0, "motor.Kt": P.KT_LOG_MEDIAN,
               "motor.current_clamp": False},
    description="Motor in unity speed feedback, 1000 rad/s step, no voltage limit: the i >= 0 "
                "limit dominates (Motor_Dynamics.slx loop 2)", figures="Fig 2.48"))
_add(Scenario(
    name="motor_pi_loop", system="motor", stop_time=4.0, plots=("motor",),
    overrides={"motor.supply": 1, "motor.Ki_w": 0.1, "motor.omega_cmd": 1000.0,
               "motor.Kt": P.KT_LOG_MEDIAN, "motor.current_clamp": False},
    events=_motor_pi_events,
    description="PI speed loop with the 12 V limit, 1000 -> 500 rad/s at 2 s "
                "(Motor_Dynamics.slx loop 3)", figures="Fig 2.48 (PI)"))
_add(Scenario(
    name="battery_replay", system="motor_battery", stop_time=50.0, plots=("battery_replay",),
    overrides={"battery.running_mean": False},
    events=_battery_replay_events,
    description="Battery_Motor replay of the thrust-stand log: motor command and battery "
                "current from the log (Battery_Motor.slx, Battery_Dynamics.m)",
    figures="Fig 2.58"))
_add(Scenario(
    name="propulsion_open_loop", system="propulsion", stop_time=400.0, plots=("propulsion",),
    overrides={**{f"motor{i}.omega_cmd": 2000.0 for i in range(1, 5)},
               "plant.z_up": True, "plant.wrap_psi": True, "battery.E_full": 11.75,
               "battery.E_exp": 11.75, "battery.R_b": 0.08},
    description="Model_with_Battery_X as saved: Z-up, 2000 rad/s on every rotor, below hover: "
                "it never lifts off; the battery runs out at 333.5 s (the thesis's Fig 2.60 "
                "does not match the model as saved)",
    figures="Fig 2.60 (as saved)"))
_add(Scenario(
    name="hover_drain", system="quadcopter", stop_time=300.0, plots=_FLIGHT_PLOTS,
    overrides={"pilot.profile": 7, "pilot.z_const": -1.0, **_CF},
    description="Closed-loop hover at 1 m until the battery's coulomb counter runs out "
                "(267 s at 9.44 A) and the vehicle drops (thesis Fig 2.60)",
    figures="Fig 2.60"))
_add(Scenario(
    name="sensors", system="imu", stop_time=50.0, plots=("imu",),
    overrides={"imu.z_ddot": P.G, "imu.noise": True, "imu.lag": True, "imu.rotation": 2,
               "imu.Gyro_bias": 0.6, "imu.Accel_bias": 1.0},
    post="bias_procedure",
    description="IMU biased, then un-biased with the two-run bias procedure (Sensors models, "
                "Model_W_MD_Sensors.m; as wired, the un-biased accelerometer Z subtracts "
                "gravity twice)",
    figures="Figs 3.5-3.9"))
_add(Scenario(
    name="cf_chirp", system="imu", stop_time=60.0, plots=("cf",),
    # imperfect sensors, so that the blend is visible: a gyro bias of 0.02 rad/s (the gyro
    # integral drifts 1.2 rad in 60 s) and accelerometer noise of sigma 0.1 m/s2 (0.01 rad of
    # noise on the accelerometer angle); seeded
    overrides={"imu.z_ddot": P.G, "imu.noise": True, "imu.noise_variance": 0.01,
               "imu.Gyro_bias": 0.02, "imu.seed": 0},
    events=_chirp_events,
    description="Complementary filter (0.5 rad/s) on a roll chirp: accelerometer below the "
                "cut-off, gyro above (thesis section 3.3)", figures="Fig 3.13"))

# --------------------------------------------------------------------------------------------
# wind (system quadcopter_wind) and faults; the SI set, whose 0.1 kg/s drag the wind acts
# through (the as-wired set has no drag: the air's motion would change nothing)
# --------------------------------------------------------------------------------------------
_NEW = "beyond the thesis"
_SI = ("quadcopter_si.ssv",)
_HOVER = {"pilot.profile": 7, "pilot.z_const": -1.0, **_CF}
_WIND_PLOTS = ("wind", "flight")
_FAULT_PLOTS = ("fault", "flight")
#: the drag time constant m/k of the SI set, s (2.84 s)
DRAG_TAU = P.MASS / P.AIR_DRAG_THESIS
WIND_STEADY = 4.0  # m/s, north


def lean_into(wind: float) -> float:
    """Pitch (rad, nose up for a north wind) at which a hovering vehicle of the SI set holds
    station in a steady wind (m/s): the thrust T balances weight and drag, T cos(theta) = m g
    and T sin(theta) = k W, so tan(theta) = k W/(m g)."""
    return math.atan(P.AIR_DRAG_THESIS * wind / (P.MASS * P.G))


def _steady(lean: bool) -> dict[str, Any]:
    ov = {**_HOVER, "wind.steady": True, "wind.steady_x": WIND_STEADY}
    if lean:
        ov["pilot.theta_const"] = lean_into(WIND_STEADY)
    return ov


_add(Scenario(
    name="wind_steady", system="quadcopter_wind", stop_time=20.0, parameter_sets=_SI,
    overrides=_steady(False), plots=_WIND_PLOTS, figures=_NEW,
    description=f"Hover at 1 m, attitude level, in a steady {WIND_STEADY:g} m/s north wind: "
                "with no position loop the drag carries the vehicle downwind, its ground speed "
                f"rising to the wind's with m/k = {DRAG_TAU:.2f} s (SI set)"))
_add(Scenario(
    name="wind_steady_lean", system="quadcopter_wind", stop_time=20.0, parameter_sets=_SI,
    overrides=_steady(True), plots=_WIND_PLOTS, figures=_NEW,
    description=f"Hover at 1 m in the same {WIND_STEADY:g} m/s north wind, pitched up by "
                f"atan(kW/mg) = {lean_into(WIND_STEADY):.4f} rad: the thrust balances the drag "
                "and the vehicle holds station once the climb settles (SI set)"))
GUSTS = {"x": (13.0, 5.0), "y": (27.0, 5.0), "z": (40.5, 4.0)}  # axis: start s, amplitude m/s
GUST_LENGTH = 3.0  # s
_add(Scenario(
    name="wind_gust", system="quadcopter_wind", stop_time=55.0, parameter_sets=_SI,
    overrides={**_CF, "wind.gust": True,
               **{f"wind.gust_{k}_{a}": v for a, (t0, amp) in GUSTS.items()
                  for k, v in (("start", t0), ("amplitude", amp), ("length", GUST_LENGTH))}},
    plots=_WIND_PLOTS, figures=_NEW,
    description="Default profile through 1-cosine gusts of 3 s (5 m/s north at 13 s, 5 m/s east "
                "at 27 s, a 4 m/s downdraft at 40.5 s): the horizontal gusts push the vehicle "
                "off its track, the downdraft dents the altitude (SI set)"))
#: MIL-F-8785C wind speeds at 20 ft of light, moderate and severe turbulence, knots
TURBULENCE_W20 = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
KNOT = 1852.0 / 3600.0  # m/s


def _turbulence(level: str) -> Scenario:
    w20 = TURBULENCE_W20[level] * KNOT
    return Scenario(
        name=f"wind_turbulence_{level}", system="quadcopter_wind", stop_time=30.0,
        parameter_sets=_SI, plots=_WIND_PLOTS, figures=_NEW,
        overrides={**_HOVER, "wind.turbulence": True, "wind.wind_speed_20ft": w20,
                   "wind.turbulence_airspeed": w20, "wind.seed": 7},
        description=f"Hover at 1 m in {level} Dryden turbulence (MIL-F-8785C low altitude, "
                    f"W20 = {TURBULENCE_W20[level]:g} kt, carried past at W20, no mean wind): "
                    "the vertical gusts shake the altitude, the horizontal ones make the "
                    "vehicle wander (SI set)")


for _level in TURBULENCE_W20:
    _add(_turbulence(_level))

T_MOTOR_FAULT = 5.0  # s
_add(Scenario(
    name="motor_failure", system="quadcopter", stop_time=8.0, overrides=_HOVER,
    actions=((T_MOTOR_FAULT, "motor1.health", 0.0),), plots=_FAULT_PLOTS, figures=_NEW,
    description=f"Motor 1 lost in hover at {T_MOTOR_FAULT:g} s (health 0): its rotor spins "
                f"down with J/b_m = {P.JR / P.B_M:.3f} s, the controller cuts the opposite rotor "
                "to hold the attitude, the vehicle yaws away and falls"))
T_GYRO_FAULT = 10.0   # s
GYRO_BIAS_STEP = 0.05  # rad/s
_add(Scenario(
    name="gyro_bias_step", system="quadcopter", stop_time=60.0, parameter_sets=_SI,
    overrides={**_HOVER, "controller.use_cf_attitude": True},
    actions=((T_GYRO_FAULT, "imu.bias_step_gyro_phi_dot", GYRO_BIAS_STEP),),
    plots=_FAULT_PLOTS, figures=_NEW,
    description=f"Roll-gyro bias step of {GYRO_BIAS_STEP:g} rad/s at {T_GYRO_FAULT:g} s in "
                "hover, the controller on the complementary filter's attitude: the filter "
                "stays level while the true roll settles at -b*T_cf = "
                f"{-GYRO_BIAS_STEP * CF_T:g} rad and the vehicle slides sideways (SI set)"))
WEAK_BATTERY = {"battery.capacity_fade": 0.5, "battery.resistance_rise": 1.0}
_add(Scenario(
    name="weak_battery", system="quadcopter", stop_time=150.0,
    overrides={"pilot.profile": 1, **_CF, **WEAK_BATTERY}, plots=_FAULT_PLOTS, figures=_NEW,
    description="Circle profile on a worn battery (half the capacity, twice the internal "
                "resistance): V_batt sags 1 V lower and the charge runs out at 134 s, before "
                "the profile ends, and the vehicle falls"))

DEFAULT = "closed_loop"
