"""A member on its own: the single run's pieces, and the single run as members of the loop.

:class:`Run` is one run of one seed (its TorchRL env and collector, its double-DQN agent, its
replay buffer of any ``buffer.kind``, its logs and checkpoint), with one method per step of the
loop (``loop.run_loop``); :class:`SingleRuns` is K of them side by side, each in random streams
of its own. :class:`LoopState` is what a checkpoint carries; :class:`Clock` the run's clocks;
:func:`log_window` and :func:`summary_of` what it writes.

SIGINT, SIGTERM and SIGUSR2 stop the loop after the iteration in progress, with a checkpoint (``signals``).
Progress: a tqdm bar on a terminal from the first random step, else (``progress=auto`` in a
batch job's log) one plain line every 30 s of wall-clock (:class:`ProgressLines`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from qdrl_torchrl.config import Config
from qdrl_torchrl.models import make_qnet
from qdrl_torchrl.models.shots import execution_counts, set_execution_counts
from qdrl_torchrl.plan import RunPlan
from qdrl_torchrl.rundir import RunDir, ScalarLogger, add_to_meta, record_resume, remove_empty_dirs, truncate_scalars
from qdrl_torchrl.training import checkpoint as ckpt
from qdrl_torchrl.training.components import (
    boundary_entry,
    make_actor,
    make_collector,
    make_exploration_policy,
    make_loggers,
    make_loss,
    make_optimizer,
    make_replay_buffer,
    make_target_updater,
    masked_mean,
    with_validity,
)
from qdrl_torchrl.training.environments import make_env, make_eval_env, snapshot_wrapper, world_options
from qdrl_torchrl.training.evaluation import EvalResult, check_deterministic, eval_env_count, eval_seed, evaluate
from qdrl_torchrl.training.schedule import epsilon_at
from qdrl_torchrl.training.signals import Interrupted, StopRequest

LINE_EVERY_S = 30.0  # plain progress lines (a log file, a batch job): one every 30 s of wall-clock


class ProgressLines:
    """Plain progress lines for a log: :meth:`due` once every ``every_s`` seconds of ``clock``,
    :meth:`line` the text: iteration of the budget, rate since the last line, the caller's details
    (epsilon, last evaluation) and the time left at the rate since :meth:`start`.

    >>> t = iter([0.0, 0.0, 10.0, 31.0, 31.0])
    >>> p = ProgressLines(1000, clock=lambda: next(t))
    >>> p.start(0); p.due(), p.due()
    (False, True)
    >>> p.line(310, "eps 0.500")
    'iteration 310/1000 (31%): 10 steps/s, eps 0.500, ETA 0:01:09'
    """

    def __init__(self, total: int, every_s: float = LINE_EVERY_S, clock=time.monotonic):
        self.total, self.every_s, self.clock = total, every_s, clock
        self.start(0)

    def start(self, iteration: int) -> None:
        """The rate and the ETA count from here (after the random warm-up, or at a resume)."""
        self.t0 = self.last_t = self.clock()
        self.it0 = self.last_it = iteration

    def due(self) -> bool:
        return self.clock() - self.last_t >= self.every_s

    def line(self, iteration: int, details: str) -> str:
        now = self.clock()
        rate = (iteration - self.last_it) / max(now - self.last_t, 1e-9)
        overall = (iteration - self.it0) / max(now - self.t0, 1e-9)
        left = self.total - iteration
        eta = str(datetime.timedelta(seconds=round(left / overall))) if overall > 0 else "unknown"
        self.last_t, self.last_it = now, iteration
        return (f"iteration {iteration}/{self.total} ({100 * iteration / max(self.total, 1):.0f}%): "
                f"{rate:.3g} steps/s, {details}, ETA {eta}")


@dataclass
class LoopState:
    """Counters and statistics that a checkpoint carries."""

    iteration: int = 0
    solved: bool = False
    steps_to_solve: int | None = None
    best_eval_reward: float = float("-inf")
    best_eval_iteration: int = 0
    best_eval_goals: float = 0.0
    last_eval_reward: float | None = None
    episodes: int = 0
    elapsed_s: float = 0.0
    # CPU seconds of the process (all its threads): on a shared machine the honest cost, where
    # wall-clock seconds also count the time other jobs held the cores
    cpu_s: float = 0.0
    phase_s: dict = field(default_factory=lambda: {"env": 0.0, "learn": 0.0, "eval": 0.0})
    last_checkpoint: int = 0
    # the loss averaging window since the last log line (a resumed run continues it)
    window_loss: list = field(default_factory=list)
    window_it0: int = 0
    # a PQC's circuit executions and shots at the checkpoint (models.shots.COUNT_KEYS), which a
    # resumed run goes on from; {} for an NN (and in checkpoints from before the counts)
    circuit: dict = field(default_factory=dict)


@dataclass
class Clock:
    """The wall and CPU clocks of a run, going on from the ``elapsed_s`` and ``cpu_s`` that a
    resumed run's checkpoint carries."""

    wall0: float
    cpu0: float

    @classmethod
    def going_on_from(cls, state: LoopState) -> Clock:
        return cls(time.perf_counter() - state.elapsed_s, time.process_time() - state.cpu_s)

    def stamp(self, state: LoopState) -> float:
        """Write both clocks into ``state``; returns the wall-clock time of the stamp."""
        now = time.perf_counter()
        state.elapsed_s, state.cpu_s = now - self.wall0, time.process_time() - self.cpu0
        return now


