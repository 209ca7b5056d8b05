"""Greedy-policy evaluation (the paper's protocol: N episodes, mean total reward).

Where the environment is exactly deterministic (the static worlds and FrozenLake: fixed start
and goal, bit-exact resets) and the greedy policy is deterministic, all N episodes are the same
episode. We then simulate it once and report it N times (``mode = "single-deterministic"``);
``check_deterministic`` runs two episodes and confirms they are identical. Otherwise
(dynamic world: random goal; CartPole: random start) the N episodes run in lock-step
(``mode = "batched"``): at every step the observations of the episodes still running go through
the policy as one batch, each of those envs takes its action, and an episode that has ended is
neither stepped nor evaluated again. Episode ``i`` is seeded with ``episode_seeds(seed, N)[i]``,
``seed`` derived from the run seed and the iteration, so an evaluation never depends on earlier
ones and never touches the training env; each batched episode is the episode that env would play
alone from its seed. ``mode = "released"`` (``eval.mode=released``) is the released code's
evaluation: the N episodes one after another on one env, which persists between evaluations and
is seeded once, at the run's first evaluation (a world whose resets carry state over, such as
``env.reset=released``, starts each episode where the one before left it).

Returns are summed in float32, like the training env's ``episode_reward`` (TorchRL's reward
spec), so an evaluation's return and a training episode's return agree to the bit.

A *goal* (``eval/goals``, ``best_eval_goals``) is an episode that succeeded, decided from its last
step (:func:`episode_goal`): a success key the env reports in ``info`` (``is_success``, as
gymnasium-robotics does, or ``success``); this package's Turtlebot worlds report
``info["event"] == "goal"``; the FrozenLake baseline reaches the goal with a positive reward (a
hole also terminates it); any other env: the episode terminated (ended by its own condition, not
cut by the time limit), e.g. Acrobot-v1 swung up, MountainCar-v0 reached the flag. For an env whose
termination means failure (CartPole's pole falling), ``eval/goals`` counts those failures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs import ExplorationType, set_exploration_type

from qdrl_torchrl.training.environments import EvalEnvs

DETERMINISTIC_KINDS = ("frozenlake",)
EVAL_MODES = ("single-deterministic", "batched", "released")


@dataclass(frozen=True)
class EvalResult:
    reward_mean: float
    reward_std: float
    goals: float          # episodes that reached the goal (``episode_goal``)
    length_mean: float
    episode_rewards: tuple


@dataclass(frozen=True)
class Episodes:
    """What ``run_episodes`` played: ``n`` episodes of at most ``max_steps`` steps.

    ``actions`` (n, max_steps) int64, -1 after an episode's end; ``rewards`` (n, max_steps)
    float32, 0 after the end; ``returns`` (n,) float32; ``lengths`` (n,) int64;
    ``terminated`` and ``truncated`` (n,) bool, how each episode ended (both false: still
    running after ``max_steps``); ``goals`` (n,) bool, which reached the goal (:func:`episode_goal`).
    """

    actions: torch.Tensor
    rewards: torch.Tensor
    returns: torch.Tensor
    lengths: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    goals: torch.Tensor

    @property
    def reached(self) -> torch.Tensor:
        """Episodes that reached the goal (:func:`episode_goal`)."""
        return self.goals


SUCCESS_KEYS = ("is_success", "success")


def episode_goal(env, info: dict, reward: float, terminated: bool) -> bool:
    """Whether an episode whose last step gave ``info``, ``reward`` and ``terminated`` reached its goal
    (see the module docstring): a success key in ``info``; the Turtlebot worlds' ``info["event"]``;
    an env marked ``goal_by_positive_reward`` (the FrozenLake baseline): terminated with a positive
    reward; otherwise: terminated."""
    for key in SUCCESS_KEYS:
        if key in info:
            return bool(info[key])
    if "event" in info:  # the Turtlebot worlds: "goal", "collision" or ""
        return info["event"] == "goal"
    if getattr(env, "goal_by_positive_reward", False):
        return bool(terminated and reward > 0)
    return bool(terminated)


def eval_mode(kind: str, world_is_static: bool) -> str:
    """``single-deterministic`` or ``batched``: see the module docstring."""
    if (kind == "turtlebot" and world_is_static) or kind in DETERMINISTIC_KINDS:
        return "single-deterministic"
    return "batched"


def eval_seed(run_seed: int, iteration: int) -> int:
    """Seed of the evaluation at ``iteration``: fixed by the run seed, independent of history."""
    return (int(run_seed) * 1_000_003 + int(iteration) * 7_919 + 17) % (2**31 - 1)


def episode_seeds(seed: int, n: int) -> list[int]:
    """The seeds of an evaluation's ``n`` episodes: ``seed``, then each drawn from the one before.

    The chain by which TorchRL seeds the envs of a batched env (``SerialEnv.set_seed``): the
    next seed is 8 bytes of ``numpy.random.default_rng(previous)``, modulo 2**32 - 1.
    """
    seeds = [int(seed)]
    for _ in range(n - 1):
        seeds.append(int.from_bytes(np.random.default_rng(seeds[-1]).bytes(8), "big") % (2**32 - 1))
    return seeds


def eval_env_count(mode: str, n_episodes: int) -> int:
    """How many env copies an evaluation of ``mode`` steps: one, or one per episode (``batched``)."""
    return n_episodes if mode == "batched" else 1


def _actor_on(eval_envs: EvalEnvs, actor):
    """``act(running, obs)`` for :func:`play_episodes`: one batched greedy call."""
    obs_dtype = eval_envs.envs[0].observation_space.dtype

    def act(running: list[int], obs: list) -> list[int]:
        batch = torch.from_numpy(np.stack([obs[i] for i in running]).astype(obs_dtype, copy=False))
        td = TensorDict({"observation": batch.to(eval_envs.device)}, batch_size=[len(running)])
        return actor(td)["action"].tolist()

    return act


@torch.no_grad()
def run_episodes_in_turn(eval_envs: EvalEnvs, actor, *, n_episodes: int, max_steps: int, seed: int) -> Episodes:
    """The released evaluation: ``n_episodes`` greedy episodes one after another on the one env of
    ``eval_envs``, each from an unseeded reset; the env is seeded with ``seed`` at its first use."""
    env = eval_envs.envs[0]
    if not getattr(eval_envs, "seeded", False):
        env.reset(seed=seed)
        eval_envs.seeded = True
    act = _actor_on(eval_envs, actor)
    played = [play_episodes([env], [None], act, max_steps=max_steps) for _ in range(n_episodes)]
    return Episodes(*(torch.cat([getattr(e, f) for e in played]) for f in Episodes.__dataclass_fields__))


@torch.no_grad()
def run_episodes(eval_envs: EvalEnvs, actor, *, max_steps: int, seed: int) -> Episodes:
    """Play one greedy episode in each of ``eval_envs``, in lock-step; see the module docstring.

    Env ``i`` is reset with ``episode_seeds(seed, n)[i]``, then once more without a seed: its
    episode starts from what that second reset draws (the dynamic world's goal, CartPole's
    start), as an env seeded by TorchRL's ``set_seed`` and then rolled out would.
    """
    envs = eval_envs.envs
    return play_episodes(envs, episode_seeds(seed, len(envs)), _actor_on(eval_envs, actor), max_steps=max_steps)


def play_episodes(envs: list, seeds: list[int], act, *, max_steps: int) -> Episodes:
    """One greedy episode in each env, in lock-step: env ``i`` reset with ``seeds[i]`` and then
    once more without a seed (a seed None: the one unseeded reset); ``act(running, obs)`` gives the actions of the envs ``running``
    (indices) from every env's latest observation ``obs``."""
    n = len(envs)
    for env, episode_seed in zip(envs, seeds):
        if episode_seed is not None:
            env.reset(seed=episode_seed)
    obs = [env.reset()[0] for env in envs]
    actions = np.full((n, max_steps), -1, dtype=np.int64)
    rewards = np.zeros((n, max_steps), dtype=np.float32)
    returns = np.zeros(n, dtype=np.float32)
    lengths = np.zeros(n, dtype=np.int64)
    terminated = np.zeros(n, dtype=bool)
    truncated = np.zeros(n, dtype=bool)
    goals = np.zeros(n, dtype=bool)
    running = list(range(n))
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for t in range(max_steps):
            chosen = act(running, obs)
            still_running = []
            for i, action in zip(running, chosen):
                obs[i], reward, term, trunc, info = envs[i].step(action)
                actions[i, t] = action
                rewards[i, t] = reward
                returns[i] += rewards[i, t]
                lengths[i] = t + 1
                terminated[i], truncated[i] = term, trunc
                if term or trunc:
                    goals[i] = episode_goal(envs[i], info, rewards[i, t], term)
                else:
                    still_running.append(i)
            running = still_running
            if not running:
                break
    return Episodes(*(torch.from_numpy(a) for a in (actions, rewards, returns, lengths, terminated, truncated,
                                                    goals)))


