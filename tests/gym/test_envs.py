"""The Gymnasium environments (quadsim.gym): Gymnasium's checker, seeding, bit-for-bit
repeatability, vector = single environments, and the physics equal to the compiled run."""

from __future__ import annotations

import numpy as np
import pytest

import gymnasium as gym
from gymnasium.utils.env_checker import check_env

import quadsim.gym  # noqa: E402,F401  (registers the environments)
from quadsim.gym.core import OMEGA_HALF, OMEGA_MID  # noqa: E402

pytestmark = pytest.mark.native
IDS = sorted(quadsim.gym.ENV_IDS)
MODES = [(a, o) for a in ("motors", "attitude") for o in ("sensors", "state")]


def _actions(seed: int, steps: int, n: int | None = None) -> np.ndarray:
    """A recorded action sequence: small random actions around 0 (near hover)."""
    rng = np.random.default_rng(seed)
    shape = (steps, 4) if n is None else (steps, n, 4)
    return (0.1 * rng.uniform(-1.0, 1.0, size=shape)).astype(np.float32)


def _rollout(env, seed: int, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    obs, _ = env.reset(seed=seed)
    rows, rewards = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        rows.append(obs)
        rewards.append(r)
        if term or trunc:
            obs, _ = env.reset()
            rows.append(obs)
    return np.array(rows), np.array(rewards)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("action_mode,obs_mode", MODES)
def test_check_env(env_id: str, action_mode: str, obs_mode: str) -> None:
    """Gymnasium's own checker (spaces, reset/step types, seeding determinism, render)."""
    env = gym.make(env_id, action_mode=action_mode, obs_mode=obs_mode, frame_skip=5)
    check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory_bit_for_bit(env_id: str) -> None:
    """Two environments, the same seed and actions: every observation and reward equal
    (tolerance 0: the same C code on the same inputs); another seed differs (noise, target)."""
    actions = _actions(1, 300)
    a = gym.make(env_id, obs_mode="sensors", frame_skip=2)
    b = gym.make(env_id, obs_mode="sensors", frame_skip=2)
    obs_a, rew_a = _rollout(a, 11, actions)
    obs_b, rew_b = _rollout(b, 11, actions)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    obs_c, _ = _rollout(b, 12, actions)
    assert not np.array_equal(obs_a, obs_c)
    # reset(seed) again on a used environment gives the same start and the same flight
    obs_d, rew_d = _rollout(a, 11, actions)
    np.testing.assert_array_equal(obs_a, obs_d)
    np.testing.assert_array_equal(rew_a, rew_d)


@pytest.mark.parametrize("env_id,action_mode", [("quadsim/Hover-v0", "motors"),
                                                 ("quadsim/GustRejection-v0", "attitude")])
def test_vector_env_equals_single_envs(env_id: str, action_mode: str) -> None:
    """make_vec(vector_entry_point) of N = N single environments seeded seed+i, the same
    actions, bit for bit, through terminations and the same-step autoreset (large motor
    actions crash some vehicles early, and 9 s passes every episode time, so episodes end and
    restart inside the test)."""
    n, steps, seed = 4, 450, 5  # 9 s at 20 ms: every episode ends at least once
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1.0, 1.0, size=(steps, n, 4)).astype(np.float32)
    actions[:, :2] *= 0.05  # vehicles 0, 1 near hover, 2, 3 tumble
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        action_mode=action_mode, frame_skip=20)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, _ = venv.reset(seed=seed)
    vec_obs, vec_rew, vec_done = [obs], [], []
    for a in actions:
        obs, r, term, trunc, _ = venv.step(a)
        vec_obs.append(obs)
        vec_rew.append(r)
        vec_done.append(term | trunc)
    vec_obs, vec_rew = np.array(vec_obs), np.array(vec_rew)
    assert np.array(vec_done).any()  # the autoreset is exercised
    for i in range(n):
        env = gym.make(env_id, action_mode=action_mode, frame_skip=20)
        obs, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs, vec_obs[0, i])
        for k in range(steps):
            obs, r, term, trunc, _ = env.step(actions[k, i])
            assert r == vec_rew[k, i]
            if term or trunc:
                obs, _ = env.reset()
            np.testing.assert_array_equal(obs, vec_obs[k + 1, i])


