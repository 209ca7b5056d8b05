"""Turtlebot navigation worlds on pybullet as gymnasium environments (``docs/PAPER.md`` section 1).

``import qdrl_torchrl`` registers the four ids of :data:`ENV_IDS` (``max_episode_steps=200``)::

    import gymnasium as gym
    import qdrl_torchrl

    env = gym.make("qdrl_torchrl/Turtlebot5x5-v0")
    obs, info = env.reset(seed=0)

Exports: :data:`WORLDS` (world name -> :class:`World` data), :class:`TurtlebotNavEnv`,
:data:`ENV_IDS` (world name -> gymnasium id), :func:`register_envs`.
"""

from __future__ import annotations

from qdrl_torchrl.envs.task import NavigationTask
from qdrl_torchrl.envs.worlds import WORLDS, Box, Cylinder, MovingCylinder, World, get_world

# The pybullet-backed names load on first use: `import qdrl_torchrl` stays light (and silent:
# pybullet prints a banner when imported), so bad command-line input fails fast with one line.
_LAZY = {"TurtlebotNavEnv": "qdrl_torchrl.envs.navigation", "PhysicsSettings": "qdrl_torchrl.envs.scene"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'qdrl_torchrl.envs' has no attribute {name!r}")

#: World name -> gymnasium id.
ENV_IDS: dict[str, str] = {
    "3x3": "qdrl_torchrl/Turtlebot3x3-v0",
    "4x4": "qdrl_torchrl/Turtlebot4x4-v0",
    "5x5": "qdrl_torchrl/Turtlebot5x5-v0",
    "dynamic": "qdrl_torchrl/TurtlebotDynamic-v0",
}

#: Actions per episode before truncation.
MAX_EPISODE_STEPS = 200


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` with gymnasium (idempotent: skips registered ids)."""
    import gymnasium

    for world, env_id in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="qdrl_torchrl.envs.navigation:TurtlebotNavEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs={"world": world},
        )


__all__ = [
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "WORLDS",
    "Box",
    "Cylinder",
    "MovingCylinder",
    "NavigationTask",
    "PhysicsSettings",
    "TurtlebotNavEnv",
    "World",
    "get_world",
    "register_envs",
]
