"""The double-DQN training loop, top to bottom like CleanRL's.

collect one step -> store -> sample 64 -> loss -> optimizer step -> target update ->
epsilon schedule -> evaluate (every ``eval.every``) -> log -> checkpoint (at episode ends).

SIGINT, SIGTERM and SIGUSR2 stop the loop after the iteration in progress, with a checkpoint (``signals``).
Progress: a tqdm bar on a terminal from the first random step, else (``progress=auto`` in a
batch job's log) one plain line every 30 s of wall-clock (:class:`ProgressLines`).
"""

from __future__ import annotations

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
from qdrl_torchrl.plan import RunPlan, world_is_static  # noqa: F401  (world_is_static: also imported from here)
from qdrl_torchrl.training.evaluation import check_deterministic, eval_env_count, eval_seed, evaluate
from qdrl_torchrl.rundir import CHECKPOINT, ScalarLogger, add_to_meta, record_resume, remove_empty_dirs, truncate_scalars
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


def train(plan: RunPlan, command: str | None = None) -> dict:
    """Train the run of ``plan`` (its seed and run dir fixed), resuming from its checkpoint if
    there is one; a resume is recorded in ``meta.json`` with ``command`` (default: as typed)."""
    cfg, run_dir = plan.config, Path(plan.run_dir)
    world, algo, eps = cfg.env, cfg.algo, cfg.algo.eps
    max_steps = world.max_episode_steps
    seed_everything(cfg.seed)

    env = make_env(world.kind, world.gym_id, max_episode_steps=max_steps,
                   **world_options(world), device=cfg.device)
    mode = plan.eval_mode
    eval_env = make_eval_env(world.kind, world.gym_id,
                             n_envs=eval_env_count(mode, cfg.eval.episodes),
                             max_episode_steps=max_steps, **world_options(world),
                             device=cfg.device)
    agent = build_agent(plan, env)
    add_to_meta(run_dir, params=agent.n_params)
    actor, egreedy = agent.actor, agent.egreedy
    buffer = make_replay_buffer(algo.buffer_size, algo.batch_size, kind=cfg.buffer.kind, alpha=cfg.buffer.alpha,
                                beta=cfg.buffer.beta)

    state = LoopState()
    checkpoint_path = run_dir / CHECKPOINT
    payload = (ckpt.load_checked(checkpoint_path, agent.loss_module, trained_on=ckpt.trained_on_of(run_dir, env))
               if checkpoint_path.is_file() else None)
    if payload is None:
        env.set_seed(cfg.seed)
    elif payload["env_snapshot"] is not None:
        snapshot_wrapper(env).restore_next_reset(payload["env_snapshot"])
    # a checkpoint taken mid-episode: the collector's first steps replay that episode's actions
    replay = len(payload["env_snapshot"].get("actions", ())) if payload and payload["env_snapshot"] else 0
    random_frames = cfg.init_random_frames if payload is None else 0
    collector = make_collector(env, agent.policy, init_random_frames=random_frames,
                               total_frames=random_frames + replay + cfg.max_iterations + 1)
    if payload is not None:
        state = LoopState(**ckpt.restore_checkpoint(payload, optimizer=agent.optimizer, buffer=buffer,
                                                    target_updater=agent.target_updater))
        truncate_scalars(run_dir / "scalars", state.iteration, payload["scalars"])
        print(f"resuming from {checkpoint_path} at iteration {state.iteration}", flush=True)
    # the CSV logger (no checkpoint: the CSVs start afresh), then logger.extra's
    logger = make_loggers(ScalarLogger(run_dir, fresh=payload is None), cfg.logger.extra, run_dir)
    remove_empty_dirs(run_dir)
    frames = iter(collector)
    if replay:  # the stopped episode up to the checkpoint's step; its transitions are in the buffer
        for _ in range(replay):
            next(frames)
        ckpt.set_rng_states(payload["rng"])  # the policy drew numbers for the actions it did not take
    if payload is not None:  # after the collector's probe and the replay, which the counts already hold
        set_execution_counts(agent.actor, state.circuit)
        record_resume(run_dir, state.iteration, command)  # the resume happens: its every step has worked
    stop = StopRequest()
    bar = tqdm(total=cfg.init_random_frames if payload is None else cfg.max_iterations,
               initial=0 if payload is None else state.iteration, disable=not show_progress(cfg.progress),
               desc="random" if payload is None else "train", unit="it", dynamic_ncols=True, file=sys.stderr)
    lines = show_progress_lines(cfg.progress)
    progress = ProgressLines(cfg.max_iterations)

    def run_eval(iteration: int) -> None:
        t0 = time.perf_counter()
        result = evaluate(eval_env, actor, n_episodes=cfg.eval.episodes, max_steps=max_steps,
                          mode=mode, seed=eval_seed(cfg.seed, iteration))
        state.phase_s["eval"] += time.perf_counter() - t0
        state.last_eval_reward = result.reward_mean
        if result.reward_mean > state.best_eval_reward:
            state.best_eval_reward = result.reward_mean
            state.best_eval_iteration = iteration
            state.best_eval_goals = result.goals
        if world.solved_threshold is not None and result.reward_mean > world.solved_threshold and not state.solved:
            state.solved, state.steps_to_solve = True, iteration
        for name, value in (("reward_mean", result.reward_mean), ("reward_std", result.reward_std),
                            ("goals", result.goals), ("episode_length_mean", result.length_mean)):
            logger.log_scalar(f"eval/{name}", value, step=iteration)

    clock = Clock.going_on_from(state)
    progress.start(state.iteration)

    def progress_line() -> None:
        print(progress.line(state.iteration, f"eps {float(egreedy.eps):.3f}, last eval reward "
                                             f"{state.last_eval_reward:.2f}"), file=sys.stderr, flush=True)

    try:
        with stop:
            if payload is None:
                if lines:
                    print(f"random warm-up: {cfg.init_random_frames} steps", file=sys.stderr, flush=True)
                state.phase_s["env"] += random_warm_up(frames, buffer, cfg.init_random_frames, bar, stop,
                                                       boundaries=algo.boundary == "released")
                run_eval(0)
                if mode == "single-deterministic" and not check_deterministic(
                        eval_env, actor, max_steps=max_steps, seed=eval_seed(cfg.seed, 0)):
                    raise RuntimeError("two greedy evaluation episodes from two resets differ: the env is not "
                                       "deterministic, so evaluating one episode for ten would be wrong")
                bar.reset(total=cfg.max_iterations)
                bar.set_description("train")
                progress.start(state.iteration)

            window_t0 = time.perf_counter()
            while state.iteration < cfg.max_iterations and not state.solved:
                # 1. act: one epsilon-greedy step, stored in the replay buffer
                t0 = time.perf_counter()
                egreedy.eps.fill_(epsilon_at(state.iteration, start=eps.start, minimum=eps.min,
                                             factor=eps.factor, every=eps.every))
                step = next(frames)
                if algo.boundary == "released":  # the released buffer: a masked pair at each boundary
                    buffer.extend(with_validity(step, True))
                    if step["next", "done"].any():
                        buffer.extend(boundary_entry(step))
                else:
                    buffer.extend(step)
                t1 = time.perf_counter()
                # 2. learn: one gradient step on 64 sampled transitions (uniformly, unless
                # buffer.kind=prioritized: then the loss's td_error becomes their priorities)
                batch = buffer.sample()
                state.window_loss.append(dqn_update(agent, batch))
                buffer.update_tensordict_priority(batch)  # a uniform buffer: does nothing
                t2 = time.perf_counter()
                state.phase_s["env"] += t1 - t0
                state.phase_s["learn"] += t2 - t1
                state.iteration += 1
                episode_ended = bool(step["next", "done"].any())
                if episode_ended:
                    state.episodes += 1
                    logger.log_scalar("train/episode_reward", float(step["next", "episode_reward"].sum()),
                                      step=state.iteration)

                # 3. evaluate, log, checkpoint
                if state.iteration % cfg.eval.every == 0:
                    run_eval(state.iteration)
                if state.iteration % cfg.log_every == 0 or state.solved or state.iteration == cfg.max_iterations:
                    now = clock.stamp(state)
                    log_window(logger, state, float(egreedy.eps), seconds=now - window_t0,
                               circuit=execution_counts(agent.actor))
                    bar.set_postfix(eps=f"{float(egreedy.eps):.3f}", eval=f"{state.last_eval_reward:.2f}",
                                    refresh=False)
                    state.window_loss, state.window_it0, window_t0 = [], state.iteration, now
                bar.update(1)
                if lines and (progress.due() or state.solved or state.iteration == cfg.max_iterations):
                    progress_line()
                # Periodic checkpoints where the env was just reset (nothing to replay on resume);
                # starting the search checkpoint_every - max_episode_steps after the last one keeps
                # the gap (and what a killed job loses) at most checkpoint_every iterations. A stop
                # checkpoints at once, mid-episode too: the snapshot holds the episode's actions.
                due = state.iteration - state.last_checkpoint >= max(1, cfg.checkpoint_every - max_steps)
                if (episode_ended and due) or stop.signum is not None:
                    save(state, clock, agent, buffer, env, checkpoint_path)
                    if stop.signum is not None:
                        raise Interrupted(stop.signum, state.iteration)
            # The final checkpoint is for `qdrl_torchrl.evaluate`; the run's summary marks it complete.
            save(state, clock, agent, buffer, env, checkpoint_path)
    finally:
        bar.close()
        collector.shutdown()
        eval_env.close()
        logger.close()
    clock.stamp(state)
    return summary_of(state, cfg, agent.n_params, mode, circuit=execution_counts(agent.actor))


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


def dqn_update(agent: Agent, batch) -> float:
    """One double-DQN gradient step on ``batch`` and the target network's update; the loss (with
    ``algo.boundary=released``, the batch's boundary pairs masked out and counted in its mean)."""
    loss = agent.loss_module(batch)["loss"]
    if "valid" in batch.keys():
        loss = masked_mean(loss, batch["valid"])
    agent.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    agent.optimizer.step()
    agent.target_updater.step()
    return loss.item()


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
