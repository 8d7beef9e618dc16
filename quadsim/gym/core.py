"""The engine every quadsim environment runs on: ``n`` vehicles of one learning system in one
:class:`~quadsim.orchestrator.batch.Fleet`, the actions written to its free inputs, the
observations, rewards and terminations computed for all of them at once (numpy, one row a
vehicle). A single environment is an engine of one vehicle; a vector environment one of N, so
vehicle i of the vector environment computes exactly what a single environment computes.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from quadsim.orchestrator.application.systems import learning_system
from quadsim.orchestrator.base.errors import SimulationError
from quadsim.orchestrator.batch import Fleet

from .tasks import COMMON_VALUES, TASKS, Task, circle_waypoints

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


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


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
        self.rngs = [np.random.default_rng() for _ in range(n)]
        names = STATE if obs_mode == "state" else (
            IMU + (ESTIMATES if self.attitude else ()) + BATTERY)
        self.obs_names = list(names)
        self.obs_dim = len(names) + 4 + (4 if self.attitude else 0)
        #: one read a step: the observed channels, then those the reward needs
        self._names = self.obs_names + list(EVAL)
        self._raw = np.zeros((n, len(self._names)))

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
        self.last_action = np.zeros((self.n, 4))
        self.read()

    def read(self) -> None:
        """Read every channel of every vehicle (one Fleet.get)."""
        self._raw = self.fleet.get(self._names)

    # ---- step -------------------------------------------------------------------------
    def apply(self, action: np.ndarray) -> None:
        """Write the actions (n, 4), clipped to [-1, 1], to the fleet's free inputs."""
        a = np.asarray(action, dtype=np.float64).reshape(self.n, 4)
        # np.clip's numbers (NaN stays NaN: Fleet.set refuses it) at a third of its cost
        a = np.minimum(np.maximum(a, -1.0), 1.0)
        self.last_action = a
        if self.attitude:
            refs = a * ATTITUDE_SCALE
            refs[:, 0] = self.target[:, 2] - refs[:, 0]
            self.fleet.set(ATTITUDE_INPUTS, refs)
        else:
            self.fleet.set(MOTOR_INPUTS, OMEGA_MID + OMEGA_HALF * a)

    def advance(self) -> np.ndarray:
        """``frame_skip`` macro steps of every vehicle; the vehicles that failed (mask)."""
        try:
            self.fleet.step(self.frame_skip)
        except SimulationError:
            pass  # the failed vehicles are frozen; they end their episodes below
        self.read()
        return self.fleet.failed.copy()

    def observe(self) -> np.ndarray:
        """The observations (n, obs_dim): the chosen channels, the target (x, y, z, yaw) and,
        in attitude mode, the last action."""
        parts = [self._raw[:, :len(self.obs_names)], self.target]
        if self.attitude:
            parts.append(self.last_action)
        obs = np.concatenate(parts, axis=1)
        if not np.isfinite(obs).all():  # a failed vehicle
            obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
        return obs

    def evaluate(self, failed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """(reward, terminated, truncated, info arrays) after a step (module docstring of
        :mod:`quadsim.gym.envs` for the definitions)."""
        s = self._raw[:, len(self.obs_names):]
        t = self.fleet.time
        d = s[:, :3] - self.target[:, :3]
        err = np.sqrt((d * d).sum(axis=1))
        yaw_err = np.abs(wrap(s[:, 3] - self.target[:, 3]))
        reward = self.dt * (np.exp(err * (-1.0 / POS_SCALE))
                            + 0.1 * np.exp(yaw_err * (-1.0 / YAW_SCALE)))
        z = s[:, 2]
        self.airborne |= z < -AIRBORNE
        crashed = self.airborne & (z >= 0.0)
        tilted = np.maximum(np.abs(s[:, 4]), np.abs(s[:, 5])) > TILT_LIMIT
        away = err > FLY_AWAY
        empty = s[:, 6] <= 0.0
        # not (err <= FLY_AWAY): flown away or a position that is not finite
        bad = failed | crashed | tilted | ~(err <= FLY_AWAY) | empty
        if self.waypoints is not None:
            reached = err < WAYPOINT_RADIUS
            reward = reward + reached.astype(np.float64)
            self._advance_waypoints(reached)
        done = self.waypoints is not None and self.wp_index >= len(self.waypoints)
        terminated = bad | done
        if bad.any():
            reward = np.where(bad, reward - CRASH_PENALTY, reward)
        if not np.isfinite(reward).all():
            reward = np.nan_to_num(reward, nan=-CRASH_PENALTY)
        truncated = ~terminated & (t >= self.task.episode_time - 1e-9)
        info = {"position_error": err, "yaw_error": yaw_err, "crashed": crashed,
                "tilted": tilted, "flew_away": away, "battery_empty": empty,
                "failed": failed, "time": t}
        if self.waypoints is not None:
            info["waypoint"] = self.wp_index.copy()
        return reward, terminated, truncated, info

    def _advance_waypoints(self, reached: np.ndarray) -> None:
        """The vehicles within reach of their waypoint go on to the next one."""
        self.wp_index = self.wp_index + reached
        last = len(self.waypoints) - 1
        nxt = np.minimum(self.wp_index, last)
        self.target[:, :3] = np.where(reached[:, None], self.waypoints[nxt],
                                      self.target[:, :3])
