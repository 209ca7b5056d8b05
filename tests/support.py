"""Helpers the test modules import (``from support import REPO, run_module``).

Not in conftest.py: tests/cluster has a conftest.py of its own, and pytest imports both as the
module ``conftest``, so ``from conftest import ...`` would find whichever was loaded last."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run_module(module: str, *args: str, cwd: Path, timeout: float = 600, env_extra: dict | None = None):
    """Run ``python -m module args...`` in a subprocess, like a user would."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env_extra or {})}
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)
