"""The paper's appendix baselines as gymnasium wrappers (FrozenLake-v1, CartPole-v1).

FrozenLake (4x4, not slippery) is re-encoded as in the paper's appendix:

====================  =====================================================
observation           4 floats: the state index as 4 binary digits (most
                      significant first), each times pi
reward                +1.0 on the goal, -0.2 on falling into a hole,
                      -0.01 for every other step
episode end           terminated on goal or hole; truncated after 80 steps
====================  =====================================================

CartPole-v1 is used unchanged (500 steps).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

FROZENLAKE_STEP_REWARD = -0.01
FROZENLAKE_HOLE_REWARD = -0.2
FROZENLAKE_GOAL_REWARD = 1.0


class BinaryFrozenLake(gym.Wrapper):
    """FrozenLake-v1 with binary-encoded states and the paper's shaped reward."""

    #: An episode reached the goal when it terminated with a positive reward (a hole terminates it
    #: too, with -0.2): ``training.evaluation.episode_goal``.
    goal_by_positive_reward = True

    def __init__(self, env: gym.Env):
        super().__init__(env)
        n_states = env.observation_space.n
        self.n_bits = max(1, math.ceil(math.log2(n_states)))
        self.observation_space = gym.spaces.Box(0.0, math.pi, (self.n_bits,), np.float32)

    def encode(self, state: int) -> np.ndarray:
        bits = [(int(state) >> k) & 1 for k in reversed(range(self.n_bits))]
        return np.asarray(bits, dtype=np.float32) * np.float32(math.pi)

    def reset(self, **kwargs):
        state, info = self.env.reset(**kwargs)
        return self.encode(state), info

    def step(self, action):
        state, reward, terminated, truncated, info = self.env.step(action)
        if terminated:
            reward = FROZENLAKE_GOAL_REWARD if reward > 0 else FROZENLAKE_HOLE_REWARD
        else:
            reward = FROZENLAKE_STEP_REWARD
        return self.encode(state), float(reward), terminated, truncated, info


def make_frozenlake(max_episode_steps: int = 80, render_mode: str | None = None) -> gym.Env:
    """FrozenLake-v1 (4x4, not slippery) as the paper's appendix uses it."""
    env = gym.make("FrozenLake-v1", is_slippery=False, max_episode_steps=max_episode_steps,
                   render_mode=render_mode)
    return BinaryFrozenLake(env)


def make_cartpole(max_episode_steps: int = 500, render_mode: str | None = None) -> gym.Env:
    """CartPole-v1 (500 steps), unchanged."""
    return gym.make("CartPole-v1", max_episode_steps=max_episode_steps, render_mode=render_mode)
