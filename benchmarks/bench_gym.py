"""quadsim.gym: environment steps per CPU-second, one environment and a vector environment.

``python benchmarks/bench_gym.py [--steps 5000] [--num-envs 1024] [--vector-steps 200]
[--repeat 3]``

Interleaved ``--repeat`` times (after a warm-up that compiles the twins), medians of CPU time
(user + sys of this process, ``resource.getrusage``) and wall time, every flight from a reset
with the same seed (the reset is not timed with the steps: it is a row of its own), 1 kHz
(frame_skip 1, the thesis's 1 ms):

1. one ``quadsim/Hover-v0`` environment, ``--steps`` steps of a constant action, in each
   action/observation mode - target >= 10,000 steps a CPU-second;
2. ``make_vec(..., num_envs=--num-envs, vectorization_mode="vector_entry_point")``,
   ``--vector-steps`` steps (motors, state) - target >= 300,000 environment-steps a
   CPU-second; beside it ``Fleet.step(1)`` of the same fleet alone (the C kernel's share);
3. the seeded reset of the vector environment (every vehicle's episode drawn, its IMU
   initialised again with its seed, the initial exchange): per vehicle, and spread over the
   steps of a Hover episode (an autoreset restarts a vehicle once an episode).

gym-pybullet-drones, the usual quadcopter environment of reinforcement learning, is not on
the package index this machine uses (``pip install gym-pybullet-drones``: "no matching
distribution"), so it is not measured side by side here (docs/gym.md).
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time

import gymnasium as gym
import numpy as np

import quadsim.gym  # noqa: F401

MODES = [("motors", "state"), ("motors", "sensors"), ("attitude", "state"),
         ("attitude", "sensors")]


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _timed(fn) -> tuple[float, float]:
    c, w = _cpu(), time.perf_counter()
    fn()
    return _cpu() - c, time.perf_counter() - w


# Each measurement is (set-up, timed part): the resets are set-up, measured as rows of their
# own, so a rate of steps is of steps (an autoreset inside the steps is counted in them).
def _single(env, steps: int):
    a = np.zeros(4, dtype=np.float32)

    def run() -> None:
        for _ in range(steps):
            env.step(a)
    return lambda: env.reset(seed=0), run


def _vector(venv, steps: int):
    a = np.zeros((venv.num_envs, 4), dtype=np.float32)

    def run() -> None:
        for _ in range(steps):
            venv.step(a)
    return lambda: venv.reset(seed=0), run


def _fleet_only(venv, steps: int):
    fleet = venv.unwrapped.engine.fleet

    def setup() -> None:
        venv.reset(seed=0)
        fleet.set([f"motor{i}.omega_cmd" for i in range(1, 5)],
                  np.full((venv.num_envs, 4), 2500.0))

    def run() -> None:
        for _ in range(steps):
            fleet.step(1)
    return setup, run


def _reset(venv):
    return lambda: None, lambda: venv.reset(seed=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--num-envs", type=int, default=1024)
    ap.add_argument("--vector-steps", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    singles = {m: gym.make("quadsim/Hover-v0", action_mode=m[0], obs_mode=m[1]).unwrapped
               for m in MODES}
    venv = gym.make_vec("quadsim/Hover-v0", num_envs=args.num_envs,
                        vectorization_mode="vector_entry_point", obs_mode="state")
    n = args.num_envs
    jobs = {**{f"one env, {a}/{o}": (_single(e, args.steps), args.steps)
               for (a, o), e in singles.items()},
            f"vector env of {n}, motors/state": (_vector(venv, args.vector_steps),
                                                 args.vector_steps * n),
            f"Fleet.step(1) alone, {n} vehicles": (_fleet_only(venv, args.vector_steps),
                                                   args.vector_steps * n),
            f"reset(seed) of the vector env of {n}": (_reset(venv), n)}
    for (setup, fn), _ in jobs.values():  # warm-up
        setup()
        fn()
    cpu: dict[str, list[float]] = {k: [] for k in jobs}
    wall: dict[str, list[float]] = {k: [] for k in jobs}
    for _ in range(args.repeat):
        for k, ((setup, fn), _) in jobs.items():
            setup()
            c, w = _timed(fn)
            cpu[k].append(c)
            wall[k].append(w)
    print("| measurement | env-steps (resets) | CPU s (median) | wall s (median) "
          "| per CPU-s |")
    print("|---|---|---|---|---|")
    rate = {}
    for k, (_, count) in jobs.items():
        c, w = statistics.median(cpu[k]), statistics.median(wall[k])
        rate[k] = count / c
        print(f"| {k} | {count} | {c:.3f} | {w:.3f} | {rate[k]:,.0f} |")
    one = min(v for k, v in rate.items() if k.startswith("one env"))
    vec = rate[f"vector env of {n}, motors/state"]
    reset_us = 1e6 / rate[f"reset(seed) of the vector env of {n}"]
    print(f"\nslowest single environment: {one:,.0f} steps/CPU-s (target >= 10,000: "
          f"{one / 1e4:.2f}x)")
    print(f"vector environment: {vec:,.0f} env-steps/CPU-s (target >= 300,000: "
          f"{vec / 3e5:.2f}x); per env-step {1e6 / vec:.2f} us, of which the fleet's step "
          f"{1e6 / rate[f'Fleet.step(1) alone, {n} vehicles']:.2f} us")
    print(f"a vehicle's reset: {reset_us:.1f} us, {reset_us / 5000:.3f} us an env-step over "
          "a Hover episode (5000 steps at 1 kHz)")

if __name__ == "__main__":
    main()
