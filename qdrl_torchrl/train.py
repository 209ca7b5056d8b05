"""Train one double-DQN agent: ``python -m qdrl_torchrl.train arch=pqc1 layers=36 env=5x5``.

The only place that sees the Hydra config: check -> plan -> loop. It checks the config once
(``qdrl_torchrl.config``), makes the run plan once (``qdrl_torchrl.plan``), fixes the seed, makes
the run directory and hands the plan to ``training.loop.train`` (``lockstep=K``: K seeds to
``training.loop.train_group``).
Rerunning the same command skips a complete run and resumes an interrupted one from its
checkpoint (an unseeded command: the one run of the same config). Ctrl-C, SIGTERM or SIGUSR2 stops
after the iteration in progress with a checkpoint (exit 130, 143 or 140); in a SLURM job of a
sweep, SIGUSR2 (the time limit is near) then requeues the job through submitit (``run_job``).
Multirun sweeps: ``python -m qdrl_torchrl.train -m +sweep=static_3x3`` (see ``conf/sweep``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import secrets
import shlex
import signal
import sys
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from qdrl_torchrl import kernels
from qdrl_torchrl.command_line import check_command_line
from qdrl_torchrl.config import CONF_DIR, ConfigError, command_line_overrides, flag_values, to_config
from qdrl_torchrl.plan import RunPlan, make_plan
from qdrl_torchrl.quiet import quiet_torchrl
from qdrl_torchrl.rundir import VOLATILE_KEYS  # keys a resumed run may change (what it computes does not)
from qdrl_torchrl.rundir import RunDir, RunFileError, command_as_typed, make_meta, run_name
from qdrl_torchrl.training import run_dir as rd
from qdrl_torchrl.training.loop import train, train_group
from qdrl_torchrl.training.signals import Interrupted, StopRequest, pass_on, start_resource_tracker_without
from qdrl_torchrl.training.threads import available_cores, parallel_jobs_of


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def parallel_jobs() -> int:
    """Runs sharing this machine's cores: a local joblib sweep runs ``n_jobs`` at a time."""
    n_jobs = None
    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        n_jobs = HydraConfig.get().launcher.get("n_jobs")
    return parallel_jobs_of(n_jobs, available_cores())


def prepare_run_dir(plan: RunPlan, resolved: dict) -> tuple[RunPlan, dict]:
    """Fix the seed, name the run, and check that an existing run dir holds the same run; returns
    the plan with its run dir and seed, and the resolved config to save (seed included).

    Without ``seed``, the run is the one run of the same config under ``out_dir`` (resumed or
    skipped), else a new run with a seed drawn from the OS.
    """
    config = plan.config
    seed = config.seed
    run_dir = Path(config.run_dir) if config.run_dir else None
    resolved = OmegaConf.create(resolved)
    if seed is None and run_dir is not None and RunDir(run_dir).config_path.is_file():
        seed = RunDir(run_dir).read_config().seed  # resume an OS-seeded run
    if seed is None and run_dir is None:
        prefix = run_name(config.env.name, plan.arch, plan.size, seed="")
        same = rd.same_config_runs(Path(config.out_dir), prefix, resolved, VOLATILE_KEYS)
        incomplete = [d for d in same if RunDir(d).complete_summary() is None]
        if len(incomplete) > 1:
            raise ConfigError(f"{len(incomplete)} incomplete runs of this config in out_dir={config.out_dir}: "
                              f"{', '.join(d.name for d in incomplete)}; expected seed=N or run_dir=... "
                              "to say which one to resume")
        if same:
            found = (incomplete or same)[0]
            seed = RunDir(found).read_config().seed
            if incomplete:
                print(f"resuming the incomplete run of this config: {found} (seed={seed}); "
                      "pass seed=N for a new run")
    if seed is None:
        seed = secrets.randbelow(2**31)
    run_dir = run_dir or Path(config.out_dir) / run_name(config.env.name, plan.arch, plan.size, seed)
    resolved.seed = seed
    if RunDir(run_dir).config_path.is_file():
        diff = rd.config_diff(RunDir(run_dir).read_config(), resolved, VOLATILE_KEYS)
        if diff:
            raise ConfigError(f"run_dir={run_dir} holds a run with a different config "
                              f"(keys differ: {', '.join(diff)}); expected the same config or a new run_dir")
    return plan.with_run(run_dir, seed), OmegaConf.to_container(resolved)