@dataclass
class Agent:
    """The learner's pieces: greedy actor, exploration policy (and its epsilon-greedy module),
    loss, target updater, optimizer."""

    actor: torch.nn.Module
    policy: torch.nn.Module
    egreedy: torch.nn.Module
    loss_module: torch.nn.Module
    target_updater: object
    optimizer: torch.optim.Optimizer
    n_params: int


def build_agent(plan: RunPlan, env) -> Agent:
    """The plan's Q-network (shaped from the env's specs, its circuit the plan's spec), wrapped for
    acting and double-DQN learning."""
    cfg = plan.config
    n_features = env.observation_spec["observation"].shape[-1]
    n_actions = env.action_spec.space.n
    algo = cfg.algo
    qnet, n_params = make_qnet(n_features=n_features, n_actions=n_actions, **plan.qnet_arguments())
    actor = make_actor(qnet.to(cfg.device), env.action_spec)
    policy, egreedy = make_exploration_policy(actor, env.action_spec, algo.eps.start)
    # algo.boundary=released: per-sample losses, masked and averaged over the batch in dqn_update
    loss_module = make_loss(actor, env.action_spec, gamma=algo.gamma, loss=algo.loss,
                            reduction="none" if algo.boundary == "released" else "mean")
    return Agent(actor, policy, egreedy, loss_module, make_target_updater(loss_module, algo.target_update_every),
                 make_optimizer(actor, dataclasses.asdict(algo.lr)), n_params)


def show_progress(progress) -> bool:
    """``auto``: a bar on a terminal only."""
    return sys.stderr.isatty() if progress == "auto" else bool(progress)


def show_progress_lines(progress) -> bool:
    """``auto`` off a terminal (a batch job's log): plain lines instead of the bar."""
    return progress == "auto" and not sys.stderr.isatty()


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


WARM_UP_CHUNK = 500  # random steps per buffer.extend: one write per step costs as much as the step


