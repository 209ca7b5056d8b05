"""Evaluate a run's checkpoint with the greedy policy: ``python -m qdrl_torchrl.evaluate run_dir=...``.

Options (``key=value``): ``run_dir`` (required), ``episodes`` (default: the run's protocol),
``seed`` (evaluation seed, default 0), ``out`` (a PNG of one greedy trajectory; Turtlebot
worlds only). Prints the mean and std of the total reward and how many episodes reached the goal.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch
from tensordict import TensorDict

from qdrl_torchrl.config import ConfigError, load_run_config

KEYS = ("run_dir", "episodes", "seed", "out")


def parse_args(argv: list[str]) -> dict:
    opts = {}
    for arg in argv:
        key, sep, value = arg.partition("=")
        if not sep or key not in KEYS:
            raise ConfigError(f"unknown argument {arg!r}; expected key=value with key one of {', '.join(KEYS)}")
        opts[key] = value
    if "run_dir" not in opts:
        raise ConfigError("missing run_dir=...; expected the directory of a run (it holds checkpoint.pt)")
    run_dir = Path(opts["run_dir"])
    if not (run_dir / "checkpoint.pt").is_file() or not (run_dir / "config.yaml").is_file():
        raise ConfigError(f"run_dir={run_dir} holds no checkpoint.pt and config.yaml; expected a run directory")
    for key in ("episodes", "seed"):
        if key in opts:
            try:
                opts[key] = int(opts[key])
            except ValueError:
                raise ConfigError(f"{key}={opts[key]} is not allowed; expected an integer") from None
    return opts


def greedy_actions(actor, env, seed: int, max_steps: int) -> list[int]:
    """One greedy episode in a plain gymnasium env, from ``reset(seed=seed)``."""
    obs, _ = env.reset(seed=seed)
    actions = []
    with torch.no_grad():
        for _ in range(max_steps):
            td = actor(TensorDict({"observation": torch.as_tensor(obs)}, batch_size=[]))
            action = int(td["action"])
            actions.append(action)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
    return actions


def main(argv: list[str] | None = None) -> dict:
    from qdrl_torchrl.train import torch_threads_of
    from qdrl_torchrl.training.checkpoint import load_checked
    from qdrl_torchrl.training.environments import make_env, make_eval_env, make_gym_env
    from qdrl_torchrl.training.evaluation import eval_mode, evaluate
    from qdrl_torchrl.training.loop import build_agent, world_is_static

    try:
        opts = parse_args(sys.argv[1:] if argv is None else argv)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    run_dir = Path(opts["run_dir"])
    try:
        cfg = load_run_config(run_dir / "config.yaml")
    except ConfigError as exc:
        print(f"error: {run_dir / 'config.yaml'}: {exc}", file=sys.stderr)
        sys.exit(2)
    torch.set_num_threads(torch_threads_of(cfg))
    world = cfg.env
    env = make_env(world.kind, world.gym_id, max_episode_steps=world.max_episode_steps,
                   progress_margin=world.progress_margin)
    agent = build_agent(cfg, env)
    env.close()
    try:
        load_checked(run_dir / "checkpoint.pt", agent.loss_module)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    episodes = opts.get("episodes", cfg.eval.episodes)
    mode = eval_mode(world.kind, world_is_static(world))
    eval_env = make_eval_env(world.kind, world.gym_id, n_envs=1 if mode == "single-deterministic" else episodes,
                             max_episode_steps=world.max_episode_steps, progress_margin=world.progress_margin)
    result = evaluate(eval_env, agent.actor, n_episodes=episodes, max_steps=world.max_episode_steps, mode=mode,
                      seed=opts.get("seed", 0))
    eval_env.close()
    print(f"{run_dir.name}: greedy reward {result.reward_mean:.3f} +- {result.reward_std:.3f} over {episodes} "
          f"episodes ({mode}); goal reached in {result.goals:.0f}; mean length {result.length_mean:.1f}")
    if "out" in opts:
        if world.kind != "turtlebot":
            print("error: out= draws Turtlebot worlds only", file=sys.stderr)
            sys.exit(2)
        from qdrl_torchrl.envs.render import draw

        gym_env = make_gym_env(world.kind, world.gym_id, max_episode_steps=world.max_episode_steps,
                               progress_margin=world.progress_margin)
        actions = greedy_actions(agent.actor, gym_env, opts.get("seed", 0), world.max_episode_steps)
        gym_env.close()
        draw(cfg.env.name, opts["out"], actions, seed=opts.get("seed", 0))
        print(f"trajectory of {len(actions)} actions written to {opts['out']}")
    return {"reward_mean": result.reward_mean, "reward_std": result.reward_std, "goals": result.goals}


if __name__ == "__main__":
    main()
