"""Evaluate a run's checkpoint with the greedy policy: ``python -m qdrl_torchrl.evaluate run_dir=...``.

Prints the mean and std of the total reward and how many episodes reached the goal; with
``out=`` it also draws one greedy episode (``.png``: the trajectory on the world's map, Turtlebot
worlds only; ``.gif``: an animation of the env's rendered frames). Options (``--help``):
``run_dir`` (required), ``episodes``, ``seed``, ``out``, each as ``key=value`` or ``--key value``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import torch
from tensordict import TensorDict

from qdrl_torchrl.cli import Parser, positive_int
from qdrl_torchrl.config import ConfigError
from qdrl_torchrl.rundir import RunDir
from qdrl_torchrl.trained import load_agent
from qdrl_torchrl.training.environments import make_eval_env, make_gym_env, world_options
from qdrl_torchrl.training.evaluation import eval_env_count, evaluate

OUT_SUFFIXES = (".png", ".gif")


def non_negative_int(text: str) -> int:
    """An evaluation seed: an integer >= 0 (what gymnasium's ``reset(seed=...)`` takes)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; got {value}")
    return value


def parse_args(argv: list[str] | None = None):
    parser = Parser(prog="python -m qdrl_torchrl.evaluate",
                    description="Score a trained run's checkpoint with the greedy policy.")
    parser.add_argument("--run-dir", required=True, type=Path,
                        help="the run directory (holds checkpoint.pt and config.yaml)")
    parser.add_argument("--episodes", type=positive_int, default=None,
                        help="evaluation episodes (default: the run's evaluation protocol)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of the evaluation episodes, an integer >= 0 (default 0)")
    parser.add_argument("--out", type=Path, default=None,
                        help="also draw one greedy episode: .png (trajectory) or .gif (animation)")
    args = parser.parse_args(argv)
    rd = RunDir(args.run_dir)
    if not rd.checkpoint_path.is_file() or not rd.config_path.is_file():
        parser.error(f"run_dir={args.run_dir} holds no checkpoint.pt and config.yaml; expected a run directory")
    if args.out is not None and args.out.suffix.lower() not in OUT_SUFFIXES:
        parser.error(f"out={args.out}: expected a file ending in {' or '.join(OUT_SUFFIXES)}")
    if args.out is not None:  # checked before scoring, not after
        folder = args.out.parent
        if not folder.is_dir():
            parser.error(f"out={args.out}: the folder {folder} does not exist; expected a path in an existing folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            parser.error(f"out={args.out}: the folder {folder} is not writable; expected a folder you can write to")
    return args


def greedy_episode(actor, env, seed: int, max_steps: int, frames: bool = False):
    """One greedy episode in a plain gymnasium env, from ``reset(seed=seed)``.

    Returns ``(actions, images)``: the actions taken and, when ``frames``, the env's
    ``render()`` image after the reset and after every step (else an empty list).
    """
    obs, _ = env.reset(seed=seed)
    actions, images = [], [env.render()] if frames else []
    with torch.no_grad():
        for _ in range(max_steps):
            td = actor(TensorDict({"observation": torch.as_tensor(obs)}, batch_size=[]))
            action = int(td["action"])
            actions.append(action)
            obs, _, terminated, truncated, _ = env.step(action)
            if frames:
                images.append(env.render())
            if terminated or truncated:
                break
    return actions, images


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    run_dir = args.run_dir
    try:  # config.yaml read and checked, the checkpoint checked against it (keys, shapes, world, specs)
        cfg, plan, agent, iteration = load_agent(run_dir)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    torch.set_num_threads(plan.torch_threads)
    world = cfg.env
    if args.out is not None and args.out.suffix.lower() == ".png" and world.kind != "turtlebot":
        print(f"error: out={args.out}: a .png trajectory draws Turtlebot worlds only; expected a .gif",
              file=sys.stderr)
        sys.exit(2)
    episodes = args.episodes or cfg.eval.episodes
    mode = plan.eval_mode
    eval_env = make_eval_env(world.kind, world.gym_id, n_envs=eval_env_count(mode, episodes),
                             max_episode_steps=world.max_episode_steps, **world_options(world))
    result = evaluate(eval_env, agent.actor, n_episodes=episodes, max_steps=world.max_episode_steps, mode=mode,
                      seed=args.seed)
    eval_env.close()
    print(f"{run_dir.name}: checkpoint of iteration {iteration}: greedy reward {result.reward_mean:.3f} +- {result.reward_std:.3f} over {episodes} "
          f"episodes ({mode}); goal reached in {result.goals:.0f}; mean length {result.length_mean:.1f}")
    if args.out is not None:
        from qdrl_torchrl.envs.render import draw, write_animation  # matplotlib, imageio: for --out only

        animate = args.out.suffix.lower() == ".gif"
        gym_env = make_gym_env(world.kind, world.gym_id, max_episode_steps=world.max_episode_steps,
                               **world_options(world), render_mode="rgb_array" if animate else None)
        try:
            actions, images = greedy_episode(agent.actor, gym_env, args.seed, world.max_episode_steps,
                                             frames=animate)
        finally:
            gym_env.close()
        if animate:
            write_animation(images, args.out, fps=gym_env.metadata.get("render_fps") or 4)
            print(f"animation of {len(actions)} actions ({len(images)} frames) written to {args.out}")
        else:
            draw(world.name, args.out, actions, seed=args.seed)
            print(f"trajectory of {len(actions)} actions written to {args.out}")
    return {"reward_mean": result.reward_mean, "reward_std": result.reward_std, "goals": result.goals,
            "iteration": iteration}


if __name__ == "__main__":
    main()
