"""The environments of a run: the TorchRL training env, and the copies that evaluation steps."""

from __future__ import annotations

import copy
from dataclasses import dataclass

import gymnasium as gym
import torch
from torchrl.envs import GymWrapper, RewardSum, TransformedEnv

from qdrl_torchrl.envs import register_envs
from qdrl_torchrl.envs.gym_baselines import make_cartpole, make_frozenlake

ENV_KINDS = ("turtlebot", "frozenlake", "cartpole", "gym")


class ResetSnapshot(gym.Wrapper):
    """Remembers what the current episode depends on, so a checkpoint can replay it exactly.

    What a reset draws (dynamic world: the goal; CartPole: the start) comes from the env's
    ``np_random`` and, for the dynamic world, the moving obstacles' state, captured here just
    before every reset (``last_reset_snapshot``); the steps since then are the actions taken,
    recorded here too, on physics that is deterministic. ``episode_snapshot()`` is both: the
    episode in progress, at any step. ``restore_next_reset(snapshot)`` makes the next reset start
    from that snapshot and the steps after it take the recorded actions, whatever action they
    are given (``replaying`` counts those left), so a resumed run's env is bit-identical to the
    original's from the step the checkpoint was taken at, mid-episode or at an episode's end.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.last_reset_snapshot: dict | None = None
        self._seed: int | None = None  # the seed of the current episode's reset, if it had one
        self._actions: list[int] = []  # taken since the last reset
        self._replay: list[int] = []  # still to take after a restored reset
        self._pending: dict | None = None

    def _capture(self) -> dict:
        base = self.env.unwrapped
        extra = base.get_extra_state() if hasattr(base, "get_extra_state") else None
        return {"np_random": copy.deepcopy(base.np_random.bit_generator.state), "extra": extra}

    def episode_snapshot(self) -> dict:
        """The episode in progress: what its reset drew (or its seed), and the actions since."""
        reset = self.last_reset_snapshot or {"np_random": None, "extra": None}
        return {**reset, "seed": self._seed, "actions": list(self._actions)}

    @property
    def replaying(self) -> int:
        """Steps left that take a restored episode's recorded actions."""
        return len(self._replay)

    def restore_next_reset(self, snapshot: dict) -> None:
        self._pending = snapshot

    def reset(self, *, seed=None, options=None):
        self._actions, self._replay = [], []
        if self._pending is not None and seed is None:
            pending, self._pending = self._pending, None
            self._replay = [int(a) for a in pending.get("actions", ())]
            seed = pending.get("seed")  # an episode that began with a seeded reset replays from its seed
            if seed is None:
                base = self.env.unwrapped
                base.np_random.bit_generator.state = pending["np_random"]
                if pending["extra"] is not None:
                    base.set_extra_state(pending["extra"])
        self._seed = seed
        if seed is None:
            self.last_reset_snapshot = self._capture()
            return self.env.reset(options=options)
        self.last_reset_snapshot = None  # a seeded reset replays from its seed alone
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        if self._replay:
            action = self._replay.pop(0)
        self._actions.append(int(action))
        return self.env.step(action)


def world_options(world) -> dict:
    """The keyword arguments of a Turtlebot world that an ``EnvConfig`` sets: the reward's
    ``progress_margin`` and the released code's ``robot``, ``cylinders``, ``reset`` and
    ``physics`` (``auto``: None, the robot's own)."""
    return {"progress_margin": world.progress_margin, "robot": world.robot, "cylinders": world.cylinders,
            "reset": world.reset, "physics": None if world.physics == "auto" else world.physics}


def make_gym_env(kind: str, gym_id: str, *, max_episode_steps: int, render_mode: str | None = None,
                 **turtlebot) -> gym.Env:
    """Build one gymnasium env of the given kind (see ``conf/env/*.yaml``); ``turtlebot``: the
    Turtlebot worlds' keyword arguments (:func:`world_options`), unused by the other kinds."""
    if kind == "turtlebot":
        register_envs()  # the Turtlebot ids (done once on import of the package; a no-op here then)
        return gym.make(gym_id, max_episode_steps=max_episode_steps, render_mode=render_mode, **turtlebot)
    if kind == "frozenlake":
        return make_frozenlake(max_episode_steps, render_mode=render_mode)
    if kind == "cartpole":
        return make_cartpole(max_episode_steps, render_mode=render_mode)
    if kind == "gym":  # any registered id, with no keyword argument of this package
        return gym.make(gym_id, max_episode_steps=max_episode_steps,
                        **({} if render_mode is None else {"render_mode": render_mode}))
    raise ValueError(f"unknown env kind {kind!r}; expected one of {', '.join(ENV_KINDS)}")


def make_env(kind: str, gym_id: str, *, max_episode_steps: int, device: str = "cpu",
             **turtlebot) -> TransformedEnv:
    """The training env: the gymnasium env in TorchRL's GymWrapper, plus the episode return.

    Actions are categorical integers (0..n-1); ``("next", "episode_reward")`` carries the
    running return that the training loop logs when an episode ends. ``snapshot_wrapper(env)``
    is the env's :class:`ResetSnapshot`, kept from when it was built.
    """
    gym_env = make_gym_env(kind, gym_id, max_episode_steps=max_episode_steps, **turtlebot)
    snapshot = ResetSnapshot(gym_env)
    env = TransformedEnv(GymWrapper(snapshot, categorical_action_encoding=True, device=device),
                         RewardSum())
    env.reset_snapshot = snapshot
    return env


def snapshot_wrapper(env: TransformedEnv) -> ResetSnapshot:
    """The ``ResetSnapshot`` of a training env built by ``make_env``."""
    snapshot = getattr(env, "reset_snapshot", None)
    if not isinstance(snapshot, ResetSnapshot):
        raise TypeError(f"expected a training env built by make_env; got {type(env).__name__}")
    return snapshot


@dataclass
class EvalEnvs:
    """``n`` copies of one gymnasium env, stepped in lock-step by ``evaluation.run_episodes``.

    Plain gymnasium envs, without a TorchRL wrapper per copy: the copies are stepped one by one
    (each is its own pybullet world) and only the still-running ones, while the policy sees the
    running copies' observations as one batch on ``device``.
    """

    envs: list
    device: torch.device

    def close(self) -> None:
        for env in self.envs:
            env.close()


def make_eval_env(kind: str, gym_id: str, *, n_envs: int, max_episode_steps: int, device: str = "cpu",
                  **turtlebot) -> EvalEnvs:
    """``n_envs`` copies of the env for lock-step evaluation (one batched policy call per step)."""
    if not (isinstance(n_envs, int) and n_envs >= 1):
        raise ValueError(f"n_envs={n_envs!r} is not allowed; expected an integer >= 1")
    envs = [make_gym_env(kind, gym_id, max_episode_steps=max_episode_steps, **turtlebot) for _ in range(n_envs)]
    return EvalEnvs(envs, torch.device(device))
