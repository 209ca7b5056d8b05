"""The released worlds (``qturtle`` of ``qdrl-turtlebot-env``) as gymnasium envs, for ``env=gym``.

Importing this module registers ``released_gym:Released3x3-v0``, ``...4x4-v0`` and ``...5x5-v0``
(``max_episode_steps=200``). Each wraps ``qturtle.make("DEFAULT_<world>_V0")`` unchanged: its
robot, physics, resets (the base moved back without resetting its velocity or the wheel joints)
and reward; only the API is gymnasium's:

======================  ================================================================
qturtle (gym 0.23 API)  this wrapper (gymnasium API)
======================  ================================================================
``reset()`` -> [pose]   ``reset(seed=None)`` -> ``(float32 [x, y, yaw], {})``; qturtle has no
                        seed: a seed only seeds the action space
``step(a)``             ``(obs, reward, terminated=done, truncated=False, {})``; truncation is
                        gymnasium's ``TimeLimit`` (200 actions)
======================  ================================================================

Needs ``gym==0.23.0`` (qturtle imports it) and the env clone on ``PYTHONPATH`` (README.md).
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
from gymnasium import spaces

WORLDS = ("3x3", "4x4", "5x5")


class ReleasedTurtlebot(gymnasium.Env):
    """``qturtle``'s default env of ``world`` (3x3, 4x4, 5x5) behind the gymnasium API."""

    metadata = {"render_modes": []}

    def __init__(self, world: str = "5x5"):
        if world not in WORLDS:
            raise ValueError(f"world: expected one of {', '.join(WORLDS)}; got {world!r}")
        import qturtle

        self._env = qturtle.make(f"DEFAULT_{world}_V0")
        size = float(world[0])
        self.observation_space = spaces.Box(np.array([0.0, 0.0, -math.pi], dtype=np.float32),
                                            np.array([size, size, math.pi], dtype=np.float32), dtype=np.float32)
        self.action_space = spaces.Discrete(self._env.action_space.n)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.action_space.seed(seed)
        state = self._env.reset()
        return np.asarray(state[0], dtype=np.float32), {}

    def step(self, action):
        state, reward, done, _ = self._env.step(int(action))
        return np.asarray(state[0], dtype=np.float32), float(reward), bool(done), False, {}

    def close(self):
        env, self._env = getattr(self, "_env", None), None
        if env is not None:
            env.close()


for _world in WORLDS:
    _id = f"Released{_world}-v0"
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=f"{__name__}:ReleasedTurtlebot", max_episode_steps=200,
                           kwargs={"world": _world})
