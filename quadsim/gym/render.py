"""The ``rgb_array`` picture of an environment: top and side views of the vehicle, its trail
and its target (matplotlib's Agg canvas, no display; imported on the first render)."""

from __future__ import annotations

import numpy as np

__all__ = ["draw"]

ARM = 0.23  # m, drawn arm length (the thesis's l)


def draw(trail: np.ndarray, target: np.ndarray, attitude: np.ndarray, t: float) -> np.ndarray:
    """An (H, W, 3) uint8 image: x-y from above and x-altitude from the side (m)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.2), dpi=80)
    canvas = FigureCanvasAgg(fig)
    top, side = fig.subplots(1, 2)
    pos = trail[-1]
    psi = attitude[2]
    for ax, (i, j, sign, ylabel) in ((top, (1, 0, 1.0, "north x (m)")),
                                     (side, (0, 2, -1.0, "altitude -z (m)"))):
        ax.plot(trail[:, i], sign * trail[:, j], color="tab:blue", lw=1)
        ax.plot(target[i], sign * target[j], "x", color="tab:red", ms=8)
        ax.plot(pos[i], sign * pos[j], "o", color="k", ms=4)
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal", adjustable="datalim")
    for k in range(4):  # the X frame's arms, seen from above
        a = psi + np.pi / 4 + k * np.pi / 2
        top.plot([pos[1], pos[1] + ARM * np.sin(a)], [pos[0], pos[0] + ARM * np.cos(a)],
                 color="k", lw=2)
    top.set_xlabel("east y (m)")
    side.set_xlabel("north x (m)")
    fig.suptitle(f"t = {t:.2f} s")
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