def test_motor_actions_equal_the_compiled_run(tmp_path) -> None:
    """A recorded motor-command sequence through the environment = the same commands given to
    simulate() of the same system (written SSD, compiled) as timed actions, on every plant
    state, bit for bit: the environment adds nothing to the physics."""
    from quadsim.orchestrator.application.api import simulate
    from quadsim.orchestrator.application.systems import learning_system, write_system
    from quadsim.gym.tasks import COMMON_VALUES

    steps = 200
    actions = _actions(7, steps)
    env = gym.make("quadsim/Hover-v0", action_mode="motors", obs_mode="state")
    env.reset(seed=4)
    imu_seed = int(env.unwrapped.engine.fleet.get("imu.seed")[0])
    states = []
    for a in actions:
        obs, *_ = env.step(a)
        states.append(obs[:12])
    ssd = write_system(learning_system(), tmp_path)
    at = [(k * 1e-3, f"motor{i + 1}.omega_cmd", float(OMEGA_MID + OMEGA_HALF * float(a[i])))
          for k, a in enumerate(actions) for i in range(4)]
    run = simulate(ssd=ssd, compiled=True, stop_time=steps * 1e-3,
                   overrides={**COMMON_VALUES, "imu.seed": imu_seed}, actions=at)
    cols = ("x", "y", "z", "x_dot", "y_dot", "z_dot", "phi", "theta", "psi", "phi_dot",
            "theta_dot", "psi_dot")
    ref = np.array([[float(run[f"plant.{c}"][k + 1]) for c in cols] for k in range(steps)])
    assert (np.array(states)[-1] != 0.0).all()  # off the ground and moving in every state
    np.testing.assert_array_equal(np.array(states), ref)


@pytest.mark.integration  # quadsim in a subprocess
def test_motor_actions_equal_quadsim_run(tmp_path) -> None:
    """The same through the command line: the recorded motor commands as --at actions of
    `quadsim run --ssd <the environment's system> --compiled`, its CSV's plant states equal
    the environment's bit for bit (the CSV's 17 digits read back to the same doubles)."""
    import subprocess
    import sys

    import pandas as pd

    from quadsim.orchestrator.application.systems import learning_system, write_system
    from quadsim.gym.tasks import COMMON_VALUES

    steps = 150  # the rotors spin up from rest; the vehicle leaves the ground after ~60 ms
    actions = _actions(8, steps)
    env = gym.make("quadsim/Hover-v0", action_mode="motors", obs_mode="state")
    env.reset(seed=6)
    imu_seed = int(env.unwrapped.engine.fleet.get("imu.seed")[0])
    states = np.array([env.step(a)[0][:16] for a in actions])  # the plant, the rotor speeds
    assert (states[-1, :12] != 0.0).all()  # airborne and moving in every state
    ssd = write_system(learning_system(), tmp_path)
    sets = [f"{k}={str(v).lower()}" for k, v in {**COMMON_VALUES, "imu.seed": imu_seed}.items()]
    ats = [f"{k * 1e-3!r}:motor{i + 1}.omega_cmd={OMEGA_MID + OMEGA_HALF * float(a[i])!r}"
           for k, a in enumerate(actions) for i in range(4)]
    out = tmp_path / "run.csv"
    cmd = [sys.executable, "-m", "quadsim", "run", "--ssd", str(ssd), "--compiled",
           "--stop-time", repr(steps * 1e-3), "--output", str(out), "--no-plots", "--quiet",
           *[a for s in sets for a in ("--set", s)], *[a for x in ats for a in ("--at", x)]]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    run = pd.read_csv(out)
    cols = ("x", "y", "z", "x_dot", "y_dot", "z_dot", "phi", "theta", "psi", "phi_dot",
            "theta_dot", "psi_dot")
    names = [f"plant.{c}" for c in cols] + [f"motor{i}.omega" for i in range(1, 5)]
    np.testing.assert_array_equal(states, run[names].to_numpy()[1:steps + 1])


def test_render_rgb_array() -> None:
    """render_mode="rgb_array" draws an RGB picture (not blank) of the vehicle and its trail."""
    env = gym.make("quadsim/Hover-v0", render_mode="rgb_array", frame_skip=10)
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.full(4, 0.05, dtype=np.float32))
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.min() < 100 < img.max()  # lines drawn on a white background


def test_refusals() -> None:
    """Unknown modes and a frame_skip below 1 are refused by name."""
    with pytest.raises(ValueError, match="action_mode 'rotors'"):
        gym.make("quadsim/Hover-v0", action_mode="rotors")
    with pytest.raises(ValueError, match="obs_mode"):
        gym.make("quadsim/Hover-v0", obs_mode="camera")
    with pytest.raises(ValueError, match="frame_skip = 0"):
        gym.make("quadsim/Hover-v0", frame_skip=0)
