"""SLURM sweeps (``hydra/launcher=slurm``): hydra-submitit-launcher, ending every sweep clearly.

hydra-submitit-launcher submits one array task per run and then collects the results job by
job: the first job that did not complete raises submitit's error (the job's whole log) and the
jobs after it are not waited for, so a rerun could start runs that the first sweep still runs.
:class:`SlurmLauncher` submits exactly as it does (submitit does the scheduling, and the jobs
are the same pickled launcher: its ``checkpoint()`` is the requeue protocol) and differs only
in the end: it waits until every job has left the queue, keeps what the others did, and fails
the sweep with one line per run that did not complete, naming the run and its log::

    run 3x3-nn-16x16-seed1 did not complete (job 12_1 CANCELLED); log: runs/.submitit/12_1/12_1_0_log.err

Rerunning the sweep command resubmits every run; complete ones are skipped by the run itself
(``summary.json``), interrupted ones resume from their checkpoints. It needs SLURM's accounting
(``sacct``): submitit reads job states from it, and without it a job that left the queue without
a result (cancelled, killed, out of memory) is never seen to end.

Hydra instantiates launchers only from its plugin registry under ``hydra_plugins.``;
:func:`register` adds this one there as ``hydra_plugins.qdrl_torchrl.SlurmLauncher``, the
``_target_`` of ``conf/hydra/launcher/slurm.yaml`` (``qdrl_torchrl.train`` registers it).
"""

from __future__ import annotations

import logging
import os
import re
import time
from pathlib import Path
from typing import Sequence

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, filter_overrides
from hydra_plugins.hydra_submitit_launcher import submitit_launcher
from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf
from omegaconf import OmegaConf
from submitit.core.utils import FailedJobError, UncompletedJobError

log = logging.getLogger(__name__)

TARGET = "hydra_plugins.qdrl_torchrl.SlurmLauncher"
STATE_POLL_S = 60  # sacct at most once a minute (submitit's own polls space out to 10 minutes)
RUN_LINE = re.compile(r"^run (\S+): logs in ")  # what qdrl_torchrl.train prints when a run starts


class SweepFailed(SystemExit):
    """Runs of a sweep did not complete: the sweep exits 1 with the message, one line per run.

    A ``SystemExit``, which Hydra lets through: it would print any other exception with a trace
    or a line about ``HYDRA_FULL_ERROR`` after it; Python prints a ``SystemExit``'s text alone."""


def register() -> None:
    """Make ``hydra/launcher=slurm`` find :class:`SlurmLauncher` (Hydra's registry of plugins)."""
    from hydra.core.plugins import Plugins

    Plugins.instance().class_name_to_class[TARGET] = SlurmLauncher


class SlurmLauncher(submitit_launcher.SlurmLauncher):
    """hydra-submitit-launcher's SLURM launcher that waits for all its jobs and fails in one line per run."""

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        jobs = self.submit(job_overrides, initial_job_idx)
        wait_all(jobs)
        returns, failed = [], []
        for overrides, job in zip(job_overrides, jobs):
            if not Path(job.paths.result_pickle).exists() and job_state(job) != "COMPLETED":
                failed.append(failure_line(job, overrides))  # (submitit would wait 15 s for the file)
                continue
            try:
                ret = job.results()[0]
            except FailedJobError as exc:  # an error in the job outside the run (submitit's trace)
                trace = [ln for ln in str(exc).split("-" * 22)[1].splitlines() if ln.strip()] if "-" * 22 in str(exc) else []
                failed.append(failure_line(job, overrides, trace[-1].strip() if trace else "FailedJobError"))
                continue
            except UncompletedJobError:  # no result: cancelled, killed, out of memory, timed out
                failed.append(failure_line(job, overrides))
                continue
            if ret.status == JobStatus.FAILED:  # the task raised; Hydra caught it inside the job
                error = ret._return_value
                first = (str(error).strip().splitlines() or [""])[0]
                failed.append(failure_line(job, overrides, f"{type(error).__name__}: {first}".rstrip(": ")))
            returns.append(ret)
        if failed:
            raise SweepFailed("\n".join(failed))
        return returns

    def submit(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> list:
        """hydra-submitit-launcher's submission (its ``launch`` up to the results), one array for the sweep."""
        import submitit

        assert self.config is not None
        params = self.params
        init_keys = {"max_num_timeout", "submitit_folder"}
        executor = submitit.AutoExecutor(cluster=self._EXECUTOR, folder=params["submitit_folder"],
                                         **{f"{self._EXECUTOR}_max_num_timeout": params["max_num_timeout"]})
        baseparams = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(**{k if k in baseparams else f"{self._EXECUTOR}_{k}": v
                                      for k, v in params.items() if k not in init_keys})
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        if "mode" in self.config.hydra.sweep:
            os.chmod(sweep_dir, mode=int(str(self.config.hydra.sweep.mode), 8))
        log.info(f"Submitit '{self._EXECUTOR}' sweep output dir : {sweep_dir}")
        job_params = []
        for idx, overrides in enumerate(job_overrides, start=initial_job_idx):
            log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}")
            job_params.append((list(overrides), "hydra.sweep.dir", idx, f"job_id_for_{idx}", Singleton.get_state()))
        return executor.map_array(self, *zip(*job_params))


def wait_all(jobs: list, poll_s: float = 2.0) -> None:
    """Until every job has a result or has left the queue (its state read from ``sacct``)."""
    last_update = time.monotonic()
    while not all(job.done() for job in jobs):
        time.sleep(poll_s)
        if jobs and time.monotonic() - last_update > STATE_POLL_S:
            jobs[0].watcher.update()
            last_update = time.monotonic()


def job_state(job) -> str:
    """The job's last state as ``sacct`` told it (``CANCELLED``, not ``CANCELLED by 0``)."""
    return ((job.watcher.get_state(job.job_id, mode="cache") or "UNKNOWN").split() or ["UNKNOWN"])[0]


def run_name(job, overrides: Sequence[str]) -> str:
    """The run's directory name, from the line the run printed in the job's log when it started
    (else the job's overrides)."""
    try:
        lines = Path(job.paths.stdout).read_text(errors="replace").splitlines()
    except OSError:
        lines = []
    names = [m.group(1) for m in map(RUN_LINE.match, lines) if m]
    return names[-1] if names else f"with overrides {' '.join(filter_overrides(overrides))}"


def failure_line(job, overrides: Sequence[str], error: str | None = None) -> str:
    """One line: which run, what SLURM (the job's state) or the job (its error, one line) said,
    where its log is."""
    if error is None:
        what = f"did not complete (job {job.job_id} {job_state(job)})"
    else:
        what = f"failed ({error})"
    return f"run {run_name(job, overrides)} {what}; log: {job.paths.stderr}"
