"""Checkpoints: everything a run needs to continue bit-identically, loaded without running code.

Saved: online and target networks (the loss module), optimizer, replay buffer, target-update
counter, loop counters and statistics, RNG states (torch, numpy, python), and the training env's
current episode: the snapshot it was reset from and the actions taken since (see
``ResetSnapshot``), which a resume replays. Periodic checkpoints are taken at episode ends (no
actions to replay); a stop signal's, at the step it arrives.

The file holds tensors and plain Python values only (numpy arrays are stored as tensors), so it
loads with ``torch.load(weights_only=True)``: a file that asks to build any other object (a
pickle ``__reduce__`` payload, say) is refused before anything in it runs. What is loaded is
checked key by key and shape by shape against the model the run's config builds, and against
what the checkpoint records it was trained on (``trained_on``: the world, the observation and
action specs, the config and its hash), so weights trained in one world are never scored or
trained on in another. It also records the scalar CSVs as they were (``scalars``: lines and
sha256 per file), which a resume checks (``rundir.truncate_scalars``).
"""

from __future__ import annotations

import io
import pickle
import random
from pathlib import Path

import numpy as np
import torch

from qdrl_torchrl.config import ConfigError
from qdrl_torchrl.rundir import RunDir, RunFileError, trained_on_mismatch, write_atomic

SECTIONS = ("loss_module", "optimizer", "buffer", "target_updater_counter", "loop", "env_snapshot", "rng")
#: Sections of checkpoints written since they were added (older checkpoints lack them).
RECORDS = ("trained_on", "scalars")
ZIP_MAGIC = b"PK\x03\x04"  # torch.save's format is a zip archive
_ARRAY = "__ndarray__"  # marks a numpy array stored as a tensor


class CheckpointError(ConfigError):
    """A checkpoint that cannot be written, read, or does not fit the run (exit status 2)."""


def to_plain(obj):
    """``obj`` with every numpy array replaced by a tensor (and its dtype), recursively."""
    if isinstance(obj, np.ndarray):
        wide = obj.astype(np.int64) if obj.dtype == np.uint32 else obj  # torch has no full uint32
        return {_ARRAY: torch.from_numpy(np.ascontiguousarray(wide)), "dtype": obj.dtype.str}
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(to_plain(v) for v in obj)
    return obj


