"""Gymnasium environments of the thesis quadcopter on the compiled twins (docs/gym.md).

Each environment is the plant, the four motors, the battery and the IMU (the wind in
GustRejection; the thesis controller in the attitude mode) stepped by a
:class:`~quadsim.orchestrator.batch.Fleet` at the 1 ms macro step, ``frame_skip`` macro steps an
environment step.

Actions (``action_mode``), four values in [-1, 1] (clipped):

- ``"motors"``: the rotor speed commands, ``omega_cmd = 2500 + 2500*a`` rad/s (0 to 5000);
- ``"attitude"``: the thesis controller's references: ``z_ref = z_target - 1 m * a0`` (the
  collective is the altitude demand of the controller's altitude PI-D, offset from the target
  altitude: a0 = +1 asks for 1 m above it), ``phi_ref = 0.35 rad * a1``,
  ``theta_ref = 0.35 rad * a2``, ``psi_dot_ref = 1 rad/s * a3``.

Observations (``obs_mode``), float64: ``"sensors"``: the IMU (accelerometer, gyro, vertical
acceleration, complementary-filter roll and pitch, integrated yaw, the dead-reckoned x, y and
their rates), in attitude mode the controller's estimates (z, vz, roll, pitch), then the
battery voltage (V) and state of charge; ``"state"``: the true position, velocity, attitude,
body rates, rotor speeds, battery voltage and SOC. Both end with the target (x, y, z, yaw) and,
in attitude mode, the last action.

Reward per step: ``dt * (exp(-e/0.5 m) + 0.1*exp(-|yaw error|/0.5 rad))`` with ``e`` the
distance to the target and ``dt`` the step (s), so a perfect second earns 1.1; Waypoints adds
1 per waypoint reached (within 0.5 m). A termination by failure costs 1.

Terminated: back on the ground after having been 0.1 m above it (crash), roll or pitch beyond 1 rad,
more than 10 m from the target, the battery's state of charge at 0, a non-finite state;
Waypoints also when the last waypoint is reached. Truncated: the episode time (Hover 5 s,
Waypoints 30 s, GustRejection 8 s).

``reset(seed=s)`` seeds the episode's generator: the target, the IMU noise seed, the turbulence
seed and the gusts; the same seed and actions give the same trajectory bit for bit.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

from .core import Engine

__all__ = ["QuadsimEnv", "QuadsimVectorEnv", "hover", "waypoints", "gust_rejection",
           "hover_vector", "waypoints_vector", "gust_rejection_vector"]

METADATA = {"render_modes": ["rgb_array"], "render_fps": 25}


def _spaces(engine: Engine) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    action = gym.spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
    obs = gym.spaces.Box(-np.inf, np.inf, shape=(engine.obs_dim,), dtype=np.float64)
    return action, obs


class QuadsimEnv(gym.Env):
    """One vehicle of a task (module docstring: actions, observations, reward, ends)."""

    metadata = METADATA

    def __init__(self, task: str = "hover", action_mode: str = "motors",
                 obs_mode: str = "sensors", frame_skip: int = 1,
                 render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in METADATA["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: one of {METADATA['render_modes']}")
        self.engine = Engine(task, 1, action_mode, obs_mode, frame_skip)
        self.action_space, self.observation_space = _spaces(self.engine)
        self.render_mode = render_mode
        self._trail: list[np.ndarray] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is None and not hasattr(self, "_seeded"):
            seed = int(self.np_random.integers(2**31 - 1))  # first reset without a seed
        self._seeded = True
        self.engine.reset([0], [seed])
        self._trail = [self.engine.fleet.get(["plant.x", "plant.y", "plant.z"])[0]]
        return self.engine.observe()[0], {"target": self.engine.target[0].copy()}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.engine.apply(np.asarray(action, dtype=np.float64)[None, :])
        self.engine.advance()
        # the engine's arrays of one vehicle, read into new Python values here
        obs, reward, terminated, truncated, info = self.engine.evaluate(copy=False)
        if self.render_mode is not None:
            self._trail.append(self.engine.fleet.get(["plant.x", "plant.y", "plant.z"])[0])
        return (obs[0].copy(), reward.item(), bool(terminated.item()), bool(truncated.item()),
                {k: v.item() for k, v in info.items()})

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from .render import draw

        return draw(np.array(self._trail), self.engine.target[0],
                    self.engine.fleet.get(["plant.phi", "plant.theta", "plant.psi"])[0],
                    float(self.engine.fleet.time[0]))


class QuadsimVectorEnv(gym.vector.VectorEnv):
    """N vehicles of a task in one Fleet, stepped in one C call; a finished vehicle is reset
    in the same step (``AutoresetMode.SAME_STEP``: the returned observation is the new
    episode's first, the last one is in ``info["final_obs"]``)."""

    metadata = {**METADATA, "autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, task: str = "hover", action_mode: str = "motors",
                 obs_mode: str = "sensors", frame_skip: int = 1,
                 render_mode: str | None = None) -> None:
        if render_mode is not None:
            raise ValueError("the vector environments do not render (make one environment)")
        self.num_envs = int(num_envs)
        self.engine = Engine(task, self.num_envs, action_mode, obs_mode, frame_skip)
        self.single_action_space, self.single_observation_space = _spaces(self.engine)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None

    def reset(self, *, seed: int | list | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict]:
        if seed is None:
            seeds = [int(s) for s in np.random.SeedSequence().generate_state(self.num_envs)]
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        self.engine.reset(list(range(self.num_envs)), seeds)
        return self.engine.observe(), {"target": self.engine.target.copy()}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        self.engine.apply(actions)
        self.engine.advance()
        obs, reward, terminated, truncated, info = self.engine.evaluate()
        done = terminated | truncated
        if done.any():
            idx = np.flatnonzero(done)
            info["final_obs"] = np.full(self.num_envs, None, dtype=object)
            for i in idx:
                info["final_obs"][i] = obs[i].copy()
            info["_final_obs"] = done.copy()
            self.engine.reset(idx, [None] * len(idx))
            obs[idx] = self.engine.observe()[idx]
        return obs, reward, terminated, truncated, info


def _maker(task: str):
    def make(**kwargs: Any) -> QuadsimEnv:
        return QuadsimEnv(task, **kwargs)
    return make


def _vector_maker(task: str):
    def make(num_envs: int = 1, **kwargs: Any) -> QuadsimVectorEnv:
        kwargs.pop("max_episode_steps", None)  # the episode time is the task's
        return QuadsimVectorEnv(num_envs, task, **kwargs)
    return make


hover, waypoints, gust_rejection = (_maker(t) for t in ("hover", "waypoints", "gust"))
hover_vector, waypoints_vector, gust_rejection_vector = (
    _vector_maker(t) for t in ("hover", "waypoints", "gust"))
