"""A lockstep group's checkpoint is one committed state: a group killed at any point of it, or whose
write fails, resumes and ends with the CSVs of a group that was not stopped."""

from __future__ import annotations

import errno
import json
import os
import shutil
import sys
from pathlib import Path

import pytest
from support import REPO, build_once, run_in_process, run_module

from test_lockstep import TINY, _assert_same_scalars, _scalars, _train

GROUP = ["arch=nn", "units=[16,16]", "max_iterations=300", "seed=0", "lockstep=2"]
NAMES = [f"3x3-nn-16x16-seed{s}" for s in (0, 1)]
KILLED_AT = 2  # the group's second checkpoint (iteration 200): the one before it is the old state

# Runs the training entry point with every file operation of the group's KILLED_AT-th checkpoint
# counted (temporary file made, fsync, rename, unlink); after the n-th it dies at once (os._exit,
# as a kill -9 would), before any later operation. It exits 0 when the checkpoint had fewer.
_DRIVER = r"""
import os, sys, tempfile
n, at = int(sys.argv[1]), int(sys.argv[2])
from qdrl_torchrl.training import group_checkpoint as gc
real_commit, seen = gc.commit, [0]
def counted(module, name):
    real = getattr(module, name)
    def op(*args, **kwargs):
        result = real(*args, **kwargs)
        seen[1] += 1
        if seen[1] >= n:
            os._exit(137)
        return result
    setattr(module, name, op)
OPS = ((tempfile, "mkstemp"), (os, "fsync"), (os, "replace"), (os, "unlink"))
def commit(*args, **kwargs):
    seen[0] += 1
    if seen[0] != at:
        return real_commit(*args, **kwargs)
    seen.append(0)
    if n == 0:
        os._exit(137)
    real = [getattr(module, name) for module, name in OPS]
    for module, name in OPS:
        counted(module, name)
    try:
        return real_commit(*args, **kwargs)
    finally:
        for (module, name), op in zip(OPS, real):
            setattr(module, name, op)
gc.commit = commit
sys.argv = ["qdrl_torchrl.train", *sys.argv[3:]]
from qdrl_torchrl.train import main
main()
"""


@pytest.fixture(scope="module")
def whole(shared_dir) -> Path:
    return build_once(shared_dir, "group-whole", lambda out: _train(out, *GROUP))