def evaluate(eval_envs: EvalEnvs, actor, *, n_episodes: int, max_steps: int, mode: str,
             seed: int) -> EvalResult:
    """The paper's evaluation: mean and std of the greedy policy's total reward.

    ``batched`` plays ``n_episodes`` episodes, one per env of ``eval_envs`` (which must hold
    that many); ``single-deterministic`` plays one and reports it ``n_episodes`` times;
    ``released`` plays ``n_episodes`` one after another on one env (:func:`run_episodes_in_turn`).
    """
    if mode not in EVAL_MODES:
        raise ValueError(f"mode={mode!r} is not allowed; expected one of {', '.join(EVAL_MODES)}")
    n_envs = len(eval_envs.envs)
    expected = eval_env_count(mode, n_episodes)
    if n_envs != expected:
        raise ValueError(f"mode={mode!r} with n_episodes={n_episodes} plays {expected} env(s) at once; "
                         f"got eval_envs with {n_envs}")
    if mode == "released":
        return result_of(run_episodes_in_turn(eval_envs, actor, n_episodes=n_episodes, max_steps=max_steps, seed=seed),
                         n_episodes=n_episodes, mode=mode)
    return result_of(run_episodes(eval_envs, actor, max_steps=max_steps, seed=seed), n_episodes=n_episodes, mode=mode)


def result_of(episodes: Episodes, *, n_episodes: int, mode: str) -> EvalResult:
    """An evaluation's result from its episodes (``single-deterministic``: the one episode counts
    ``n_episodes`` times)."""
    returns = episodes.returns.to(torch.float64)
    lengths = episodes.lengths.to(torch.float64)
    reached = episodes.reached
    if mode == "single-deterministic":
        returns, lengths, reached = (t.expand(n_episodes) for t in (returns, lengths, reached))
    return EvalResult(
        reward_mean=float(returns.mean()),
        reward_std=float(returns.std(unbiased=False)),
        goals=float(reached.sum()),
        length_mean=float(lengths.mean()),
        episode_rewards=tuple(returns.tolist()),
    )


def check_deterministic(eval_envs: EvalEnvs, actor, *, max_steps: int, seed: int) -> bool:
    """True when two greedy episodes from two resets are identical (actions and returns)."""
    first = run_episodes(eval_envs, actor, max_steps=max_steps, seed=seed)
    second = run_episodes(eval_envs, actor, max_steps=max_steps, seed=seed + 1)
    return bool(torch.equal(first.returns, second.returns) and torch.equal(first.actions, second.actions))
