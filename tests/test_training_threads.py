"""``torch_threads=auto``: one thread for small Q-networks, the run's share of the cores for 12 qubits."""

from __future__ import annotations

import os

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig

from qdrl_torchrl.config import CONF_DIR, ConfigError, to_config
from qdrl_torchrl.plan import make_plan
from qdrl_torchrl.train import parallel_jobs


def torch_threads_of(config):
    """The threads the entry point gives a run of ``config`` (its plan's)."""
    return make_plan(config, parallel_jobs=parallel_jobs()).torch_threads
from qdrl_torchrl.training.threads import (
    auto_torch_threads,
    available_cores,
    parallel_jobs_of,
    resolve_torch_threads,
)


@pytest.mark.parametrize("arch,n_qubits,cores,jobs,expected", [
    ("nn", None, 16, 1, 1),        # small nets: threads only slow them down
    ("pqc1", 3, 16, 1, 1),         # 3-qubit circuits likewise
    ("pqc3", 7, 16, 1, 1),
    ("pqc1", 8, 16, 1, 16),        # from 8 qubits on: every core...
    ("pqc3", 12, 16, 2, 8),        # ...shared among the runs of a local sweep
    ("pqc1", 12, 16, 3, 5),
    ("pqc1", 12, 2, 4, 1),         # at least one
])
def test_auto_rule(arch, n_qubits, cores, jobs, expected):
    assert auto_torch_threads(arch=arch, n_qubits=n_qubits, cores=cores, parallel_jobs=jobs) == expected


@pytest.mark.parametrize("n_jobs,cores,expected", [(None, 8, 1), (2, 8, 2), (-1, 8, 8), (-2, 8, 7),
                                                   (-20, 8, 1)])
def test_parallel_jobs_follow_joblib(n_jobs, cores, expected):
    assert parallel_jobs_of(n_jobs, cores) == expected


def test_a_number_is_kept_and_bad_values_are_named():
    assert resolve_torch_threads(3, arch="nn", n_qubits=None, cores=16) == 3
    for bad in (0, -1, "two", True, 1.5):
        with pytest.raises(ValueError, match=f"torch_threads={bad!r} is not allowed; expected auto"):
            resolve_torch_threads(bad, arch="nn", n_qubits=None, cores=16)


def test_available_cores_is_the_process_affinity(monkeypatch):
    monkeypatch.delenv("SLURM_CPUS_PER_TASK", raising=False)
    assert available_cores() == len(os.sched_getaffinity(0))


def test_available_cores_inside_a_slurm_job_are_at_most_its_cpus_per_task(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(16)))  # a node without CPU binding
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "4")
    assert available_cores() == 4
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "32")  # never more than the affinity
    assert available_cores() == 16
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "")  # set but empty (srun without -c): the affinity
    assert available_cores() == 16


def _compose(*overrides, hydra_config=False):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides), return_hydra_config=hydra_config)


def _config(*overrides):
    return to_config(_compose(*overrides))


def test_the_entry_point_resolves_auto_from_the_config():
    cores = available_cores()
    assert torch_threads_of(_config("env=dynamic", "+model=pqc1-L24", "torch_threads=auto")) == cores
    assert torch_threads_of(_config("env=dynamic", "+model=pqc3-L16", "torch_threads=auto")) == cores
    assert torch_threads_of(_config("env=dynamic", "+model=nn-256x128", "torch_threads=auto")) == 1
    assert torch_threads_of(_config("env=5x5", "+model=pqc1-L36", "torch_threads=auto")) == 1
    assert torch_threads_of(_config("env=dynamic", "+model=pqc1-L24")) == 1  # the default


def test_a_local_multirun_divides_the_cores_by_its_jobs(monkeypatch):
    overrides = ["env=dynamic", "+model=pqc3-L16", "torch_threads=auto", "hydra/launcher=local",
                 "hydra.launcher.n_jobs=2"]
    for user in ("qdrl_torchrl.plan", "qdrl_torchrl.train"):  # the modules that count the cores
        monkeypatch.setattr(f"{user}.available_cores", lambda: 16)
    HydraConfig.instance().set_config(_compose(*overrides, "hydra.mode=MULTIRUN", hydra_config=True))
    try:
        assert torch_threads_of(_config(*overrides)) == 8
    finally:
        HydraConfig.instance().cfg = None


def test_the_config_check_names_a_bad_value():
    for bad in ("0", "two"):
        with pytest.raises(ConfigError, match="is not allowed; expected auto or a positive integer"):
            _config(f"torch_threads={bad}")
    assert _config("torch_threads=auto").torch_threads == "auto"
    assert _config("torch_threads=2").torch_threads == 2
