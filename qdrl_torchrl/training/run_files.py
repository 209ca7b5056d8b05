"""What a run directory holds, and writing it safely.

Layout (stable; the analysis reads it)::

    <out_dir>/<env>-<arch>-<size>-seed<seed>/
        config.yaml      resolved config
        meta.json        seed, command, package versions, eval mode, start time
        scalars/...csv   TorchRL CSVLogger: one headerless "step,value" file per metric
        checkpoint.pt    latest checkpoint (resume point)
        summary.json     written last and atomically: its presence means "complete"
"""

from __future__ import annotations

import json
import os
import platform
import sys
import tempfile
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

SUMMARY = "summary.json"
META = "meta.json"
CONFIG = "config.yaml"
CHECKPOINT = "checkpoint.pt"

VERSIONED_PACKAGES = ("torch", "torchrl", "tensordict", "gymnasium", "pybullet", "numpy",
                      "hydra-core", "omegaconf", "pennylane", "qdrl_torchrl")


def size_label(arch: str, layers: int | None, units) -> str:
    """``L36`` for a PQC, ``256x128`` for an NN."""
    if arch == "nn":
        return "x".join(str(int(u)) for u in units)
    return f"L{int(layers)}"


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


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_json(path: Path, obj: dict) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


def read_summary(run_dir: Path) -> dict | None:
    """The run's summary if the run completed, else None."""
    path = Path(run_dir) / SUMMARY
    if not path.is_file():
        return None
    try:
        summary = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    return summary if summary.get("complete") else None


def make_meta(seed: int, name: str, eval_mode: str) -> dict:
    return {
        "seed": int(seed),
        "run_name": name,
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "host": platform.node(),
        "versions": package_versions(),
        "eval_mode": eval_mode,
    }


def truncate_scalars(scalars_dir: Path, last_step: int) -> None:
    """Drop CSV lines logged after ``last_step`` (a resumed run logs them again)."""
    for csv in Path(scalars_dir).rglob("*.csv"):
        lines = csv.read_text().splitlines()
        kept = [ln for ln in lines if ln and int(float(ln.split(",", 1)[0])) <= last_step]
        if len(kept) != len(lines):
            write_atomic(csv, "".join(f"{ln}\n" for ln in kept))
