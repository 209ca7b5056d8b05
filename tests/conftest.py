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


@pytest.fixture(scope="session")
def shared_dir(tmp_path_factory, worker_id) -> Path:
    """A folder that every pytest-xdist worker of this session sees (the session's temp root)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if worker_id != "master" else base



def pytest_collection_modifyitems(config, items):
    """The ``slow`` tests first (in their own order), then the rest as collected: pytest-xdist
    hands tests out in this order, so the long ones start at once instead of ending the session
    on one worker. Only tests without module-scoped fixtures of their own move (a module fixture
    would otherwise be set up again when its module's tests are split up)."""
    def moves(item) -> bool:
        if item.get_closest_marker("slow") is None:
            return False
        defs = getattr(item, "_fixtureinfo", None)
        names = defs.names_closure if defs is not None else []
        return not any(fd.scope == "module" for name in names
                       for fd in (defs.name2fixturedefs.get(name) or ()) if fd is not None)

    items[:] = [i for i in items if moves(i)] + [i for i in items if not moves(i)]
