"""The thesis quadcopter as Gymnasium environments on the compiled twins (docs/gym.md).

``import quadsim.gym`` registers ``quadsim/Hover-v0``, ``quadsim/Waypoints-v0`` and
``quadsim/GustRejection-v0`` (each with a vector entry point: one Fleet of N vehicles).
"""

from __future__ import annotations

try:
    import gymnasium as gym
except ImportError as exc:  # the gym extra is not installed
    raise ImportError("quadsim.gym needs Gymnasium, the gym extra: pip install \"quadsim[gym]\" "
                      "(in a checkout: pip install -e \".[gym]\")") from exc

from .envs import QuadsimEnv, QuadsimVectorEnv

__all__ = ["QuadsimEnv", "QuadsimVectorEnv", "ENV_IDS"]

ENV_IDS = {"quadsim/Hover-v0": "hover", "quadsim/Waypoints-v0": "waypoints",
           "quadsim/GustRejection-v0": "gust_rejection"}

for _id, _name in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=f"quadsim.gym.envs:{_name}",
                     vector_entry_point=f"quadsim.gym.envs:{_name}_vector")
