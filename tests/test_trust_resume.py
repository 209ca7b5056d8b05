"""Stopped or killed runs resume bit-identically (every CSV but the timings), seeded or not."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR, ConfigError
from qdrl_torchrl.train import run
from qdrl_torchrl.training.checkpoint import load_checkpoint
from support import build_once, run_in_process

# 400 iterations, a checkpoint at 200: a kill after it leaves 200 iterations to resume
ARGS = ["env=3x3", "+model=nn-16x16", "max_iterations=400", "init_random_frames=100", "eval.every=50",
        "checkpoint_every=200", "log_every=50", "progress=false"]
SUMMARY_KEYS = ("solved", "steps_to_solve", "best_eval_reward", "best_eval_iteration", "final_eval_reward",
                "iterations", "episodes", "params", "seed")


def train_cmd(out: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "qdrl_torchrl.train", f"out_dir={out}", *ARGS, *args]


def start(cmd: list[str], cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(path_glob: str, root: Path, proc: subprocess.Popen, timeout: float = 300) -> Path:
    """The first file matching ``path_glob`` under ``root`` once it exists (while ``proc`` runs)."""
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        found = sorted(root.glob(path_glob))
        if found and found[0].stat().st_size > 0:
            return found[0]
        time.sleep(0.05)
    raise AssertionError(f"{path_glob} did not appear under {root} while the run was going")


def scalars(run_dir: Path) -> dict[str, str]:
    """Every CSV's text, the wall-clock timings (``time/*``) left out."""
    root = run_dir / "scalars"
    return {str(p.relative_to(root)): p.read_text() for p in sorted(root.rglob("*.csv"))
            if p.relative_to(root).parts[0] != "time"}


def assert_same_run(straight: Path, resumed: Path) -> None:
    a = json.loads((straight / "summary.json").read_text())
    b = json.loads((resumed / "summary.json").read_text())
    assert {k: a[k] for k in SUMMARY_KEYS} == {k: b[k] for k in SUMMARY_KEYS}
    left, right = scalars(straight), scalars(resumed)
    assert "train/loss.csv" in left and left.keys() == right.keys()
    for name in left:
        assert left[name] == right[name], name


@pytest.fixture(scope="session")
def straight(shared_dir):
    """The uninterrupted run (seed 11) that the stopped ones must reproduce (one for all workers)."""
    def build(out):
        subprocess.run(train_cmd(out, "seed=11"), check=True, capture_output=True, cwd=out)

    return build_once(shared_dir, "resume-straight", build) / "3x3-nn-16x16-seed11"


