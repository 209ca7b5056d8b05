"""Seeds in lockstep, stacked: K double-DQN agents of one config, differing only by seed, in one
process, as the members of ``loop.run_loop`` (:class:`Stacked`, one method per step of the loop).
Configs a stack does not take (:func:`stacks`) are trained as single runs side by side instead
(``single.SingleRuns``).

Every member is the single run of its seed, computed side by side:

==================  ==============================================================================
part                how the K members share it
==================  ==============================================================================
env                 :class:`MemberEnvs`: one TorchRL env of batch ``[K]``, member ``k`` its own
                    gymnasium env (own pybullet client), seeded with its seed; one ``Collector``
Q-network           the members' parameters stacked on a leading axis (``StackedMLP``,
                    ``StackedReuploadingPQC``, ``StackedNoisyPQC``): one batched call acts,
                    learns and evaluates for all
random streams      member ``k`` draws its warm-up actions, exploration and replay indices from its
                    own ``torch.Generator``, started where the single run's global generator is
                    after building its network: the same numbers as its single run
replay              :class:`MemberReplay`: one storage with a member axis, ``[K, capacity]``,
                    sampled with each member's generator (the single run's ``RandomSampler`` draw)
loss                ``DQNLoss(double_dqn=True, reduction="none")``'s operations on plain tensors
                    (:func:`stacked_double_dqn_loss`, equal to the bit); the loss minimised is the sum
                    over members of each member's mean loss, so member ``k``'s gradient is its
                    single run's; Adam over the stacked parameters is elementwise (K Adams)
target, epsilon     one ``HardUpdate`` and one schedule: every member is at the same iteration
evaluation          members x episodes in one batched greedy rollout (:func:`evaluate_members`)
run directories     member ``k`` writes the standard run directory of its seed (config, meta.json
                    naming its group, CSVs, checkpoint, summary.json)
==================  ==============================================================================

The only difference from K single runs is the rounding of batched kernels. A solved member stops
learning and writes its summary at once; the group ends when every member is done. Checkpoints
are taken for all members at one iteration (mid-episode: the env snapshot replays the episode's
actions) and committed as one state (``group_checkpoint``: a kill while they are written leaves
every member at the old iteration or every member at the new one), so a stopped group resumes
bit-identical to one that was not stopped.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from torchrl.objectives.utils import distance_loss

from qdrl_torchrl.models import make_qnet
from qdrl_torchrl.models.noise import NoisyPQC, StackedNoisyPQC
from qdrl_torchrl.models.stacked import StackedReuploadingPQC
from qdrl_torchrl.models.stacked_mlp import StackedMLP
from qdrl_torchrl.models.value_module import QuantumValueModule
from qdrl_torchrl.plan import RunPlan
from qdrl_torchrl.training import checkpoint as ckpt
from qdrl_torchrl.training import group_checkpoint
from qdrl_torchrl.training.components import (LOSS_FUNCTIONS, boundary_entry, make_actor, make_collector, make_loggers, make_loss,
                                              make_optimizer, make_target_updater, masked_mean, with_validity)
from qdrl_torchrl.training.environments import ResetSnapshot, make_eval_env, make_gym_env, world_options
from qdrl_torchrl.training.evaluation import (EvalResult, Episodes, episode_seeds, eval_env_count, eval_seed,
                                              play_episodes, result_of)
from qdrl_torchrl.rundir import RunDir, ScalarLogger, add_to_meta, record_resume, truncate_scalars
from qdrl_torchrl.training.single import (Clock, LoopState, ProgressLines, log_window, optimizer_step, record_eval,
                                          seed_everything, summary_of)
from qdrl_torchrl.training.schedule import epsilon_at
from qdrl_torchrl.training.signals import Interrupted, StopRequest

__all__ = ["MemberEnvs", "MemberReplay", "MemberPolicy", "Group", "Stacked", "evaluate_members", "stacks"]


# --------------------------------------------------------------------------------------- the env


class MemberEnvs(EnvBase):
    """K gymnasium envs, one per member, as one TorchRL env of batch size ``[K]``.

    Its tensordicts are those of the single run's env (``GymWrapper`` + ``RewardSum``) stacked:
    ``observation [K, F]`` (float32), ``action [K]`` (categorical), ``reward``, ``done``,
    ``terminated``, ``truncated`` and ``episode_reward`` ``[K, 1]`` (the running return, summed
    in float32 as ``RewardSum`` does). A partial reset (``"_reset"``) resets only the members it
    names. Member ``k`` is wrapped in a :class:`ResetSnapshot`, so a checkpoint can record its
    episode in progress and :meth:`restore` can replay it.
    """

    def __init__(self, gym_envs: list, device: str = "cpu"):
        n = len(gym_envs)
        super().__init__(device=device, batch_size=[n])
        self.members = [env if isinstance(env, ResetSnapshot) else ResetSnapshot(env) for env in gym_envs]
        space = self.members[0].observation_space
        n_features = int(space.shape[-1])
        self.observation_spec = Composite(
            observation=Bounded(low=torch.as_tensor(space.low).expand(n, n_features),
                                high=torch.as_tensor(space.high).expand(n, n_features),
                                shape=(n, n_features), dtype=torch.float32, device=device),
            episode_reward=Unbounded(shape=(n, 1), dtype=torch.float32, device=device),
            shape=(n,), device=device)
        self.action_spec = Categorical(int(self.members[0].action_space.n), shape=(n,), device=device)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32, device=device)
        self.done_spec = Composite(
            {key: Categorical(2, shape=(n, 1), dtype=torch.bool, device=device)
             for key in ("done", "terminated", "truncated")}, shape=(n,), device=device)
        self._obs_dtype = space.dtype
        self._obs = torch.zeros(n, n_features)
        self._returns = torch.zeros(n, 1)
        self._held: set[int] = set()  # members restored mid-episode: their next reset keeps the episode

    def seed_members(self, seeds: list[int]) -> None:
        """Seed member ``k`` with ``seeds[k]`` as the single run's ``env.set_seed`` does: a reset
        with that seed (the collector's first reset follows)."""
        for env, seed in zip(self.members, seeds):
            env.reset(seed=int(seed))

    def restore(self, k: int, snapshot: dict) -> None:
        """Put member ``k`` back into the episode ``snapshot`` recorded (``episode_snapshot()``):
        reset as it was, then the recorded actions replayed, its return summed again."""
        env = self.members[k]
        env.restore_next_reset(snapshot)
        obs, _ = env.reset()
        ret = torch.zeros(1)
        while env.replaying:
            obs, reward, *_ = env.step(0)  # the recorded action is taken, whatever is given
            ret = ret + torch.tensor([reward], dtype=torch.float32)
        self._obs[k] = torch.as_tensor(np.asarray(obs, dtype=self._obs_dtype))
        self._returns[k] = ret
        self._held.add(k)

    def _flags(self, n: int) -> dict:
        return {key: torch.zeros(n, 1, dtype=torch.bool) for key in ("done", "terminated", "truncated")}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        which = range(len(self.members)) if mask is None else mask.reshape(-1).nonzero().reshape(-1).tolist()
        for k in which:
            if k in self._held:  # restored mid-episode: the collector's first reset keeps it
                self._held.discard(k)
                continue
            obs, _ = self.members[k].reset()
            self._obs[k] = torch.as_tensor(np.asarray(obs, dtype=self._obs_dtype))
            self._returns[k] = 0.0
        n = len(self.members)
        return TensorDict({"observation": self._obs.clone(), "episode_reward": self._returns.clone(),
                           **self._flags(n)}, batch_size=[n], device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        # the members' results gathered in numpy and made tensors once (one conversion per key,
        # not one per member: measured in docs/BENCHMARKS.md, "Lockstep groups")
        actions = tensordict.get("action").reshape(-1).tolist()
        n = len(self.members)
        obs_all = np.empty((n, self._obs.shape[-1]), dtype=self._obs_dtype)
        rewards = np.empty((n, 1), dtype=np.float32)
        terminated_all, truncated_all = np.empty((n, 1), dtype=bool), np.empty((n, 1), dtype=bool)
        for k, (env, action) in enumerate(zip(self.members, actions)):
            obs, reward, terminated, truncated, _ = env.step(int(action))
            obs_all[k], rewards[k, 0] = obs, reward
            terminated_all[k, 0], truncated_all[k, 0] = bool(terminated), bool(truncated)
        self._obs = torch.from_numpy(obs_all).to(torch.float32)
        reward_t = torch.from_numpy(rewards)
        terminated_t, truncated_t = torch.from_numpy(terminated_all), torch.from_numpy(truncated_all)
        self._returns = self._returns + reward_t
        return TensorDict({"observation": self._obs.clone(), "reward": reward_t,
                           "episode_reward": self._returns.clone(), "done": terminated_t | truncated_t,
                           "terminated": terminated_t, "truncated": truncated_t}, batch_size=[n], device=self.device)

    def _set_seed(self, seed: int | None) -> None:
        raise RuntimeError("a MemberEnvs is seeded per member: seed_members(seeds)")

    def close(self, **kwargs) -> None:
        if not getattr(self, "_members_closed", False):
            self._members_closed = True
            for env in self.members:
                env.close()
        super().close(**kwargs)


# ------------------------------------------------------------------------------------- the policy


class MemberPolicy(TensorDictModuleBase):
    """Epsilon-greedy (or, in the warm-up, uniformly random) actions of K members, each drawn from
    its member's generator exactly as the single run's ``EGreedyModule`` / ``RandomPolicy`` draw
    them from the global one: ``rand(())`` then ``randint(n, ())`` per member and step (random:
    ``randint(n, ())`` alone)."""

    in_keys = ["observation"]
    out_keys = ["action"]

    def __init__(self, actor, n_actions: int, generators: list[torch.Generator]):
        super().__init__()
        self.actor, self.n_actions, self.generators = actor, n_actions, generators
        # float32 like EGreedyModule's eps buffer: the comparison and the logged value are its
        self.eps = torch.ones(())
        self.random = True
        self.armed = False  # draws only once the loop runs (a collector may probe its policy)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = self.n_actions
        if self.random:
            drawn = [torch.randint(n, (), generator=g) if self.armed else torch.zeros((), dtype=torch.long)
                     for g in self.generators]
            return tensordict.set("action", torch.stack(drawn))
        self.actor(tensordict)
        greedy = tensordict.get("action")
        if self.armed:
            chosen = []
            for k, g in enumerate(self.generators):
                explore = torch.rand((), generator=g) < self.eps
                random_action = torch.randint(n, (), generator=g)
                chosen.append(random_action if explore else greedy[k])
            tensordict.set("action", torch.stack(chosen))
        return tensordict


# ------------------------------------------------------------------------------------- the replay


class MemberReplay:
    """The members' replay buffers as one storage ``[K, capacity]`` (all members store one
    transition per step, so their lengths and write cursors are equal).

    Member ``k`` samples ``randint(0, len, (batch_size,))`` from its generator: the draw of the
    single run's uniform ``RandomSampler``. A plain, non-prioritised buffer, as the paper's.
    """

    def __init__(self, capacity: int, batch_size: int, generators: list[torch.Generator]):
        self.capacity, self.batch_size, self.generators = capacity, batch_size, generators
        self.store: TensorDictBase | None = None
        # per member: equal unless some members store more entries (algo.boundary=released)
        self.cursor = [0] * len(generators)
        self.length = [0] * len(generators)
        self.write_count = [0] * len(generators)

    def extend(self, step: TensorDictBase, members: list[int] | None = None) -> None:
        """Add one transition per member (``step``: batch ``[K]``), or of the ``members`` only."""
        if self.store is None:
            self.store = step.unsqueeze(1).expand(step.shape[0], self.capacity).clone()
        # the keys of the first step stored (the warm-up's): later steps also carry the actor's
        # action values, which the loss recomputes
        step = step.select(*self.store.keys(True, True))
        if members is None and len(set(self.cursor)) == 1:
            self.store[:, self.cursor[0]] = step
            members = range(len(self.generators))
        else:
            members = range(len(self.generators)) if members is None else members
            for k in members:
                self.store[k, self.cursor[k]] = step[k]
        for k in members:
            self.cursor[k] = (self.cursor[k] + 1) % self.capacity
            self.length[k] = min(self.length[k] + 1, self.capacity)
            self.write_count[k] += 1

    def indices(self) -> torch.Tensor:
        return torch.stack([torch.randint(0, length, (self.batch_size,), generator=g)
                            for g, length in zip(self.generators, self.length)])

    def sample(self) -> TensorDictBase:
        """``[K, batch_size]``: member ``k``'s row drawn from its own transitions."""
        index = self.indices()
        rows = torch.arange(index.shape[0]).unsqueeze(1).expand_as(index)
        return self.store[rows, index]

    def member_state(self, k: int) -> dict:
        # plain nested dicts of tensors: a checkpoint is loaded with weights_only
        return {"member_axis": {"store": self.store[k].to_dict() if self.store is not None else None,
                                "cursor": self.cursor[k], "length": self.length[k],
                                "write_count": self.write_count[k]}}

    def load_member_state(self, k: int, state: dict) -> None:
        part = state.get("member_axis") if isinstance(state, dict) else None
        if part is None:
            raise ckpt.CheckpointError("the checkpoint's replay buffer is not a lockstep member's; expected a "
                                       "checkpoint written by a lockstep group")
        store = TensorDict(part["store"], batch_size=[self.capacity])
        if self.store is None:
            self.store = store.unsqueeze(0).expand(len(self.generators), self.capacity).clone()
        self.store[k] = store
        self.cursor[k], self.length[k], self.write_count[k] = part["cursor"], part["length"], part["write_count"]


# ----------------------------------------------------------------------------- circuit executions


class MemberCounters:
    """Each member's circuit executions and shots (``models.shots.ExecutionCounter``'s rules),
    counted from the stacked circuit's forwards: every call counts member ``k``'s slice as its
    single run's circuit would count it. Evaluation is counted from the episodes' lengths instead
    (the batched rollout also feeds finished episodes to the circuit; the single run does not)."""

    def __init__(self, stacked, n_members: int):
        from qdrl_torchrl.models.shots import ExecutionCounter

        self.stacked = stacked
        self.counters = [ExecutionCounter() for _ in range(n_members)]
        self.enabled = True
        stacked.register_forward_pre_hook(self, with_kwargs=True)

    def _member(self, k: int):
        from types import SimpleNamespace

        net = self.stacked
        return SimpleNamespace(spec=net.spec, theta=net.theta[k], input_scale=net.input_scale[k])

    def __call__(self, net, args, kwargs) -> None:
        if not self.enabled:
            return
        obs = torch.as_tensor(args[0] if args else kwargs["observation"])
        for k, counter in enumerate(self.counters):
            counter(self._member(k), (obs[k],), {})

    def count_probe(self) -> None:
        """The one acting call the single run's collector makes when it is built."""
        with torch.no_grad():
            for k, counter in enumerate(self.counters):
                counter(self._member(k), (torch.zeros(self.stacked.spec.n_features),), {})

    def count_evaluation(self, k: int, executions: int) -> None:
        c = self.counters[k].counts
        for key in ("executions_eval", "executions_total", "executions_total_parameter_shift"):
            c[key] += executions

    def counts(self, k: int) -> dict:
        return dict(self.counters[k].counts)

    def set_counts(self, k: int, counts: dict) -> None:
        """Member ``k`` goes on from its checkpoint's counts (``{}``: from its own count)."""
        if counts:
            self.counters[k].restore(counts)


# ---------------------------------------------------------------------------------- the Q-network


def stack_qnets(plan: RunPlan, nets: list) -> torch.nn.Module:
    """The members' single Q-networks (``QuantumValueModule`` of an MLP or a PQC) as one stacked
    ``QuantumValueModule``."""
    singles = [net.module for net in nets]
    if plan.circuit is None:
        stacked = StackedMLP.from_modules(singles)
    elif isinstance(singles[0], NoisyPQC):
        stacked = StackedNoisyPQC.from_modules(singles)
    else:
        stacked = StackedReuploadingPQC.from_modules(singles)
    return QuantumValueModule(stacked)


def single_key(stacked_key: str) -> str:
    """A stacked loss-module key under the single run's name (``weight_0`` -> ``0.weight``)."""
    head, _, leaf = stacked_key.rpartition(".")
    for kind in ("weight", "bias"):
        if leaf.startswith(kind + "_") and leaf[len(kind) + 1:].isdigit():
            return f"{head}.{leaf[len(kind) + 1:]}.{kind}"
    return stacked_key


@dataclass
class Member:
    """One member: its plan (seed, run dir), state, logger, generator and the single-run pieces
    used to write and read its checkpoint in the single run's layout."""

    plan: RunPlan
    state: LoopState
    logger: object
    generator: torch.Generator
    shadow_loss: torch.nn.Module
    done: bool = False


class Group:
    """The K members' shared pieces (see the module's table)."""

    def __init__(self, plans: list[RunPlan]):
        first = plans[0]
        cfg, world, algo = first.config, first.config.env, first.config.algo
        self.plans = plans
        gym_envs, nets, generators, shadows = [], [], [], []
        for plan in plans:  # each member as its single run builds it, in the same order of draws
            seed_everything(plan.seed)
            gym_envs.append(make_gym_env(world.kind, world.gym_id, max_episode_steps=world.max_episode_steps,
                                         **world_options(world)))
            net, self.n_params = make_qnet(n_features=first.n_features, n_actions=first.n_actions,
                                           **plan.qnet_arguments())
            nets.append(net)
            generator = torch.Generator()
            generator.set_state(torch.get_rng_state())
            # the single run's collector calls its epsilon-greedy policy once when it is built
            # (rand, then randint): the same two draws here keep the streams aligned
            torch.rand((), generator=generator)
            torch.randint(first.n_actions, (), generator=generator)
            generators.append(generator)
        self.env = MemberEnvs(gym_envs, device=cfg.device)
        for plan, net in zip(plans, nets):  # the single run's loss module, for the member's checkpoint
            spec = _single_action_spec(first.n_actions, cfg.device)
            shadows.append(make_loss(make_actor(copy.deepcopy(net), spec), spec, gamma=algo.gamma, loss=algo.loss))
        self.generators, self.shadows = generators, shadows
        qnet = stack_qnets(first, nets).to(cfg.device)
        self.stacked_net = qnet.module  # the stacked network itself: [K, B, F] -> [K, B, n_actions]
        # the single run's action spec: the actor's argmax and the loss's gather act on the last
        # dim, whatever the leading (member, batch) dims
        member_spec = _single_action_spec(first.n_actions, cfg.device)
        self.actor = make_actor(qnet, member_spec)
        self.policy = MemberPolicy(self.actor, first.n_actions, generators)
        self.loss_module = make_loss(self.actor, member_spec, gamma=algo.gamma, loss=algo.loss, reduction="none")
        self.target_updater = make_target_updater(self.loss_module, algo.target_update_every)
        self.optimizer = make_optimizer(self.actor, dataclasses.asdict(algo.lr))
        self.buffer = MemberReplay(algo.buffer_size, algo.batch_size, generators)
        self.counters = None if first.circuit is None else MemberCounters(qnet.module, len(plans))

    def circuit_counts(self, k: int) -> dict | None:
        return None if self.counters is None else self.counters.counts(k)

    # -- the member's checkpoint in the single run's layout

    def member_loss_state(self, k: int) -> dict:
        """Member ``k``'s slice of the stacked loss module, under the single run's keys."""
        out = {}
        for key, value in self.loss_module.state_dict().items():
            out[single_key(key)] = value[k].detach().clone() if _is_stacked(key) else value
        return out

    def load_member_loss_state(self, k: int, state: dict) -> None:
        with torch.no_grad():
            for key, value in self.loss_module.state_dict(keep_vars=True).items():
                if _is_stacked(key):
                    value[k].copy_(state[single_key(key)])

    def member_optimizer_state(self, k: int) -> dict:
        full = self.optimizer.state_dict()
        state = {i: {name: (v[k].clone() if name != "step" else v.clone()) for name, v in s.items()}
                 for i, s in full["state"].items()}
        return {"state": state, "param_groups": full["param_groups"]}

    def load_member_optimizer_state(self, k: int, saved: dict) -> None:
        if not self.optimizer.state:  # Adam builds its state at its first step: make it (zeros) to copy into
            full = self.optimizer.state_dict()
            params = [p for group in self.optimizer.param_groups for p in group["params"]]
            full["state"] = {i: {name: (v.clone() if name == "step" else
                                        torch.zeros_like(params[i]))
                                 for name, v in saved["state"][i].items()} for i in range(len(params))}
            self.optimizer.load_state_dict(full)
        params = [p for group in self.optimizer.param_groups for p in group["params"]]
        for i, p in enumerate(params):
            for name, v in saved["state"][i].items():
                target = self.optimizer.state[p][name]
                if name == "step":
                    target.copy_(v)
                else:
                    target[k].copy_(v)


_STACKED_SUFFIXES = ("theta", "input_scale", "output_scale") + tuple(
    f"{kind}_{i}" for kind in ("weight", "bias") for i in (0, 2, 4))


def _is_stacked(key: str) -> bool:
    return key.endswith(_STACKED_SUFFIXES) and "network_params" in key


def _single_action_spec(n_actions: int, device) -> Categorical:
    return Categorical(n_actions, shape=(), device=device)


# ----------------------------------------------------------------------------------- evaluation


@torch.no_grad()
def member_episodes(eval_envs: list, actor, *, max_steps: int, seeds: list[int]) -> list[Episodes]:
    """Each member's greedy episodes (``evaluation.run_episodes``' protocol), all members' episodes
    in one batched rollout (``evaluation.play_episodes``): member ``k`` plays its
    ``eval_envs[k]``'s episodes, env ``i`` seeded with ``episode_seeds(seeds[k], n)[i]``, and the
    stacked actor picks every member's actions in one call per step."""
    n_members, n = len(eval_envs), len(eval_envs[0].envs)
    envs = [env for e in eval_envs for env in e.envs]
    dtype = envs[0].observation_space.dtype

    def act(running: list[int], obs: list) -> list[int]:
        batch = torch.from_numpy(np.stack(obs).astype(dtype, copy=False)).reshape(n_members, n, -1)
        chosen = actor(TensorDict({"observation": batch}, batch_size=[n_members, n]))["action"].reshape(-1)
        return chosen[running].tolist()

    seeds_all = [s for seed in seeds for s in episode_seeds(seed, n)] if seeds is not None else [None] * len(envs)
    episodes = play_episodes(envs, seeds_all, act, max_steps=max_steps)
    return [Episodes(*(getattr(episodes, f.name)[k * n:(k + 1) * n] for f in dataclasses.fields(Episodes)))
            for k in range(n_members)]


def member_episodes_in_turn(eval_envs: list, actor, *, n_episodes: int, max_steps: int,
                            seeds: list[int]) -> list[Episodes]:
    """``evaluation.run_episodes_in_turn`` for every member (its one env, ``n_episodes`` episodes
    one after another, the env seeded at its first use), all members stepped together."""
    for e, seed in zip(eval_envs, seeds):
        if not getattr(e, "seeded", False):
            e.envs[0].reset(seed=seed)
            e.seeded = True
    played = [member_episodes(eval_envs, actor, max_steps=max_steps, seeds=None) for _ in range(n_episodes)]
    return [Episodes(*(torch.cat([getattr(p[k], f.name) for p in played]) for f in dataclasses.fields(Episodes)))
            for k in range(len(eval_envs))]


def evaluate_members(eval_envs: list, actor, *, n_episodes: int, max_steps: int, mode: str,
                     seeds: list[int]) -> list[tuple[EvalResult, int]]:
    """Each member's greedy evaluation (``evaluation.evaluate``) and its number of greedy steps."""
    if mode == "released":
        episodes = member_episodes_in_turn(eval_envs, actor, n_episodes=n_episodes, max_steps=max_steps, seeds=seeds)
    else:
        episodes = member_episodes(eval_envs, actor, max_steps=max_steps, seeds=seeds)
    return [(result_of(e, n_episodes=n_episodes, mode=mode), int(e.lengths.sum())) for e in episodes]


def deterministic_members(eval_envs: list, actor, *, max_steps: int, seeds: list[int]) -> tuple[list[bool], list[int]]:
    """``evaluation.check_deterministic`` for every member (two episodes from two resets are the
    same), and each member's greedy steps."""
    first = member_episodes(eval_envs, actor, max_steps=max_steps, seeds=seeds)
    second = member_episodes(eval_envs, actor, max_steps=max_steps, seeds=[s + 1 for s in seeds])
    same = [bool(torch.equal(a.returns, b.returns) and torch.equal(a.actions, b.actions))
            for a, b in zip(first, second)]
    return same, [int(a.lengths.sum() + b.lengths.sum()) for a, b in zip(first, second)]


# ------------------------------------------------------------------------------------------ the loop


def stacks(plan: RunPlan) -> bool:
    """Whether a group of ``plan``'s config is trained stacked (:class:`Group`: one batched network,
    one storage): an NN or a circuit of exact values (noisy or not) with the uniform replay. The
    others (``buffer.kind=prioritized``, ``arch.shots``, ``arch.gradient=parameter_shift``) are
    trained as their members' single runs side by side (``single.SingleRuns``): a member's shots
    come from its own stream in its single run's order, its priorities from its own losses; and a
    stack would hardly help a parameter-shift update (docs/BENCHMARKS.md, "Shots")."""
    cfg = plan.config
    return cfg.buffer.kind == "uniform" and cfg.arch.shots is None and cfg.arch.gradient == "exact"


def stacked_double_dqn_loss(net: torch.nn.Module, loss_module, batch: TensorDictBase, *,
                            loss_function: str) -> torch.Tensor:
    """The per-sample loss ``[K, B]`` of ``DQNLoss(double_dqn=True)`` with its TD(0) target,
    computed on plain tensors: the same operations on the same values as
    ``loss_module(batch)["loss"]`` (``reduction="none"``), so the same numbers (the group goldens
    are byte-identical, ``tests/test_loop_golden.py``), without TorchRL's tensordict plumbing
    around them (a third of a stacked update's time: docs/BENCHMARKS.md, "Lockstep groups").

    ``net`` is the loss module's stacked network (``[K, B, F] -> [K, B, n_actions]``); the target
    network is its parameters swapped for the loss module's target parameters. All three calls
    run with gradients on, as ``DQNLoss``'s do (a PQC's execution counter counts them as learning
    calls, and counts parameter-shift circuits only for the first, whose parameters require
    gradients)."""
    nxt = batch["next"]
    pred = torch.gather(net(batch["observation"]), -1, batch["action"].unsqueeze(-1)).squeeze(-1)
    next_obs = nxt["observation"]
    # the online network picks the next action, with its parameters' data (as DQNLoss: a PQC's
    # counter then sees no trainable rotation in this call), the target network values it
    with loss_module.value_network_params.data.to_module(loss_module.value_network, preserve_module_state=False):
        next_action = torch.argmax(net(next_obs), dim=-1).to(torch.long).unsqueeze(-1)
    with loss_module.target_value_network_params.to_module(loss_module.value_network, preserve_module_state=False):
        next_target = net(next_obs)
    next_value = torch.gather(next_target, -1, index=next_action)
    not_terminated = (~nxt["terminated"]).int()
    target = (nxt["reward"] + loss_module.value_estimator.gamma * not_terminated * next_value).squeeze(-1)
    return distance_loss(pred, target, loss_function)


COMPACT_WHEN = 0.5  # the group goes on without its finished members once at most half are left


class Stacked:
    """K members stacked (the module's table), with one method per step of ``loop.run_loop``;
    resumed from their checkpoints if they all have one.

    Finished members stop learning; once at most half the members of a group of 4 or more are
    left, those left are checkpointed and go on as a stacked group of their own
    (:meth:`compacted`; the resume is exact, so this changes only the cost: a group no longer
    steps members that are done). ``compacted``: this group is such a smaller one."""

    def __init__(self, plans: list[RunPlan], command: str | None = None, compacted: bool = False):
        first = plans[0]
        cfg, world = first.config, first.config.env
        self.plans, self.cfg, self.command = plans, cfg, command
        self.max_steps = max_steps = world.max_episode_steps
        self.closed = False
        self.group = group = Group(plans)
        self.n_members = n_members = len(plans)
        self.mode = first.eval_mode
        n_eval_envs = eval_env_count(self.mode, cfg.eval.episodes)
        self.eval_envs = [make_eval_env(world.kind, world.gym_id, n_envs=n_eval_envs, max_episode_steps=max_steps,
                                        **world_options(world), device=cfg.device) for _ in plans]
        run_dirs = [RunDir(plan.run_dir) for plan in plans]
        self.paths = paths = [d.checkpoint_path for d in run_dirs]
        recovered = group_checkpoint.recover([d.path for d in run_dirs],
                                             lambda path: ckpt.load_checkpoint(path)["loop"]["iteration"])
        if recovered:
            print(recovered, flush=True)
        have = [p.is_file() for p in paths]
        if any(have) and not all(have):
            missing = [d.path.name for d, h in zip(run_dirs, have) if not h]
            raise ckpt.CheckpointError(f"a lockstep group resumes all its members or none; no checkpoint in "
                                       f"{', '.join(missing)}: delete the other members' checkpoints to start over")
        self.resume = resume = all(have)
        members = []
        self.trained_on = trained_on = [ckpt.trained_on_of(d.path, _SpecView(first)) for d in run_dirs]
        # every member's checkpoint read and checked before anything is changed or recorded
        payloads = ([ckpt.load_checked(paths[k], group.shadows[k], trained_on=trained_on[k]) for k in range(n_members)]
                    if resume else [None] * n_members)
        states = [LoopState() if payload is None else LoopState(**payload["loop"]) for payload in payloads]
        iterations = {s.iteration for s in states if not is_done(s, cfg.max_iterations)}
        if resume and len(iterations) > 1:
            raise ckpt.CheckpointError(f"the members' checkpoints are at different iterations "
                                       f"({sorted(iterations)}); expected one group checkpoint")
        for k, plan in enumerate(plans):
            add_to_meta(run_dirs[k].path, params=group.n_params)
            if resume:
                payload = payloads[k]
                group.load_member_loss_state(k, payload["loss_module"])
                group.load_member_optimizer_state(k, payload["optimizer"])
                group.buffer.load_member_state(k, payload["buffer"])
                group.target_updater.counter = payload["target_updater_counter"]
                group.generators[k].set_state(payload["rng"]["torch"])
                group.env.restore(k, payload["env_snapshot"])
                truncate_scalars(run_dirs[k].scalars_path, states[k].iteration, payload["scalars"])
            members.append(Member(plan, states[k], make_loggers(ScalarLogger(run_dirs[k].path, fresh=not resume),
                                                                plan.config.logger.extra, run_dirs[k].path),
                                  group.generators[k], group.shadows[k]))
        self.members = members
        if resume:
            if not compacted:  # the resume happens: recorded once every member's part of it has worked
                for m in members:
                    record_resume(Path(m.plan.run_dir), m.state.iteration, command)
            print(f"{'going on with' if compacted else 'resuming'} the lockstep group of {n_members} from "
                  f"iteration {iterations.pop() if iterations else members[0].state.iteration}", flush=True)
        else:
            group.env.seed_members([plan.seed for plan in plans])
        self.collector = make_collector(group.env, group.policy, init_random_frames=0,
                                        total_frames=n_members * (cfg.init_random_frames + cfg.max_iterations + 2))
        self.frames = iter(self.collector)
        group.policy.armed = True
        group.policy.random = not resume
        if group.counters is not None:
            group.counters.count_probe()
            for k, m in enumerate(members):  # a resumed (or smaller) group: the checkpoints' counts hold the probe
                group.counters.set_counts(k, m.state.circuit)
        # the group's clock and last checkpoint: every member's cost is the group's time
        going = next((m for m in members if not is_done(m.state, cfg.max_iterations)), members[0])
        self.state0 = LoopState(elapsed_s=going.state.elapsed_s, cpu_s=going.state.cpu_s,
                                last_checkpoint=going.state.last_checkpoint)
        self.clock = Clock.going_on_from(self.state0)
        self.progress = ProgressLines(cfg.max_iterations)
        # members done before the loop steps them (a checkpoint at the end of the member's run,
        # whose summary was not written): that checkpoint is their last
        self.saved_last = {k for k, m in enumerate(members) if resume and is_done(m.state, cfg.max_iterations)}
        self.window_t0 = time.perf_counter()
        if self.active():
            self.progress.start(self.iteration())

    def active(self) -> list[int]:
        return [k for k, m in enumerate(self.members) if not m.done]

    def iteration(self) -> int:
        """The members' iteration (every active member is at the same one)."""
        return self.members[self.active()[0]].state.iteration

    # -- the warm-up and the loop's steps, in its order

    def warm_up(self, stop: StopRequest) -> None:
        """A fresh group's random warm-up and first evaluation (with the check that one episode
        may stand for ten); nothing for a resumed group."""
        if self.resume:
            return
        cfg, group = self.cfg, self.group
        for _ in range(cfg.init_random_frames):
            t0 = time.perf_counter()
            self.extend(next(self.frames).squeeze(1))
            _add_phase(self.members, "env", time.perf_counter() - t0)
            if stop.signum is not None:
                raise Interrupted(stop.signum, None)
        self._evaluate(0)
        if self.mode == "single-deterministic":
            self._check_deterministic(0)
        group.policy.random = False
        self.window_t0 = time.perf_counter()
        if self.active():
            self.progress.start(self.iteration())

    def set_epsilon(self) -> None:
        eps = self.cfg.algo.eps
        self.group.policy.eps.fill_(epsilon_at(self.iteration(), start=eps.start, minimum=eps.min,
                                               factor=eps.factor, every=eps.every))

    def collect(self) -> TensorDictBase:
        """One epsilon-greedy step of every member (batch ``[K]``)."""
        return next(self.frames).squeeze(1)

    def extend(self, step: TensorDictBase) -> None:
        """Each member's transition, and with ``algo.boundary=released`` the boundary entry of each
        member whose episode it ended (members' buffers then differ in length)."""
        buffer = self.group.buffer
        if self.cfg.algo.boundary != "released":
            buffer.extend(step)
            return
        buffer.extend(with_validity(step, True))
        ended = step["next", "done"].reshape(len(self.plans), -1).any(-1).nonzero().flatten().tolist()
        if ended:
            buffer.extend(boundary_entry(step), members=ended)

    def sample(self) -> TensorDictBase:
        return self.group.buffer.sample()

    def loss(self, batch: TensorDictBase) -> torch.Tensor:
        """Each member's mean loss ``[K]`` (``algo.boundary=released``: its boundary pairs masked
        out and counted in its mean)."""
        group = self.group
        per_sample = stacked_double_dqn_loss(group.stacked_net, group.loss_module, batch,
                                             loss_function=LOSS_FUNCTIONS[self.cfg.algo.loss])  # [K, batch]
        return masked_mean(per_sample, batch["valid"]) if "valid" in batch.keys() else per_sample.mean(-1)

    def optimizer_step(self, per_member: torch.Tensor) -> None:
        """One Adam step on the sum of the active members' losses: each member's gradient is its
        single run's (Adam is elementwise: K Adams)."""
        mask = torch.zeros(len(self.plans), dtype=per_member.dtype)
        mask[self.active()] = 1.0
        optimizer_step(self.group.optimizer, (per_member * mask).sum())

    def update_priorities(self, batch: TensorDictBase) -> None:
        """Nothing: a stacked group's replay is uniform (``stacks``)."""

    def update_target(self) -> None:
        self.group.target_updater.step()

    def advance(self, step: TensorDictBase, per_member: torch.Tensor, env_s: float, learn_s: float) -> None:
        active = self.active()
        losses = per_member.detach().tolist()
        ended = step["next", "done"].reshape(-1).tolist()
        for k in active:
            m = self.members[k]
            m.state.phase_s["env"] += env_s / len(active)
            m.state.phase_s["learn"] += learn_s / len(active)
            m.state.window_loss.append(losses[k])
            m.state.iteration += 1
            if ended[k]:
                m.state.episodes += 1
                m.logger.log_scalar("train/episode_reward", float(step["next", "episode_reward"][k].sum()),
                                    step=m.state.iteration)

    def evaluate_due(self) -> None:
        iteration = self.iteration()
        if iteration % self.cfg.eval.every == 0:
            self._evaluate(iteration)

    def log_due(self) -> None:
        cfg, iteration, now = self.cfg, self.iteration(), None
        for k in self.active():
            m = self.members[k]
            if iteration % cfg.log_every == 0 or m.state.solved or iteration == cfg.max_iterations:
                now = now or self.clock.stamp(self.state0)
                _copy_clock(self.state0, m.state)
                log_window(m.logger, m.state, float(self.group.policy.eps), seconds=now - self.window_t0,
                           circuit=self.group.circuit_counts(k))
                m.state.window_loss, m.state.window_it0 = [], iteration
        if now is not None:
            self.window_t0 = now

    def done(self) -> list[int]:
        return [k for k in self.active() if is_done(self.members[k].state, self.cfg.max_iterations)]

    def finish(self, k: int) -> dict:
        """Member ``k`` is done: its last checkpoint (unless its checkpoint is the last one
        already), its summary; it leaves the group."""
        m = self.members[k]
        if k not in self.saved_last:
            self.clock.stamp(self.state0)
            _copy_clock(self.state0, m.state)
            _save_member(self.group, k, m, self.paths[k], self.trained_on[k])
        m.done = True
        m.logger.close()
        return summary_of(m.state, m.plan.config, self.group.n_params, self.mode, circuit=self.group.circuit_counts(k))

    def report(self) -> None:
        """A progress line every 30 s: the members still training (all of them once done)."""
        if self.cfg.progress is False or not (self.progress.due() or not self.active()):
            return
        members, active = self.members, self.active()
        last = [members[k].state.last_eval_reward for k in active] or [m.state.last_eval_reward for m in members]
        iteration = max(m.state.iteration for m in members)
        print(f"lockstep group of {self.n_members}: " + self.progress.line(
            iteration, f"{self.n_members - len(active)} done, eps {float(self.group.policy.eps):.3f}, "
                       f"last eval reward {sum(last) / len(last):.2f} (members' mean)"),
              file=sys.stderr, flush=True)

    def checkpoint_due(self, stop: StopRequest) -> None:
        """One checkpoint for every member at one iteration, mid-episode or not (the env snapshot
        replays the episode in progress), every ``checkpoint_every`` and at a stop."""
        iteration = self.iteration()
        if iteration - self.state0.last_checkpoint >= self.cfg.checkpoint_every or stop.signum is not None:
            self._save_all()
            self.state0.last_checkpoint = iteration

    def compacted(self) -> Stacked:
        """This group, or (once at most :data:`COMPACT_WHEN` of a group of 4 or more are left) its
        active members checkpointed and going on as a smaller stacked group."""
        active = self.active()
        if self.n_members < 4 or len(active) > COMPACT_WHEN * self.n_members:
            return self
        self._save_all()
        self.close()
        return Stacked([self.plans[k] for k in active], self.command, compacted=True)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for k in self.active():  # the finished members closed theirs
            self.members[k].logger.close()
        self.collector.shutdown()
        self.group.env.close()
        for e in self.eval_envs:
            e.close()

    # -- evaluation and checkpoints

    def _evaluate(self, iteration: int) -> None:
        group, active = self.group, self.active()
        t0 = time.perf_counter()
        if group.counters is not None:
            group.counters.enabled = False
        found = evaluate_members(self.eval_envs, group.actor, n_episodes=self.cfg.eval.episodes,
                                 max_steps=self.max_steps, mode=self.mode,
                                 seeds=[eval_seed(p.seed, iteration) for p in self.plans])
        seconds = time.perf_counter() - t0
        for k in active:
            m, (result, executions) = self.members[k], found[k]
            m.state.phase_s["eval"] += seconds / len(active)
            if group.counters is not None:
                group.counters.count_evaluation(k, executions)
            record_eval(m.state, m.logger, result, iteration, self.cfg.env.solved_threshold)
        if group.counters is not None:
            group.counters.enabled = True

    def _check_deterministic(self, iteration: int) -> None:
        group = self.group
        if group.counters is not None:
            group.counters.enabled = False
        same, executions = deterministic_members(self.eval_envs, group.actor, max_steps=self.max_steps,
                                                 seeds=[eval_seed(p.seed, iteration) for p in self.plans])
        if group.counters is not None:
            group.counters.enabled = True
            for k in self.active():
                group.counters.count_evaluation(k, executions[k])
        if not all(same):
            raise RuntimeError("two greedy evaluation episodes from two resets differ: the env is not "
                               "deterministic, so evaluating one episode for ten would be wrong")

    def _save_all(self) -> None:
        """One group checkpoint of the active members, committed as one (``group_checkpoint``)."""
        self.clock.stamp(self.state0)
        data = []
        for k in self.active():
            m = self.members[k]
            _copy_clock(self.state0, m.state)
            m.state.last_checkpoint = m.state.iteration
            data.append(_member_checkpoint(self.group, k, m, self.paths[k], self.trained_on[k]))
        group_checkpoint.commit([Path(self.members[k].plan.run_dir) for k in self.active()], self.iteration(), data)


class _SpecView:
    """The two specs ``checkpoint.trained_on_of`` reads, of the plan's single env."""

    def __init__(self, plan: RunPlan):
        self.observation_spec = {"observation": torch.zeros(plan.n_features)}
        self.action_spec = Categorical(plan.n_actions, shape=())


def _add_phase(members: list[Member], phase: str, seconds: float) -> None:
    for m in members:
        m.state.phase_s[phase] += seconds / len(members)


def _copy_clock(source: LoopState, target: LoopState) -> None:
    """A member's clocks are the group's: its cost is the group's time (members share one process)."""
    target.elapsed_s, target.cpu_s = source.elapsed_s, source.cpu_s


@contextlib.contextmanager
def _global_rng_of(generator: torch.Generator):
    """The global torch generator set to ``generator``'s state (the checkpoint records it as the
    run's), restored afterwards."""
    saved = torch.get_rng_state()
    torch.set_rng_state(generator.get_state())
    try:
        yield
    finally:
        torch.set_rng_state(saved)


class _StateDict:
    """A part of a member's checkpoint that is already a state dict (its optimizer, its replay)."""

    def __init__(self, state: dict):
        self._state = state

    def state_dict(self) -> dict:
        return self._state


def _member_checkpoint(group: Group, k: int, m: Member, path: Path, trained_on: dict) -> memoryview:
    """Member ``k``'s checkpoint (bytes): its networks and optimizer in the single run's layout,
    its slice of the replay, its episode in progress and its generator as the run's torch RNG."""
    m.shadow_loss.load_state_dict(group.member_loss_state(k))
    m.state.circuit = group.circuit_counts(k) or {}
    with _global_rng_of(m.generator):
        return ckpt.checkpoint_bytes(path, loss_module=m.shadow_loss,
                                     optimizer=_StateDict(group.member_optimizer_state(k)),
                                     buffer=_StateDict(group.buffer.member_state(k)),
                                     target_updater=group.target_updater, loop_state=dict(m.state.__dict__),
                                     env_snapshot=group.env.members[k].episode_snapshot(), trained_on=trained_on)


def _save_member(group: Group, k: int, m: Member, path: Path, trained_on: dict) -> None:
    """Member ``k``'s checkpoint alone (a member that is done: the last one of its run)."""
    ckpt.write_checkpoint(path, _member_checkpoint(group, k, m, path, trained_on))


def is_done(state: LoopState, max_iterations: int) -> bool:
    """Whether a member in ``state`` has finished: solved, or at the end of its budget."""
    return state.solved or state.iteration >= max_iterations
