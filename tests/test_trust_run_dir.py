"""The run directory: locked while in use, checked before it exists, readable by colleagues."""

from __future__ import annotations

import json
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from support import REPO, run_in_process, run_module
from qdrl_torchrl.config import CONF_DIR, ConfigError
from qdrl_torchrl.train import run

TINY = ["env=3x3", "+model=nn-16x16", "seed=5", "max_iterations=40", "init_random_frames=64",
        "eval.every=20", "log_every=10"]
RUN = "3x3-nn-16x16-seed5"


def compose_cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def error_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.strip() and not ln.startswith("pybullet build time")]


def test_two_identical_commands_at_once_one_trains_one_refuses(tmp_path):
    out = tmp_path / "runs"
    cmd = [sys.executable, "-m", "qdrl_torchrl.train", f"out_dir={out}", "progress=false", *TINY[:3],
           "max_iterations=600", "init_random_frames=100", "eval.every=100", "log_every=50"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = [subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p, *p.communicate(timeout=600)) for p in procs]
    codes = sorted(p.returncode for p, _, _ in results)
    assert codes == [0, 2], [err for _, _, err in results]
    (winner, _, _), (loser, _, loser_err) = sorted(results, key=lambda r: r[0].returncode)
    assert error_lines(loser_err) == [
        f"error: run_dir={out / RUN} is in use by pid {winner.pid} (another process is training this run); "
        "expected one process per run: wait for it or stop it"]
    for csv in (out / RUN / "scalars").rglob("*.csv"):
        steps = [ln.split(",")[0] for ln in csv.read_text().splitlines()]
        assert len(steps) == len(set(steps)) > 0, csv


def test_the_lock_is_released_when_the_holder_ends(tmp_path):
    from qdrl_torchrl.training.run_dir import RunLock

    with RunLock(tmp_path):
        with pytest.raises(ConfigError, match=f"in use by pid {os.getpid()}"):
            RunLock(tmp_path).__enter__()
    with RunLock(tmp_path):  # free again
        pass


FAULTS = [
    (["device=tpu"], "device='tpu' is not allowed; expected cpu or cuda"),
    (["device=cuda:99"], "device='cuda:99'"),
    (["out_dir=/proc/self/runs"], "out_dir=/proc/self/runs is not writable"),
    (["arch=nn", "units=[100000000,100000000]"], "units=[100000000, 100000000] needs about 1e+16 parameters"),
]
if torch.version.cuda is None:  # the CPU build of torch
    FAULTS.append((["device=cuda"], "device='cuda' needs a CUDA build of torch"))


@pytest.mark.parametrize("args,message", FAULTS)
def test_faults_before_the_run_dir_exists(tmp_path, monkeypatch, capfd, args, message):
    """In this process (``train.main`` with its argv); the real command line: device=tpu below."""
    out = tmp_path / "runs"
    out_arg = [] if any(a.startswith("out_dir=") for a in args) else [f"out_dir={out}"]
    proc = run_in_process("qdrl_torchrl.train", *args, *out_arg, "max_iterations=5", cwd=tmp_path,
                          monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 2, proc.stderr
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], proc.stderr
    assert not out.exists()


