"""Train one double-DQN agent: ``python -m qdrl_torchrl.train arch=pqc1 layers=36 env=5x5``.

The only place that sees the Hydra config: it checks it (``qdrl_torchrl.config``), fixes the
seed, makes the run directory and hands the typed ``Config`` to ``training.loop.train``.
Rerunning the same command skips a complete run and resumes an interrupted one from its
checkpoint (an unseeded command: the one run of the same config). Ctrl-C or SIGTERM stops at the
next episode end with a checkpoint (exit 130 or 143).
Multirun sweeps: ``python -m qdrl_torchrl.train -m +sweep=static_3x3`` (see ``conf/sweep``).
"""

from __future__ import annotations

import dataclasses
import secrets
import shlex
import sys
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from qdrl_torchrl.config import CONF_DIR, Config, ConfigError, check_overrides, to_config
from qdrl_torchrl.quiet import quiet_torchrl

# Keys that do not change what a run computes: a resumed run may differ in them.
VOLATILE_KEYS = ("progress", "out_dir", "run_dir", "torch_threads")


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    sys.exit(2)


def torch_threads_of(config: Config) -> int:
    """``config.torch_threads`` as a number for this process (``auto``: ``training/threads.py``)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from qdrl_torchrl.training.threads import available_cores, parallel_jobs_of, resolve_torch_threads

    n_qubits = None
    if config.torch_threads == "auto" and config.arch.name != "nn":
        n_qubits = network_dims(config)[2]
    cores = available_cores()
    n_jobs = None  # a local joblib sweep runs n_jobs runs at a time
    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        n_jobs = HydraConfig.get().launcher.get("n_jobs")
    return resolve_torch_threads(config.torch_threads, arch=config.arch.name, n_qubits=n_qubits,
                                 cores=cores, parallel_jobs=parallel_jobs_of(n_jobs, cores))


def run_label(cfg: DictConfig) -> tuple[str, str]:
    """``(arch, size)`` of the run's Q-network: ``("nn", "256x128")``, ``("pqc1", "L36")``, or for
    ``arch=pqc`` the circuit's name (``("hea", "L20")``)."""
    from qdrl_torchrl.models import model_label

    circuit = cfg.get("circuit")
    return model_label(cfg.arch.name, circuit=None if circuit is None else OmegaConf.to_container(circuit),
                       layers=cfg.layers, units=cfg.units)


def prepare_run_dir(cfg: DictConfig) -> tuple[Path, int, DictConfig]:
    """Fix the seed, name the run, and check that an existing run dir holds the same run.

    Without ``seed``, the run is the one run of the same config under ``out_dir`` (resumed or
    skipped), else a new run with a seed drawn from the OS.
    """
    from qdrl_torchrl.training import run_dir as rd
    from qdrl_torchrl.training import run_files

    arch, size = run_label(cfg)
    seed = cfg.seed
    run_dir = Path(cfg.run_dir) if cfg.run_dir else None
    resolved = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))
    if seed is None and run_dir is not None and (run_dir / run_files.CONFIG).is_file():
        seed = OmegaConf.load(run_dir / run_files.CONFIG).seed  # resume an OS-seeded run
    if seed is None and run_dir is None:
        prefix = run_files.run_name(cfg.env.name, arch, size, seed="")
        same = rd.same_config_runs(Path(cfg.out_dir), prefix, resolved, VOLATILE_KEYS)
        incomplete = [d for d in same if run_files.read_summary(d) is None]
        if len(incomplete) > 1:
            raise ConfigError(f"{len(incomplete)} incomplete runs of this config in out_dir={cfg.out_dir}: "
                              f"{', '.join(d.name for d in incomplete)}; expected seed=N or run_dir=... "
                              "to say which one to resume")
        if same:
            found = (incomplete or same)[0]
            seed = OmegaConf.load(found / run_files.CONFIG).seed
            if incomplete:
                print(f"resuming the incomplete run of this config: {found} (seed={seed}); "
                      "pass seed=N for a new run")
    if seed is None:
        seed = secrets.randbelow(2**31)
    name = run_files.run_name(cfg.env.name, arch, size, seed)
    run_dir = run_dir or Path(cfg.out_dir) / name
    resolved.seed = seed
    saved = run_dir / run_files.CONFIG
    if saved.is_file():
        diff = rd.config_diff(OmegaConf.load(saved), resolved, VOLATILE_KEYS)
        if diff:
            raise ConfigError(f"run_dir={run_dir} holds a run with a different config "
                              f"(keys differ: {', '.join(diff)}); expected the same config or a new run_dir")
    return run_dir, seed, resolved


def network_dims(config: Config) -> tuple[int, int, int | None]:
    """``(n_features, n_actions, n_qubits)`` of the run's Q-network, from the env's spaces (the
    circuit's width follows the observation, as when the Q-network is built; None for the NN)."""
    from qdrl_torchrl.models import make_circuit
    from qdrl_torchrl.training.environments import make_gym_env

    world, arch = config.env, config.arch.name
    gym_env = make_gym_env(world.kind, world.gym_id, max_episode_steps=world.max_episode_steps,
                           progress_margin=world.progress_margin)
    n_features, n_actions = gym_env.observation_space.shape[-1], int(gym_env.action_space.n)
    gym_env.close()
    if arch == "nn":
        return n_features, n_actions, None
    circuit = arch if config.circuit is None else dataclasses.asdict(config.circuit)
    try:
        n_qubits = make_circuit(circuit, n_features, n_actions, layers=config.layers,
                                readout=config.arch.readout).n_qubits
    except ValueError as exc:
        raise ConfigError(f"arch={arch} on env={world.name}: {exc}") from None
    return n_features, n_actions, n_qubits


def check_resources(config) -> None:
    """What must hold before a run dir is made: the device, the output folder, the memory."""
    from qdrl_torchrl.training import run_dir as rd

    rd.check_device(config.device)
    if config.run_dir:
        rd.check_out_dir(Path(config.run_dir), key="run_dir")
    else:
        rd.check_out_dir(Path(config.out_dir))
    arch = config.arch.name
    n_features, n_actions, n_qubits = network_dims(config)
    params, needed = rd.memory_estimate(
        arch=arch, n_features=n_features, n_actions=n_actions, units=config.units, n_qubits=n_qubits,
        layers=config.layers, batch_size=config.algo.batch_size, buffer_size=config.algo.buffer_size)
    size = f"units={list(config.units)}" if arch == "nn" else f"arch={arch} layers={config.layers} on {n_qubits} qubits"
    rd.check_memory(size, params, needed, rd.available_memory(config.device))


def job_command() -> str:
    """The command that runs this one run: as typed for a single run; for a job of a multirun,
    whose process is the launcher's (a joblib worker, a SLURM job), the entry point with this
    job's own overrides (``python -m qdrl_torchrl.train +model=nn-16x16 seed=3``)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from qdrl_torchrl.training.run_files import command_as_typed

    if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
        return shlex.join([sys.executable, "-m", "qdrl_torchrl.train", *HydraConfig.get().overrides.task])
    return command_as_typed()


def resume_hint(command: str, seed: int) -> str:
    """The command that resumes this run: ``command``, with the seed if it was drawn."""
    has_seed = any(arg.lstrip("+").startswith("seed=") for arg in shlex.split(command))
    return command if has_seed else f"{command} seed={seed}"


def run(cfg: DictConfig) -> dict | None:
    """Run (or resume, or skip) the run the config describes; returns its summary."""
    from qdrl_torchrl.training import run_files
    from qdrl_torchrl.training.evaluation import eval_mode
    from qdrl_torchrl.training.loop import train, world_is_static
    from qdrl_torchrl.training.run_dir import RunLock
    from qdrl_torchrl.training.signals import Interrupted

    config = to_config(cfg)
    check_resources(config)
    torch.set_num_threads(torch_threads_of(config))
    run_dir, seed, resolved = prepare_run_dir(cfg)
    done = run_files.read_summary(run_dir)
    if done is not None:
        print(f"complete already, skipped: {run_dir}")
        return done
    config = dataclasses.replace(config, seed=seed)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create run_dir={run_dir} ({exc.strerror}); expected a writable out_dir") from None
    with RunLock(run_dir):
        done = run_files.read_summary(run_dir)  # another process may have finished it meanwhile
        if done is not None:
            print(f"complete already, skipped: {run_dir}")
            return done
        if not (run_dir / run_files.CONFIG).is_file():
            run_files.write_atomic(run_dir / run_files.CONFIG, OmegaConf.to_yaml(resolved))
        command = job_command()
        meta = run_files.make_meta(seed, run_dir.name, eval_mode(config.env.kind, world_is_static(config.env)),
                                   command)
        meta_path = run_dir / run_files.META
        if not meta_path.is_file():
            run_files.write_json(meta_path, meta)
        print(f"run {run_dir.name}: logs in {run_dir}", flush=True)
        try:
            result = train(config, run_dir, command)
        except Interrupted as stop:
            where = (f"checkpoint at iteration {stop.iteration} in {run_dir}" if stop.iteration is not None
                     else "no checkpoint yet (still in the random warm-up)")
            print(f"{stop}: {where}; resume with: {resume_hint(command, seed)}", file=sys.stderr, flush=True)
            raise SystemExit(stop.exit_status) from None
        arch, size = run_label(cfg)
        summary = {
            "arch": arch, "env": cfg.env.name, "size": size,
            "layers": cfg.layers, "units": None if cfg.units is None else list(cfg.units),
            "seed": seed, **result, "complete": True,
        }
        run_files.write_json(run_dir / run_files.SUMMARY, summary)
        from qdrl_torchrl.analysis.run_curve import save_run_curve

        try:  # a picture for the person who started the run; the run itself is complete already
            save_run_curve(run_dir)
        except (OSError, ValueError) as exc:
            print(f"warning: no curve.png ({exc}); redraw it with python -m qdrl_torchrl.analysis plot {run_dir}",
                  file=sys.stderr)
    solved = f"solved at iteration {summary['steps_to_solve']}" if summary["solved"] else "not solved"
    print(f"done: {solved}; best eval reward {summary['best_eval_reward']:.2f}; "
          f"{summary['iterations']} iterations in {summary['wall_time_s']:.0f} s; summary in "
          f"{run_dir / run_files.SUMMARY}")
    return summary


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def hydra_main(cfg: DictConfig) -> None:
    quiet_torchrl()
    try:
        run(cfg)
    except ConfigError as exc:
        fail(str(exc))


def command_line_overrides(argv: list[str]) -> list[str]:
    """The ``key=value`` overrides among Hydra's command-line arguments (flags start with -)."""
    return [arg for arg in argv if "=" in arg and not arg.startswith("-")]


