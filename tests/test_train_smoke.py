"""A short run of each architecture on each world completes and writes well-formed logs."""

from __future__ import annotations

import json
import math

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from qdrl_torchrl.config import CONF_DIR
from qdrl_torchrl.train import run

SUMMARY_KEYS = {"arch", "env", "size", "params", "seed", "solved", "steps_to_solve", "best_eval_reward",
                "iterations", "wall_time_s", "cpu_time_s", "complete", "best_eval_iteration", "best_eval_goals",
                "final_eval_reward", "max_iterations"}
SCALARS = ["eval/reward_mean", "eval/reward_std", "eval/goals", "eval/episode_length_mean", "train/loss",
           "train/epsilon", "time/steps_per_s", "time/wall_s", "time/cpu_s", "time/env_s", "time/learn_s", "time/eval_s"]
# paper Tables conf_nn, conf_pqc (docs/PAPER.md section 5): parameter counts of the configurations the smoke runs use
SMOKE = {
    ("3x3", "nn"): (["units=[16,8]"], 227),
    ("3x3", "pqc1"): (["layers=12"], 156),
    ("3x3", "pqc3"): (["layers=8"], 156),
    ("4x4", "nn"): (["units=[8,8]"], 131),
    ("4x4", "pqc1"): (["layers=15"], 192),
    ("4x4", "pqc3"): (["layers=10"], 192),
    ("5x5", "nn"): (["units=[32,16]"], 707),
    ("5x5", "pqc1"): (["layers=36"], 444),
    ("5x5", "pqc3"): (["layers=24"], 444),
    ("dynamic", "nn"): ([], 36_611),
    ("dynamic", "pqc1"): ([], 1_191),
    ("dynamic", "pqc3"): ([], 1_191),
    # appendix baselines: 4 qubits; CartPole reads <Z0 Z1> w0, <Z2 Z3> w1 (2 outputs)
    ("frozenlake", "nn"): ([], 4 * 128 + 128 + 128 * 64 + 64 + 4 * 64 + 4),
    ("frozenlake", "pqc1"): ([], 3 * 4 * 16 + 4 * 15 + 4),
    ("cartpole", "nn"): ([], 4 * 256 + 256 + 256 * 128 + 128 + 2 * 128 + 2),
    ("cartpole", "pqc1"): ([], 3 * 4 * 6 + 4 * 5 + 2),
}


EVAL_EPISODES = 3  # (10, CartPole 100, by default: the logs' form does not depend on it)


def compose_cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize("env,arch", list(SMOKE))
def test_short_run_writes_logs_and_summary(tmp_path, env, arch):
    sizes, params = SMOKE[env, arch]
    cfg = compose_cfg(f"env={env}", f"arch={arch}", *sizes, "seed=3", f"out_dir={tmp_path}",
                      "max_iterations=30", "init_random_frames=64", "eval.every=15", "log_every=10",
                      "env.max_episode_steps=25", f"eval.episodes={EVAL_EPISODES}", "progress=false")
    summary = run(cfg)
    run_dir = next(tmp_path.iterdir())
    assert run_dir.name == f"{env}-{arch}-{summary['size']}-seed3"
    on_disk = json.loads((run_dir / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    assert SUMMARY_KEYS <= set(on_disk) and on_disk["complete"] is True
    assert on_disk["params"] == params
    assert on_disk["iterations"] == 30 and not on_disk["solved"]
    assert on_disk["steps_to_solve"] == (None if env == "dynamic" else 30)
    n_episodes = EVAL_EPISODES
    saved = OmegaConf.load(run_dir / "config.yaml")
    assert saved.seed == 3 and saved.env.name == env and saved.arch.name == arch
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["seed"] == 3 and meta["versions"]["torch"] and meta["versions"]["torchrl"]
    assert meta["params"] == params  # known while the run goes, before its summary
    assert meta["eval_mode"] == ("batched" if env in ("dynamic", "cartpole") else "single-deterministic")
    for name in SCALARS:
        rows = [ln.split(",") for ln in (run_dir / "scalars" / f"{name}.csv").read_text().splitlines()]
        assert all(len(r) == 2 for r in rows), name
        steps = [int(r[0]) for r in rows]
        values = [float(r[1]) for r in rows]
        assert steps == sorted(steps) and all(math.isfinite(v) for v in values), name
    eval_steps = [int(ln.split(",")[0]) for ln in (run_dir / "scalars/eval/reward_mean.csv").read_text().split()]
    assert eval_steps == [0, 15, 30]
    goals = [float(ln.split(",")[1]) for ln in (run_dir / "scalars/eval/goals.csv").read_text().split()]
    assert all(0 <= g <= n_episodes for g in goals)
    assert (run_dir / "checkpoint.pt").is_file()
