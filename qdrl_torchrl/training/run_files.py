"""What a run directory holds, and writing it safely.

Layout (stable; the analysis reads it)::

    <out_dir>/<env>-<arch>-<size>-seed<seed>/
        config.yaml      resolved config
        meta.json        seed, command as typed, package versions, code version, eval mode, start time
        scalars/...csv   TorchRL CSVLogger: one headerless "step,value" file per metric
        checkpoint.pt    latest checkpoint (resume point)
        summary.json     written last and atomically: its presence means "complete"
        .lock            held (``fcntl.flock``) by the process training in the directory

Every file is created with the mode the user's umask gives (0644 under umask 0022), so
colleagues on a shared cluster can read a run.
"""

from __future__ import annotations

import errno
import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from qdrl_torchrl.config import ConfigError

SUMMARY = "summary.json"
META = "meta.json"
CONFIG = "config.yaml"
CHECKPOINT = "checkpoint.pt"

VERSIONED_PACKAGES = ("torch", "torchrl", "tensordict", "gymnasium", "pybullet", "numpy",
                      "hydra-core", "omegaconf", "pennylane", "qdrl_torchrl")


def run_name(env: str, arch: str, size: str, seed: int) -> str:
    return f"{env}-{arch}-{size}-seed{seed}"


def package_versions() -> dict:
    versions = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def umask_mode() -> int:
    """The mode a new file gets under the process's umask (``mkstemp`` would give 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomic(path: Path, data: str | bytes | memoryview) -> None:
    """Write ``data`` (text, or bytes such as a checkpoint) to ``path`` so that readers see the
    old file or the whole new one: a crash or a full disk mid-write keeps the old one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, umask_mode())
        with os.fdopen(fd, "w" if isinstance(data, str) else "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
            raise RunFileError(f"no space left on {path.parent} while writing {path.name} (the previous one "
                               "is kept); free some space and rerun the same command to resume") from None
        raise


def write_json(path: Path, obj: dict) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


class RunFileError(ConfigError):
    """A run directory's file that cannot be read as what it claims to be."""


def read_summary(run_dir: Path) -> dict | None:
    """The run's summary if the run completed, else None; ``RunFileError`` if it is unreadable."""
    path = Path(run_dir) / SUMMARY
    if not path.is_file():
        return None
    summary = read_json_object(path, fix=f"expected the JSON object a finished run writes: delete {path} "
                                         "to resume the run from its checkpoint (or fix the file)")
    return summary if summary.get("complete") is True else None


def read_json_object(path: Path, fix: str) -> dict:
    """The JSON object in ``path``, or a one-line ``RunFileError`` that ends with ``fix``."""
    try:
        obj = json.loads(Path(path).read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise RunFileError(f"{path} is not UTF-8 text; {fix}") from None
    except json.JSONDecodeError as exc:
        raise RunFileError(f"{path} is not valid JSON ({exc.msg} at line {exc.lineno}); {fix}") from None
    if not isinstance(obj, dict):
        raise RunFileError(f"{path} holds a JSON {type(obj).__name__}, not an object; {fix}")
    return obj


def command_as_typed() -> str:
    """The command line as the user typed it (``python -m qdrl_torchrl.train ...``)."""
    return shlex.join(getattr(sys, "orig_argv", sys.argv))


def code_version() -> dict:
    """The package version and, in a git checkout, its commit and whether the tree was dirty."""
    try:
        version = metadata.version("qdrl_torchrl")
    except metadata.PackageNotFoundError:
        version = None
    code = {"version": version, "git_commit": None, "git_dirty": None}
    root = Path(__file__).resolve().parents[2]

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit:
        code["git_commit"] = commit.strip()
        status = git("status", "--porcelain", "--untracked-files=no")
        code["git_dirty"] = None if status is None else bool(status.strip())
    return code


def make_meta(seed: int, name: str, eval_mode: str, command: str | None = None) -> dict:
    """``meta.json`` at a run's start; ``command`` defaults to the command line as typed."""
    return {
        "seed": int(seed),
        "run_name": name,
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": command if command is not None else command_as_typed(),
        "host": platform.node(),
        "versions": package_versions(),
        "code": code_version(),
        "eval_mode": eval_mode,
    }


def add_to_meta(run_dir: Path, **fields) -> None:
    """Add what is known only once the run is built (its parameter count) to ``meta.json``, so
    that a run still going, or stopped, shows it too."""
    meta = read_meta(run_dir)
    if any(meta.get(k) != v for k, v in fields.items()):
        write_json(Path(run_dir) / META, {**meta, **fields})


def read_meta(run_dir: Path) -> dict:
    """``meta.json`` of ``run_dir`` ({} if there is none yet), or a one-line error if it is broken."""
    path = Path(run_dir) / META
    return read_json_object(path, fix=f"expected the JSON object a run writes at its start: delete {path} "
                                      "and rerun to write it again") if path.is_file() else {}


def record_resume(run_dir: Path, iteration: int, command: str | None = None) -> None:
    """Append to ``meta.json``'s ``resumes`` list where the run went on from a checkpoint, with
    the code and versions that ran from there: ``code`` and ``versions`` at the top describe
    only the start, and a resumed run may run another commit (or a dirty tree)."""
    resume = {"iteration": int(iteration),
              "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "command": command if command is not None else command_as_typed(),
              "host": platform.node(), "versions": package_versions(), "code": code_version()}
    add_to_meta(run_dir, resumes=[*read_meta(run_dir).get("resumes", []), resume])


def remove_empty_dirs(run_dir: Path, names=("videos", "texts")) -> None:
    """Remove the empty folders TorchRL's CSVLogger makes for media this package never logs."""
    for name in names:
        try:
            (Path(run_dir) / name).rmdir()
        except OSError:  # absent or not empty: leave it
            pass


def _step_of(line: str) -> int | None:
    """The step of a ``step,value`` line; None if it does not parse."""
    step, sep, value = line.partition(",")
    try:
        float(value)
        return int(step) if sep else None
    except ValueError:
        return None


def truncate_scalars(scalars_dir: Path, last_step: int) -> None:
    """Drop CSV lines logged after ``last_step`` (a resumed run logs them again).

    A last line without its newline was cut short by a kill (``300,4.`` of ``300,4.25``) and is
    dropped too, as is any line that does not parse.
    """
    for csv in Path(scalars_dir).rglob("*.csv"):
        text = csv.read_text()
        lines = text.splitlines()
        whole = lines if text.endswith("\n") else lines[:-1]
        kept = [ln for ln in whole if (step := _step_of(ln)) is not None and step <= last_step]
        if kept != lines:
            write_atomic(csv, "".join(f"{ln}\n" for ln in kept))