def _kill_point(n: int, out: Path, at: int = KILLED_AT):
    import subprocess

    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run([sys.executable, "-c", _DRIVER, str(n), str(at), *TINY, *GROUP, f"out_dir={out}"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


#: The file operations of a group checkpoint of two members: temporary file, fsync, rename and
#: the folder's fsync for each member's pending file; then its rename into place and the folder's fsync.
OPS = 2 * 4 + 2 * 2


#: Where the group is killed: before anything (0); with the first member's pending file renamed but
#: its folder not synced (3); with the last member's pending file written but not renamed, just
#: before the commit (6); just after the commit, the last pending rename (7); with the first member
#: in place (9); with both in place and synced (12); and past the last operation
#: (OPS + 1, unkilled). Each stretch between two of them leaves the same files in the same states;
#: every point is 14 seconds of test time.
KILL_POINTS = (0, 3, 6, 7, 9, 12, OPS + 1)


@pytest.mark.slow
@pytest.mark.parametrize("n", KILL_POINTS)
def test_a_group_killed_at_any_point_of_its_checkpoint_resumes_to_the_csvs_of_one_not_killed(whole, tmp_path, n):
    """Killed before the first operation of the group's second checkpoint (n=0) or right after its
    n-th; n = OPS + 1: there is no such operation, and the group ends unkilled."""
    child = _kill_point(n, tmp_path)
    assert child.returncode == (0 if n > OPS else 137), child.stdout + child.stderr
    if n <= OPS:
        assert not any((tmp_path / name / "summary.json").exists() for name in NAMES)
        _train(tmp_path, *GROUP)  # the rerun: resumes from the old state or the new one, and ends
    for name in NAMES:
        _assert_same_scalars(whole / name, tmp_path / name)
        assert not [p.name for p in (tmp_path / name).iterdir() if p.name.startswith(".checkpoint.pt")], n


@pytest.mark.slow
@pytest.mark.parametrize("n", [4, 10])
def test_a_group_killed_in_its_first_checkpoint_starts_over_or_resumes_to_the_same_csvs(whole, tmp_path, n):
    """The first checkpoint has no old state: killed after the first member's pending file (n=4),
    the rerun starts over; after the first rename into place (n=10), it resumes from it."""
    child = _kill_point(n, tmp_path, at=1)
    assert child.returncode == 137, child.stdout + child.stderr
    _train(tmp_path, *GROUP)
    for name in NAMES:
        _assert_same_scalars(whole / name, tmp_path / name)


def _train_with_checkpoint_fsync(fault, args, monkeypatch, capfd):
    """Train in this process with ``fault(name, calls)`` called before each fsync of a checkpoint
    file (it raises to fail or stop the write; ``calls`` is its own list to count in)."""
    real_fsync, calls = os.fsync, []

    def fsync(fd):
        name = os.readlink(f"/proc/self/fd/{fd}")
        if "checkpoint.pt" in name and os.path.isfile(name):
            fault(name, calls)
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    try:
        return run_in_process("qdrl_torchrl.train", *args, cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    finally:
        monkeypatch.setattr(os, "fsync", real_fsync)


def test_a_group_whose_checkpoint_write_fails_resumes_as_the_advice_says(whole, tmp_path, monkeypatch, capfd):
    """A full disk while the second member's checkpoint is written (at the group's second one):
    one line that says to free space and rerun; the rerun resumes and ends with the CSVs of a
    group that was not stopped."""
    def full_disk(name: str, calls: list) -> None:
        calls.append(name)
        if len(calls) == 2 * KILLED_AT and NAMES[1] in name:  # member 1, the group's second checkpoint
            raise OSError(errno.ENOSPC, "No space left on device")

    args = [*TINY, *GROUP, f"out_dir={tmp_path}"]
    failed = _train_with_checkpoint_fsync(full_disk, args, monkeypatch, capfd)
    assert failed.returncode == 2, failed.stderr
    [line] = [ln for ln in failed.stderr.splitlines() if ln.startswith("error:")]
    assert "no space left" in line and "rerun the same command to resume" in line
    assert "Traceback" not in failed.stderr
    rerun = run_in_process("qdrl_torchrl.train", *args, cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert rerun.returncode == 0, rerun.stderr
    assert "resuming the lockstep group of 2 from iteration 100" in rerun.stdout
    for name in NAMES:
        _assert_same_scalars(whole / name, tmp_path / name)


def test_a_second_ctrl_c_during_the_group_checkpoint_leaves_the_old_one(whole, tmp_path, monkeypatch, capfd):
    """A second Ctrl-C stops at once (SystemExit 130, from wherever the run is): here while the
    second member's file of the group's second checkpoint is written. The rerun resumes from the
    first and ends with the CSVs of a group that was not stopped."""
    def second_ctrl_c(name: str, calls: list) -> None:
        if NAMES[1] in name:
            calls.append(name)
            if len(calls) == KILLED_AT:
                raise SystemExit(130)

    args = [*TINY, *GROUP, f"out_dir={tmp_path}"]
    stopped = _train_with_checkpoint_fsync(second_ctrl_c, args, monkeypatch, capfd)
    assert stopped.returncode == 130, stopped.stderr
    rerun = run_in_process("qdrl_torchrl.train", *args, cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert rerun.returncode == 0, rerun.stderr
    assert "resuming the lockstep group of 2 from iteration 100" in rerun.stdout
    for name in NAMES:
        _assert_same_scalars(whole / name, tmp_path / name)


def _copy(whole: Path, to: Path) -> Path:
    shutil.copytree(whole, to)
    return to


def test_a_member_solved_at_its_first_evaluation_records_no_iterations_like_its_single_run(tmp_path):
    # every evaluation passes a threshold of -100: solved at iteration 0
    solved = ["arch=nn", "units=[16,16]", "env.solved_threshold=-100"]
    _train(tmp_path / "group", *solved, "seed=0", "lockstep=2")
    _train(tmp_path / "single", *solved, "seed=1")
    single = json.loads((tmp_path / "single" / NAMES[1] / "summary.json").read_text())
    assert (single["iterations"], single["steps_to_solve"]) == (0, 0)
    for name in NAMES:
        member = json.loads((tmp_path / "group" / name / "summary.json").read_text())
        assert (member["iterations"], member["steps_to_solve"]) == (0, 0), name
    assert _scalars(tmp_path / "group" / NAMES[1]) == _scalars(tmp_path / "single" / NAMES[1])


def test_a_member_resumed_from_its_last_checkpoint_does_not_train_past_its_budget(whole, tmp_path):
    # killed after the members' last checkpoints, before their summaries: the rerun writes them
    out = _copy(whole, tmp_path / "out")
    for name in NAMES:
        (out / name / "summary.json").unlink()
    _train(out, *GROUP)
    for name in NAMES:
        summary = json.loads((out / name / "summary.json").read_text())
        assert summary["iterations"] <= summary["max_iterations"] == 300
        assert summary["iterations"] == json.loads((whole / name / "summary.json").read_text())["iterations"]
        _assert_same_scalars(whole / name, out / name)


def test_a_resume_that_fails_is_not_recorded_in_meta_json(whole, tmp_path, monkeypatch, capfd):
    out = _copy(whole, tmp_path / "out")
    for name in NAMES:
        (out / name / "summary.json").unlink()
    (out / NAMES[1] / "checkpoint.pt").write_bytes(b"PK\x03\x04 not a checkpoint")
    failed = run_in_process("qdrl_torchrl.train", *TINY, *GROUP, f"out_dir={out}", cwd=REPO, monkeypatch=monkeypatch,
                            capfd=capfd)
    assert failed.returncode == 2 and "corrupt or truncated" in failed.stderr, failed.stderr
    for name in NAMES:
        assert "resumes" not in json.loads((out / name / "meta.json").read_text()), name


def test_a_single_run_whose_resume_fails_does_not_record_it(tmp_path, monkeypatch, capfd):
    """A single run stopped with a checkpoint whose resume fails (a logger that cannot start):
    meta.json records no resume."""
    args = [*TINY, "arch=nn", "units=[16,16]", "seed=5", f"out_dir={tmp_path}"]
    done = run_in_process("qdrl_torchrl.train", *args, cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert done.returncode == 0, done.stderr
    [run_dir] = tmp_path.glob("*-seed5")
    (run_dir / "summary.json").unlink()
    import qdrl_torchrl.training.single as single

    def broken(*_args, **_kwargs):
        raise ConfigErrorForTest("the logger could not start")

    from qdrl_torchrl.config import ConfigError

    class ConfigErrorForTest(ConfigError):
        pass

    monkeypatch.setattr(single, "make_loggers", broken)
    failed = run_in_process("qdrl_torchrl.train", *args, cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert failed.returncode == 2 and "the logger could not start" in failed.stderr, failed.stderr
    assert "resumes" not in json.loads((run_dir / "meta.json").read_text())


def test_rerunning_one_member_from_its_config_reruns_that_member_and_says_so_first(whole, tmp_path, monkeypatch,
                                                                                   capfd):
    member = whole / NAMES[1]
    rerun = run_in_process("qdrl_torchrl.train", "--config-path", str(member), "--config-name", "config",
                           f"out_dir={tmp_path}", "progress=false", cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert rerun.returncode == 0, rerun.stderr
    first = rerun.stdout.splitlines()[0]
    assert first.startswith("rerunning seed 1 alone, as the member of the lockstep group it ran in (seeds 0, 1)"), first
    assert sorted(p.name for p in tmp_path.iterdir()) == [NAMES[1]]
    _assert_same_scalars(member, tmp_path / NAMES[1])
