"""The engine every quadsim environment runs on: ``n`` vehicles of one learning system in one
:class:`~quadsim.orchestrator.batch.Fleet`, the actions written to its free inputs, the
observations, rewards and terminations computed for all of them in one C call (evaluate.c,
over arrays of one row a vehicle). A single environment is an engine of one vehicle; a vector
environment one of N, so vehicle i of the vector environment computes exactly what a single
environment computes.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import Sequence

import numpy as np

from quadsim.orchestrator.application.systems import learning_system
from quadsim.orchestrator.base.errors import SimulationError
from quadsim.orchestrator.batch import Fleet
from quadsim.orchestrator.cosim.compiled import build_shared, check_layout

from .tasks import COMMON_VALUES, TASKS, Task, circle_waypoints

#: evaluate.c's outputs, one value a vehicle, and their types
_OUT = {"reward": np.float64, "time": np.float64, "err": np.float64, "yaw_err": np.float64,
        **{k: np.bool_ for k in ("terminated", "truncated", "crashed", "tilted", "away",
                                 "empty", "failed_flag")}}

__all__ = ["Engine", "ACTION_MODES", "OBS_MODES", "OMEGA_MID", "OMEGA_HALF", "ATTITUDE_SCALE"]

ACTION_MODES = ("motors", "attitude")
OBS_MODES = ("sensors", "state")
#: motors mode: omega_cmd = OMEGA_MID + OMEGA_HALF * a, rad/s: [-1, 1] -> [0, 5000] rad/s
#: (hover is 2491 rad/s with the thesis's mass and thrust coefficient)
OMEGA_MID, OMEGA_HALF = 2500.0, 2500.0
#: attitude mode: (altitude offset above the target, m; roll, pitch, rad; yaw rate, rad/s) at
#: a = 1: z_ref = z_target - 1.0*a0, phi_ref = 0.35*a1, theta_ref = 0.35*a2, psi_dot_ref = a3
ATTITUDE_SCALE = np.array([1.0, 0.35, 0.35, 1.0])
ATTITUDE_INPUTS = ("controller.z_ref", "controller.phi_ref", "controller.theta_ref",
                   "controller.psi_dot_ref")
MOTOR_INPUTS = tuple(f"motor{i}.omega_cmd" for i in range(1, 5))
TILT_LIMIT = 1.0      # rad: beyond it in roll or pitch the episode ends
FLY_AWAY = 10.0       # m from the target: the episode ends
AIRBORNE = 0.1        # m: above it a vehicle has taken off; touching the ground then is a crash
CRASH_PENALTY = 1.0   # reward lost on a crash, tilt, fly-away or empty battery
POS_SCALE, YAW_SCALE = 0.5, 0.5  # m, rad: the reward's length scales
WAYPOINT_RADIUS = 0.5  # m: a waypoint is reached within it
STATE = ("plant.x", "plant.y", "plant.z", "plant.x_dot", "plant.y_dot", "plant.z_dot",
         "plant.phi", "plant.theta", "plant.psi", "plant.phi_dot", "plant.theta_dot",
         "plant.psi_dot", "motor1.omega", "motor2.omega", "motor3.omega", "motor4.omega",
         "battery.v_batt", "battery.soc")
IMU = ("imu.accel_x", "imu.accel_y", "imu.accel_z", "imu.gyro_phi_dot", "imu.gyro_theta_dot",
       "imu.gyro_psi_dot", "imu.z_ddot_ned", "imu.phi_cf", "imu.theta_cf", "imu.state_psi_imu",
       "imu.x_sensor", "imu.y_sensor", "imu.state_vx_sensor", "imu.state_vy_sensor")
ESTIMATES = ("controller.state_z_s", "controller.state_vz_s", "controller.state_phi_s",
             "controller.state_theta_s")
BATTERY = ("battery.v_batt", "battery.soc")
EVAL = ("plant.x", "plant.y", "plant.z", "plant.psi", "plant.phi", "plant.theta", "battery.soc")


_P, _L, _D = ctypes.c_void_p, ctypes.c_long, ctypes.c_double


class GymArgs(ctypes.Structure):
    """``qs_gym`` of evaluate.c: the engine's arrays and constants (checked against the C
    layout when the library loads)."""

    _fields_ = [*[(f, _L) for f in ("n", "n_raw", "n_obs", "obs_dim", "with_action",
                                    "n_waypoints")],
                *[(f, _D) for f in ("dt", "t0", "h", "t_end", "pos_scale", "yaw_scale",
                                    "airborne_z", "tilt_limit", "fly_away", "waypoint_radius",
                                    "crash_penalty")],
                *[(f, _P) for f in ("raw", "waypoints", "action", "k", "failed", "target",
                                    "wp_index", "airborne", "obs", "reward", "time", "err",
                                    "yaw_err", "terminated", "truncated", "crashed", "tilted",
                                    "away", "empty", "failed_flag")]]


@functools.lru_cache(maxsize=1)
def _library() -> ctypes.CDLL:
    """evaluate.c, compiled once per source version (cached beside the kernel's library)."""
    src = Path(__file__).with_name("evaluate.c")
    lib = ctypes.CDLL(str(build_shared("libquadsim_gym_", [src], what="quadsim/gym/evaluate.c")))
    check_layout(lib, {"qs_gym": GymArgs}, source="evaluate.c")
    for name in ("qs_gym_evaluate", "qs_gym_observe"):
        getattr(lib, name).argtypes = [ctypes.POINTER(GymArgs)]
        getattr(lib, name).restype = None
    return lib


class Engine:
    """``n`` vehicles of one task (see the module docstring)."""

    def __init__(self, task: str, n: int, action_mode: str = "motors",
                 obs_mode: str = "sensors", frame_skip: int = 1) -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode {action_mode!r}: one of {ACTION_MODES}")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode {obs_mode!r}: one of {OBS_MODES}")
        if int(frame_skip) < 1:
            raise ValueError(f"frame_skip = {frame_skip!r} must be an integer >= 1")
        self.task: Task = TASKS[task]
        self.n, self.action_mode, self.obs_mode = n, action_mode, obs_mode
        self.frame_skip = int(frame_skip)
        self.attitude = action_mode == "attitude"
        spec = learning_system(controller=self.attitude, wind=self.task.wind)
        self.fleet = Fleet(system=spec, n=n, values={**COMMON_VALUES, **self.task.fixed})
        self.dt = self.fleet.step_size * self.frame_skip
        self.waypoints = circle_waypoints() if task == "waypoints" else None
        self.target = np.zeros((n, 4))
        self.wp_index = np.zeros(n, dtype=np.int64)
        self.airborne = np.zeros(n, dtype=bool)
        self.last_action = np.zeros((n, 4))
        self.rngs = [np.random.default_rng() for _ in range(n)]
        names = STATE if obs_mode == "state" else (
            IMU + (ESTIMATES if self.attitude else ()) + BATTERY)
        self.obs_names = list(names)
        self.obs_dim = len(names) + 4 + (4 if self.attitude else 0)
        #: one read a step: the observed channels, then those the reward needs
        self._names = self.obs_names + list(EVAL)
        self._raw = np.zeros((n, len(self._names)))
        self._out = {k: np.zeros(n, dtype=d) for k, d in _OUT.items()}
        self._obs = np.zeros((n, self.obs_dim))
        self._args = self._arguments()
        self._lib = _library()

    def _arguments(self) -> GymArgs:
        """The C evaluation's arguments: the engine's arrays (kept for its lifetime) and the
        task's constants."""
        vehicles, wp = self.fleet.vehicles, self.waypoints
        self._wp = np.ascontiguousarray(wp if wp is not None else np.zeros((1, 3)))
        a = GymArgs(n=self.n, n_raw=len(self._names), n_obs=len(self.obs_names),
                    obs_dim=self.obs_dim, with_action=int(self.attitude),
                    n_waypoints=0 if wp is None else len(wp), dt=self.dt, t0=vehicles.t0,
                    h=vehicles.h, t_end=self.task.episode_time - 1e-9, pos_scale=POS_SCALE,
                    yaw_scale=YAW_SCALE, airborne_z=AIRBORNE, tilt_limit=TILT_LIMIT,
                    fly_away=FLY_AWAY, waypoint_radius=WAYPOINT_RADIUS,
                    crash_penalty=CRASH_PENALTY)
        arrays = {"raw": self._raw, "waypoints": self._wp, "action": self.last_action,
                  "k": vehicles.k, "failed": vehicles.failed, "target": self.target,
                  "wp_index": self.wp_index, "airborne": self.airborne, "obs": self._obs,
                  **self._out}
        for name, arr in arrays.items():
            assert arr.flags.c_contiguous  # rows of vehicles, as evaluate.c reads them
            setattr(a, name, arr.ctypes.data)
        return a

    # ---- reset ------------------------------------------------------------------------
    def reset(self, idx: Sequence[int], seeds: Sequence[int | None]) -> None:
        """Restart the vehicles ``idx``; a seed (not None) restarts that vehicle's generator,
        which then draws the episode: target, IMU and turbulence seeds, gusts."""
        values = []
        for i, seed in zip(idx, seeds):
            if seed is not None:
                self.rngs[i] = np.random.default_rng(seed)
            target, vals = self.task.draw(self.rngs[i])
            self.target[i] = target
            values.append(vals)
        idx = np.asarray(idx, dtype=np.int64)
        self.airborne[idx] = False
        if self.waypoints is not None:
            self.wp_index[idx] = 0
            self.target[idx, :3] = self.waypoints[0]
        self.fleet.reset(idx, values=values)
        self.last_action[idx] = 0.0
        self.read()

    def read(self) -> None:
        """Read every channel of every vehicle (one Fleet.get) into the engine's array."""
        self.fleet.get(self._names, out=self._raw)

    # ---- step -------------------------------------------------------------------------
    def apply(self, action: np.ndarray) -> None:
        """Write the actions (n, 4), clipped to [-1, 1], to the fleet's free inputs."""
        a = np.asarray(action, dtype=np.float64).reshape(self.n, 4)
        # np.clip's numbers (NaN stays NaN: Fleet.set refuses it) at a third of its cost
        a = np.minimum(np.maximum(a, -1.0), 1.0)
        self.last_action[:] = a
        if self.attitude:
            refs = a * ATTITUDE_SCALE
            refs[:, 0] = self.target[:, 2] - refs[:, 0]
            self.fleet.set(ATTITUDE_INPUTS, refs)
        else:
            self.fleet.set(MOTOR_INPUTS, OMEGA_MID + OMEGA_HALF * a)

    def advance(self) -> None:
        """``frame_skip`` macro steps of every vehicle (a failed one stays where it stopped:
        :attr:`Fleet.failed`, which :meth:`evaluate` reads), then the read."""
        try:
            self.fleet.step(self.frame_skip)
        except SimulationError:
            pass  # the failed vehicles are frozen; they end their episodes in evaluate
        self.read()

    def observe(self) -> np.ndarray:
        """The observations (n, obs_dim), a new array: the chosen channels, the target (x, y,
        z, yaw) and, in attitude mode, the last action; a value that is not finite (a failed
        vehicle) reads 0."""
        self._lib.qs_gym_observe(self._args)
        return self._obs.copy()

    def evaluate(self, copy: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """(observations, reward, terminated, truncated, info arrays) after a step (module
        docstring of :mod:`quadsim.gym.envs` for the definitions; evaluate.c computes them);
        a vehicle within reach of its waypoint goes on to the next one. New arrays, or with
        ``copy=False`` the engine's own, valid until its next evaluation."""
        self._lib.qs_gym_evaluate(self._args)
        out = self._out
        info = {"position_error": out["err"], "yaw_error": out["yaw_err"],
                "crashed": out["crashed"], "tilted": out["tilted"], "flew_away": out["away"],
                "battery_empty": out["empty"], "failed": out["failed_flag"],
                "time": out["time"]}
        if self.waypoints is not None:
            info["waypoint"] = self.wp_index
        result = (self._obs, out["reward"], out["terminated"], out["truncated"])
        if copy:
            return (*(a.copy() for a in result), {k: v.copy() for k, v in info.items()})
        return (*result, info)
