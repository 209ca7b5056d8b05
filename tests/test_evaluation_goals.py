"""What counts as a goal in ``eval/goals`` (``training.evaluation.episode_goal``): no training runs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from qdrl_torchrl.training.environments import EvalEnvs, make_eval_env
from qdrl_torchrl.training.evaluation import episode_goal, evaluate, run_episodes


class Pump:
    """Acrobot's energy pump: torque along the second joint's velocity swings it up in ~100 steps."""

    def __call__(self, td):
        td["action"] = torch.where(td["observation"][:, 5] > 0, 2, 0)
        return td


def test_acrobot_goals_are_its_terminations_not_its_truncations():
    """Acrobot-v1 rewards -1 every step, the swing-up too: a goal is an episode that terminated."""
    envs = make_eval_env("gym", "Acrobot-v1", n_envs=6, max_episode_steps=100)
    try:
        episodes = run_episodes(envs, Pump(), max_steps=100, seed=3)
        result = evaluate(envs, Pump(), n_episodes=6, max_steps=100, mode="batched", seed=3)
    finally:
        envs.close()
    assert bool((episodes.rewards[episodes.rewards != 0] == -1).all())  # no positive last reward to go by
    assert 0 < int(episodes.terminated.sum()) < 6  # some swung up, some were cut at 100 steps
    assert torch.equal(episodes.goals, episodes.terminated)
    assert not bool((episodes.goals & episodes.truncated & ~episodes.terminated).any())
    assert result.goals == float(episodes.terminated.sum())


class ReportsSuccess(gym.Wrapper):
    """Terminates every episode after 3 steps; ``info["is_success"]`` says whether it succeeded."""

    def __init__(self, success: bool):
        super().__init__(gym.make("CartPole-v1"))
        self.success, self.t = success, 0

    def reset(self, **kwargs):
        self.t = 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, _, truncated, info = self.env.step(action)
        self.t += 1
        done = self.t == 3
        return obs, reward, done, truncated, {**info, **({"is_success": self.success} if done else {})}


@pytest.mark.parametrize("success", [True, False])
def test_a_success_key_in_info_decides(success):
    class Left:
        def __call__(self, td):
            td["action"] = torch.zeros(td.batch_size, dtype=torch.int64)
            return td

    envs = EvalEnvs([ReportsSuccess(success) for _ in range(2)], torch.device("cpu"))
    episodes = run_episodes(envs, Left(), max_steps=10, seed=0)
    assert episodes.terminated.all() and list(episodes.lengths) == [3, 3]
    assert episodes.goals.tolist() == [success, success]


def test_the_rule_for_each_kind_of_env():
    plain = gym.make("Acrobot-v1")
    assert episode_goal(plain, {}, -1.0, True) and not episode_goal(plain, {}, -1.0, False)
    assert not episode_goal(plain, {"is_success": False}, 1.0, True)
    assert episode_goal(plain, {"success": np.bool_(True)}, -1.0, False)
    # the Turtlebot worlds: their own info["event"] (a collision terminates too)
    assert episode_goal(plain, {"goal": np.zeros(2), "event": "goal"}, 10.0, True)
    assert not episode_goal(plain, {"goal": np.zeros(2), "event": "collision"}, -1.0, True)
    # FrozenLake: a hole terminates with -0.2, the goal with +1
    from qdrl_torchrl.envs.gym_baselines import make_frozenlake

    lake = make_frozenlake()
    assert episode_goal(lake, {"prob": 1.0}, 1.0, True) and not episode_goal(lake, {"prob": 1.0}, -0.2, True)
