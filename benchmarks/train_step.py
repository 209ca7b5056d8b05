"""Wall-clock per 1,000 training iterations, with the paper's evaluation protocol, and its split.

    python benchmarks/train_step.py                       # 5x5: NN (256;128), PQC-1 L=36, PQC-3 L=24
    python benchmarks/train_step.py --worlds 3x3 5x5 dynamic --iterations 1000
    python benchmarks/train_step.py --worlds dynamic --arches pqc1 --iterations 100 --threads 1 2
    python benchmarks/train_step.py --eval-overhead --worlds dynamic

An untrained, fixed-seed policy runs ``--iterations`` iterations (after 1,000 random frames,
not timed) on ``--threads`` torch threads, evaluating 10 greedy episodes at iteration 0 and every
100. Split: ``env`` = bare gymnasium steps (measured separately), ``torchrl`` = the collector's
and replay buffer's overhead around them, ``learner`` = sample + double-DQN loss + backward +
Adam + target update, ``eval`` = the evaluations. A run shorter than 1,000 iterations is scaled
per part: the training parts per iteration, the evaluations per evaluation (11 in 1,000
iterations). Prints one row per (world, arch, threads).

``--eval-overhead``: the cost of an evaluated episode step against one bare physics action. The
evaluation's episodes are played again, action for action, in the same envs without a policy;
the ratio of the two times per step is the evaluation's overhead (1.0: none).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR, to_config
from qdrl_torchrl.training.environments import make_env, make_eval_env, make_gym_env
from qdrl_torchrl.training.evaluation import episode_seeds, eval_seed, run_episodes
from qdrl_torchrl.plan import make_plan
from qdrl_torchrl.training.loop import train
from qdrl_torchrl.training.single import build_agent

ARCHES = {"nn": "+model=nn-256x128", "pqc1": "+model=pqc1-L36", "pqc3": "+model=pqc3-L24"}
DYNAMIC = {"nn": "+model=nn-256x128", "pqc1": "+model=pqc1-L24", "pqc3": "+model=pqc3-L16"}


def bare_env_ms(kind: str, gym_id: str, steps: int = 2000, clock=time.perf_counter) -> float:
    """ms of one gymnasium step with random actions (resets included), by ``clock``."""
    env = make_gym_env(kind, gym_id, max_episode_steps=200)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    t0 = clock()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        if term or trunc:
            env.reset()
    env.close()
    return (clock() - t0) / steps * 1e3


def config_for(world: str, arch: str, iterations: int):
    overrides = [f"env={world}", (DYNAMIC if world == "dynamic" else ARCHES)[arch], "seed=0",
                 f"max_iterations={iterations}", "init_random_frames=1000", "progress=false",
                 "env.solved_threshold=null"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    return to_config(cfg)


def measure(world: str, arch: str, iterations: int, threads: int) -> dict:
    torch.set_num_threads(threads)
    config = config_for(world, arch, iterations)
    with tempfile.TemporaryDirectory() as tmp:
        result = train(make_plan(config).with_run(Path(tmp), config.seed))
    torch.set_num_threads(1)
    phase = result["phase_s"]
    # the random-fill frames are in phase["env"] too: scale them out by their share of steps
    per_step_env = phase["env"] / (iterations + config.init_random_frames)
    env_total = per_step_env * iterations
    bare = bare_env_ms(config.env.kind, config.env.gym_id) * iterations / 1e3
    fill_s = per_step_env * config.init_random_frames
    train_s = result["wall_time_s"] - fill_s - phase["eval"]
    per_evaluation = phase["eval"] / (iterations // config.eval.every + 1)
    eval_per_1000 = per_evaluation * (1000 // config.eval.every + 1)
    return {
        "world": world, "arch": arch, "threads": threads, "params": result["params"],
        "s_per_1000": train_s / iterations * 1000 + eval_per_1000,
        "env": bare / iterations * 1000, "torchrl": (env_total - bare) / iterations * 1000,
        "learner": phase["learn"] / iterations * 1000, "eval": eval_per_1000,
        "eval_mode": result["eval_mode"],
    }


def eval_overhead(world: str, arch: str, repeats: int = 5) -> dict:
    """ms per evaluated episode step and per bare action of the same episodes.

    Medians over ``repeats`` evaluations (each followed by its replay), and the ratio of the
    fastest evaluation to the fastest replay (the least disturbed by other load).
    """
    config = config_for(world, arch, 1000)
    world_cfg = config.env
    env = make_env(world_cfg.kind, world_cfg.gym_id, max_episode_steps=world_cfg.max_episode_steps)
    torch.manual_seed(0)
    actor = build_agent(make_plan(config), env).actor
    env.close()
    eval_envs = make_eval_env(world_cfg.kind, world_cfg.gym_id, n_envs=config.eval.episodes,
                              max_episode_steps=world_cfg.max_episode_steps)
    evaluated, bare = [], []
    for r in range(repeats):
        seed = eval_seed(0, 100 * r)
        t0 = time.perf_counter()
        episodes = run_episodes(eval_envs, actor, max_steps=world_cfg.max_episode_steps, seed=seed)
        t1 = time.perf_counter()
        steps = int(episodes.lengths.sum())
        replay_s = 0.0
        for gym_env, episode_seed, actions, length in zip(eval_envs.envs, episode_seeds(seed, len(eval_envs.envs)),
                                                          episodes.actions.tolist(), episodes.lengths.tolist()):
            gym_env.reset(seed=episode_seed)
            gym_env.reset()
            t2 = time.perf_counter()
            for action in actions[:length]:
                gym_env.step(action)
            replay_s += time.perf_counter() - t2
        evaluated.append((t1 - t0) / steps * 1e3)
        bare.append(replay_s / steps * 1e3)
    eval_envs.close()
    return {"world": world, "arch": arch, "episodes": config.eval.episodes, "steps": steps,
            "eval_ms": statistics.median(evaluated), "bare_ms": statistics.median(bare),
            "ratio": statistics.median(e / b for e, b in zip(evaluated, bare)),
            "best_ratio": min(evaluated) / min(bare)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", nargs="+", default=["5x5"])
    parser.add_argument("--arches", nargs="+", help="default: nn pqc1 pqc3 (--eval-overhead: nn)")
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--threads", nargs="+", type=int, default=[1])
    parser.add_argument("--eval-overhead", action="store_true",
                        help="time evaluated episode steps against bare actions instead")
    args = parser.parse_args()
    torch.set_num_threads(1)
    import qdrl_torchrl  # noqa: F401

    gym.logger.min_level = 40
    if args.eval_overhead:
        print(f"{'world':8} {'arch':5} {'episodes':>8} {'steps':>6} {'eval ms/step':>12} {'bare ms/action':>14} "
              f"{'ratio':>6} {'best':>5}")
        for world in args.worlds:
            for arch in args.arches or ["nn"]:
                r = eval_overhead(world, arch)
                print(f"{r['world']:8} {r['arch']:5} {r['episodes']:8d} {r['steps']:6d} {r['eval_ms']:12.3f} "
                      f"{r['bare_ms']:14.3f} {r['ratio']:6.2f} {r['best_ratio']:5.2f}", flush=True)
        return
    print(f"{'world':8} {'arch':5} {'thr':>3} {'params':>7} {'s/1000 it':>10} {'env':>7} {'torchrl':>8} "
          f"{'learner':>8} {'eval':>7}  eval mode")
    for world in args.worlds:
        for arch in args.arches or list(ARCHES):
            for threads in args.threads:
                r = measure(world, arch, args.iterations, threads)
                print(f"{r['world']:8} {r['arch']:5} {r['threads']:3d} {r['params']:7d} {r['s_per_1000']:10.2f} "
                      f"{r['env']:7.2f} {r['torchrl']:8.2f} {r['learner']:8.2f} {r['eval']:7.2f}  "
                      f"{r['eval_mode']}", flush=True)
    print("columns env..eval: seconds per 1,000 iterations spent in each part")


if __name__ == "__main__":
    main()
