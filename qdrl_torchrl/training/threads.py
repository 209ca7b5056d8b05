"""How many torch threads a run computes with (``torch_threads`` in the config).

``torch_threads=auto`` gives a run one thread unless its Q-network is a circuit of at least
``MIN_QUBITS_FOR_THREADS`` qubits. Below that, one update is a few milliseconds of small tensor
operations that extra threads only slow down (the NN and the 3-qubit PQCs); a 12-qubit circuit
is a state of 4,096 amplitudes per sample, large enough to split. Such a run gets every core
the process may run on (its CPU affinity: what ``taskset`` or a SLURM allocation grants, and at
most ``SLURM_CPUS_PER_TASK`` inside a SLURM job), shared
out among the runs that a local joblib sweep runs at the same time, at least one each. It
assumes those cores are the runs' own: threads that must wait for cores held by other work are
far slower than one thread (the default, ``torch_threads=1``).

>>> auto_torch_threads(arch="pqc1", n_qubits=12, cores=16, parallel_jobs=2)
8
>>> auto_torch_threads(arch="nn", n_qubits=None, cores=16, parallel_jobs=1)
1
"""

from __future__ import annotations

import os

MIN_QUBITS_FOR_THREADS = 8


def available_cores() -> int:
    """Cores this process may run on: its CPU affinity where the OS reports one, and inside a
    SLURM job at most the job's ``SLURM_CPUS_PER_TASK`` (a cluster without CPU binding leaves
    the affinity at the whole node, whose other cores belong to other jobs)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    granted = os.environ.get("SLURM_CPUS_PER_TASK", "")
    if granted.isdigit() and int(granted) >= 1:
        cores = min(cores, int(granted))
    return cores


def parallel_jobs_of(n_jobs: int | None, cores: int) -> int:
    """Runs at a time of a joblib launcher set to ``n_jobs`` (None: one; -1: one per core; -2: all but one...)."""
    if n_jobs is None:
        return 1
    if n_jobs < 0:
        return max(1, cores + 1 + n_jobs)
    return max(1, n_jobs)


def auto_torch_threads(*, arch: str, n_qubits: int | None, cores: int, parallel_jobs: int = 1) -> int:
    """Threads for ``torch_threads=auto``: see the module docstring."""
    if arch == "nn" or n_qubits is None or n_qubits < MIN_QUBITS_FOR_THREADS:
        return 1
    return max(1, cores // max(1, parallel_jobs))


def check_torch_threads(setting):
    """The one rule of ``torch_threads``: ``auto`` or a positive integer (ValueError otherwise)."""
    if setting != "auto" and (isinstance(setting, bool) or not isinstance(setting, int) or setting < 1):
        raise ValueError(f"torch_threads={setting!r} is not allowed; expected auto or a positive integer")
    return setting


def resolve_torch_threads(setting, *, arch: str, n_qubits: int | None, cores: int,
                          parallel_jobs: int = 1) -> int:
    """The thread count of a run: ``setting`` itself if it is a positive integer, else ``auto``'s."""
    if check_torch_threads(setting) == "auto":
        return auto_torch_threads(arch=arch, n_qubits=n_qubits, cores=cores, parallel_jobs=parallel_jobs)
    return setting
