"""The SLURM launcher's ending (qdrl_torchrl/slurm.py) without a cluster: it waits for every job,
keeps the completed ones and fails the sweep with one line per run that did not complete.
The real sweeps are tests/cluster (make test-cluster)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from hydra.core.utils import JobReturn, JobStatus

from qdrl_torchrl import slurm
from qdrl_torchrl.config import CONF_DIR


class FakeJob:
    """What the launcher reads of a submitit job: its paths, state, result."""

    def __init__(self, folder, job_id, state, result=None, run=None):
        folder.mkdir(parents=True, exist_ok=True)
        self.job_id = job_id
        self.paths = SimpleNamespace(stdout=folder / f"{job_id}_0_log.out", stderr=folder / f"{job_id}_0_log.err",
                                     result_pickle=folder / f"{job_id}_0_result.pkl")
        if run:
            self.paths.stdout.write_text(f"submitit INFO - Starting\nrun {run}: logs in runs/{run}\n")
        if result is not None:
            self.paths.result_pickle.write_bytes(b"done")
        self._result = result
        self.watcher = SimpleNamespace(get_state=lambda job_id, mode: state, update=lambda: None)

    def done(self):
        return True

    def results(self):
        if self._result is None:
            raise AssertionError("results() of a job without a result: submitit would wait 15 s, then raise")
        return [self._result]


def job_return(status, value):
    ret = JobReturn(overrides=[], cfg=None, hydra_cfg=None, working_dir=".", task_name="train")
    ret.status, ret.return_value = status, value
    return ret


def test_a_sweep_with_a_cancelled_and_a_failed_run_fails_in_one_line_each_after_all_jobs(tmp_path, monkeypatch):
    ok = job_return(JobStatus.COMPLETED, None)
    jobs = [
        FakeJob(tmp_path / "7_0", "7_0", "COMPLETED", result=ok, run="3x3-nn-16x16-seed0"),
        FakeJob(tmp_path / "7_1", "7_1", "CANCELLED by 0", run="3x3-nn-16x16-seed1"),
        FakeJob(tmp_path / "7_2", "7_2", "COMPLETED", run="3x3-nn-16x16-seed2",
                result=job_return(JobStatus.FAILED, RuntimeError("Job not requeued because: timed-out too many "
                                                                 "times.\nmore"))),
        FakeJob(tmp_path / "7_3", "7_3", "OUT_OF_MEMORY"),  # ended before the run printed its name
    ]
    launcher = slurm.SlurmLauncher()
    waited = []
    monkeypatch.setattr(launcher, "submit", lambda overrides, idx: jobs)
    monkeypatch.setattr(slurm, "wait_all", lambda js: waited.append(list(js)))
    overrides = [["seed=0"], ["seed=1"], ["seed=2"], ["seed=3", "+model=nn-16x16"]]
    with pytest.raises(slurm.SweepFailed) as failed:
        launcher.launch(overrides, initial_job_idx=0)
    assert waited == [jobs]  # every job, before any result is read
    assert isinstance(failed.value, SystemExit)  # the sweep exits 1 with these lines alone
    assert str(failed.value).splitlines() == [
        f"run 3x3-nn-16x16-seed1 did not complete (job 7_1 CANCELLED); log: {tmp_path}/7_1/7_1_0_log.err",
        f"run 3x3-nn-16x16-seed2 failed (RuntimeError: Job not requeued because: timed-out too many times.); "
        f"log: {tmp_path}/7_2/7_2_0_log.err",
        f"run with overrides seed=3 +model=nn-16x16 did not complete (job 7_3 OUT_OF_MEMORY); "
        f"log: {tmp_path}/7_3/7_3_0_log.err",
    ]


def test_a_sweep_whose_jobs_all_complete_returns_their_results(tmp_path, monkeypatch):
    rets = [job_return(JobStatus.COMPLETED, {"seed": s}) for s in (0, 1)]
    jobs = [FakeJob(tmp_path / f"8_{s}", f"8_{s}", "COMPLETED", result=rets[s]) for s in (0, 1)]
    launcher = slurm.SlurmLauncher()
    monkeypatch.setattr(launcher, "submit", lambda overrides, idx: jobs)
    monkeypatch.setattr(slurm, "wait_all", lambda js: None)
    assert launcher.launch([["seed=0"], ["seed=1"]], initial_job_idx=0) == rets


def test_the_slurm_launcher_config_names_this_launcher():
    from hydra.core.plugins import Plugins
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(CONF_DIR / "hydra" / "launcher" / "slurm.yaml")
    assert cfg._target_ == slurm.TARGET
    slurm.register()
    assert Plugins.instance().class_name_to_class[slurm.TARGET] is slurm.SlurmLauncher
    assert cfg.max_num_timeout >= 1  # time limits requeue the job (0: the first one fails the run)