def check_resources(plan: RunPlan) -> None:
    """What must hold before a run dir is made: the device, the output folder, the memory."""
    config = plan.config
    rd.check_device(config.device)
    if config.run_dir:
        rd.check_out_dir(Path(config.run_dir), key="run_dir")
    else:
        rd.check_out_dir(Path(config.out_dir))
    params, needed = rd.memory_estimate(
        arch=config.arch.name, n_features=plan.n_features, n_actions=plan.n_actions, units=config.units,
        n_qubits=plan.n_qubits, layers=config.layers, batch_size=config.algo.batch_size,
        buffer_size=config.algo.buffer_size)
    size = (f"units={list(config.units)}" if not plan.quantum
            else f"arch={config.arch.name} layers={config.layers} on {plan.n_qubits} qubits")
    if config.lockstep > 1:  # K members: K networks, optimizers, replay buffers and worlds
        size = f"lockstep={config.lockstep} of {size}"
        params, needed = config.lockstep * params, config.lockstep * (needed + rd.MEMBER_WORLD_BYTES)
    rd.check_memory(size, params, needed, rd.available_memory(config.device))


def job_command() -> str:
    """The command that runs this one run: as typed for a single run; for a job of a multirun,
    whose process is the launcher's (a joblib worker, a SLURM job), the entry point with this
    job's own overrides (``python -m qdrl_torchrl.train +model=nn-16x16 seed=3``)."""
    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        return shlex.join([sys.executable, "-m", "qdrl_torchrl.train", *HydraConfig.get().overrides.task])
    return command_as_typed()


def resume_hint(command: str, seed: int) -> str:
    """The command that resumes this run: ``command``, with the seed if it was drawn."""
    has_seed = any(arg.lstrip("+").startswith("seed=") for arg in shlex.split(command))
    return command if has_seed else f"{command} seed={seed}"


def run(cfg: DictConfig, members: list[int] | None = None) -> dict | None:
    """Run (or resume, or skip) the run the composed config describes; returns its summary.
    ``members``: of a lockstep group, only these seeds (:func:`member_rerun`).

    check -> plan -> loop: the config is checked once (``to_config``), the plan made once
    (``plan.make_plan``), and only the plan goes on."""
    config = to_config(cfg)
    if config.kernels != kernels.current():
        raise ConfigError(f"kernels={config.kernels}, but this process runs {kernels.current()} kernels (torch read "
                          f"MKL_CBWR and ATEN_CPU_CAPABILITY when it loaded); expected kernels={config.kernels} on the "
                          f"command line of python -m qdrl_torchrl.train, which sets them before torch loads, or "
                          f"{' and '.join(f'{k}={v}' for k, v in kernels.PORTABLE_ENV.items())} exported"
                          f"{'' if config.kernels == 'portable' else ' only for kernels=portable'}")
    plan = make_plan(config, parallel_jobs=parallel_jobs())
    if os.environ.get("SUBMITIT_EXECUTOR") == "slurm":
        return run_job(plan, OmegaConf.to_container(cfg, resolve=True))
    return run_plan(plan, OmegaConf.to_container(cfg, resolve=True), members)


def member_rerun(argv: list[str], cfg: DictConfig) -> list[int] | None:
    """A rerun of one lockstep member from its run dir's config.yaml (``--config-path RUN_DIR``,
    whose meta.json names its group): that seed alone, as the member it was (a group of one: its
    CSVs are the member's), said in one line first; None for any other command. ``lockstep=K``
    or ``seed=N`` on the command line: the group the command asks for, as for any config."""
    paths = flag_values(argv, "--config-path", "-cp")
    lockstep = cfg.get("lockstep", 1)
    if not paths or not isinstance(lockstep, int) or lockstep <= 1:
        return None
    if any(o.lstrip("+~").split("=", 1)[0] in ("lockstep", "seed") for o in command_line_overrides(argv)):
        return None
    try:
        group = RunDir(paths[-1]).meta_fields().get("lockstep")
    except RunFileError:
        group = None
    if not isinstance(group, dict):
        return None
    seeds = group.get("seeds")
    print(f"rerunning seed {cfg.seed} alone, as the member of the lockstep group it ran in "
          f"(seeds {', '.join(map(str, seeds)) if isinstance(seeds, list) else '?'}); pass lockstep={lockstep} "
          f"to train the group of seeds {cfg.seed}..{cfg.seed + lockstep - 1} instead", flush=True)
    return [cfg.seed]


