"""The side-by-side figure of docs/gym.md: the learned hover policy and the thesis PI-D flying
the same episode of ``quadsim/Hover-v0`` (the same seed: the same target and sensor noise).

    python examples/learn_hover/figure.py --weights learned_hover.npy --output hover.png
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

from learn import ENV_KW, features


def fly(w: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(time s, rows of x, y, z, yaw, position error) of one episode under policy ``w``."""
    env = gym.make("quadsim/Hover-v0", **ENV_KW)
    obs, info = env.reset(seed=seed)
    target = info["target"]
    rows, times = [], []
    done = False
    while not done:
        act = np.clip(w @ features(obs[None])[0], -1.0, 1.0).astype(np.float32)
        obs, _, term, trunc, info = env.step(act)
        times.append(info["time"])
        rows.append([*obs[0:3], obs[8], info["position_error"]])
        done = term or trunc
    return np.array(times), np.array(rows), target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default="learned_hover.npy")
    parser.add_argument("--output", default="hover.png")
    parser.add_argument("--seed", type=int, default=1003)
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.load(args.weights)
    fig, axes = plt.subplots(1, 4, figsize=(12, 3.0))
    for name, policy, style in (("learned (ES)", w, "-"),
                                ("thesis PI-D", np.zeros_like(w), "--")):
        t, r, target = fly(policy, args.seed)
        for ax, col, label, sign in ((axes[0], 0, "north x (m)", 1), (axes[1], 1, "east y (m)", 1),
                                     (axes[2], 2, "altitude -z (m)", -1),
                                     (axes[3], 4, "distance to target (m)", 1)):
            ax.plot(t, sign * r[:, col], style, label=name)
            ax.set_ylabel(label)
            ax.set_xlabel("time (s)")
    for ax, col, sign in ((axes[0], 0, 1), (axes[1], 1, 1), (axes[2], 2, -1)):
        ax.axhline(sign * target[col], color="grey", lw=0.8, label="target")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"quadsim/Hover-v0, seed {args.seed}: learned linear policy vs the thesis PI-D")
    fig.tight_layout()
    fig.savefig(args.output, dpi=80)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
