"""Real sweeps of tiny runs through ``hydra/launcher=slurm`` on the local SLURM (``scripts/local-slurm.sh``).

(a) a sweep completes; (b) a run requeued mid-run (``scontrol requeue``: SIGTERM, checkpoint,
SLURM's requeue) and (c) a run through one-minute time limits (submitit's SIGUSR2, checkpoint,
submitit's requeue, at least twice) complete with CSVs equal to uninterrupted runs' outside
``time/*``; (d) a cancelled run (``scancel``) fails the sweep with one line and no hang, the
other run's result is kept, and rerunning the sweep command completes it.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.cluster

TINY = ["env=3x3", "+model=nn-16x16", "init_random_frames=100", "eval.every=100", "checkpoint_every=1000",
        "log_every=100", "progress=false"]
A_ITERATIONS = 2000  # (a) and (b): a few tens of seconds per run
# (c): one-minute jobs with signal_delay_s=5 get SIGUSR2 25-55 s after they start (SLURM checks
# limits every 30 s and signals at the last check before limit - delay), so a job trains at most
# about 50 s; a run of 130 s of training needs 3 jobs, at least 2 requeues, at the speed (a) saw
# (and still if the machine runs it up to 30 % faster)
C_TRAINING_S = 130
C_SIGNAL_DELAY_S = 5


def train_cmd(out: Path, *overrides: str, multirun: bool = True) -> list[str]:
    flags = ["-m", "hydra/launcher=slurm"] if multirun else []
    return [sys.executable, "-m", "qdrl_torchrl.train", *flags, *TINY, *overrides, f"out_dir={out}"]


def wait_until(condition, proc: subprocess.Popen, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended (exit {proc.returncode}) before {what}: {proc.stderr.read()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"no {what} within {timeout:.0f} s")
        time.sleep(0.2)


def logged_iteration(run_dir: Path) -> int:
    """The last iteration in the run's train/loss.csv (0 before the first line)."""
    try:
        lines = (run_dir / "scalars" / "train" / "loss.csv").read_text().splitlines()
    except OSError:
        return 0
    steps = [int(ln.split(",")[0]) for ln in lines if re.match(r"^\d+,\S", ln)]
    return steps[-1] if steps else 0


def job_of(out: Path, run: str) -> str:
    """The SLURM job id (``12`` or ``12_1``) of the task that runs ``run``, from the job logs."""
    for log in sorted((out / ".submitit").glob("*/*_0_log.out")):
        if f"run {run}: logs in " in log.read_text(errors="replace"):
            return log.parent.name
    raise AssertionError(f"no job log names {run} under {out / '.submitit'}")


def job_logs(out: Path, suffix: str) -> str:
    return "\n".join(p.read_text(errors="replace") for p in sorted((out / ".submitit").glob(f"*/*_0_log.{suffix}")))


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


def assert_same_run(straight: Path, resumed: Path) -> None:
    """Summaries and every CSV equal, the wall-clock ``time/*`` ones aside."""
    keys = ("solved", "steps_to_solve", "best_eval_reward", "best_eval_iteration", "final_eval_reward",
            "iterations", "episodes", "seed")
    assert {k: summary(straight)[k] for k in keys} == {k: summary(resumed)[k] for k in keys}

    def scalars(run_dir):
        root = run_dir / "scalars"
        return {str(p.relative_to(root)): p.read_text() for p in sorted(root.rglob("*.csv"))
                if p.relative_to(root).parts[0] != "time"}

    left, right = scalars(straight), scalars(resumed)
    assert "train/loss.csv" in left and left.keys() == right.keys()
    for name in left:
        assert left[name] == right[name], name


def assert_clean_logs(out: Path) -> None:
    """No traceback in any job's error log (multiprocessing's resource tracker included)."""
    errors = job_logs(out, "err")
    assert "Traceback" not in errors and "KeyError" not in errors, errors[-3000:]


@pytest.fixture(scope="module")
def complete_sweep(slurm_env, tmp_path_factory):
    """(a)'s sweep: two runs, no interruption; the references of (b) and the speed (c) is sized by."""
    out = tmp_path_factory.mktemp("complete") / "runs"
    t0 = time.monotonic()
    done = subprocess.run(train_cmd(out, "seed=1,2", f"max_iterations={A_ITERATIONS}",
                                    "hydra.launcher.timeout_min=10"),
                          cwd=out.parent, env=slurm_env, capture_output=True, text=True, timeout=600)
    return out, done, time.monotonic() - t0


def test_a_sweep_completes_every_run(complete_sweep):
    out, done, seconds = complete_sweep
    assert done.returncode == 0, done.stderr
    for seed in (1, 2):
        result = summary(out / f"3x3-nn-16x16-seed{seed}")
        assert result["complete"] and result["iterations"] == A_ITERATIONS
    assert_clean_logs(out)
    print(f"(a) sweep of 2 runs x {A_ITERATIONS} iterations: {seconds:.0f} s")


