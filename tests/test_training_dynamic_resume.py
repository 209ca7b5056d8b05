"""A dynamic-world run killed with SIGKILL and started again ends exactly as one run straight through.

The dynamic world is the case where a resume has most to restore: the training env's next goal
and the moving obstacles (its reset snapshot), and evaluations of several random episodes.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ARGS = ["env=dynamic", "+model=nn-16x16", "seed=4", "max_iterations=200", "init_random_frames=100",
        "env.max_episode_steps=40", "eval.every=50", "eval.episodes=3",
        "checkpoint_every=100", "log_every=50", "progress=false"]
RUN = "dynamic-nn-16x16-seed4"


def train_cmd(out: Path) -> list[str]:
    return [sys.executable, "-m", "qdrl_torchrl.train", f"out_dir={out}", *ARGS]


def scalars(run_dir: Path) -> dict[str, str]:
    """Every logged scalar but the wall-clock ones (``time/``), as its CSV text."""
    root = run_dir / "scalars"
    return {p.relative_to(root).as_posix(): p.read_text() for p in sorted(root.rglob("*.csv"))
            if p.relative_to(root).parts[0] != "time"}


@pytest.mark.slow
def test_killed_dynamic_run_resumes_bit_identically(tmp_path):
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    subprocess.run(train_cmd(straight), check=True, capture_output=True, cwd=tmp_path)
    run_dir = resumed / RUN
    proc = subprocess.Popen(train_cmd(resumed), cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not (run_dir / "checkpoint.pt").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    time.sleep(0.2)  # let it write the checkpoint and run on past it
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (run_dir / "summary.json").exists(), "the run finished before it could be killed"
    killed_at = torch.load(run_dir / "checkpoint.pt", weights_only=False)["loop"]["iteration"]
    assert 0 < killed_at < 200
    again = subprocess.run(train_cmd(resumed), capture_output=True, text=True, cwd=tmp_path)
    assert again.returncode == 0, again.stderr

    a = json.loads((straight / RUN / "summary.json").read_text())
    b = json.loads((run_dir / "summary.json").read_text())
    for key in ("best_eval_reward", "best_eval_iteration", "best_eval_goals", "final_eval_reward",
                "iterations", "episodes"):
        assert a[key] == b[key], key
    expected, got = scalars(straight / RUN), scalars(run_dir)
    assert {"eval/reward_mean.csv", "train/loss.csv", "train/episode_reward.csv"} <= set(expected)
    # train/loss is a mean over the iterations since the last log; the resumed process starts
    # its first window at the checkpoint, so that one row is a mean over fewer iterations
    first_log = (killed_at // 50 + 1) * 50
    for logs in (expected, got):
        logs["train/loss.csv"] = "".join(row for row in logs["train/loss.csv"].splitlines(keepends=True)
                                         if not row.startswith(f"{first_log},"))
    assert got == expected
    # the logs are worth comparing: evaluations differ from one another, training episodes ended
    eval_rows = expected["eval/reward_mean.csv"].splitlines()
    assert len(eval_rows) == 5 and len({row.split(",")[1] for row in eval_rows}) > 1
    assert a["episodes"] > 3
