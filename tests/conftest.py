"""Shared test settings: one torch thread (as every run uses), paths to the repo and shared/."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from support import REPO

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO
