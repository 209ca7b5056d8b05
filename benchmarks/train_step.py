"""Wall-clock per 1,000 training iterations, with the paper's evaluation protocol, and its split.

    python benchmarks/train_step.py                       # 5x5: NN (256;128), PQC-1 L=36, PQC-3 L=24
    python benchmarks/train_step.py --worlds 3x3 5x5 dynamic --iterations 1000

An untrained, fixed-seed policy runs ``--iterations`` iterations (after 1,000 random frames,
not timed) on one torch thread, evaluating 10 greedy episodes at iteration 0 and every 100.
Split: ``env`` = bare gymnasium steps (measured separately), ``torchrl`` = the collector's and
replay buffer's overhead around them, ``learner`` = sample + double-DQN loss + backward + Adam +
target update, ``eval`` = the evaluations. Prints one row per (world, arch).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR, to_config
from qdrl_torchrl.training.environments import make_gym_env
from qdrl_torchrl.training.loop import train

ARCHES = {"nn": "+model=nn-256x128", "pqc1": "+model=pqc1-L36", "pqc3": "+model=pqc3-L24"}
DYNAMIC = {"nn": "+model=nn-256x128", "pqc1": "+model=pqc1-L24", "pqc3": "+model=pqc3-L16"}


def bare_env_ms(kind: str, gym_id: str, steps: int = 2000) -> float:
    env = make_gym_env(kind, gym_id, max_episode_steps=200)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(env.action_space.n)))
        if term or trunc:
            env.reset()
    env.close()
    return (time.perf_counter() - t0) / steps * 1e3


def measure(world: str, arch: str, iterations: int) -> dict:
    overrides = [f"env={world}", (DYNAMIC if world == "dynamic" else ARCHES)[arch], "seed=0",
                 f"max_iterations={iterations}", "init_random_frames=1000", "progress=false",
                 "env.solved_threshold=null"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    config = to_config(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        result = train(config, Path(tmp))
    phase = result["phase_s"]
    # the random-fill frames are in phase["env"] too: scale them out by their share of steps
    per_step_env = phase["env"] / (iterations + config.init_random_frames)
    env_total = per_step_env * iterations
    bare = bare_env_ms(config.env.kind, config.env.gym_id) * iterations / 1e3
    fill_s = per_step_env * config.init_random_frames
    total = result["wall_time_s"] - fill_s
    return {
        "world": world, "arch": arch, "params": result["params"],
        "s_per_1000": total / iterations * 1000,
        "env": bare / iterations * 1000, "torchrl": (env_total - bare) / iterations * 1000,
        "learner": phase["learn"] / iterations * 1000, "eval": phase["eval"] / iterations * 1000,
        "eval_mode": result["eval_mode"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", nargs="+", default=["5x5"])
    parser.add_argument("--arches", nargs="+", default=list(ARCHES))
    parser.add_argument("--iterations", type=int, default=1000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    import qdrl_torchrl  # noqa: F401

    gym.logger.min_level = 40
    print(f"{'world':8} {'arch':5} {'params':>7} {'s/1000 it':>10} {'env':>7} {'torchrl':>8} "
          f"{'learner':>8} {'eval':>7}  eval mode")
    for world in args.worlds:
        for arch in args.arches:
            r = measure(world, arch, args.iterations)
            print(f"{r['world']:8} {r['arch']:5} {r['params']:7d} {r['s_per_1000']:10.2f} {r['env']:7.2f} "
                  f"{r['torchrl']:8.2f} {r['learner']:8.2f} {r['eval']:7.2f}  {r['eval_mode']}", flush=True)
    print("columns env..eval: seconds per 1,000 iterations spent in each part")


if __name__ == "__main__":
    main()
