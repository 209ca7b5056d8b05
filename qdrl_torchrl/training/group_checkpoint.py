"""A lockstep group's checkpoint: one committed state for all its members.

A group of K members checkpoints all of them at one iteration ``N``. Written one after the other
as K ``checkpoint.pt`` files, a kill between two would leave the members at different iterations,
and the group could not resume. So a group checkpoint is a two-phase commit:

1. **prepare**: each member's checkpoint goes to ``.checkpoint.pt.group-N`` in its run dir
   (written to a temporary file, fsynced, renamed; the run dir fsynced). The rename of the last
   member's file is the commit: from then on every member's new checkpoint is on disk.
2. **finish**: each member's ``.checkpoint.pt.group-N`` is renamed over its ``checkpoint.pt``.

:func:`recover`, before a group resumes, completes whichever of the two was cut short: when
every member has iteration ``N`` (its pending file, or its ``checkpoint.pt`` renamed already),
the commit happened and the pending files are renamed into place; otherwise none of them counts
and they are deleted, and every member goes on from its previous ``checkpoint.pt``. So a kill at
any instant leaves every member at the old state or every member at the new one. A write that
fails (a full disk, a read-only file) before the commit deletes what it wrote: the previous
checkpoints stay the group's.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Callable

from qdrl_torchrl.rundir import RunDir, RunFileError, write_atomic
from qdrl_torchrl.training.checkpoint import CheckpointError

PENDING = ".checkpoint.pt.group-"
_PENDING = re.compile(r"\.checkpoint\.pt\.group-(\d+)")
_LEFTOVER = re.compile(r"\.\.?checkpoint\.pt\..+\.tmp")  # write_atomic's temporary files, if killed


def pending_path(run_dir: Path, iteration: int) -> Path:
    return Path(run_dir) / f"{PENDING}{int(iteration)}"


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def commit(run_dirs: list[Path], iteration: int, checkpoints: list) -> None:
    """Make ``checkpoints`` (bytes, one per run dir) the members' checkpoints at ``iteration``,
    all or none (see the module's docstring)."""
    pendings = [pending_path(d, iteration) for d in run_dirs]
    try:
        for path, data in zip(pendings, checkpoints):
            write_atomic(path, data)
            _fsync_dir(path.parent)
    except BaseException as exc:  # before the commit: no member's checkpoint changed
        for path in pendings:
            path.unlink(missing_ok=True)
        if isinstance(exc, RunFileError):
            raise CheckpointError(f"{exc}; no member's checkpoint changed (the group goes on from its previous "
                                  "one)") from None
        raise
    for path in pendings:  # committed: a rerun would finish this too (recover)
        os.replace(path, RunDir(path.parent).checkpoint_path)
        _fsync_dir(path.parent)


def pending_files(run_dir: Path) -> dict[int, Path]:
    """The pending checkpoints in ``run_dir`` by iteration; the temporary files of a checkpoint write
    that was killed (``write_atomic``'s) are deleted."""
    found = {}
    for path in Path(run_dir).iterdir() if Path(run_dir).is_dir() else ():
        if _LEFTOVER.fullmatch(path.name):
            path.unlink()
        elif (match := _PENDING.fullmatch(path.name)) and not path.is_symlink():
            found[int(match.group(1))] = path
    return found


def recover(run_dirs: list[Path], iteration_of: Callable[[Path], int]) -> str | None:
    """Finish or undo a group checkpoint that was cut short; returns a line saying which (None if
    there was none). ``iteration_of(checkpoint_path)``: the iteration a member's checkpoint is at."""
    pending = {Path(d): pending_files(d) for d in run_dirs}
    latest = max((n for files in pending.values() for n in files), default=None)
    if latest is None:
        return None

    def has(run_dir: Path) -> bool:
        if latest in pending[run_dir]:
            return True
        current = RunDir(run_dir).checkpoint_path
        return current.is_file() and iteration_of(current) >= latest

    committed = all(has(d) for d in pending)
    for run_dir, files in pending.items():
        for n, path in files.items():
            if committed and n == latest:
                os.replace(path, RunDir(run_dir).checkpoint_path)
                _fsync_dir(run_dir)
            else:
                path.unlink()
    if committed:
        return f"finished the lockstep group's checkpoint at iteration {latest}, which a stop had cut short"
    return (f"dropped the lockstep group's checkpoint at iteration {latest}, which a stop cut short before every "
            "member's was written: the members go on from their previous checkpoints")