@pytest.mark.slow
@pytest.mark.parametrize("sig,status", [(signal.SIGINT, 130)])  # SIGTERM: the PQC test below
def test_a_signal_stops_with_a_checkpoint_and_the_resumed_run_is_bit_identical(straight, tmp_path, sig, status):
    out = tmp_path / "runs"
    cmd = train_cmd(out, "seed=11")
    proc = start(cmd, tmp_path)
    run_dir = out / "3x3-nn-16x16-seed11"
    wait_for("scalars/train/loss.csv", run_dir, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == status, err
    assert not (run_dir / "summary.json").exists(), "the run finished before the signal"
    iteration = load_checkpoint(run_dir / "checkpoint.pt")["loop"]["iteration"]
    assert 0 < iteration < 400
    last = [ln for ln in err.splitlines() if ln.strip()][-1]
    assert last == (f"stopped by {sig.name}: checkpoint at iteration {iteration} in {run_dir}; resume with: "
                    f"{' '.join(cmd)}")
    again = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert f"resuming from {run_dir / 'checkpoint.pt'} at iteration {iteration}" in again.stdout
    assert_same_run(straight, run_dir)
    meta = json.loads((run_dir / "meta.json").read_text())
    [resume] = meta["resumes"]  # the start's code and versions stay; the resume adds its own
    assert resume["iteration"] == iteration and resume["command"] == " ".join(cmd)
    assert set(resume["code"]) == {"version", "git_commit", "git_dirty"} and "torch" in resume["versions"]


@pytest.mark.slow
def test_a_stopped_pqc_run_goes_on_from_its_checkpoints_circuit_counts(tmp_path, monkeypatch, capfd):
    # mid-episode: the resume's collector probe and replayed actions are in the checkpoint's counts
    swap = {"+model=nn-16x16": "arch=pqc1", "max_iterations=400": "max_iterations=200",
            "checkpoint_every=200": "checkpoint_every=100"}
    pqc = [swap.get(a, a) for a in ARGS] + ["layers=3", "seed=5"]
    cmds = {d: [sys.executable, "-m", "qdrl_torchrl.train", f"out_dir={tmp_path / d}", *pqc]
            for d in ("straight", "stopped")}
    # the signal needs a process of its own; the run not stopped goes in this one
    assert run_in_process("qdrl_torchrl.train", *cmds["straight"][3:], cwd=tmp_path, monkeypatch=monkeypatch,
                          capfd=capfd).returncode == 0
    run_dir = tmp_path / "stopped" / "3x3-pqc1-L3-seed5"
    proc = start(cmds["stopped"], tmp_path)
    wait_for("scalars/circuit/executions_learn.csv", run_dir, proc)
    proc.send_signal(signal.SIGTERM)  # what SLURM sends at a time limit
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143 and not (run_dir / "summary.json").exists()
    checkpoint = load_checkpoint(run_dir / "checkpoint.pt")["loop"]
    assert checkpoint["circuit"]["executions_learn"] > 0
    iteration, cmd = checkpoint["iteration"], " ".join(cmds["stopped"])
    last = [ln for ln in err.splitlines() if ln.strip()][-1]
    assert last == f"stopped by SIGTERM: checkpoint at iteration {iteration} in {run_dir}; resume with: {cmd}"
    subprocess.run(cmds["stopped"], check=True, capture_output=True, cwd=tmp_path)
    straight = tmp_path / "straight" / "3x3-pqc1-L3-seed5"
    assert_same_run(straight, run_dir)  # every CSV, scalars/circuit/* among them
    [resume] = json.loads((run_dir / "meta.json").read_text())["resumes"]
    assert resume["iteration"] == iteration and resume["command"] == cmd
    counts = [json.loads((d / "summary.json").read_text())["circuit"] for d in (straight, run_dir)]
    assert counts[0] == counts[1] and counts[0]["executions_act"] == 200 + 1  # each step, and the probe


@pytest.mark.slow
def test_a_killed_run_resumes_bit_identically(straight, tmp_path, monkeypatch, capfd):
    """(Also what test_train_cli's killed-run test checked: the same run, now one test.)"""
    out = tmp_path / "runs"
    cmd = train_cmd(out, "seed=11")
    proc = start(cmd, tmp_path)
    run_dir = out / "3x3-nn-16x16-seed11"
    wait_for("checkpoint.pt", run_dir, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (run_dir / "summary.json").exists(), "the run finished before it could be killed"
    ckpt_iteration = load_checkpoint(run_dir / "checkpoint.pt")["loop"]["iteration"]
    assert 0 < ckpt_iteration < 400
    # the resume and the third call in this process (the kill was the one that needed a process)
    again = run_in_process("qdrl_torchrl.train", *cmd[3:], cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert again.returncode == 0, again.stderr
    assert_same_run(straight, run_dir)
    # a third call skips the complete run
    third = run_in_process("qdrl_torchrl.train", *cmd[3:], cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert third.returncode == 0 and "complete already, skipped" in third.stdout


def tiny_cfg(out: Path, *overrides: str):
    tiny = ["env=3x3", "+model=nn-16x16", "max_iterations=20", "init_random_frames=64", "eval.every=10",
            "progress=false", f"out_dir={out}"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=[*tiny, *overrides])


def test_an_unseeded_command_resumes_its_incomplete_run_then_skips_it(tmp_path, capsys):
    first = run(tiny_cfg(tmp_path))
    (run_dir,) = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
    assert run_dir.name == f"3x3-nn-16x16-seed{first['seed']}"
    (run_dir / "summary.json").unlink()  # as if it had been killed
    capsys.readouterr()
    again = run(tiny_cfg(tmp_path))
    assert f"resuming the incomplete run of this config: {run_dir} (seed={first['seed']})" in capsys.readouterr().out
    assert again["seed"] == first["seed"] and again["complete"]
    run(tiny_cfg(tmp_path))
    assert f"complete already, skipped: {run_dir}" in capsys.readouterr().out
    assert [p for p in tmp_path.iterdir() if not p.name.startswith(".")] == [run_dir]


def test_an_unseeded_command_with_two_incomplete_runs_asks_which(tmp_path):
    seeded = [tiny_cfg(tmp_path, f"seed={seed}") for seed in (1, 2)]
    unseeded, other = tiny_cfg(tmp_path), tiny_cfg(tmp_path, "algo.gamma=0.9")
    for cfg in seeded:
        run(cfg)
        (tmp_path / f"3x3-nn-16x16-seed{cfg.seed}" / "summary.json").unlink()
    with pytest.raises(ConfigError, match=r"^2 incomplete runs of this config in out_dir=.*: 3x3-nn-16x16-seed1, "
                                          r"3x3-nn-16x16-seed2; expected seed=N or run_dir="):
        run(unseeded)
    summary = run(other)  # another config is a new run with a new seed
    assert summary["complete"] and summary["seed"] not in (1, 2)
