"""Every command has --help and prints only its own lines: no pybullet banner, no TorchRL INFO
line, no colour codes in a log file."""

from __future__ import annotations

import re

import pytest

from support import run_in_process, run_module

NOISE = ("pybullet build time", "[torchrl][INFO]", "\x1b[")

HELP = {
    "qdrl_torchrl.evaluate": ["--run-dir RUN_DIR", "--episodes EPISODES", "--seed SEED", "--out OUT"],
    "qdrl_torchrl.envs.render": ["--env {3x3,4x4,5x5,dynamic}", "--out OUT", "--actions ACTIONS", "--seed SEED",
                                 "--width WIDTH", "--title TITLE"],
    "qdrl_torchrl.analysis": ["report", "summary", "plot"],
}


@pytest.mark.parametrize("module", list(HELP))
def test_help_lists_each_option_on_one_line(module, tmp_path):
    proc = run_module(module, "--help", cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    for option in HELP[module]:
        (line,) = [ln for ln in lines if re.match(rf"\s+{re.escape(option)}\s", ln)]
        assert len(line.split(option, 1)[1].strip()) > 5  # its help text follows on the same line
    assert not any(n in proc.stdout + proc.stderr for n in NOISE)


def test_render_accepts_both_spellings_and_is_quiet(tmp_path):
    for i, args in enumerate((["env=3x3", "out=a.png", "actions=0,0,2", "width=96"],
                              ["--env", "3x3", "--out", "b.png", "--actions", "0,0,2", "--width", "96"])):
        proc = run_module("qdrl_torchrl.envs.render", *args, cwd=tmp_path, timeout=120)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout == f"wrote {'ab'[i]}.png\n" and proc.stderr == ""
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


@pytest.mark.parametrize("args, message", [
    (["env=9x9", "out=a.png"], "argument --env: invalid choice: '9x9'"),
    (["env=3x3", "out=a.png", "actions=0,7"], "expected 0 (forward), 1 (right), 2 (left); got 7"),
    (["env=3x3"], "the following arguments are required: --out"),
    (["env=3x3", "out=a.png", "colour=red"], "unrecognized arguments: colour=red"),
])
def test_render_bad_input_is_one_line(tmp_path, monkeypatch, capfd, args, message):
    """In this process (``render.main``); test_render_accepts_both_spellings_and_is_quiet runs the real one."""
    proc = run_in_process("qdrl_torchrl.envs.render", *args, cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 2 and message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A few seconds of training, as a user runs it: (the process, its run directory)."""
    out = tmp_path_factory.mktemp("runs")
    proc = run_module("qdrl_torchrl.train", "env=3x3", "arch=nn", "units=[8,8]", "seed=0", "max_iterations=40",
                      "init_random_frames=64", "eval.every=20", "progress=false", f"out_dir={out}",
                      cwd=out, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc, out / "3x3-nn-8x8-seed0"


def test_training_output_holds_no_library_noise(tiny_run):
    proc, _ = tiny_run
    out = proc.stdout + proc.stderr
    assert "done: " in proc.stdout
    assert not [n for n in NOISE if n in out], out


def test_a_finished_run_has_its_learning_curve(tiny_run):
    _, run_dir = tiny_run
    from PIL import Image

    with Image.open(run_dir / "curve.png") as im:
        assert im.format == "PNG" and im.size[0] > 600 and im.size[1] > 800  # four panels, one above the other


def test_rerun_from_the_saved_config_gives_the_same_scalars(tiny_run, tmp_path, monkeypatch, capfd):
    _, run_dir = tiny_run
    proc = run_in_process("qdrl_torchrl.train", "--config-path", str(run_dir), "--config-name", "config",
                          f"out_dir={tmp_path}", cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 0, proc.stderr
    rerun = tmp_path / run_dir.name
    for name in ("eval/reward_mean", "train/loss", "train/epsilon"):
        assert (rerun / "scalars" / f"{name}.csv").read_text() == (run_dir / "scalars" / f"{name}.csv").read_text()