def test_out_dir_that_is_a_file(tmp_path, monkeypatch, capfd):
    target = tmp_path / "runs"
    target.write_text("not a folder\n")
    proc = run_in_process("qdrl_torchrl.train", f"out_dir={target}", "max_iterations=5", cwd=tmp_path,
                          monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 2
    assert error_lines(proc.stderr) == [f"error: out_dir={target} is a file; expected a directory (or a path that can "
                                 "be created as one)"]
    assert target.read_text() == "not a folder\n"


def test_a_wrong_device_leaves_nothing_so_the_corrected_command_works(tmp_path, monkeypatch, capfd):
    out = tmp_path / "runs"
    args = [f"out_dir={out}", *TINY, "progress=false"]
    bad = run_module("qdrl_torchrl.train", *args, "device=tpu", cwd=tmp_path, timeout=120)  # the real command line
    assert bad.returncode == 2 and not out.exists()
    lines = error_lines(bad.stderr)
    assert len(lines) == 1 and lines[0].startswith("error: ") and "device='tpu' is not allowed" in lines[0], bad.stderr
    good = run_in_process("qdrl_torchrl.train", *args, "device=cpu", cwd=tmp_path, monkeypatch=monkeypatch,
                          capfd=capfd)
    assert good.returncode == 0, good.stderr
    assert json.loads((out / RUN / "summary.json").read_text())["complete"] is True


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One finished tiny run, trained under umask 0022 in this process."""
    out = tmp_path_factory.mktemp("runs")
    old = os.umask(0o022)
    try:
        run(compose_cfg(*TINY, f"out_dir={out}", "progress=false"))
    finally:
        os.umask(old)
    return out / RUN


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


RUN_FILES = ["config.yaml", "meta.json", "summary.json", "scalars/train/loss.csv", "scalars/eval/reward_mean.csv"]


@pytest.mark.parametrize("bad,message", [
    (b"[1, 2]\n", "holds a JSON list, not an object"),
    (b"\xff\xfe{}", "is not UTF-8 text"),
    (b'{"complete": tr', "is not valid JSON"),
])
def test_a_broken_summary_on_rerun_is_one_line_naming_the_file(finished, tmp_path, monkeypatch, capfd, bad,
                                                                message):
    import shutil

    run_dir = tmp_path / "runs" / RUN
    shutil.copytree(finished, run_dir)
    (run_dir / "summary.json").write_bytes(bad)
    proc = run_in_process("qdrl_torchrl.train", *TINY, f"out_dir={tmp_path / 'runs'}", "progress=false",
                          cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 2
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and lines[0].startswith(f"error: {run_dir / 'summary.json'} {message}"), proc.stderr
    assert f"delete {run_dir / 'summary.json'} to resume" in lines[0]


def test_files_follow_the_umask_before_and_after_a_resume(finished, tmp_path):
    import shutil

    assert {name: oct(mode(finished / name)) for name in RUN_FILES} == {name: "0o644" for name in RUN_FILES}
    run_dir = shutil.copytree(finished, tmp_path / RUN)
    (run_dir / "summary.json").unlink()
    loss = run_dir / "scalars" / "train" / "loss.csv"
    whole = loss.read_text()
    loss.write_text(whole + "50,4.")  # a line cut short by a kill (the loss at step 50 was 4.25...)
    old = os.umask(0o022)
    try:
        summary = run(compose_cfg(*TINY, f"run_dir={run_dir}", "progress=false"))
    finally:
        os.umask(old)
    assert summary["complete"] and summary["iterations"] == 40
    assert loss.read_text() == whole  # the cut-short line is dropped, nothing else
    assert {name: oct(mode(run_dir / name)) for name in RUN_FILES} == {name: "0o644" for name in RUN_FILES}


def test_run_dir_holds_no_empty_folders_and_meta_records_code_version(tmp_path):
    out = tmp_path / "runs"
    proc = run_module("qdrl_torchrl.train", *TINY, f"out_dir={out}", "progress=false", cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    run_dir = out / RUN
    assert sorted(p.name for p in run_dir.iterdir() if p.is_dir()) == ["scalars"]
    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["command"] == " ".join([sys.executable, "-m", "qdrl_torchrl.train", *TINY, f"out_dir={out}",
                                        "progress=false"])
    assert meta["code"]["version"] == meta["versions"]["qdrl_torchrl"]
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:  # a git checkout (a wheel install has no commit to record)
        assert meta["code"]["git_commit"] == head.stdout.strip()
        assert isinstance(meta["code"]["git_dirty"], bool)


def test_progress_lines_in_a_log_and_a_bar_from_the_first_random_step(tmp_path, capsys):
    out = tmp_path / "runs"
    proc = run_module("qdrl_torchrl.train", *TINY, f"out_dir={out}", "progress=auto", cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("iteration ")]
    assert re.fullmatch(r"iteration 40/40 \(100%\): [0-9.e+]+ steps/s, eps 1\.000, last eval reward -?[0-9.]+, "
                        r"ETA 0:00:00", lines[-1]), lines
    # one line every 30 s (tests/test_training_progress.py) and one at the end: a run of seconds prints one
    assert len(lines) == 1, lines
    assert proc.stderr.index("random warm-up: 64 steps") < proc.stderr.index(lines[0])
    run(compose_cfg(*TINY, f"out_dir={tmp_path / 'bar'}", "progress=true"))
    err = capsys.readouterr().err
    assert "random:" in err and err.index("random:") < err.index("train:")


def test_disk_full_while_writing_a_run_file_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    import errno

    from qdrl_torchrl import rundir

    target = tmp_path / "summary.json"
    rundir.write_json(target, {"complete": False})

    def fsync(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(rundir.RunFileError, match=f"^no space left on {tmp_path} while writing summary.json"):
        rundir.write_json(target, {"complete": True})
    assert json.loads(target.read_text()) == {"complete": False}
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_meta_gets_the_parameter_count_and_a_broken_meta_is_one_line(tmp_path):
    from qdrl_torchrl import rundir

    rundir.write_json(tmp_path / "meta.json", {"seed": 3})
    rundir.add_to_meta(tmp_path, params=227)
    assert json.loads((tmp_path / "meta.json").read_text()) == {"seed": 3, "params": 227}
    (tmp_path / "meta.json").write_bytes(b'{"seed": 3,')
    with pytest.raises(rundir.RunFileError, match=r"meta.json is not valid JSON .*; expected the JSON object"):
        rundir.add_to_meta(tmp_path, params=227)
