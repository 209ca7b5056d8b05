"""The TorchRL env wrappers: reset snapshots for exact resume, batched evaluation envs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from qdrl_torchrl.training.environments import ResetSnapshot, make_env, make_eval_env, make_gym_env
from qdrl_torchrl.training.evaluation import check_deterministic, evaluate

ACTIONS = [0, 0, 2, 0, 1, 0, 0, 2, 2, 0, 0, 0, 1, 0, 0]


def play(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a % env.action_space.n)
        out.append((obs.copy(), r, term, trunc))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("kind,gym_id", [("turtlebot", "qdrl_torchrl/TurtlebotDynamic-v0"),
                                         ("cartpole", "CartPole-v1")])
def test_reset_snapshot_replays_an_unseeded_reset_exactly(kind, gym_id):
    """A resumed run restores what the original's last reset drew (goal, obstacles, start)."""
    original = ResetSnapshot(make_gym_env(kind, gym_id, max_episode_steps=200))
    original.reset(seed=5)
    for _ in range(3):  # episodes move the obstacles and the RNG on
        play(original, ACTIONS)
        original.reset()
    obs, info = original.reset()
    snapshot = original.last_reset_snapshot
    expected = play(original, ACTIONS)

    resumed = ResetSnapshot(make_gym_env(kind, gym_id, max_episode_steps=200))
    resumed.restore_next_reset(snapshot)
    obs2, info2 = resumed.reset()
    np.testing.assert_array_equal(obs, obs2)
    got = play(resumed, ACTIONS)
    assert len(got) == len(expected)
    for (o1, r1, t1, u1), (o2, r2, t2, u2) in zip(expected, got):
        np.testing.assert_array_equal(o1, o2)
        assert (r1, t1, u1) == (r2, t2, u2)
    if kind == "turtlebot":
        np.testing.assert_array_equal(info["goal"], info2["goal"])
    original.close()
    resumed.close()


def _actor_for(gym_id):
    """An untrained greedy actor shaped, as in training, from the unbatched training env."""
    from qdrl_torchrl.models import make_qnet
    from qdrl_torchrl.training.components import make_actor

    torch.manual_seed(0)
    env = make_env("turtlebot", gym_id, max_episode_steps=200)
    n_features = env.observation_spec["observation"].shape[-1]
    qnet, _ = make_qnet("nn", n_features, env.action_spec.space.n, units=[16, 16])
    actor = make_actor(qnet, env.action_spec)
    env.close()
    return actor


def test_static_world_evaluation_is_deterministic_and_single_episode_equals_ten():
    single = make_eval_env("turtlebot", "qdrl_torchrl/Turtlebot3x3-v0", n_envs=1, max_episode_steps=60)
    actor = _actor_for("qdrl_torchrl/Turtlebot3x3-v0")
    assert check_deterministic(single, actor, max_steps=60, seed=0)
    one = evaluate(single, actor, n_episodes=10, max_steps=60, mode="single-deterministic", seed=0)
    batch = make_eval_env("turtlebot", "qdrl_torchrl/Turtlebot3x3-v0", n_envs=3, max_episode_steps=60)
    three = evaluate(batch, actor, n_episodes=3, max_steps=60, mode="batched", seed=0)
    assert three.episode_rewards == pytest.approx([one.reward_mean] * 3)
    assert one.reward_std == 0.0 and len(one.episode_rewards) == 10
    single.close()
    batch.close()


def test_batched_evaluation_counts_each_first_episode_once():
    env = make_eval_env("turtlebot", "qdrl_torchrl/TurtlebotDynamic-v0", n_envs=4, max_episode_steps=30)
    actor = _actor_for("qdrl_torchrl/TurtlebotDynamic-v0")
    result = evaluate(env, actor, n_episodes=4, max_steps=30, mode="batched", seed=1)
    assert len(result.episode_rewards) == 4
    assert 0 <= result.goals <= 4 and 1 <= result.length_mean <= 30
    # each return is a sum of per-step rewards in {+10, -1, +0.1, -0.2} over at most 30 steps
    assert all(-6.0 - 1e-4 <= r <= 13.0 for r in result.episode_rewards)
    again = evaluate(env, actor, n_episodes=4, max_steps=30, mode="batched", seed=1)
    assert again == result  # an evaluation depends on its seed only
    env.close()


def test_training_env_has_categorical_actions_and_episode_return():
    env = make_env("turtlebot", "qdrl_torchrl/Turtlebot3x3-v0", max_episode_steps=200)
    td = env.rollout(5)
    assert td["action"].dtype == torch.int64 and td["action"].shape == (5,)
    rewards = td["next", "reward"].squeeze(-1)
    torch.testing.assert_close(td["next", "episode_reward"].squeeze(-1), rewards.cumsum(0))
    env.close()


def test_closing_a_batched_eval_env_keeps_one_torch_thread(monkeypatch):
    import torchrl

    from qdrl_torchrl.training.environments import close_env

    # torchrl remembers the thread count it was imported with (2 on a 2-core machine when it is
    # imported before torch.set_num_threads(1), as in a training process) and restores up to it
    monkeypatch.setattr(torchrl, "_THREAD_POOL_INIT", 4)
    torch.set_num_threads(1)
    env = make_eval_env("cartpole", "CartPole-v1", n_envs=4, max_episode_steps=10)
    env.rollout(3)
    close_env(env)
    assert torch.get_num_threads() == 1
