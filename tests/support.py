"""Helpers the test modules import (``from support import REPO, run_module``).

Not in conftest.py: tests/cluster has a conftest.py of its own, and pytest imports both as the
module ``conftest``, so ``from conftest import ...`` would find whichever was loaded last."""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]


def run_module(module: str, *args: str, cwd: Path, timeout: float = 600, env_extra: dict | None = None):
    """Run ``python -m module args...`` in a subprocess, like a user would."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env_extra or {})}
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


class Completed:
    """What a finished command gave: its exit status and its output (``subprocess.CompletedProcess``'s names)."""

    def __init__(self, returncode: int, stdout: str, stderr: str):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run_in_process(module: str, *args: str, cwd: Path, monkeypatch, capfd) -> Completed:
    """``python -m module args...`` in this process (no interpreter start, no imports): the exit
    status and everything written to the file descriptors 1 and 2 (``capfd``), with each warning
    the command raised as a line of stderr, as a fresh interpreter would print it (Python hides
    DeprecationWarnings outside ``__main__``, so those are left out here too). For the checks of
    what a command refuses; the tests that need the real process (signals, locks, import-time
    output, ``--help``) keep ``run_module``."""
    import importlib
    import warnings

    entry = importlib.import_module(module)
    monkeypatch.chdir(cwd)
    monkeypatch.setattr(sys, "argv", [module, *args])
    if hasattr(entry, "quiet_torchrl"):
        # TorchRL's log handler keeps the stream of the test that imported it: leave its format alone
        monkeypatch.setattr(entry, "quiet_torchrl", lambda: None)
    capfd.readouterr()
    with warnings.catch_warnings(record=True) as raised:
        warnings.simplefilter("always")
        for hidden in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", hidden)
        try:
            returned = entry.main(list(args)) if module != "qdrl_torchrl.train" else entry.main()
            # a main that returns its exit status (sys.exit(main()) under __main__)
            status = returned if isinstance(returned, int) else 0
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if isinstance(exc.code, str):
                print(exc.code, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    out, err = capfd.readouterr()
    err += "".join(f"{w.filename}:{w.lineno}: {w.category.__name__}: {w.message}\n" for w in raised)
    return Completed(status, out, err)


def build_once(shared: Path, name: str, build: Callable[[Path], None]) -> Path:
    """``shared/name``, made by ``build(folder)`` once for the whole session: the first worker to
    get here builds it under a file lock, the others wait and reuse it. Tests read it only (or copy it)."""
    target = shared / name
    with open(shared / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (shared / f"{name}.done").exists():
            if target.exists():
                shutil.rmtree(target)
            target.mkdir(parents=True)
            build(target)
            (shared / f"{name}.done").touch()
    return target
