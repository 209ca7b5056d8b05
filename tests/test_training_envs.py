"""The run's envs: reset snapshots for exact resume; lock-step evaluation against single episodes and TorchRL."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.envs import (Compose, ExplorationType, GymWrapper, RewardSum, SerialEnv, StepCounter,
                          TransformedEnv, set_exploration_type)

from qdrl_torchrl.training.environments import (ResetSnapshot, make_env, make_eval_env, make_gym_env,
                                                snapshot_wrapper)
from qdrl_torchrl.training.evaluation import check_deterministic, episode_seeds, evaluate, run_episodes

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


def _varied_actor(n_actions):
    """A deterministic policy whose action changes with small changes of the observation.

    An untrained network picks the same action almost everywhere; this one turns, drives and
    collides, so episodes of different seeds differ and end at different steps.
    """
    def pick(observation):
        return (observation * 1000).sum(-1).long() % n_actions

    return TensorDictModule(pick, in_keys=["observation"], out_keys=["action"])


def _play_alone(kind, gym_id, actor, *, seed, max_steps):
    """One greedy episode in a fresh env of its own, one observation at a time."""
    env = make_gym_env(kind, gym_id, max_episode_steps=max_steps)
    env.reset(seed=seed)
    obs, _ = env.reset()
    actions, rewards, end = [], [], (False, False)
    for _ in range(max_steps):
        td = TensorDict({"observation": torch.as_tensor(obs).unsqueeze(0)}, batch_size=[1])
        action = int(actor(td)["action"][0])
        obs, reward, terminated, truncated, _ = env.step(action)
        actions.append(action)
        rewards.append(np.float32(reward))
        end = (terminated, truncated)
        if terminated or truncated:
            break
    env.close()
    return actions, rewards, end


@pytest.mark.parametrize("kind,gym_id,n,max_steps", [
    ("turtlebot", "qdrl_torchrl/TurtlebotDynamic-v0", 5, 200),
    ("cartpole", "CartPole-v1", 6, 500),
])
def test_each_batched_episode_equals_the_same_episode_played_alone(kind, gym_id, n, max_steps):
    actor = _varied_actor(3 if kind == "turtlebot" else 2)
    eval_envs = make_eval_env(kind, gym_id, n_envs=n, max_episode_steps=max_steps)
    episodes = run_episodes(eval_envs, actor, max_steps=max_steps, seed=11)
    result = evaluate(eval_envs, actor, n_episodes=n, max_steps=max_steps, mode="batched", seed=11)
    eval_envs.close()
    goals = 0
    for i, episode_seed in enumerate(episode_seeds(11, n)):
        actions, rewards, (terminated, truncated) = _play_alone(kind, gym_id, actor, seed=episode_seed,
                                                                 max_steps=max_steps)
        length = len(actions)
        assert episodes.lengths[i] == length
        assert episodes.actions[i, :length].tolist() == actions
        assert (episodes.actions[i, length:] == -1).all()  # nothing played after the end
        np.testing.assert_array_equal(episodes.rewards[i, :length].numpy(), np.array(rewards))
        assert (bool(episodes.terminated[i]), bool(episodes.truncated[i])) == (terminated, truncated)
        expected_return = np.float32(0)
        for r in rewards:
            expected_return += r
        assert result.episode_rewards[i] == float(expected_return)
        goals += terminated and rewards[-1] > 0
    assert result.goals == goals
    assert result.length_mean == pytest.approx(float(episodes.lengths.double().mean()))
    # the case is worth testing: episodes differ and end at different steps, before the limit
    assert len(set(episodes.lengths.tolist())) > 1 and (episodes.lengths < max_steps).any()
    assert len(set(result.episode_rewards)) > 1


@pytest.mark.parametrize("kind,gym_id,n,max_steps", [
    ("turtlebot", "qdrl_torchrl/TurtlebotDynamic-v0", 4, 120),
    ("cartpole", "CartPole-v1", 8, 500),
])
def test_evaluation_equals_a_torchrl_batched_rollout(kind, gym_id, n, max_steps):
    """The reference: TorchRL's SerialEnv seeded with the same seed, rolled out to all done."""
    actor = _varied_actor(3 if kind == "turtlebot" else 2)
    reference_env = TransformedEnv(
        SerialEnv(n, lambda: GymWrapper(make_gym_env(kind, gym_id, max_episode_steps=max_steps),
                                        categorical_action_encoding=True)),
        Compose(RewardSum(), StepCounter()))
    reference_env.set_seed(5)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = reference_env.rollout(max_steps, actor, break_when_any_done=False,
                                        break_when_all_done=True)
    reference_env.close()
    last = rollout[..., -1]["next"]
    eval_envs = make_eval_env(kind, gym_id, n_envs=n, max_episode_steps=max_steps)
    result = evaluate(eval_envs, actor, n_episodes=n, max_steps=max_steps, mode="batched", seed=5)
    eval_envs.close()
    assert result.episode_rewards == tuple(last["episode_reward"].reshape(-1).double().tolist())
    assert result.length_mean == float(last["step_count"].double().mean())
    assert result.goals == float((last["terminated"] & (last["reward"] > 0)).sum())


def test_static_world_evaluation_is_deterministic_and_one_episode_stands_for_ten():
    actor = _varied_actor(3)
    single = make_eval_env("turtlebot", "qdrl_torchrl/Turtlebot3x3-v0", n_envs=1, max_episode_steps=60)
    assert check_deterministic(single, actor, max_steps=60, seed=0)
    one = evaluate(single, actor, n_episodes=10, max_steps=60, mode="single-deterministic", seed=0)
    single.close()
    batch = make_eval_env("turtlebot", "qdrl_torchrl/Turtlebot3x3-v0", n_envs=10, max_episode_steps=60)
    ten = evaluate(batch, actor, n_episodes=10, max_steps=60, mode="batched", seed=0)
    batch.close()
    assert ten == one
    assert one.length_mean > 1  # a real episode, not one that ends at once


def test_the_determinism_check_catches_a_random_world():
    actor = _varied_actor(3)
    eval_envs = make_eval_env("turtlebot", "qdrl_torchrl/TurtlebotDynamic-v0", n_envs=1,
                              max_episode_steps=60)
    # evaluation seeds 1 and 2 draw different goals (0 and 1 happen to draw the same one)
    assert not check_deterministic(eval_envs, actor, max_steps=60, seed=1)
    eval_envs.close()


def test_an_evaluation_depends_on_its_seed_only():
    actor = _varied_actor(3)
    eval_envs = make_eval_env("turtlebot", "qdrl_torchrl/TurtlebotDynamic-v0", n_envs=3,
                              max_episode_steps=40)
    first = evaluate(eval_envs, actor, n_episodes=3, max_steps=40, mode="batched", seed=1)
    other = evaluate(eval_envs, actor, n_episodes=3, max_steps=40, mode="batched", seed=2)
    again = evaluate(eval_envs, actor, n_episodes=3, max_steps=40, mode="batched", seed=1)
    eval_envs.close()
    assert again == first and other != first


def test_episode_seeds_follow_torchrls_seed_chain():
    from torchrl._utils import seed_generator

    seeds = episode_seeds(123, 4)
    assert seeds[0] == 123
    assert seeds[1:] == [seed_generator(s) for s in seeds[:-1]]


def test_evaluate_rejects_a_wrong_number_of_envs_or_mode():
    eval_envs = make_eval_env("cartpole", "CartPole-v1", n_envs=3, max_episode_steps=10)
    with pytest.raises(ValueError, match="got eval_envs with 3"):
        evaluate(eval_envs, _varied_actor(2), n_episodes=10, max_steps=10, mode="batched", seed=0)
    with pytest.raises(ValueError, match="mode='greedy' is not allowed; expected one of single-deterministic"):
        evaluate(eval_envs, _varied_actor(2), n_episodes=3, max_steps=10, mode="greedy", seed=0)
    eval_envs.close()


def test_training_env_has_categorical_actions_and_episode_return():
    env = make_env("turtlebot", "qdrl_torchrl/Turtlebot3x3-v0", max_episode_steps=200)
    env.set_seed(0)
    torch.manual_seed(0)  # the random actions: 5 steps without a collision, whatever ran before
    td = env.rollout(5)
    assert td["action"].dtype == torch.int64 and td["action"].shape == (5,)
    rewards = td["next", "reward"].squeeze(-1)
    torch.testing.assert_close(td["next", "episode_reward"].squeeze(-1), rewards.cumsum(0))
    env.close()


def test_snapshot_wrapper_is_the_one_the_training_env_resets():
    env = make_env("cartpole", "CartPole-v1", max_episode_steps=50)
    snapshot = snapshot_wrapper(env)
    env.reset()
    assert snapshot.last_reset_snapshot is not None  # the unseeded reset went through it
    with pytest.raises(TypeError, match="expected a training env built by make_env"):
        snapshot_wrapper(TransformedEnv(env.base_env, RewardSum()))
    env.close()
