"""Shared test settings: one torch thread (as every run uses), paths to the repo and shared/."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[1]
torch.set_num_threads(1)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO


def run_module(module: str, *args: str, cwd: Path, timeout: float = 600, env_extra: dict | None = None):
    """Run ``python -m module args...`` in a subprocess, like a user would."""
    import subprocess

    env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env_extra or {})}
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)
