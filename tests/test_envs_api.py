"""Gymnasium / TorchRL interface of the Turtlebot worlds: ids, spaces, info, errors, determinism."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import qdrl_torchrl  # noqa: F401  (registers the ids)
from qdrl_torchrl.envs import ENV_IDS, WORLDS, TurtlebotNavEnv, register_envs

STATIC = ["3x3", "4x4", "5x5"]


@pytest.fixture(scope="module")
def envs():
    made = {w: gym.make(ENV_IDS[w]) for w in WORLDS}
    yield made
    for e in made.values():
        e.close()


def test_ids_registered_with_time_limit():
    assert set(ENV_IDS) == set(WORLDS) == {"3x3", "4x4", "5x5", "dynamic"}
    assert ENV_IDS["3x3"] == "qdrl_torchrl/Turtlebot3x3-v0"
    assert ENV_IDS["dynamic"] == "qdrl_torchrl/TurtlebotDynamic-v0"
    for env_id in ENV_IDS.values():
        assert gym.registry[env_id].max_episode_steps == 200


def test_register_is_idempotent():
    """Registering again re-registers nothing (the same specs, no new ids) and warns about nothing
    (gymnasium warns when an id is overridden)."""
    register_envs()
    before_ids = set(gym.registry)
    before = {env_id: gym.registry[env_id] for env_id in ENV_IDS.values()}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        register_envs()
        register_envs()
    assert [str(w.message) for w in caught] == []
    assert set(gym.registry) == before_ids
    assert all(gym.registry[env_id] is spec for env_id, spec in before.items())


def test_deterministic_worlds_are_the_ones_with_one_goal_and_nothing_moving():
    assert {w for w, world in WORLDS.items() if world.deterministic} == set(STATIC)
    moving_only = WORLDS["3x3"].__class__(name="m", size=(3.0, 3.0), start=(0.5, 0.5, 0.0),
                                          goals=((2.5, 2.5),), moving=WORLDS["dynamic"].moving[:1])
    assert not moving_only.deterministic


@pytest.mark.parametrize("world", list(WORLDS))
def test_spaces_and_info(envs, world):
    env = envs[world]
    assert env.action_space == gym.spaces.Discrete(3)
    space = env.observation_space
    assert isinstance(space, gym.spaces.Box) and space.dtype == np.float32
    assert space.shape == ((12,) if world == "dynamic" else (3,))
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and space.contains(obs)
    assert set(info) == {"goal", "event"} and info["event"] == ""
    assert info["goal"].dtype == np.float32 and info["goal"].shape == (2,)
    assert tuple(info["goal"]) in {tuple(map(np.float32, g)) for g in WORLDS[world].goals}
    obs, reward, terminated, truncated, info = env.step(1)
    assert space.contains(obs) and isinstance(reward, float)
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert set(info) == {"goal", "event"} and info["event"] in ("", "goal", "collision")
    assert info["goal"].dtype == np.float32 and info["goal"].shape == (2,)


def test_static_observation_is_pose(envs):
    obs, _ = envs["3x3"].reset(seed=0)
    np.testing.assert_allclose(obs, [0.5, 0.5, 0.0], atol=2e-3)


@pytest.mark.parametrize("world", list(WORLDS))
def test_check_env(world):
    env = gym.make(ENV_IDS[world], render_mode="rgb_array", render_width=64).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=False)
    env.close()


def test_kwargs_pass_through_make():
    env = gym.make(ENV_IDS["4x4"], progress_margin=0.0)
    assert env.unwrapped.task.progress_margin == 0.0
    assert env.unwrapped.world.name == "4x4"
    env.close()


def test_unknown_world():
    expected = r"unknown world 'foo'; expected one of 3x3, 4x4, 5x5, dynamic"
    with pytest.raises(ValueError, match=expected):
        TurtlebotNavEnv("foo")


@pytest.mark.parametrize("bad", [3, -1, 1.0, "0", None, np.array([0, 1]), True])
def test_bad_action(envs, bad):
    env = envs["3x3"].unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"invalid action .*expected one of 0 \(forward\), 1"):
        env.step(bad)


def test_numpy_and_0d_actions_accepted():
    """A numpy integer or a 0-d array steps exactly like the Python int of the same value."""
    plain, numpy_ = TurtlebotNavEnv("3x3"), TurtlebotNavEnv("3x3")
    plain.reset(seed=0), numpy_.reset(seed=0)
    for action, same in ((1, np.int64(1)), (2, np.array(2)), (0, np.array(0, dtype=np.int32))):
        a, b = plain.step(action), numpy_.step(same)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4] and a[4]["event"] == b[4]["event"]
    with pytest.raises((ValueError, TypeError)):
        numpy_.step(np.array([1, 2]))  # not one action
    plain.close(), numpy_.close()


def test_step_before_reset_and_after_end():
    env = TurtlebotNavEnv("3x3")
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        env.step(0)
    env.reset(seed=0)
    for _ in range(30):  # straight along y = 0.5 into the wall at x = 3
        _, _, terminated, _, info = env.step(0)
        if terminated:
            break
    assert info["event"] == "collision"
    with pytest.raises(RuntimeError, match=r"after the episode ended \(collision\)"):
        env.step(0)
    env.close()
    with pytest.raises(RuntimeError, match="closed"):
        env.reset()
    env.close()  # idempotent


@pytest.mark.parametrize("limit", [None, 37, 300])
def test_truncation_is_gymnasiums_time_limit_of_any_length(limit):
    env = gym.make(ENV_IDS["3x3"], **({} if limit is None else {"max_episode_steps": limit}))
    steps = 200 if limit is None else limit
    env.reset(seed=0)
    for t in range(1, steps + 1):
        _, _, terminated, truncated, info = env.step(2)  # turning in place never ends
        assert not terminated
        assert truncated == (t == steps), t
    assert info["event"] == ""
    env.close()


def test_the_env_itself_never_truncates():
    env = TurtlebotNavEnv("3x3")
    env.reset(seed=0)
    assert not any(env.step(2)[3] for _ in range(250))
    env.close()


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [obs.tobytes(), info["goal"].tobytes()]
    for a in actions:
        obs, r, te, tr, info = env.step(int(a))
        out += [obs.tobytes(), repr(r), te, tr, info["event"]]
        if te or tr:
            break
    return out


@pytest.mark.parametrize("world", list(WORLDS))
def test_seeded_reset_is_exact_after_other_episodes(world):
    rng = np.random.default_rng(3)
    actions = rng.choice(3, size=120, p=[0.6, 0.2, 0.2])
    fresh = gym.make(ENV_IDS[world])
    reference = _rollout(fresh, 11, actions)
    fresh.close()
    env = gym.make(ENV_IDS[world])
    for kind in ("turn", "forward", "random"):  # end near the start, in a wall, anywhere
        env.reset()
        for _ in range(200):
            a = {"turn": 2, "forward": 0}.get(kind, int(rng.integers(3)))
            _, _, te, tr, _ = env.step(a)
            if te or tr:
                break
        assert _rollout(env, 11, actions) == reference
    env.close()


def test_dynamic_goal_draw_uses_np_random():
    env = TurtlebotNavEnv("dynamic")
    goals = [tuple(env.reset(seed=s)[1]["goal"]) for s in range(40)]
    assert set(goals) == {tuple(map(np.float32, g)) for g in WORLDS["dynamic"].goals}
    again = [tuple(env.reset(seed=s)[1]["goal"]) for s in range(40)]
    assert goals == again
    np.random.seed(0)  # global RNGs are not used
    import random

    random.seed(0)
    assert tuple(env.reset(seed=5)[1]["goal"]) == goals[5]
    env.close()


def test_goal_option():
    env = TurtlebotNavEnv("dynamic")
    _, info = env.reset(seed=0, options={"goal": 2})
    assert tuple(info["goal"]) == (0.5, 11.5)
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"goal": 7})
    env.close()


def test_pickle_rebuilds_a_working_env():
    env = TurtlebotNavEnv("5x5", progress_margin=0.05)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.client_id != env.client_id
    assert clone.task.progress_margin == 0.05
    a, _ = env.reset(seed=0)
    b, _ = clone.reset(seed=0)
    assert a.tobytes() == b.tobytes()
    assert env.step(0)[0].tobytes() == clone.step(0)[0].tobytes()
    env.close()
    clone.close()


def test_own_client_and_close():
    import pybullet as p

    a, b = TurtlebotNavEnv("3x3"), TurtlebotNavEnv("3x3")
    assert a.client_id != b.client_id
    cid = a.client_id
    a.close()
    assert not p.isConnected(physicsClientId=cid)
    assert b.reset(seed=0)[0].shape == (3,)
    del a
    b.close()


@pytest.mark.parametrize("world", ["3x3", "dynamic"])
def test_render_rgb_array(world):
    env = gym.make(ENV_IDS[world], render_mode="rgb_array", render_width=120)
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[1] == 120 and img.shape[2] == 3
    assert img.std() > 5  # not blank: walls, obstacles, goal, robot are drawn
    env.close()
    assert TurtlebotNavEnv("3x3").render() is None


def test_render_cli(tmp_path, capsys):
    from qdrl_torchrl.envs.render import main

    out = tmp_path / "w.png"
    main(["env=3x3", f"out={out}", "actions=0,0,2", "width=96"])
    assert out.stat().st_size > 1000
    for args, message in ((["env=foo", f"out={out}"], "invalid choice: 'foo'"),
                          (["env=3x3", f"out={out}", "actions=0,5"], "got 5"),
                          (["env=3x3", f"out={out}", "seed=-1"], "expected an integer in 0..4294967295; got -1")):
        capsys.readouterr()
        with pytest.raises(SystemExit) as exit_:
            main(args)
        assert exit_.value.code == 2 and message in capsys.readouterr().err


def test_torchrl_gymenv_rollout():
    from torchrl.envs import GymEnv

    env = GymEnv(ENV_IDS["3x3"])
    env.set_seed(0)
    # random actions may crash into a wall before step 5: keep going through the reset
    td = env.rollout(5, break_when_any_done=False)
    assert td["next", "observation"].shape == (5, 3)
    assert td["next", "reward"].shape == (5, 1)
    env.close()


def test_torchrl_parallel_env():
    from functools import partial

    from torchrl.envs import GymEnv, ParallelEnv

    # Worker processes must import qdrl_torchrl to have the ids registered: the "module:id"
    # form of gymnasium.make does that (so does a factory that imports qdrl_torchrl).
    env = ParallelEnv(2, partial(GymEnv, "qdrl_torchrl:qdrl_torchrl/TurtlebotDynamic-v0"))
    try:
        td = env.rollout(4)
        assert td["next", "observation"].shape == (2, 4, 12)
    finally:
        env.close()


def test_training_env_ends_episodes_at_the_configured_length():
    import torch

    from qdrl_torchrl.training.environments import make_env

    env = make_env("turtlebot", ENV_IDS["3x3"], max_episode_steps=300)
    env.set_seed(0)
    turn = lambda td: td.set("action", torch.tensor(2))  # noqa: E731  (turning in place never ends)
    rollout = env.rollout(400, turn, break_when_any_done=True)
    assert rollout.shape[0] == 300
    assert bool(rollout[-1]["next", "truncated"]) and not bool(rollout[-1]["next", "terminated"])
    env.close()
