"""Greedy-policy evaluation (the paper's protocol: N episodes, mean total reward).

Where the environment is exactly deterministic (the static worlds and FrozenLake: fixed start
and goal, bit-exact resets) and the greedy policy is deterministic, all N episodes are the same
episode. We then simulate it once and report it N times (``mode = "single-deterministic"``);
``check_deterministic`` runs two episodes and confirms they are identical. Otherwise
(dynamic world: random goal; CartPole: random start) the N episodes run as one batch of N
environments in lock-step, each reset from a seed derived from the run seed and the iteration,
so an evaluation never depends on earlier ones and never touches the training env.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type

DETERMINISTIC_KINDS = ("frozenlake",)


@dataclass(frozen=True)
class EvalResult:
    reward_mean: float
    reward_std: float
    goals: float          # episodes that ended by reaching the goal (terminated, reward > 0)
    length_mean: float
    episode_rewards: tuple


def eval_mode(kind: str, world_is_static: bool) -> str:
    """``single-deterministic`` or ``batched``: see the module docstring."""
    if (kind == "turtlebot" and world_is_static) or kind in DETERMINISTIC_KINDS:
        return "single-deterministic"
    return "batched"


def eval_seed(run_seed: int, iteration: int) -> int:
    """Seed of the evaluation at ``iteration``: fixed by the run seed, independent of history."""
    return (int(run_seed) * 1_000_003 + int(iteration) * 7_919 + 17) % (2**31 - 1)


@torch.no_grad()
def run_episodes(env: EnvBase, actor, *, max_steps: int, seed: int):
    """Run one greedy episode in each of ``env``'s batch entries; return per-episode stats."""
    env.set_seed(seed)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = env.rollout(
            max_steps,
            actor,
            break_when_any_done=not env.batch_size,
            break_when_all_done=bool(env.batch_size),
        )
    last = rollout[..., -1]
    returns = last["next", "episode_reward"].reshape(-1)
    lengths = last["next", "step_count"].reshape(-1).to(torch.float64)
    reached = last["next", "terminated"].reshape(-1) & (last["next", "reward"].reshape(-1) > 0)
    actions = rollout["action"]
    return returns.to(torch.float64), lengths, reached, actions


def evaluate(env: EnvBase, actor, *, n_episodes: int, max_steps: int, mode: str, seed: int) -> EvalResult:
    """The paper's evaluation: mean and std of the greedy policy's total reward."""
    returns, lengths, reached, _ = run_episodes(env, actor, max_steps=max_steps, seed=seed)
    if mode == "single-deterministic":
        returns, lengths, reached = (t.expand(n_episodes) for t in (returns, lengths, reached))
    return EvalResult(
        reward_mean=float(returns.mean()),
        reward_std=float(returns.std(unbiased=False)),
        goals=float(reached.sum()),
        length_mean=float(lengths.mean()),
        episode_rewards=tuple(returns.tolist()),
    )


def check_deterministic(env: EnvBase, actor, *, max_steps: int, seed: int) -> bool:
    """True when two greedy episodes from two resets are identical (actions and returns)."""
    first = run_episodes(env, actor, max_steps=max_steps, seed=seed)
    second = run_episodes(env, actor, max_steps=max_steps, seed=seed + 1)
    return bool(torch.equal(first[0], second[0]) and torch.equal(first[3], second[3]))
