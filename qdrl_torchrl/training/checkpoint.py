"""Checkpoints: everything a run needs to continue bit-identically.

Saved: online and target networks (the loss module), optimizer, replay buffer, target-update
counter, loop counters and statistics, RNG states (torch, numpy, python), and the snapshot the
training env's current episode was reset from (see ``ResetSnapshot``). Checkpoints are taken
only at episode boundaries, where that snapshot fully describes the env.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

import numpy as np
import torch


def rng_states() -> dict:
    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
    }


def set_rng_states(states: dict) -> None:
    torch.set_rng_state(states["torch"])
    np.random.set_state(states["numpy"])
    random.setstate(states["python"])


def save_checkpoint(path: Path, *, loss_module, optimizer, buffer, target_updater,
                    loop_state: dict, env_snapshot: dict | None) -> None:
    """Write the checkpoint atomically (a crash mid-write keeps the previous one)."""
    path = Path(path)
    payload = {
        "loss_module": loss_module.state_dict(),
        "optimizer": optimizer.state_dict(),
        "buffer": buffer.state_dict(),
        "target_updater_counter": target_updater.counter,
        "loop": loop_state,
        "env_snapshot": env_snapshot,
        "rng": rng_states(),
    }
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: Path) -> dict:
    # weights_only=False: the checkpoint holds numpy/python RNG states; it is our own file.
    return torch.load(Path(path), map_location="cpu", weights_only=False)


def restore_checkpoint(payload: dict, *, loss_module, optimizer, buffer, target_updater) -> dict:
    """Load a checkpoint's state into the built pieces; returns the loop state."""
    loss_module.load_state_dict(payload["loss_module"])
    optimizer.load_state_dict(payload["optimizer"])
    buffer.load_state_dict(payload["buffer"])
    target_updater.counter = payload["target_updater_counter"]
    set_rng_states(payload["rng"])
    return payload["loop"]
