"""The command line, end to end, before Hydra runs: the one check of ``python -m qdrl_torchrl.train``.

It sits above :mod:`qdrl_torchrl.config` (the schema, the overrides' checks, ``to_config``) and
:mod:`qdrl_torchrl.plan` (``make_plan``), since a multirun is checked by planning each of its
runs: kept in ``config.py``, that dry run made ``config`` and ``plan`` import each other.
"""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

from qdrl_torchrl.config import (
    FLAGS_WITH_VALUE,
    HYDRA_MODES,
    ConfigError,
    check_code_on_command_line,
    check_overrides,
    check_words,
    circuit_file_error,
    command_line_overrides,
    config_dirs,
    flag_values,
    one_line,
    sweep_probes,
    to_config,
    with_sweeper_params,
)
from qdrl_torchrl.plan import make_plan

__all__ = ["check_command_line"]


def check_command_line(argv: list[str]) -> DictConfig | None:
    """Refuse bad overrides before Hydra runs: malformed, unknown keys and choices, and anything
    that does not compose, so the error is one line.

    A single run (``key=value`` words, optionally ``--config-dir DIR`` or a saved run's
    ``--config-path DIR --config-name config``) is composed here once and its composed config
    returned: the run goes on from it (``train.run``: checked and planned once, before its run dir
    exists), without Hydra's job machinery, so nothing like ``outputs/<date>/`` is written. A
    multirun (``-m``) is checked value by value through the run plan (a dry run,
    ``plan.make_plan``): each value of each sweep once, the other sweeps at their first value,
    before Hydra launches anything; it returns None, as do Hydra's own modes (``--help``,
    ``--cfg``, ...)."""
    dirs = config_dirs(argv)
    check_words(argv)
    overrides = command_line_overrides(argv)
    check_overrides(overrides, dirs)
    flags = [a for i, a in enumerate(argv) if a.startswith("-") and not (i and argv[i - 1] in FLAGS_WITH_VALUE)]
    modes = sorted({HYDRA_MODES[f.split("=", 1)[0]] for f in flags if f.split("=", 1)[0] in HYDRA_MODES})
    if len(modes) > 1:  # Hydra would raise a ValueError (a traceback) for these
        raise ConfigError(f"{' and '.join(modes)} together; expected at most one of "
                          f"{', '.join(sorted(set(HYDRA_MODES.values())))}")
    ours = {"-m", "--multirun", "--config-dir", "-cd", "--config-path", "-cp", "--config-name", "-cn"}
    if any(f.split("=", 1)[0] not in ours for f in flags):
        return None  # --help, --cfg, ...: Hydra's own modes
    multirun = bool({"-m", "--multirun"} & set(flags))
    name = (flag_values(argv, "--config-name", "-cn") or ["config"])[-1]
    extra = flag_values(argv, "--config-dir", "-cd")
    search = []
    if extra:  # --config-dir DIR: the same search path for the probe
        path = ",".join(f"file://{Path(d).resolve()}" for d in extra)
        search = [f"hydra.searchpath=[{path}]"]

    def composed(probe: list[str], **kwargs) -> DictConfig:
        try:
            return compose(name, overrides=[*probe, *search], **kwargs)
        except Exception as exc:  # Hydra's composition errors
            raise ConfigError(circuit_file_error(probe, dirs) or one_line(exc, probe)) from None

    with initialize_config_dir(config_dir=str(dirs[0].resolve()), version_base="1.3"):
        runs = [overrides]
        hydra_cfg = composed(sweep_probes(overrides)[0] if multirun else overrides, return_hydra_config=True).hydra
        if multirun:  # the sweep a config file names (hydra.sweeper.params) is swept as well
            runs = sweep_probes(with_sweeper_params(hydra_cfg.sweeper.get("params"), overrides))
        for probe in runs:
            cfg = composed(probe)
            check_code_on_command_line(cfg, overrides, hydra_cfg)
            if multirun:
                make_plan(to_config(cfg))
    return None if multirun else cfg