def random_warm_up(frames, buffer, n_frames: int, bar, stop: StopRequest, boundaries: bool = False) -> float:
    """Fill the replay buffer with ``n_frames`` random steps; returns the seconds it took.

    The steps are stored in chunks of :data:`WARM_UP_CHUNK`, in order: the same storage as one
    ``extend`` per step (the sampler draws nothing while storing), at a fraction of the cost.
    ``boundaries`` (``algo.boundary=released``): each episode's end is followed by its boundary
    entry, as the released code's random warm-up stores it."""
    t0 = time.perf_counter()
    chunk = []
    for i in range(n_frames):
        frame = next(frames)
        if boundaries:
            chunk.append(with_validity(frame, True))
            if frame["next", "done"].any():
                chunk.append(boundary_entry(frame))
        else:
            chunk.append(frame)
        bar.update(1)
        if stop.signum is not None:  # nothing to checkpoint yet: a rerun starts over
            raise Interrupted(stop.signum, None)
        if len(chunk) >= WARM_UP_CHUNK or i == n_frames - 1:
            buffer.extend(torch.cat(chunk))
            chunk = []
    return time.perf_counter() - t0


def dqn_loss(agent: Agent, batch) -> torch.Tensor:
    """The double-DQN loss of ``batch`` (with ``algo.boundary=released``, the batch's boundary
    pairs masked out and counted in its mean)."""
    loss = agent.loss_module(batch)["loss"]
    if "valid" in batch.keys():
        loss = masked_mean(loss, batch["valid"])
    return loss


