"""`python -m qdrl_torchrl.evaluate` reloads a checkpoint and replays the greedy policy."""

from __future__ import annotations

import json

import numpy as np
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


def test_evaluate_writes_an_animation_of_the_greedy_episode(trained, tmp_path):
    from PIL import Image

    run_dir, summary = trained
    gif = tmp_path / "episode.gif"
    proc = run_module("qdrl_torchrl.evaluate", "--run-dir", str(run_dir), "--episodes", "1", f"out={gif}",
                      cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    actions = int(proc.stdout.split("animation of ")[1].split()[0])
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == actions + 1  # the reset, then one per action
        assert im.size == (480, 480)
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert first.std() > 0 and not np.array_equal(first, last)  # a picture, and the robot moved
    assert "pybullet build time" not in proc.stdout + proc.stderr


def test_analysis_plot_draws_the_runs_curve(trained, tmp_path):
    run_dir, _ = trained
    out = tmp_path / "curve.png"
    proc = run_module("qdrl_torchrl.analysis", "plot", str(run_dir), "--out", str(out), cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


@pytest.mark.parametrize("args,message", [
    ([], "the following arguments are required: --run-dir"),
    (["run_dir=/nonexistent"], "run_dir=/nonexistent holds no checkpoint.pt"),
    (["run_dir=.", "rundir=x"], "unrecognized arguments: rundir=x"),
    (["run_dir=.", "episodes=0"], "expected an integer >= 1; got 0"),
])
def test_evaluate_bad_input(tmp_path, args, message):
    proc = run_module("qdrl_torchrl.evaluate", *args, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_evaluate_bad_out_suffix(trained, tmp_path):
    run_dir, _ = trained
    proc = run_module("qdrl_torchrl.evaluate", f"run_dir={run_dir}", "out=x.mp4", cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and "out=x.mp4: expected a file ending in .png or .gif" in proc.stderr