def run_job(plan: RunPlan, resolved: dict) -> dict | None:
    """``run_plan`` as a task of a SLURM sweep (hydra-submitit-launcher's job).

    submitit's own handlers would act wherever the run is: on SIGUSR2 (``--signal=USR2@
    signal_delay_s``, before the time limit) it requeues the job and exits from inside the
    training loop. Here SIGTERM and SIGUSR2, from the job's start, ask for a stop at the loop's
    next safe point (a checkpoint); then SIGUSR2 goes on to submitit's handler, which calls the
    launcher's ``checkpoint()`` (the same task again: the run resumes from its checkpoint),
    ``scontrol requeue``s the job and exits, or, after ``max_num_timeout`` time limits, fails the
    run's job. SIGTERM (``scancel``, ``scontrol requeue``, a preemption) exits 143: SLURM requeues
    the job or has cancelled it."""
    start_resource_tracker_without(signal.SIGUSR2)
    with StopRequest():
        try:
            return run_plan(plan, resolved)
        except SystemExit as exc:
            stop = exc.__cause__
            if not isinstance(stop, Interrupted):
                raise
    if stop.signum == signal.SIGUSR2:
        pass_on(stop.signum)
    raise SystemExit(stop.exit_status)


def run_plan(plan: RunPlan, resolved: dict, members: list[int] | None = None) -> dict | None:
    """Run (or resume, or skip) the run of ``plan``; ``resolved`` is its config as saved;
    ``members``: of a lockstep group, only these seeds."""
    check_resources(plan)
    torch.set_num_threads(plan.torch_threads)
    if plan.config.lockstep > 1:
        return run_group(plan, resolved, members)
    plan, resolved = prepare_run_dir(plan, resolved)
    run_dir, seed = plan.run_dir, plan.seed
    files = RunDir(run_dir)
    done = files.complete_summary()
    if done is not None:
        print(f"complete already, skipped: {run_dir}")
        return done
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create run_dir={run_dir} ({exc.strerror}); expected a writable out_dir") from None
    files.check_no_symlinks()
    with rd.RunLock(run_dir):
        done = files.complete_summary()  # another process may have finished it meanwhile
        if done is not None:
            print(f"complete already, skipped: {run_dir}")
            return done
        if not files.config_path.is_file():
            files.write_config(OmegaConf.to_yaml(OmegaConf.create(resolved)))
        command = job_command()
        if not files.meta_path.is_file():
            files.write_meta(make_meta(seed, run_dir.name, plan.eval_mode, command))
        else:  # a resume: on another CPU model?
            line = kernels.other_cpu_warning(files.meta_fields())
            if line:
                print(line, file=sys.stderr, flush=True)
        print(f"run {run_dir.name}: logs in {run_dir}", flush=True)
        try:
            result = train(plan, command)
        except Interrupted as stop:
            where = (f"checkpoint at iteration {stop.iteration} in {run_dir}" if stop.iteration is not None
                     else "no checkpoint yet (still in the random warm-up)")
            print(f"{stop}: {where}; resume with: {resume_hint(command, seed)}", file=sys.stderr, flush=True)
            raise SystemExit(stop.exit_status) from stop
        summary = write_summary(plan, result)
    print(done_line(plan, summary))
    return summary


def run_group(plan: RunPlan, resolved: dict, members: list[int] | None = None) -> list[dict]:
    """Run (or resume, or skip) the lockstep group of ``plan`` (``lockstep=K seed=N``: the seeds
    N..N+K-1, each in the run directory its single run would have); returns the members' summaries.

    Complete members are skipped; the others train side by side (``training/lockstep.py``), each
    writing its config, meta.json (naming its group), CSVs, checkpoint and summary."""
    seeds = members or list(range(plan.seed, plan.seed + plan.config.lockstep))
    members = []
    for seed in seeds:
        member = dataclasses.replace(plan, config=dataclasses.replace(plan.config, seed=seed))
        members.append(prepare_run_dir(member, {**resolved, "seed": seed}))
    summaries = {m.seed: RunDir(m.run_dir).complete_summary() for m, _ in members}
    todo = [(m, r) for m, r in members if summaries[m.seed] is None]
    for m, _ in members:
        if summaries[m.seed] is not None:
            print(f"complete already, skipped: {m.run_dir}")
    if not todo:
        return [summaries[s] for s in seeds]
    command = job_command()
    group = {"seeds": seeds, "training": [m.seed for m, _ in todo], "command": command}
    with contextlib.ExitStack() as locks:
        for m, saved in todo:
            try:
                m.run_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise ConfigError(f"cannot create run_dir={m.run_dir} ({exc.strerror}); expected a writable "
                                  "out_dir") from None
            files = RunDir(m.run_dir)
            files.check_no_symlinks()
            locks.enter_context(rd.RunLock(m.run_dir))
            if not files.config_path.is_file():
                files.write_config(OmegaConf.to_yaml(OmegaConf.create(saved)))
            if not files.meta_path.is_file():
                files.write_meta({**make_meta(m.seed, m.run_dir.name, m.eval_mode, command), "lockstep": group})
        print(f"lockstep group of {len(todo)} (seeds {', '.join(str(m.seed) for m, _ in todo)}): logs in "
              f"{Path(plan.config.out_dir)}", flush=True)

        def on_done(member: RunPlan, result: dict) -> None:
            summaries[member.seed] = write_summary(member, result)
            print(done_line(member, summaries[member.seed]), flush=True)

        try:
            train_group([m for m, _ in todo], command, on_done=on_done)
        except Interrupted as stop:
            where = (f"checkpoints at iteration {stop.iteration}" if stop.iteration is not None
                     else "no checkpoint yet (still in the random warm-up)")
            print(f"{stop}: {where}; resume with: {command}", file=sys.stderr, flush=True)
            raise SystemExit(stop.exit_status) from stop
    return [summaries[s] for s in seeds]