def optimizer_step(optimizer: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    """One gradient step of ``optimizer`` on ``loss``."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()


def record_eval(state: LoopState, logger, result: EvalResult, iteration: int, threshold: float | None) -> None:
    """An evaluation at ``iteration`` into ``state`` (last and best rewards; solved once the mean
    passes ``threshold``) and the eval/* scalars."""
    state.last_eval_reward = result.reward_mean
    if result.reward_mean > state.best_eval_reward:
        state.best_eval_reward, state.best_eval_iteration = result.reward_mean, iteration
        state.best_eval_goals = result.goals
    if threshold is not None and result.reward_mean > threshold and not state.solved:
        state.solved, state.steps_to_solve = True, iteration
    for name, value in (("reward_mean", result.reward_mean), ("reward_std", result.reward_std),
                        ("goals", result.goals), ("episode_length_mean", result.length_mean)):
        logger.log_scalar(f"eval/{name}", value, step=iteration)


def log_window(logger, state: LoopState, eps: float, seconds: float, circuit: dict | None = None) -> None:
    """The train/* and time/* scalars of the log window that ends at ``state.iteration``, and a
    PQC's circuit/* counts so far (``models.shots.execution_counts``; none for an NN)."""
    step = state.iteration
    logger.log_scalar("train/loss", float(np.mean(state.window_loss)), step=step)
    logger.log_scalar("train/epsilon", eps, step=step)
    logger.log_scalar("time/steps_per_s", (step - state.window_it0) / max(seconds, 1e-9), step=step)
    logger.log_scalar("time/wall_s", state.elapsed_s, step=step)
    logger.log_scalar("time/cpu_s", state.cpu_s, step=step)
    for phase, phase_seconds in state.phase_s.items():
        logger.log_scalar(f"time/{phase}_s", phase_seconds, step=step)
    for name, count in (circuit or {}).items():
        logger.log_scalar(f"circuit/{name}", count, step=step)


def summary_of(state: LoopState, cfg: Config, n_params: int, mode: str, circuit: dict | None = None) -> dict:
    """What ``train`` returns (the run's ``summary.json`` without its labels); a PQC's ``circuit``
    counts (executions and shots by phase, ``models.shots.execution_counts``) when given."""
    world = cfg.env
    extra = {"circuit": dict(circuit)} if circuit else {}
    return {
        "params": n_params,
        "solved": state.solved,
        "steps_to_solve": state.steps_to_solve if state.solved else (
            cfg.max_iterations if world.solved_threshold is not None else None),
        "best_eval_reward": state.best_eval_reward,
        "best_eval_iteration": state.best_eval_iteration,
        "best_eval_goals": state.best_eval_goals,
        "final_eval_reward": state.last_eval_reward,
        "iterations": state.iteration,
        "max_iterations": cfg.max_iterations,
        "wall_time_s": state.elapsed_s,
        "cpu_time_s": state.cpu_s,
        "episodes": state.episodes,
        "eval_mode": mode,
        "phase_s": dict(state.phase_s),
        **extra,
    }


def save(state: LoopState, clock: Clock, agent: Agent, buffer, env, path: Path) -> None:
    clock.stamp(state)
    state.last_checkpoint = state.iteration
    state.circuit = execution_counts(agent.actor)
    ckpt.save_checkpoint(path, loss_module=agent.loss_module, optimizer=agent.optimizer, buffer=buffer,
                         target_updater=agent.target_updater, loop_state=dict(state.__dict__),
                         env_snapshot=snapshot_wrapper(env).episode_snapshot(),
                         trained_on=ckpt.trained_on_of(path.parent, env))


class Run:
    """One run, built as the single run of ``plan`` builds it (resumed from its checkpoint if it
    has one): its env, agent, replay buffer, logs, checkpoint and counters (``state``), and one
    method per step of the loop (``loop.run_loop``).

    ``alone``: the only run of its process (a tqdm bar or progress lines as ``progress`` says, and
    no random streams to swap); else one run of a group, quiet."""

    def __init__(self, plan: RunPlan, command: str | None = None, alone: bool = True):
        cfg, run_dir = plan.config, Path(plan.run_dir)
        self.plan, self.cfg, self.run_dir, self.alone = plan, cfg, run_dir, alone
        world, algo = cfg.env, cfg.algo
        self.max_steps = max_steps = world.max_episode_steps
        self.closed = False
        self.episode_ended = False
        seed_everything(cfg.seed)

        self.env = env = make_env(world.kind, world.gym_id, max_episode_steps=max_steps,
                                  **world_options(world), device=cfg.device)
        self.mode = mode = plan.eval_mode
        self.eval_env = make_eval_env(world.kind, world.gym_id,
                                      n_envs=eval_env_count(mode, cfg.eval.episodes),
                                      max_episode_steps=max_steps, **world_options(world),
                                      device=cfg.device)
        self.agent = agent = build_agent(plan, env)
        add_to_meta(run_dir, params=agent.n_params)
        self.buffer = buffer = make_replay_buffer(algo.buffer_size, algo.batch_size, kind=cfg.buffer.kind,
                                                  alpha=cfg.buffer.alpha, beta=cfg.buffer.beta)

        self.state = LoopState()
        self.checkpoint_path = checkpoint_path = RunDir(run_dir).checkpoint_path
        payload = (ckpt.load_checked(checkpoint_path, agent.loss_module, trained_on=ckpt.trained_on_of(run_dir, env))
                   if checkpoint_path.is_file() else None)
        self.fresh = payload is None
        if payload is None:
            env.set_seed(cfg.seed)
        elif payload["env_snapshot"] is not None:
            snapshot_wrapper(env).restore_next_reset(payload["env_snapshot"])
        # a checkpoint taken mid-episode: the collector's first steps replay that episode's actions
        replay = len(payload["env_snapshot"].get("actions", ())) if payload and payload["env_snapshot"] else 0
        random_frames = cfg.init_random_frames if payload is None else 0
        self.collector = make_collector(env, agent.policy, init_random_frames=random_frames,
                                        total_frames=random_frames + replay + cfg.max_iterations + 1)
        if payload is not None:
            self.state = LoopState(**ckpt.restore_checkpoint(payload, optimizer=agent.optimizer, buffer=buffer,
                                                             target_updater=agent.target_updater))
            truncate_scalars(RunDir(run_dir).scalars_path, self.state.iteration, payload["scalars"])
            print(f"resuming from {checkpoint_path} at iteration {self.state.iteration}", flush=True)
        # the CSV logger (no checkpoint: the CSVs start afresh), then logger.extra's
        self.logger = make_loggers(ScalarLogger(run_dir, fresh=payload is None), cfg.logger.extra, run_dir)
        remove_empty_dirs(run_dir)
        self.frames = iter(self.collector)
        if replay:  # the stopped episode up to the checkpoint's step; its transitions are in the buffer
            for _ in range(replay):
                next(self.frames)
            ckpt.set_rng_states(payload["rng"])  # the policy drew numbers for the actions it did not take
        if payload is not None:  # after the collector's probe and the replay, which the counts already hold
            set_execution_counts(agent.actor, self.state.circuit)
            record_resume(run_dir, self.state.iteration, command)  # the resume happens: its every step has worked
        self.bar = tqdm(total=cfg.init_random_frames if payload is None else cfg.max_iterations,
                        initial=0 if payload is None else self.state.iteration,
                        disable=not (alone and show_progress(cfg.progress)),
                        desc="random" if payload is None else "train", unit="it", dynamic_ncols=True,
                        file=sys.stderr)
        self.lines = alone and show_progress_lines(cfg.progress)
        self.progress = ProgressLines(cfg.max_iterations)
        self.clock = Clock.going_on_from(self.state)
        self.progress.start(self.state.iteration)
        self.window_t0 = time.perf_counter()
        # the run's own random streams, from here on swapped in around its every call (a group)
        self.rng = None if alone else ckpt.rng_states()

    @contextlib.contextmanager
    def streams(self):
        """The run's random streams as the global generators while inside (none to swap for a run
        alone in its process): in a group, each run draws the numbers of its single run."""
        if self.rng is None:
            yield
            return
        ckpt.set_rng_states(self.rng)
        try:
            yield
        finally:
            self.rng = ckpt.rng_states()

    @property
    def done(self) -> bool:
        """Solved, or at the end of its budget."""
        return self.state.solved or self.state.iteration >= self.cfg.max_iterations

    def evaluate(self, iteration: int) -> None:
        """Greedy evaluation at ``iteration``: the eval/* scalars, the best and last rewards, solved."""
        cfg, state = self.cfg, self.state
        t0 = time.perf_counter()
        result = evaluate(self.eval_env, self.agent.actor, n_episodes=cfg.eval.episodes, max_steps=self.max_steps,
                          mode=self.mode, seed=eval_seed(cfg.seed, iteration))
        state.phase_s["eval"] += time.perf_counter() - t0
        record_eval(state, self.logger, result, iteration, cfg.env.solved_threshold)

    def warm_up(self, stop: StopRequest) -> None:
        """A fresh run's random warm-up, its first evaluation (and the check that one episode may
        stand for ten); nothing for a resumed run."""
        if not self.fresh:
            return
        cfg, state = self.cfg, self.state
        if self.lines:
            print(f"random warm-up: {cfg.init_random_frames} steps", file=sys.stderr, flush=True)
        state.phase_s["env"] += random_warm_up(self.frames, self.buffer, cfg.init_random_frames, self.bar, stop,
                                               boundaries=cfg.algo.boundary == "released")
        self.evaluate(0)
        if self.mode == "single-deterministic" and not check_deterministic(
                self.eval_env, self.agent.actor, max_steps=self.max_steps, seed=eval_seed(cfg.seed, 0)):
            raise RuntimeError("two greedy evaluation episodes from two resets differ: the env is not "
                               "deterministic, so evaluating one episode for ten would be wrong")
        self.bar.reset(total=cfg.max_iterations)
        self.bar.set_description("train")
        self.progress.start(state.iteration)
        self.window_t0 = time.perf_counter()

    # -- the loop's steps, in its order

    def set_epsilon(self) -> None:
        eps = self.cfg.algo.eps
        self.agent.egreedy.eps.fill_(epsilon_at(self.state.iteration, start=eps.start, minimum=eps.min,
                                                factor=eps.factor, every=eps.every))

    def collect(self):
        """One epsilon-greedy step of the env."""
        return next(self.frames)

    def extend(self, step) -> None:
        """``step`` into the replay buffer (``algo.boundary=released``: a masked pair at each boundary)."""
        if self.cfg.algo.boundary == "released":
            self.buffer.extend(with_validity(step, True))
            if step["next", "done"].any():
                self.buffer.extend(boundary_entry(step))
        else:
            self.buffer.extend(step)

    def sample(self):
        """64 transitions (uniformly, unless ``buffer.kind=prioritized``)."""
        return self.buffer.sample()

    def loss(self, batch) -> torch.Tensor:
        return dqn_loss(self.agent, batch)

    def optimizer_step(self, loss: torch.Tensor) -> None:
        optimizer_step(self.agent.optimizer, loss)

    def update_priorities(self, batch) -> None:
        """``buffer.kind=prioritized``: the loss's td_error becomes the batch's priorities (a
        uniform buffer: does nothing)."""
        self.buffer.update_tensordict_priority(batch)

    def update_target(self) -> None:
        self.agent.target_updater.step()

    def advance(self, step, loss: torch.Tensor, env_s: float, learn_s: float) -> None:
        """The iteration is done: its loss into the log window, its seconds, the episode count (and
        the train/episode_reward of an episode it ended)."""
        state = self.state
        state.window_loss.append(loss.item())
        state.phase_s["env"] += env_s
        state.phase_s["learn"] += learn_s
        state.iteration += 1
        self.episode_ended = bool(step["next", "done"].any())
        if self.episode_ended:
            state.episodes += 1
            self.logger.log_scalar("train/episode_reward", float(step["next", "episode_reward"].sum()),
                                   step=state.iteration)

    def evaluate_due(self) -> None:
        if self.state.iteration % self.cfg.eval.every == 0:
            self.evaluate(self.state.iteration)

    def log_due(self) -> None:
        """The train/* and time/* scalars every ``log_every`` (and at the end); the progress."""
        cfg, state, egreedy = self.cfg, self.state, self.agent.egreedy
        if state.iteration % cfg.log_every == 0 or state.solved or state.iteration == cfg.max_iterations:
            now = self.clock.stamp(state)
            log_window(self.logger, state, float(egreedy.eps), seconds=now - self.window_t0,
                       circuit=execution_counts(self.agent.actor))
            self.bar.set_postfix(eps=f"{float(egreedy.eps):.3f}", eval=f"{state.last_eval_reward:.2f}",
                                 refresh=False)
            state.window_loss, state.window_it0, self.window_t0 = [], state.iteration, now
        self.bar.update(1)
        if self.lines and (self.progress.due() or state.solved or state.iteration == cfg.max_iterations):
            print(self.progress.line(state.iteration, f"eps {float(egreedy.eps):.3f}, last eval "
                                                      f"reward {state.last_eval_reward:.2f}"),
                  file=sys.stderr, flush=True)

    def checkpoint_due(self, stop: StopRequest) -> None:
        """Periodic checkpoints where the env was just reset (nothing to replay on resume);
        starting the search checkpoint_every - max_episode_steps after the last one keeps the gap
        (and what a killed job loses) at most checkpoint_every iterations. A stop checkpoints at
        once, mid-episode too: the snapshot holds the episode's actions."""
        state = self.state
        due = state.iteration - state.last_checkpoint >= max(1, self.cfg.checkpoint_every - self.max_steps)
        if (self.episode_ended and due) or stop.signum is not None:
            self.save()

    def save(self) -> None:
        """The run's checkpoint at its current iteration."""
        save(self.state, self.clock, self.agent, self.buffer, self.env, self.checkpoint_path)

    def finish(self) -> dict:
        """The run is done: its last checkpoint (for ``qdrl_torchrl.evaluate``), and its result;
        closes it."""
        self.save()
        self.close()
        self.clock.stamp(self.state)
        return summary_of(self.state, self.cfg, self.agent.n_params, self.mode,
                          circuit=execution_counts(self.agent.actor))

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.bar.close()
        self.collector.shutdown()
        self.eval_env.close()
        self.logger.close()


class SingleRuns:
    """Members that are single runs (:class:`Run`), trained side by side by ``loop.run_loop``: one
    run alone (``train``), or the members of a group whose config a stack does not take
    (``lockstep.stacks``). Each method does its step for every active run, inside the run's own
    random streams, so each run draws the numbers of its single run."""

    def __init__(self, plans: list[RunPlan], command: str | None = None):
        self.plans = plans
        self.runs: list[Run] = []
        self.progress = ProgressLines(plans[0].config.max_iterations)
        try:
            for plan in plans:  # each built from its seed, as its single run is
                self.runs.append(Run(plan, command, alone=len(plans) == 1))
        except BaseException:
            self.close()
            raise

    def active(self) -> list[int]:
        return [k for k, run in enumerate(self.runs) if not run.closed]

    def _each(self, method: str, *per_run) -> list:
        """``run.method(*args)`` of every active run in its streams, with ``per_run[i][j]`` the
        ``i``-th argument of the ``j``-th active run."""
        out = []
        for j, k in enumerate(self.active()):
            run = self.runs[k]
            if run.rng is None:  # a run alone: no streams to swap (its loop costs what it did)
                out.append(getattr(run, method)(*(args[j] for args in per_run)))
                continue
            with run.streams():
                out.append(getattr(run, method)(*(args[j] for args in per_run)))
        return out

    def warm_up(self, stop: StopRequest) -> None:
        self._each("warm_up", [stop] * len(self.runs))
        self.progress.start(min(r.state.iteration for r in self.runs))

    def set_epsilon(self) -> None:
        self._each("set_epsilon")

    def collect(self) -> list:
        return self._each("collect")

    def extend(self, steps: list) -> None:
        self._each("extend", steps)

    def sample(self) -> list:
        return self._each("sample")

    def loss(self, batches: list) -> list:
        return self._each("loss", batches)

    def optimizer_step(self, losses: list) -> None:
        self._each("optimizer_step", losses)

    def update_priorities(self, batches: list) -> None:
        self._each("update_priorities", batches)

    def update_target(self) -> None:
        self._each("update_target")

    def advance(self, steps: list, losses: list, env_s: float, learn_s: float) -> None:
        n = len(self.active())
        # a group's seconds shared among its runs (a run alone: all of them its own)
        self._each("advance", steps, losses, [env_s / n] * n, [learn_s / n] * n)

    def evaluate_due(self) -> None:
        self._each("evaluate_due")

    def log_due(self) -> None:
        self._each("log_due")

    def done(self) -> list[int]:
        """The active runs that are done (solved, or at the end of their budgets)."""
        return [k for k in self.active() if self.runs[k].done]

    def finish(self, k: int) -> dict:
        with self.runs[k].streams():
            return self.runs[k].finish()

    def report(self) -> None:
        """A group's progress line every 30 s (a run alone prints its own, :meth:`Run.log_due`)."""
        runs, active = self.runs, self.active()
        if len(runs) == 1 or runs[0].cfg.progress is False or not (self.progress.due() or not active):
            return
        last = [r.state.last_eval_reward for r in ([runs[k] for k in active] or runs)
                if r.state.last_eval_reward is not None] or [float("nan")]
        print(f"lockstep group of {len(runs)} (single runs): " + self.progress.line(
            max(r.state.iteration for r in runs), f"{len(runs) - len(active)} done, last eval reward "
                                                  f"{sum(last) / len(last):.2f} (members' mean)"),
              file=sys.stderr, flush=True)

    def checkpoint_due(self, stop: StopRequest) -> None:
        self._each("checkpoint_due", [stop] * len(self.active()))

    def iteration(self) -> int:
        """The first active run's iteration (what a stop names)."""
        return self.runs[self.active()[0]].state.iteration

    def compacted(self):
        return self  # a run that is done costs nothing: it is closed

    def close(self) -> None:
        for run in self.runs:
            run.close()
