"""Train one double-DQN agent: ``python -m qdrl_torchrl.train arch=pqc1 layers=36 env=5x5``.

The only place that sees the Hydra config: it checks it, fixes the seed, makes the run
directory and hands plain settings to ``qdrl_torchrl.training.loop.train``. Rerunning the same
command (same seed) skips a complete run and resumes an interrupted one from its checkpoint.
Multirun sweeps: ``python -m qdrl_torchrl.train -m +sweep=static_3x3`` (see ``conf/sweep``).
"""

from __future__ import annotations

import secrets
import sys
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from qdrl_torchrl.config_checks import ConfigError, check_config, check_overrides

CONF_DIR = str(Path(__file__).resolve().parent.parent / "conf")
# Keys that do not change what a run computes: a resumed run may differ in them.
VOLATILE_KEYS = ("progress", "out_dir", "run_dir", "torch_threads")


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def settings_from_config(cfg: DictConfig, seed: int):
    """The loop's plain settings from the (checked) config."""
    from qdrl_torchrl.training.loop import TrainSettings

    env, arch = cfg.env, cfg.arch
    progress = sys.stderr.isatty() if cfg.progress == "auto" else bool(cfg.progress)
    return TrainSettings(
        kind=env.kind, gym_id=env.gym_id, static_world=env.name != "dynamic",
        max_episode_steps=env.max_episode_steps, progress_margin=env.progress_margin,
        arch=arch.name, layers=cfg.layers, units=None if cfg.units is None else list(cfg.units),
        n_qubits=env.n_qubits, readout=env.readout, backend=arch.backend,
        seed=seed, max_iterations=cfg.max_iterations, init_random_frames=cfg.init_random_frames,
        eval_every=env.eval_every, eval_episodes=env.eval_episodes,
        solved_threshold=env.solved_threshold,
        eps_start=env.eps.start, eps_min=env.eps.min, eps_factor=env.eps.factor, eps_every=env.eps.every,
        buffer_size=env.buffer_size, batch_size=env.batch_size,
        target_update_every=env.target_update_every, gamma=env.gamma,
        lr=OmegaConf.to_container(env.lr), loss=cfg.loss, device=cfg.device,
        log_every=cfg.log_every, checkpoint_every=cfg.checkpoint_every, progress=progress,
    )


def prepare_run_dir(cfg: DictConfig) -> tuple[Path, int, DictConfig]:
    """Fix the seed, name the run, and check that an existing run dir holds the same run."""
    from qdrl_torchrl.training import run_files

    size = run_files.size_label(cfg.arch.name, cfg.layers, cfg.units)
    seed = cfg.seed
    run_dir = Path(cfg.run_dir) if cfg.run_dir else None
    if seed is None and run_dir is not None and (run_dir / run_files.CONFIG).is_file():
        seed = OmegaConf.load(run_dir / run_files.CONFIG).seed  # resume an OS-seeded run
    if seed is None:
        seed = secrets.randbelow(2**31)
    name = run_files.run_name(cfg.env.name, cfg.arch.name, size, seed)
    run_dir = run_dir or Path(cfg.out_dir) / name
    resolved = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    resolved.seed = seed
    saved = run_dir / run_files.CONFIG
    if saved.is_file():
        old = OmegaConf.load(saved)
        diff = [k for k in sorted(set(old) | set(resolved))
                if k not in VOLATILE_KEYS and old.get(k) != resolved.get(k)]
        if diff:
            raise ConfigError(f"run_dir={run_dir} holds a run with a different config "
                              f"(keys differ: {', '.join(diff)}); expected the same config or a new run_dir")
    return run_dir, seed, resolved


def run(cfg: DictConfig) -> dict | None:
    """Run (or resume, or skip) the run the config describes; returns its summary."""
    from qdrl_torchrl.training import run_files
    from qdrl_torchrl.training.evaluation import eval_mode
    from qdrl_torchrl.training.loop import train

    check_config(cfg)
    torch.set_num_threads(cfg.torch_threads)
    run_dir, seed, resolved = prepare_run_dir(cfg)
    done = run_files.read_summary(run_dir)
    if done is not None:
        print(f"complete already, skipped: {run_dir}")
        return done
    settings = settings_from_config(cfg, seed)
    run_dir.mkdir(parents=True, exist_ok=True)
    if not (run_dir / run_files.CONFIG).is_file():
        run_files.write_atomic(run_dir / run_files.CONFIG, OmegaConf.to_yaml(resolved))
    meta = run_files.make_meta(seed, run_dir.name, eval_mode(settings.kind, settings.static_world))
    meta_path = run_dir / run_files.META
    if not meta_path.is_file():
        run_files.write_json(meta_path, meta)
    print(f"run {run_dir.name}: logs in {run_dir}")
    result = train(settings, run_dir)
    summary = {
        "arch": cfg.arch.name, "env": cfg.env.name,
        "size": run_files.size_label(cfg.arch.name, cfg.layers, cfg.units),
        "layers": cfg.layers, "units": None if cfg.units is None else list(cfg.units),
        "seed": seed, **result, "complete": True,
    }
    run_files.write_json(run_dir / run_files.SUMMARY, summary)
    solved = f"solved at iteration {summary['steps_to_solve']}" if summary["solved"] else "not solved"
    print(f"done: {solved}; best eval reward {summary['best_eval_reward']:.2f}; "
          f"{summary['iterations']} iterations in {summary['wall_time_s']:.0f} s; summary in "
          f"{run_dir / run_files.SUMMARY}")
    return summary


@hydra.main(version_base="1.3", config_path=CONF_DIR, config_name="config")
def hydra_main(cfg: DictConfig) -> None:
    try:
        run(cfg)
    except ConfigError as exc:
        fail(str(exc))


def main() -> None:
    from hydra._internal.utils import get_args_parser

    try:
        check_overrides(get_args_parser().parse_known_args(sys.argv[1:])[0].overrides)
    except ConfigError as exc:
        fail(str(exc))
    hydra_main()


if __name__ == "__main__":
    main()
