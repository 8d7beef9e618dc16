"""The three tasks of :mod:`quadsim.gym`: what a vehicle is asked to do, what an episode
draws at its reset, and the fixed values of its system.

Every task starts the vehicle where the plant starts: at rest on the ground at the origin,
level, heading north (the plant has no start-position parameter). "A random start near the
target" is therefore drawn as a random target near the start.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Task", "TASKS", "circle_waypoints"]

#: values every environment sets on its system: the IMU's Gaussian noise on (seeded by the
#: episode), and the plant's ground-contact correction (a vehicle resting on the ground builds
#: up no downward velocity, so a policy's take-off does not depend on how long it waited)
COMMON_VALUES = {"imu.noise": True, "plant.limit_z_dot": True}
#: linear air drag, kg/s: without drag the wind moves nothing. 0.01 kg/s on the thesis's
#: as-wired mass (0.0290 kg) gives the time constant m/k = 2.9 s of the wind scenarios (0.1 kg/s
#: on the SI set's 0.284 kg: 2.84 s)
DRAG = 0.01
DRAG_VALUES = {"plant.Ax": DRAG, "plant.Ay": DRAG, "plant.Az": DRAG, "plant.drag_z_uses_Az": True,
               "wind.gust": True, "wind.gust_shape": 0, "wind.turbulence": True}
SEED_MAX = 2**31 - 1


@dataclass(frozen=True)
class Task:
    """One task: its name, episode length (s), whether it has the wind, and how it draws."""

    name: str
    episode_time: float
    wind: bool = False
    fixed: dict = field(default_factory=dict)

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, dict]:
        """(target x, y, z, yaw) and the episode's values (seeds, gusts) from ``rng``."""
        values = {"imu.seed": int(rng.integers(SEED_MAX))}
        if self.name == "hover":
            target = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5),
                               -1.0 + rng.uniform(-0.25, 0.25), rng.uniform(-0.5, 0.5)])
        else:
            target = np.array([0.0, 0.0, -1.0, 0.0])
        if self.wind:
            values["wind.seed"] = int(rng.integers(SEED_MAX))
            for axis, amp in (("x", 3.0), ("y", 3.0), ("z", 1.0)):
                values[f"wind.gust_amplitude_{axis}"] = float(rng.uniform(-amp, amp))
                values[f"wind.gust_start_{axis}"] = float(rng.uniform(1.5, 4.0))
                values[f"wind.gust_length_{axis}"] = float(rng.uniform(0.5, 2.0))
        return target, values


@functools.lru_cache(maxsize=1)
def circle_waypoints() -> np.ndarray:
    """The thesis's "Circle" flight as waypoints: the positions (x, y, z, m, NED) of the
    ``circle`` scenario (the thesis controller on the Circle profile, Fig 4.30) every 2 s
    from 4 s to 30 s: one lap of about 30 m across while climbing from 1.06 m to 1.6 m."""
    from quadsim.orchestrator.application.api import simulate

    run = simulate("circle", compiled=True, stop_time=30.0)
    times = np.asarray(run["time"])
    rows = [int(np.searchsorted(times, t - 1e-9)) for t in np.arange(4.0, 30.5, 2.0)]
    return np.array([[float(run[c][i]) for c in ("plant.x", "plant.y", "plant.z")]
                     for i in rows])


TASKS = {
    "hover": Task("hover", 5.0),
    "waypoints": Task("waypoints", 30.0),
    "gust": Task("gust", 8.0, wind=True, fixed=DRAG_VALUES),
}
