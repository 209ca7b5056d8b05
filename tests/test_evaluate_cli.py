"""`python -m qdrl_torchrl.evaluate` reloads a checkpoint and replays the greedy policy."""

from __future__ import annotations

import json

import pytest
from hydra import compose, initialize_config_dir

from conftest import run_module
from qdrl_torchrl.config import CONF_DIR
from qdrl_torchrl.train import run


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["env=3x3", "+model=pqc1-L12", "seed=4", f"out_dir={out}",
                                            "max_iterations=50", "init_random_frames=64", "eval.every=25",
                                            "progress=false"])
    summary = run(cfg)
    return out / "3x3-pqc1-L12-seed4", summary


def test_evaluate_reproduces_the_final_evaluation(trained, tmp_path):
    run_dir, summary = trained
    png = tmp_path / "traj.png"
    proc = run_module("qdrl_torchrl.evaluate", f"run_dir={run_dir}", f"out={png}", cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    # the static world is deterministic, so the checkpoint's greedy return equals the last eval's
    assert f"greedy reward {summary['final_eval_reward']:.3f}" in proc.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((run_dir / "summary.json").read_text())["iterations"] == 50


@pytest.mark.parametrize("args,message", [
    ([], "missing run_dir"),
    (["run_dir=/nonexistent"], "holds no checkpoint.pt"),
    (["rundir=x"], "unknown argument 'rundir=x'"),
])
def test_evaluate_bad_input(tmp_path, args, message):
    proc = run_module("qdrl_torchrl.evaluate", *args, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and message in proc.stderr
