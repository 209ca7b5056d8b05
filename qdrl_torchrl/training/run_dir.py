"""Before a run directory is made or used: the checks that would otherwise fail half-way, and the lock.

Every check raises ``ConfigError`` with one line naming the bad value and what is allowed, so the
entry point exits with status 2 and leaves nothing behind.
"""

from __future__ import annotations

import fcntl
import os
import sys
from pathlib import Path

import torch
from omegaconf import OmegaConf

from qdrl_torchrl.config import Config, ConfigError
from qdrl_torchrl.rundir import RunDir, RunFileError

FLOAT_BYTES = 4


def check_device(device: str) -> None:
    """The learner's device exists in this torch build and on this machine."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ConfigError(f"device={device!r} is not allowed; expected cpu or cuda (cuda:N for GPU N)") from None
    if dev.type == "cpu":
        return
    if dev.type != "cuda":
        raise ConfigError(f"device={device!r} is not supported; expected cpu or cuda (cuda:N for GPU N)")
    if torch.version.cuda is None:
        raise ConfigError(f"device={device!r} needs a CUDA build of torch, but torch {torch.__version__} was "
                          "built without CUDA; expected device=cpu, or install a CUDA build of torch")
    count = torch.cuda.device_count()
    if count == 0:
        raise ConfigError(f"device={device!r} is not available: no GPU is visible; expected device=cpu")
    if dev.index is not None and dev.index >= count:
        raise ConfigError(f"device={device!r} is not available: {count} GPU(s) visible; expected cuda:0.."
                          f"cuda:{count - 1}")


def check_out_dir(path: Path, key: str = "out_dir") -> None:
    """``path`` is a directory we can write in, or can be created as one."""
    path = Path(path)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        what = "is a file" if existing == path else f"is inside {existing}, which is a file"
        raise ConfigError(f"{key}={path} {what}; expected a directory (or a path that can be created as one)")
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "" if existing == path else f" ({existing} is the nearest existing folder)"
        raise ConfigError(f"{key}={path} is not writable{where}; expected a directory you can write to")


def memory_estimate(*, arch: str, n_features: int, n_actions: int, units, n_qubits: int | None,
                    layers: int | None, batch_size: int, buffer_size: int) -> tuple[int, int]:
    """(parameters, bytes) a run needs at least: networks, gradients, optimizer, activations, buffer.

    A lower bound, so that no model that fits is refused: five copies of the parameters (online,
    target, gradient, Adam's two moments), one batch of activations for each of the three forward
    passes of double DQN, one batch of state vectors for a circuit, and the replay buffer.
    """
    if arch == "nn":
        widths = [n_features, *[int(u) for u in units], n_actions]
        params = sum(a * b + b for a, b in zip(widths, widths[1:]))
        activations = 3 * batch_size * sum(widths[1:]) * FLOAT_BYTES
    else:
        params = 3 * int(layers) * int(n_qubits) + int(n_qubits) + n_actions
        activations = 3 * batch_size * 2 ** int(n_qubits) * 2 * FLOAT_BYTES  # complex64 states
    buffer = buffer_size * (2 * n_features + 8) * FLOAT_BYTES
    return params, 5 * params * FLOAT_BYTES + activations + buffer


#: A lockstep member's worlds (its training and evaluation pybullet clients) at least, in bytes.
MEMBER_WORLD_BYTES = 20 * 2**20


def available_memory(device: str) -> int:
    """Bytes the learner's device can offer: free RAM, or the GPU's total memory."""
    if torch.device(device).type == "cuda":
        return torch.cuda.get_device_properties(torch.device(device)).total_memory
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_memory(size: str, params: int, needed: int, available: int) -> None:
    if needed > available:
        raise ConfigError(f"{size} needs about {params:.3g} parameters and {needed / 1e9:.3g} GB of memory "
                          f"(networks, gradients, optimizer, activations, replay buffer); "
                          f"{available / 1e9:.3g} GB are available; expected a smaller "
                          f"{'group or model' if size.startswith('lockstep=') else 'model'}")


def config_diff(old, new, volatile) -> list[str]:
    """Top-level keys in which two resolved configs differ, ``volatile`` ones left out. A key one
    of them lacks (a ``config.yaml`` saved before the schema had ``lockstep``, ``logger`` or
    ``buffer``) counts as the schema's default, so such a run still resumes."""
    defaults = OmegaConf.to_container(OmegaConf.structured(Config))  # MISSING: "???", never equal

    def value(cfg, key):
        return cfg.get(key) if key in cfg else defaults.get(key)

    return [k for k in sorted(set(old) | set(new)) if k not in volatile and value(old, k) != value(new, k)]


def same_config_runs(out_dir: Path, prefix: str, resolved, volatile) -> list[Path]:
    """Run dirs under ``out_dir`` named ``<prefix><seed>`` whose config equals ``resolved`` but for the seed.

    A sibling whose ``config.yaml`` does not read is skipped with one warning line: another run's
    broken file must not stop this command.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return []
    found = []
    for run_dir in sorted(out_dir.glob(f"{prefix}*")):
        rd = RunDir(run_dir)
        if not rd.config_path.is_file():
            continue
        try:
            config = rd.read_config()
        except RunFileError as exc:
            print(f"warning: skipped {run_dir} when looking for runs of this config: {exc}", file=sys.stderr,
                  flush=True)
            continue
        if not config_diff(config, resolved, (*volatile, "seed")):
            found.append(run_dir)
    return found


class RunLock:
    """An exclusive ``fcntl.flock`` on ``<run_dir>/.lock`` while a process trains in ``run_dir``.

    The kernel drops the lock when the process ends, however it ends, so a killed run never
    leaves a stale lock behind. A second process refuses with the holder's pid.
    """

    def __init__(self, run_dir: Path):
        self.path = RunDir(run_dir).lock_path
        self.fd: int | None = None

    def __enter__(self) -> RunLock:
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)  # never through a link
        except OSError as exc:
            what = ("is a symbolic link" if self.path.is_symlink() else "is a directory" if self.path.is_dir()
                    else f"cannot be opened ({exc.strerror})")
            raise ConfigError(f"{self.path} {what}; expected the run's lock file there (or none): remove it and "
                              "rerun") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise ConfigError(f"run_dir={self.path.parent} is in use by pid {holder} (another process is "
                              "training this run); expected one process per run: wait for it or stop it") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd
        return self

    def __exit__(self, *exc) -> None:
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)
        self.fd = None