def from_plain(obj):
    """Invert :func:`to_plain`."""
    if isinstance(obj, dict):
        if _ARRAY in obj:
            return obj[_ARRAY].numpy().astype(np.dtype(obj["dtype"]))
        return {k: from_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(from_plain(v) for v in obj)
    return obj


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


def checkpoint_bytes(path: Path, *, loss_module, optimizer, buffer, target_updater,
                     loop_state: dict, env_snapshot: dict | None, trained_on: dict | None = None) -> memoryview:
    """The checkpoint of a run whose checkpoint is ``path``, serialised in memory (the scalar CSVs
    next to ``path`` are recorded); ``trained_on``: ``RunDir.trained_on`` of the run.

    In memory first: torch.save on a full disk fails with an opaque "unexpected pos" error, a
    plain file write with ENOSPC."""
    path = Path(path)
    payload = {
        "loss_module": loss_module.state_dict(),
        "optimizer": optimizer.state_dict(),
        "buffer": buffer.state_dict(),
        "target_updater_counter": target_updater.counter,
        "loop": loop_state,
        # the two parts with numpy arrays (state dicts keep their metadata: left as they are)
        "env_snapshot": to_plain(env_snapshot),
        "rng": to_plain(rng_states()),
        "trained_on": trained_on,
        "scalars": RunDir(path.parent).scalar_record(),
    }
    data = io.BytesIO()
    torch.save(payload, data)
    return data.getbuffer()


def save_checkpoint(path: Path, **parts) -> None:
    """Write the checkpoint (:func:`checkpoint_bytes` of ``parts``) atomically: a crash or a full
    disk mid-write keeps the previous one."""
    write_checkpoint(path, checkpoint_bytes(path, **parts))


def write_checkpoint(path: Path, data) -> None:
    """Write checkpoint bytes atomically, or raise a one-line ``CheckpointError`` (a full disk: the
    previous checkpoint kept)."""
    try:
        write_atomic(Path(path), data)
    except RunFileError as exc:
        raise CheckpointError(str(exc)) from None


def load_checkpoint(path: Path) -> dict:
    """Read a checkpoint (tensors and plain values only) or raise a one-line ``CheckpointError``."""
    path = Path(path)
    fix = (f"a run keeps only its latest checkpoint, so delete it and rerun to train the run again from the "
           f"start (rm {path})")
    try:
        with open(path, "rb") as fh:
            magic = fh.read(4)
    except IsADirectoryError:
        raise CheckpointError(f"{path} is a directory, not a checkpoint; remove it and rerun") from None
    except OSError as exc:
        raise CheckpointError(f"cannot read {path} ({exc.strerror}); expected a readable checkpoint") from None
    if magic != ZIP_MAGIC:
        what = "is empty" if not magic else "is not a checkpoint (not a file torch.save writes)"
        raise CheckpointError(f"{path} {what}; expected a checkpoint written by this package: {fix}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if "Weights only load failed" in str(exc):  # refused a global before calling it
            detail = next((ln.strip().removeprefix("WeightsUnpickler error: ").split(". ")[0].rstrip(".")
                           for ln in str(exc).splitlines() if "nsupported" in ln), "")
            raise CheckpointError(f"{path} holds objects other than tensors and plain values and was not "
                                  f"loaded (it could run code{': ' + detail if detail else ''}); expected a "
                                  f"checkpoint written by this package: {fix}") from None
        raise CheckpointError(f"{path} is corrupt or truncated ({exc}); {fix}") from None
    except OSError as exc:  # a truncated archive: "Invalid argument" from the zip reader's seek
        raise CheckpointError(f"{path} is corrupt or truncated ({exc.strerror or exc}); {fix}") from None
    except Exception as exc:  # junk bytes fail anywhere in the reader (EOFError, KeyError, RuntimeError, ...)
        first = (str(exc).strip().splitlines() or [""])[0].split(". ")[0].rstrip(".")
        raise CheckpointError(f"{path} is corrupt or truncated ({type(exc).__name__}: {first}); {fix}") from None
    if not isinstance(payload, dict) or set(SECTIONS) - set(payload):
        missing = sorted(set(SECTIONS) - set(payload)) if isinstance(payload, dict) else list(SECTIONS)
        raise CheckpointError(f"{path} is not a training checkpoint (missing: {', '.join(missing)}); {fix}")
    return {**{k: None for k in RECORDS}, **payload, "env_snapshot": from_plain(payload["env_snapshot"]),
            "rng": from_plain(payload["rng"])}


def check_state_dict(expected: dict, loaded: dict, path: Path) -> None:
    """Raise ``CheckpointError`` unless ``loaded`` has exactly ``expected``'s keys and shapes."""
    missing = sorted(set(expected) - set(loaded), key=_online_first)
    unexpected = sorted(set(loaded) - set(expected), key=_online_first)
    shapes = [f"{k} {tuple(loaded[k].shape)} vs {tuple(expected[k].shape)}"
              for k in sorted(set(expected) & set(loaded), key=_online_first)
              if hasattr(expected[k], "shape") and tuple(getattr(loaded[k], "shape", ())) != tuple(expected[k].shape)]
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"missing {_few(missing)}")
        if unexpected:
            parts.append(f"unexpected {_few(unexpected)}")
        if shapes:
            parts.append(f"shapes differ: {_few(shapes)}")
        raise CheckpointError(f"{path} does not fit the model this run's config.yaml builds ({'; '.join(parts)}); "
                              "expected a checkpoint of the same architecture and size")


def _online_first(key: str) -> tuple:
    """Online-network keys before the target network's (which repeat them)."""
    return key.startswith("target_"), key


def _few(items: list[str], n: int = 3) -> str:
    more = f" and {len(items) - n} more" if len(items) > n else ""
    return ", ".join(items[:n]) + more


def trained_on_of(run_dir: Path, env) -> dict:
    """``RunDir.trained_on`` of the run in ``run_dir`` whose (TorchRL) training env is ``env``."""
    return RunDir(run_dir).trained_on(env.observation_spec["observation"].shape[-1], env.action_spec.space.n)


def check_trained_on(saved: dict | None, expected: dict | None, path: Path) -> None:
    """Raise ``CheckpointError`` naming what differs when the checkpoint was trained on another world,
    other specs or another config than the run's (checkpoints from before the record: not checked)."""
    if saved is None or expected is None:
        return
    differ = trained_on_mismatch(saved, expected)
    if differ:
        raise CheckpointError(f"{path} was trained on another run than this run directory's config.yaml describes "
                              f"({'; '.join(differ)}); expected the config.yaml it was trained with: restore it, "
                              "or train a new run for this config")


def load_checked(path: Path, loss_module, trained_on: dict | None = None) -> dict:
    """Load ``path`` and check its networks against ``loss_module`` (and, given the run's
    ``trained_on``, what it was trained on); load them into it.

    Returns the whole checkpoint (for a resume, :func:`restore_checkpoint` loads the rest).
    """
    payload = load_checkpoint(path)
    check_state_dict(dict(loss_module.state_dict()), dict(payload["loss_module"]), path)
    check_trained_on(payload.get("trained_on"), trained_on, path)
    loss_module.load_state_dict(payload["loss_module"])
    return payload


def restore_checkpoint(payload: dict, *, optimizer, buffer, target_updater) -> dict:
    """Load a checked checkpoint's remaining state into the built pieces; returns the loop state."""
    optimizer.load_state_dict(payload["optimizer"])
    buffer.load_state_dict(payload["buffer"])
    target_updater.counter = payload["target_updater_counter"]
    set_rng_states(payload["rng"])
    return payload["loop"]
