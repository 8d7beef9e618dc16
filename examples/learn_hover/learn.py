"""Learn a hover policy on ``quadsim/Hover-v0`` with an evolution strategy, and compare it with
the thesis's PI-D (docs/gym.md, "Learning to hover").

The policy is linear, on top of the thesis controller (the attitude action mode): from the
horizontal position error and velocity, the yaw error and the attitude it sets the roll and
pitch demands and the yaw-rate demand, ``a = clip(W f, -1, 1)`` (the altitude offset stays 0:
the thesis's altitude loop holds the height). With W = 0 the controller
gets the target altitude, level attitude and no yaw rate: that *is* the thesis's PI-D, which
holds altitude and attitude but has no horizontal position loop. The search (antithetic
Gaussian perturbations of W, rank-shaped returns, plain gradient steps) evaluates every
candidate of a generation in one vector environment: one Fleet, one C call a step.

    python examples/learn_hover/learn.py            # train (60 generations, about 40 s CPU here) and compare
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import quadsim.gym  # noqa: F401  (registers the environments)

FRAME_SKIP = 10  # 10 ms a decision (the controller and the physics still run at 1 ms)
N_FEATURES = 9
ENV_KW = {"action_mode": "attitude", "obs_mode": "state", "frame_skip": FRAME_SKIP}
#: which weights are searched: the altitude offset stays 0 (the thesis's altitude loop holds
#: the height), the roll, pitch and yaw-rate demands see the horizontal error, velocity, yaw
#: error and attitude (the vertical error and velocity are left out)
MASK = np.ones((4, N_FEATURES))
MASK[0, :] = 0.0
MASK[1:, 2] = MASK[1:, 5] = 0.0


def features(obs: np.ndarray) -> np.ndarray:
    """(n, 9): position error (m), velocity (m/s), yaw error (rad), roll and pitch (rad), from
    the "state" observation (position 0:3, velocity 3:6, attitude 6:9, ..., target 18:22)."""
    err = obs[:, 0:3] - obs[:, 18:21]
    yaw = (obs[:, 8] - obs[:, 21] + np.pi) % (2 * np.pi) - np.pi
    return np.column_stack([err, obs[:, 3:6], yaw, obs[:, 6:8]])


def returns(weights: np.ndarray, seeds: list[int], venv=None) -> np.ndarray:
    """The first episode's return of each policy ``weights[i]`` (4 x 9) from the start of
    ``seeds[i]`` (one vehicle each, all in one vector environment)."""
    n = len(weights)
    venv = venv or gym.make_vec("quadsim/Hover-v0", num_envs=n,
                                vectorization_mode="vector_entry_point", **ENV_KW)
    obs, _ = venv.reset(seed=seeds)
    total, alive = np.zeros(n), np.ones(n, dtype=bool)
    while alive.any():
        act = np.clip(np.einsum("nij,nj->ni", weights, features(obs)), -1.0, 1.0)
        obs, reward, term, trunc, _ = venv.step(act.astype(np.float32))
        total += np.where(alive, reward, 0.0)
        alive &= ~(term | trunc)
    return total


def train(iterations: int = 30, pairs: int = 16, sigma: float = 0.05, lr: float = 0.02,
          seed: int = 0, log=print) -> tuple[np.ndarray, list[float]]:
    """The evolution strategy from W = 0 (the thesis PI-D); (W, mean return a generation).
    Each generation flies 2*pairs candidates on the same 2*pairs episode seeds (common random
    numbers: both halves of a pair see the same start)."""
    rng = np.random.default_rng(seed)
    w = np.zeros((4, N_FEATURES))
    venv = gym.make_vec("quadsim/Hover-v0", num_envs=2 * pairs,
                        vectorization_mode="vector_entry_point", **ENV_KW)
    history = []
    for it in range(iterations):
        eps = rng.standard_normal((pairs, 4, N_FEATURES)) * MASK
        cands = np.concatenate([w + sigma * eps, w - sigma * eps])
        starts = [int(s) for s in rng.integers(2**31 - 1, size=pairs)] * 2
        ret = returns(cands, starts, venv)
        ranks = np.argsort(np.argsort(ret)) / (len(ret) - 1) - 0.5  # in [-0.5, 0.5]
        grad = np.einsum("p,pij->ij", ranks[:pairs] - ranks[pairs:], eps) / (pairs * sigma)
        w = w + lr * grad
        history.append(float(ret.mean()))
        log(f"generation {it + 1:2d}: mean return {ret.mean():.3f}, best {ret.max():.3f}")
    return w, history


def compare(w: np.ndarray, seeds: list[int]) -> dict[str, np.ndarray]:
    """Returns of the learned policy, the thesis PI-D (W = 0) and a random policy (uniform
    actions in attitude mode) on the same episode seeds."""
    n = len(seeds)
    learned = returns(np.repeat(w[None], n, axis=0), seeds)
    pid = returns(np.zeros((n, 4, N_FEATURES)), seeds)
    venv = gym.make_vec("quadsim/Hover-v0", num_envs=n,
                        vectorization_mode="vector_entry_point", **ENV_KW)
    venv.action_space.seed(0)
    venv.reset(seed=seeds)
    total, alive = np.zeros(n), np.ones(n, dtype=bool)
    while alive.any():
        _, reward, term, trunc, _ = venv.step(venv.action_space.sample())
        total += np.where(alive, reward, 0.0)
        alive &= ~(term | trunc)
    return {"learned": learned, "thesis PI-D": pid, "random": total}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--output", default="learned_hover.npy", help="the learned W (.npy)")
    args = parser.parse_args()
    t0 = time.process_time()
    w, _ = train(args.iterations)
    print(f"trained in {time.process_time() - t0:.1f} s CPU")
    np.save(args.output, w)
    scores = compare(w, list(range(1000, 1032)))
    for name, r in scores.items():
        print(f"{name:12s} mean return {r.mean():.3f} (of 5.5 at most) over 32 new starts")


if __name__ == "__main__":
    main()