def test_a_run_requeued_mid_run_completes_bit_identical(slurm_env, complete_sweep, tmp_path):
    out = tmp_path / "runs"
    run_dir = out / "3x3-nn-16x16-seed1"
    proc = subprocess.Popen(train_cmd(out, "seed=1", f"max_iterations={A_ITERATIONS}", "hydra.launcher.timeout_min=10"),
                            cwd=tmp_path, env=slurm_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_until(lambda: logged_iteration(run_dir) >= 500, proc, 300, "iteration 500 logged")
    subprocess.run(["scontrol", "requeue", job_of(out, run_dir.name)], env=slurm_env, check=True)
    requeued = time.monotonic()
    wait_until(lambda: "resumes" in json.loads((run_dir / "meta.json").read_text()), proc, 300, "the resume")
    back = time.monotonic() - requeued
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    [resume] = json.loads((run_dir / "meta.json").read_text())["resumes"]
    assert 500 <= resume["iteration"] < A_ITERATIONS
    assert f"stopped by SIGTERM: checkpoint at iteration {resume['iteration']} in {run_dir}" in job_logs(out, "err")
    assert_same_run(complete_sweep[0] / run_dir.name, run_dir)
    assert_clean_logs(out)
    print(f"(b) requeued at iteration {resume['iteration']}: resumed {back:.0f} s after scontrol requeue")


def test_a_run_through_two_time_limits_completes_bit_identical(slurm_env, complete_sweep, tmp_path):
    out, done, _ = complete_sweep
    assert done.returncode == 0, done.stderr
    rate = min(summary(out / f"3x3-nn-16x16-seed{s}")["iterations"] / summary(out / f"3x3-nn-16x16-seed{s}")[
        "wall_time_s"] for s in (1, 2))
    iterations = math.ceil(rate * C_TRAINING_S / 500) * 500  # needs 3 jobs of a minute at least
    args = ["seed=3", f"max_iterations={iterations}", "env.solved_threshold=null"]
    straight = subprocess.Popen(train_cmd(tmp_path / "straight", *args, multirun=False), cwd=tmp_path,
                                env=slurm_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    out = tmp_path / "runs"
    t0 = time.monotonic()
    timed = subprocess.run(train_cmd(out, *args, "hydra.launcher.timeout_min=1",
                                     f"hydra.launcher.signal_delay_s={C_SIGNAL_DELAY_S}"),
                           cwd=tmp_path, env=slurm_env, capture_output=True, text=True, timeout=1200)
    seconds = time.monotonic() - t0
    _, straight_err = straight.communicate(timeout=600)
    assert straight.returncode == 0, straight_err
    assert timed.returncode == 0, timed.stderr
    run_dir = out / "3x3-nn-16x16-seed3"
    resumes = json.loads((run_dir / "meta.json").read_text())["resumes"]
    stops = re.findall(r"stopped by SIGUSR2: checkpoint at iteration (\d+)", job_logs(out, "err"))
    assert len(resumes) >= 2 and len(stops) >= 2, (resumes, stops)
    assert [r["iteration"] for r in resumes] == [int(s) for s in stops]  # each job resumed where the last stopped
    assert job_logs(out, "out").count("Requeued job") >= len(stops)  # submitit requeued the job after each stop
    assert_same_run(tmp_path / "straight" / run_dir.name, run_dir)
    assert_clean_logs(out)
    print(f"(c) {iterations} iterations through {len(stops)} time limits (stops at {stops}): {seconds:.0f} s")


def test_a_cancelled_run_fails_the_sweep_in_one_line_and_a_rerun_completes_it(slurm_env, tmp_path):
    out = tmp_path / "runs"
    cmd = train_cmd(out, "seed=4,5", f"max_iterations={A_ITERATIONS}", "hydra.launcher.timeout_min=10")
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=slurm_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    cancelled = out / "3x3-nn-16x16-seed4"
    wait_until(lambda: logged_iteration(cancelled) >= 300, proc, 300, "iteration 300 logged")
    job = job_of(out, cancelled.name)
    subprocess.run(["scancel", job], env=slurm_env, check=True)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=300)  # no hang: the sweep ends once SLURM says the job has ended
    ended = time.monotonic() - t0
    assert proc.returncode == 1
    log = out / ".submitit" / job / f"{job}_0_log.err"
    assert err.strip().splitlines() == [f"run {cancelled.name} did not complete (job {job} CANCELLED); log: {log}"]
    assert summary(out / "3x3-nn-16x16-seed5")["complete"]  # the other run's result is kept
    assert not (cancelled / "summary.json").exists()

    again = subprocess.run(cmd, cwd=tmp_path, env=slurm_env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    assert summary(cancelled)["complete"]
    assert f"complete already, skipped: {out / '3x3-nn-16x16-seed5'}" in job_logs(out, "out")
    [resume] = json.loads((cancelled / "meta.json").read_text())["resumes"]
    assert resume["iteration"] >= 300
    print(f"(d) the sweep ended {ended:.0f} s after scancel")