def write_summary(plan: RunPlan, result: dict) -> dict:
    """The run's ``summary.json`` (which marks it complete) and its ``curve.png``."""
    config, run_dir = plan.config, plan.run_dir
    summary = {
        "arch": plan.arch, "env": config.env.name, "size": plan.size,
        "layers": config.layers, "units": None if config.units is None else list(config.units),
        "seed": plan.seed, **result, "complete": True,
    }
    RunDir(run_dir).write_summary(summary)
    from qdrl_torchrl.analysis.run_curve import save_run_curve  # matplotlib: loaded once a run is complete

    try:  # a picture for the person who started the run; the run itself is complete already
        save_run_curve(run_dir)
    except (OSError, ValueError) as exc:
        print(f"warning: no curve.png ({exc}); redraw it with python -m qdrl_torchrl.analysis plot {run_dir}",
              file=sys.stderr)
    return summary


def done_line(plan: RunPlan, summary: dict) -> str:
    """The line that ends a run: solved or not (and against which threshold), cost, where."""
    threshold = plan.config.env.solved_threshold
    if summary["solved"]:
        solved = f"solved at iteration {summary['steps_to_solve']}"
    elif threshold is None:
        solved = "no solve threshold (env.solved_threshold is null): ran the full budget"
    else:
        solved = f"not solved (no evaluation above env.solved_threshold={threshold})"
    return (f"{plan.run_dir.name} done: {solved}; best eval reward {summary['best_eval_reward']:.2f}; "
            f"{summary['iterations']} iterations in {summary['wall_time_s']:.0f} s; summary in "
            f"{RunDir(plan.run_dir).summary_path}")


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def hydra_main(cfg: DictConfig) -> None:
    quiet_torchrl()
    try:
        run(cfg)
    except ConfigError as exc:
        fail(str(exc))


def main() -> None:
    try:
        _main()
    except BrokenPipeError:  # stdout closed by the reader (``train --help | head``): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        sys.exit(0)


def _main() -> None:
    try:
        single = check_command_line(sys.argv[1:])
    except ConfigError as exc:
        fail(str(exc))
    if single is None:
        from qdrl_torchrl.slurm import register  # submitit: loaded for a multirun only

        if "kernels=portable" in command_line_overrides(sys.argv[1:]):  # a sweep's jobs inherit them
            kernels.ensure("portable", sys.argv[1:])

        register()  # hydra/launcher=slurm: our submitit launcher (qdrl_torchrl/slurm.py)
        hydra_main()  # multirun, --help, --cfg ...: Hydra's own launcher and modes
        return
    kernels.ensure(single.get("kernels", "native"), sys.argv[1:])  # before the run's torch work
    warn_other_cpu(sys.argv[1:])
    quiet_torchrl()
    try:
        run(single, member_rerun(sys.argv[1:], single))
    except ConfigError as exc:
        fail(str(exc))


def warn_other_cpu(argv: list[str]) -> None:
    """A rerun from a saved run's config (``--config-path RUN_DIR``) made with native kernels on
    another CPU model: one warning line (``kernels.other_cpu_warning``)."""
    for path in flag_values(argv, "--config-path", "-cp")[-1:]:
        try:
            meta = RunDir(path).meta_fields()
        except RunFileError:
            meta = {}
        line = kernels.other_cpu_warning(meta)
        if line:
            print(line, file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
