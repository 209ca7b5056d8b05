"""The local SLURM of the cluster tests: brought up by ``scripts/local-slurm.sh`` for the session
(and down after it, unless it was up before), or every cluster test skipped with the one line that
says why it could not start."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "local-slurm.sh"
SLURM_DIR = os.environ.get("LOCAL_SLURM_DIR", "/tmp/qdrl-slurm")


def script(command: str, timeout: float) -> subprocess.CompletedProcess:
    env = {**os.environ, "LOCAL_SLURM_DIR": SLURM_DIR}
    return subprocess.run(["bash", str(SCRIPT), command], env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def slurm_env() -> dict:
    """The environment that points SLURM's commands (and so submitit's) at the local cluster."""
    was_up = script("status", timeout=60).returncode == 0
    try:
        up = script("up", timeout=900)  # installs the packages on a fresh machine (about a minute)
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"no local SLURM: scripts/local-slurm.sh up did not finish ({exc})")
    if up.returncode != 0:
        lines = [ln for ln in up.stderr.splitlines() if ln.strip()] or ["scripts/local-slurm.sh up failed"]
        pytest.skip(f"no local SLURM: {lines[-1].removeprefix('local-slurm: error: ')}")
    yield {**os.environ, "SLURM_CONF": f"{SLURM_DIR}/etc/slurm.conf", "PYTHONUNBUFFERED": "1"}
    if not was_up:
        script("down", timeout=300)