def check_command_line(argv: list[str]) -> None:
    """Refuse bad overrides before Hydra runs: malformed, unknown keys and choices, and anything
    that does not compose or check, so the error is one line. A multirun (``-m``) is checked one
    value at a time: each value of each sweep once, the other sweeps at their first value."""
    overrides = command_line_overrides(argv)
    check_overrides(overrides)
    flags = [arg for arg in argv if arg.startswith("-")]
    if not flags:
        runs = [overrides]
    elif set(flags) <= {"-m", "--multirun"}:
        runs = sweep_probes(overrides)
    else:
        return  # --help, --cfg, ...: Hydra's own modes
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for probe in runs:
            try:
                cfg = compose("config", overrides=probe)
            except Exception as exc:  # Hydra's composition errors
                raise ConfigError(one_line(exc, probe)) from None
            to_config(cfg)


def sweep_probes(overrides: list[str]) -> list[list[str]]:
    """Single-run override lists that between them hold every value of every sweep override
    (``a=1,2 b=x,y`` -> ``[a=1 b=x], [a=2 b=x], [a=1 b=y]``): as many composes as values, not
    the product. A sweep whose values need Hydra's config loader (``glob()``) is left to Hydra."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    choices: list[list[str]] = []
    for text in overrides:
        (override,) = parser.parse_overrides([text])
        if not override.is_sweep_override():
            choices.append([text])
            continue
        try:
            values = list(dict.fromkeys(override.sweep_string_iterator()))
        except HydraException:
            values = []
        # a value that does not parse back as key=value (quoting) is left to Hydra, not refused
        texts = [f"{override.get_key_element()}={v}" for v in values]
        texts = [t for t in texts if _parses(parser, t)]
        if texts:
            choices.append(texts)
    first = [c[0] for c in choices]
    probes = [first]
    for i, texts in enumerate(choices):
        probes += [[*first[:i], t, *first[i + 1:]] for t in texts[1:]]
    return probes


def _parses(parser, text: str) -> bool:
    from hydra.errors import OverrideParseException

    try:
        (override,) = parser.parse_overrides([text])
    except OverrideParseException:
        return False
    return not override.is_sweep_override()


def one_line(exc: Exception, overrides: list[str] = ()) -> str:
    """Hydra's "Error merging override k=v" + OmegaConf's reason as one line."""
    text = f"{exc}\n{exc.__cause__}" if exc.__cause__ is not None else str(exc)
    if "Could not override 'circuit'" in text:  # only arch=pqc has a circuit group
        given = next((o for o in overrides if o.lstrip("+").startswith("circuit=")), "circuit=...")
        return (f"{given.lstrip('+')} needs arch=pqc: the other archs have their circuit built in; "
                f"expected arch=pqc {given.lstrip('+')}")
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip() and not ln.startswith(" ")]
    if len(lines) > 1 and lines[0].startswith("Error merging override "):
        return f"{lines[0].removeprefix('Error merging override ')} is not allowed: {lines[1]}"
    return lines[0] if lines else type(exc).__name__


def main() -> None:
    try:
        check_command_line(sys.argv[1:])
    except ConfigError as exc:
        fail(str(exc))
    hydra_main()


if __name__ == "__main__":
    main()
