"""The typed schema of ``conf/`` and the one validation layer of the training entry point.

The schema (``Config`` and its sections) is registered in Hydra's ConfigStore as ``schema``, the
first entry of ``conf/config.yaml``'s defaults list, so Hydra checks key names and types while it
composes. Each default is written once: a value the YAML states (``conf/config.yaml``,
``conf/algo/dqn.yaml``) is ``MISSING`` here, and a default given here (``arch.backend``,
``arch.readout``, ``layers``/``units``, ``circuit``, ...) is not restated in the YAML. ``check_overrides`` runs before Hydra (unknown keys and choices get one line naming the
close match) and ``to_config`` after it (allowed values and the rules between sections). Every
check raises ``ConfigError`` with one line naming the key, the bad value and what is allowed; the
entry points print it and exit with status 2. Allowed values come from the registries that define
them (archs from the model factory, losses from the DQN components, ...), never from a copy.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
import typing
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional

import gymnasium as gym
import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

# The modules whose rules and registries the config applies (their values are checked where they
# are defined, never copied here). None of them imports this module: the config is above them.
from qdrl_torchrl.fidelity import OPTIONS
from qdrl_torchrl.kernels import check_kernels
from qdrl_torchrl.models.circuits import CircuitFields, check_layers, check_readout, preset_fields, read_circuit_file
from qdrl_torchrl.models.factory import arch_names, check_execution
from qdrl_torchrl.models.mlp import check_units
from qdrl_torchrl.models.pqc import BACKENDS
from qdrl_torchrl.resources import CONF_DIR
from qdrl_torchrl.schema_help import keys_help
from qdrl_torchrl.training.components import (
    BUFFER_KINDS,
    LOSS_FUNCTIONS,
    check_buffer,
    check_logger,
    check_target_update_every,
)
from qdrl_torchrl.training.environments import ENV_KINDS
from qdrl_torchrl.training.threads import check_torch_threads


class ConfigError(ValueError):
    """Bad user input (config value or command-line override)."""


@dataclass
class EnvConfig:
    """The world: which gymnasium env, how long an episode lasts, when it counts as solved."""

    name: str = MISSING                       # the world: 3x3 | 4x4 | 5x5 | dynamic | frozenlake | cartpole | your own
    kind: str = MISSING                       # how to build it: training.environments.ENV_KINDS
    gym_id: str = MISSING                     # the registered gymnasium id (env=gym: your own env)
    max_episode_steps: int = 200              # steps after which an episode is truncated
    solved_threshold: Optional[float] = None  # null: no solve criterion, the full budget runs
    progress_margin: float = 0.1              # Turtlebot reward: metres of progress per +0.1
    # The released code's world, option by option (qdrl_torchrl/fidelity.py; Turtlebot worlds only).
    robot: str = "lean"                       # lean | released (its collision body and wheel radii)
    cylinders: str = "cylinder"               # cylinder | sphere (the released collision shape)
    reset: str = "exact"                      # exact | released (the base moved back, still moving)
    physics: str = "auto"                     # auto (the robot's own) | fast | released (pybullet's defaults)


@dataclass
class ArchConfig:
    """The Q-function's kind (its size is the top-level ``layers`` or ``units``)."""

    name: str = MISSING                       # models.factory.arch_names()
    backend: str = "fast"                     # PQC simulator: models.pqc.BACKENDS
    readout: Any = "single"                   # single | pairs | per action a list of qubits, [[0,1],[2]]
    shots: Optional[int] = None               # PQC readouts from N shots (models.shots); null: exact
    gradient: str = "exact"                   # exact (autograd) | parameter_shift (models.shots.GRADIENTS)
    noise: Optional[float] = None             # depolarizing p after every gate, <= 6 qubits (models.noise)
    init: str = "torch"                       # NN start: torch (nn.Linear) | keras (Glorot, zero biases: released)


@dataclass
class EpsilonConfig:
    """``eps = max(min, start * factor ** (iteration // every))`` (values: conf/algo/dqn.yaml)."""

    start: float = MISSING                    # epsilon at iteration 0
    min: float = MISSING                      # the floor epsilon decays to
    factor: float = MISSING                   # multiplied in every `every` iterations
    every: int = MISSING                      # iterations between two decays


@dataclass
class LearningRates:
    """Adam learning rate per parameter group (NN weights; PQC input scaling, angles, output)."""

    nn: float = MISSING                       # the NN's weights
    input_scale: float = MISSING              # a PQC's input scaling
    theta: float = MISSING                    # a PQC's rotation angles
    output_scale: float = MISSING             # a PQC's output scaling


@dataclass
class AlgoConfig:
    """Double DQN (values: conf/algo/dqn.yaml)."""

    eps: EpsilonConfig = field(default_factory=EpsilonConfig)
    buffer_size: int = MISSING                # replay buffer capacity (transitions)
    batch_size: int = MISSING                 # transitions per gradient step
    target_update_every: int = MISSING        # iterations between target-network copies
    gamma: float = MISSING                    # discount factor
    lr: LearningRates = field(default_factory=LearningRates)
    loss: str = MISSING                       # training.components.LOSS_FUNCTIONS
    boundary: str = "none"                    # none | released (a masked pair at each episode boundary, in the mean)


@dataclass
class EvalConfig:
    """Greedy evaluation: ``episodes`` episodes every ``every`` iterations (and at iteration 0);
    values: conf/config.yaml."""

    every: int = MISSING                      # iterations between greedy evaluations (and one at 0)
    episodes: int = MISSING                   # episodes per evaluation
    mode: str = "auto"                        # auto (one episode if deterministic, else side by side) | released (in turn, one env)


@dataclass
class LoggerConfig:
    """Loggers beside the CSV one (always written: the analysis reads it); each entry of ``extra``
    is ``tensorboard``, ``mlflow`` (TorchRL's ``get_logger``, where its package is installed) or
    ``module:function``, a factory of your own (training.components.make_loggers)."""

    extra: List[str] = field(default_factory=list)  # tensorboard | mlflow | module:function


@dataclass
class BufferConfig:
    """The replay buffer's sampler (its size and batch are ``algo.buffer_size``/``algo.batch_size``):
    ``uniform``, the paper's; ``prioritized``, TorchRL's PrioritizedSampler with ``alpha`` (how much
    the TD error counts) and ``beta`` (importance-weight exponent), unused by ``uniform``."""

    kind: str = "uniform"                     # training.components.BUFFER_KINDS
    alpha: float = 0.6                        # prioritized: how much the TD error counts
    beta: float = 0.4                         # prioritized: importance-weight exponent


@dataclass
class Config:
    """One training run (``conf/config.yaml``, which holds the run settings' values)."""

    arch: ArchConfig = field(default_factory=ArchConfig)
    circuit: Optional[CircuitFields] = None   # arch=pqc: the ansatz (conf/circuit/<name>.yaml)
    layers: Optional[int] = None              # PQC size
    units: Optional[List[int]] = None         # NN size (u1, u2)
    env: EnvConfig = field(default_factory=EnvConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    # The paper's size per arch for the chosen world (conf/paper/<env>.yaml), read by conf/arch/.
    paper_sizes: Dict[str, Any] = field(default_factory=dict)
    seed: Optional[int] = MISSING             # null: drawn from the OS at start, logged in meta.json
    torch_threads: Any = MISSING              # N >= 1 | auto (training/threads.py)
    device: str = MISSING                     # the learner's device: cpu | cuda
    max_iterations: int = MISSING             # the budget: training iterations (the paper: 50,000 static)
    init_random_frames: int = MISSING         # random-policy steps that fill the buffer first
    log_every: int = MISSING                  # iterations between train/* and time/* scalars
    checkpoint_every: int = MISSING           # iterations between checkpoints (and one at the end)
    progress: Any = MISSING                   # auto | true | false
    out_dir: str = MISSING                    # all runs go under this root
    run_dir: Optional[str] = MISSING          # null: ${out_dir}/<env>-<arch>-<size>-seed<seed>
    # K >= 1: seeds seed..seed+K-1 trained side by side in one process (training/lockstep.py);
    # each writes the run directory of its seed. Only here (not in conf/): configs saved before
    # it existed compose unchanged.
    lockstep: int = 1
    # CPU kernels: native (this CPU's fastest) | portable (the same digits on any x86-64 CPU;
    # qdrl_torchrl.kernels). Only here, like lockstep.
    kernels: str = "native"
    # Seams (only here, not in conf/: configs saved before them compose unchanged).
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    buffer: BufferConfig = field(default_factory=BufferConfig)


ConfigStore.instance().store(name="schema", node=Config)


def _schema_keys() -> str:
    return keys_help(Config).replace("$", "$$")  # Hydra fills its help in as a string.Template


# ``train --help`` lists every key with its comment above (conf/config.yaml's hydra.help.footer)
OmegaConf.register_new_resolver("qdrl_schema_keys", _schema_keys, replace=True)


# -- before composition: the command line ------------------------------------------------------

def _dirs(conf_dir) -> list[Path]:
    return [Path(conf_dir)] if isinstance(conf_dir, (str, Path)) else [Path(d) for d in conf_dir]


def group_options(group: str, conf_dir: Path | list[Path] = CONF_DIR) -> list[str]:
    """The names a config group accepts (its yaml files, in every config directory given: the
    package's ``conf/`` and your own, see :func:`config_dirs`)."""
    return sorted({p.stem for d in _dirs(conf_dir) for p in (d / group).glob("*.yaml")})


def user_groups(conf_dir: Path | list[Path] = CONF_DIR) -> list[str]:
    """Our config groups (the folders of ``conf/``; Hydra's own are checked by Hydra)."""
    return sorted({p.name for d in _dirs(conf_dir) if d.is_dir() for p in d.iterdir()
                   if p.is_dir() and p.name != "hydra"})


def flag_values(argv: list[str], *names: str) -> list[str]:
    """The values of a command-line flag given as ``--flag VALUE`` or ``--flag=VALUE``."""
    values = []
    for i, arg in enumerate(argv):
        for name in names:
            if arg == name and i + 1 < len(argv):
                values.append(argv[i + 1])
            elif arg.startswith(f"{name}="):
                values.append(arg.split("=", 1)[1])
    return values


def searchpath_dirs(overrides: list[str]) -> list[Path]:
    """The ``file://`` directories of a ``hydra.searchpath=[file://DIR,...]`` override."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    dirs = []
    for text in overrides:
        if text.lstrip("+").startswith("hydra.searchpath="):
            try:
                (override,) = OverridesParser.create().parse_overrides([text])
            except Exception:  # malformed: check_overrides names it
                continue
            value = override.value()
            for item in value if isinstance(value, list) else [value]:
                if isinstance(item, str) and item.startswith("file://"):
                    dirs.append(Path(item[len("file://"):]))
    return dirs


def config_dirs(argv: list[str]) -> list[Path]:
    """Where a command's config groups come from: the primary directory (the package's ``conf/``,
    or ``--config-path DIR``), then ``--config-dir DIR`` and ``hydra.searchpath=[file://DIR]``:
    e.g. a circuit of your own, ``DIR/circuit/mine.yaml``, is ``arch=pqc circuit=mine``."""
    primary = [Path(p) for p in flag_values(argv, "--config-path", "-cp")] or [CONF_DIR]
    extra = [Path(p) for p in flag_values(argv, "--config-dir", "-cd")]
    return [*primary, *extra, *searchpath_dirs(command_line_overrides(argv))]


def command_line_overrides(argv: list[str]) -> list[str]:
    """The ``key=value`` overrides among Hydra's command-line arguments (flags start with -;
    a flag's value is not an override)."""
    out = []
    for i, arg in enumerate(argv):
        if "=" in arg and not arg.startswith("-") and not (i and argv[i - 1] in FLAGS_WITH_VALUE):
            out.append(arg)
    return out


#: Hydra's flags that take the next word as their value.
FLAGS_WITH_VALUE = {"--config-path", "-cp", "--config-name", "-cn", "--config-dir", "-cd", "--cfg", "-c",
                    "--package", "-p", "--experimental-rerun", "--info", "-i", "--shell-completion", "-sc"}

# Hydra's modes, of which a command takes one (short flag -> its long name)
HYDRA_MODES = {flag: long for long, short in [("--run", "-r"), ("--multirun", "-m"), ("--cfg", "-c"),
                                              ("--info", "-i"), ("--shell-completion", "-sc")]
               for flag in (long, short)}


def schema_keys(schema=Config, prefix: str = "") -> dict[str, bool]:
    """Every key path of the schema -> whether below it any key is allowed (a ``Dict`` field)."""
    keys = {}
    hints = typing.get_type_hints(schema)
    for f in fields(schema):
        path = f"{prefix}{f.name}"
        default = f.default_factory() if callable(f.default_factory) else f.default
        section = type(default) if is_dataclass(default) else _optional_dataclass(hints[f.name])
        if section is not None:
            keys[path] = False
            keys.update(schema_keys(section, f"{path}."))
        else:
            keys[path] = isinstance(default, dict)
    return keys


def _optional_dataclass(hint):
    """``X`` for a field typed ``Optional[X]`` with ``X`` a dataclass (a section that may be null)."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    return args[0] if len(args) == 1 and is_dataclass(args[0]) else None


def check_key(key: str) -> None:
    """Refuse a key the schema does not have, naming the closest one."""
    keys = schema_keys()
    if key in keys or any(key.startswith(f"{k}.") for k, open_ in keys.items() if open_):
        return
    close = difflib.get_close_matches(key, list(keys), n=1)
    hint = f"did you mean {close[0]!r}?" if close else "see conf/config.yaml for the keys"
    raise ConfigError(f"unknown key {key!r}; {hint}")


def _quoting_hint(text: str) -> str:
    """For a value Hydra's grammar refuses unquoted (non-ASCII letters, brackets, spaces): how to
    quote it (single quotes for the shell, double quotes for Hydra)."""
    key, _, value = text.partition("=")
    if value and not value.startswith(("'", '"')) and any(not c.isascii() or c in " ()[]{},:=" for c in value):
        return f"; quote the value: '{key}=\"{value}\"'"
    return ""


def check_overrides(overrides: list[str], conf_dir: Path | list[Path] = CONF_DIR) -> None:
    """Reject malformed overrides, unknown keys and unknown config-group choices (the group
    choices of every directory in ``conf_dir``: the package's and your own)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException, OverrideParseException

    parser = OverridesParser.create()
    groups = user_groups(conf_dir)
    for text in overrides:
        try:
            (override,) = parser.parse_overrides([text])
        except OverrideParseException as exc:
            first = str(exc).strip().splitlines()[0]
            hint = _quoting_hint(text) or "; expected key=value, e.g. arch=pqc1 layers=36 env=5x5"
            raise ConfigError(f"malformed override {text!r}: {first}{hint}") from None
        key = override.key_or_group
        if key.split("/")[0] == "hydra" or key.split(".")[0] == "hydra" or override.is_delete():
            continue
        if key not in groups:
            check_key(key)
            if override.is_add():
                raise ConfigError(f"{text!r} adds a key the config already has; expected "
                                  f"{text.lstrip('+')} (without +)")
            continue
        allowed = group_options(key, conf_dir)
        if override.is_sweep_override():
            try:
                values = list(override.sweep_string_iterator())
            except HydraException:  # glob(): Hydra matches it against the group's options itself
                continue
        else:
            values = [str(override.value())]
        for value in values:
            if value not in allowed:
                close = difflib.get_close_matches(value, allowed, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                own = (f"; or a file of your own: --config-dir DIR with DIR/{key}/{value}.yaml"
                       if key == "circuit" else "")
                raise ConfigError(f"unknown {key} {value!r}{hint}; expected one of {', '.join(allowed)}{own}")


# -- after composition: values and the rules between sections ----------------------------------

@functools.cache
def registries() -> dict[str, tuple[str, ...]]:
    """Allowed values, from the modules that define them."""
    return {"arch.name": arch_names(), "arch.backend": tuple(BACKENDS),
            "algo.loss": tuple(LOSS_FUNCTIONS), "env.kind": tuple(ENV_KINDS), "buffer.kind": BUFFER_KINDS,
            **OPTIONS}


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _positive(key: str, value) -> None:
    if not _is_int(value) or value < 1:
        raise ConfigError(f"{key}={value} is not allowed; expected a positive integer")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _owned(key: str, value, rule, *args) -> None:
    """Apply a builder's own rule (``rule(value)`` raises ValueError, "expected X; got Y") and
    give its refusal as the config's one line, naming the key."""
    try:
        rule(value, *args)
    except (ValueError, TypeError) as exc:
        reason = str(exc).partition(": ")[2] or str(exc)  # "units: expected ..." -> "expected ..."
        shown = list(value) if isinstance(value, (list, tuple)) else value
        raise ConfigError(f"{key}={shown} is not allowed; {reason}") from None


def _leaf_keys(cfg, prefix: str = "") -> list[str]:
    keys = []
    for key in cfg:
        if prefix == "" and key == "hydra":
            continue
        value = cfg._get_node(key) if isinstance(cfg, DictConfig) else cfg[key]
        if isinstance(value, DictConfig):
            keys += _leaf_keys(value, f"{prefix}{key}.") or [f"{prefix}{key}"]
        else:
            keys.append(f"{prefix}{key}")
    return keys


def to_config(cfg: DictConfig) -> Config:
    """The composed config as a checked ``Config`` (the loop's typed input).

    A config of the old layout (a run directory's ``config.yaml`` written before ``arch=pqc1`` was
    ``arch=pqc circuit=pqc1``: ``arch.name: pqc1`` with ``circuit: null``) gets the circuit of
    that name (``conf/circuit/pqc1.yaml``): the same network as it had."""
    for key in _leaf_keys(cfg):
        check_key(key)
    try:
        config = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), cfg))
    except Exception as exc:  # OmegaConf's validation errors: keep their first line
        raise ConfigError(str(exc).strip().splitlines()[0]) from None
    migrate_old_layout(config)
    check(config)
    return config


def migrate_old_layout(config: Config) -> Config:
    """``arch.name=<circuit>`` with ``circuit: null`` (the old layout of ``arch=pqc1``/``pqc3``):
    fill in that circuit's fields from its file, in place; any other config is left as it is."""
    presets = preset_fields()
    if config.circuit is None and config.arch.name in presets:
        config.circuit = CircuitFields(**presets[config.arch.name])
    return config


def load_run_config(path: Path) -> Config:
    """A run directory's ``config.yaml`` as a checked ``Config``."""
    return to_config(OmegaConf.load(path))


#: Run names (and so run directories) are built from ``env.name``: the characters allowed there.
SAFE_NAME = r"[A-Za-z0-9._-]+"


def check_env_name(name) -> None:
    """``env.name`` names run directories (``<out_dir>/<env>-<arch>-<size>-seed<seed>``): letters,
    digits, ``.``, ``_`` and ``-`` only and no ``..``, so every run path stays inside ``out_dir``."""
    if not isinstance(name, str) or not re.fullmatch(SAFE_NAME, name) or ".." in name:
        raise ConfigError(f"env.name={name!r} is not allowed; expected letters, digits, '.', '_' and '-' "
                          "(no '/', no '..', no brackets: it names the run directory), e.g. env.name=my_env")


NAME_MAX, PATH_MAX = 255, 4096  # bytes of one file name and of a whole path (Linux, macOS: less)


def check_path(key: str, value) -> None:
    """A folder setting (``out_dir``, ``run_dir``) the OS can make: no file name in it longer than
    ``NAME_MAX`` bytes, and room for the run's files below it (ENAMETOOLONG, one line)."""
    if value is None:
        return
    parts = [p for p in str(value).split("/") if p]
    long = next((p for p in parts if len(p.encode()) > NAME_MAX), None)
    if long is not None:
        raise ConfigError(f"{key}={str(value)[:40]}... is not allowed; expected folder names of at most "
                          f"{NAME_MAX} bytes (one has {len(long.encode())}: the OS refuses it, ENAMETOOLONG)")
    if len(str(value).encode()) > PATH_MAX - NAME_MAX:
        raise ConfigError(f"{key}={str(value)[:40]}... is not allowed; expected a path of at most "
                          f"{PATH_MAX - NAME_MAX} bytes (the run's files go below it; ENAMETOOLONG)")


def _check_algo(a: AlgoConfig) -> None:
    """The ranges of the double-DQN hyper-parameters (before any run dir exists)."""
    for name in ("nn", "input_scale", "theta", "output_scale"):
        value = getattr(a.lr, name)
        if not _number(value) or value <= 0:
            raise ConfigError(f"algo.lr.{name}={value} is not allowed; expected a finite number > 0")
    if not _number(a.gamma) or not 0 < a.gamma <= 1:
        raise ConfigError(f"algo.gamma={a.gamma} is not allowed; expected a number in (0, 1]")
    eps = a.eps
    for name in ("start", "min"):
        value = getattr(eps, name)
        if not _number(value) or not 0 <= value <= 1:
            raise ConfigError(f"algo.eps.{name}={value} is not allowed; expected a number in [0, 1]")
    if eps.min > eps.start:
        raise ConfigError(f"algo.eps.min={eps.min} is not allowed; expected at most algo.eps.start={eps.start}")
    if not _number(eps.factor) or not 0 < eps.factor <= 1:
        raise ConfigError(f"algo.eps.factor={eps.factor} is not allowed; expected a number in (0, 1]")
    _positive("algo.eps.every", eps.every)
    for key in ("buffer_size", "batch_size"):
        _positive(f"algo.{key}", getattr(a, key))
    _owned("algo.target_update_every", a.target_update_every, check_target_update_every)
    if a.buffer_size < a.batch_size:  # a smaller buffer than the paper's warm-up only keeps the last steps
        raise ConfigError(f"algo.buffer_size={a.buffer_size} is not allowed; expected at least "
                          f"algo.batch_size={a.batch_size} (a batch is drawn from the buffer)")


def _check_model(c: Config) -> None:
    """The Q-network's choice and size: the rules of their builders (``models.mlp.check_units``,
    ``models.circuits.check_layers``), plus which sections go together. The circuit itself is
    built once, by the run plan (``plan.make_plan``), which needs the world's sizes."""
    _in_section("arch", check_readout, c.arch.readout)
    arch = c.arch.name
    if arch == "nn":
        if c.layers is not None:
            raise ConfigError(f"layers={c.layers} is for the PQCs; arch=nn is sized by "
                              "units=[u1,u2] (e.g. units=[64,32])")
        _owned("units", c.units, check_units)
        if c.circuit is not None:
            raise ConfigError(f"circuit={c.circuit.name} does not fit arch=nn; expected a circuit "
                              "(circuit=<name> of conf/circuit/) only with arch=pqc")
        return
    if c.units is not None:
        raise ConfigError(f"units={list(c.units)} is for arch=nn; arch={arch} is sized by layers=L")
    _owned("layers", c.layers, check_layers)
    if c.circuit is None:
        raise ConfigError(f"circuit=None does not fit arch={arch}; expected a circuit (circuit=<name> "
                          "of conf/circuit/) with arch=pqc")
    if arch != "pqc" and c.circuit.name != arch:  # arch=pqc1: short for arch=pqc circuit=pqc1
        raise ConfigError(f"circuit={c.circuit.name} needs arch=pqc: arch={arch} is short for arch=pqc "
                          f"circuit={arch}; expected arch=pqc circuit={c.circuit.name}")


def _in_section(section: str, rule, *args):
    """Apply a builder's rule whose ``ValueError`` names its argument (``"shots: expected ...;
    got ..."``) and give its refusal as the config's one line, naming the key (``"arch.shots:
    expected ...; got ..."``): the rule is written once, in the builder."""
    try:
        return rule(*args)
    except ValueError as exc:
        raise ConfigError(f"{section}.{exc}") from None


def _check_circuit_execution(c: Config) -> None:
    """``arch.shots``, ``arch.gradient``, ``arch.noise``, ``arch.backend``: how the circuit is
    executed (PQCs only), by the model factory's rules (``models.factory.check_execution``)."""
    a = c.arch
    noisy = _in_section("arch", check_execution, a.backend, a.shots, a.gradient, a.noise)
    if a.name == "nn" and (a.shots is not None or a.gradient != "exact" or noisy):
        raise ConfigError(f"arch.shots, arch.gradient, arch.noise: expected their defaults (null, exact, null) "
                          f"for arch=nn; got {a.shots!r}, {a.gradient!r}, {a.noise!r}")


def check(c: Config) -> None:
    """Allowed values and the rules between sections (``ConfigError`` on the first violation)."""
    for key, allowed in registries().items():
        section, name = key.split(".")
        value = getattr(getattr(c, section), name)
        if value not in allowed:
            raise ConfigError(f"{key}={value!r} is not allowed; expected one of {', '.join(allowed)}")
    check_env_name(c.env.name)
    _check_fidelity(c)
    check_path("out_dir", c.out_dir)
    check_path("run_dir", c.run_dir)
    _check_model(c)
    _check_circuit_execution(c)
    if c.seed is not None and (not _is_int(c.seed) or not 0 <= c.seed < 2**31):
        raise ConfigError(f"seed={c.seed} is not allowed; expected null or an integer in 0..{2**31 - 1}")
    _check_lockstep(c.lockstep, c.seed, c.run_dir)
    try:
        check_kernels(c.kernels)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    for key in ("max_iterations", "log_every", "checkpoint_every"):
        _positive(key, getattr(c, key))
    try:
        check_torch_threads(c.torch_threads)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    for key in ("every", "episodes"):
        _positive(f"eval.{key}", getattr(c.eval, key))
    _check_algo(c.algo)
    _check_seams(c)
    _positive("env.max_episode_steps", c.env.max_episode_steps)
    if c.init_random_frames < c.algo.batch_size:
        raise ConfigError(f"init_random_frames={c.init_random_frames} is not allowed; expected an "
                          f"integer >= the batch size ({c.algo.batch_size})")
    if c.progress not in ("auto", True, False):
        raise ConfigError(f"progress={c.progress!r} is not allowed; expected auto, true or false")
    if c.env.kind == "gym":
        check_gym_env(c.env.gym_id)


def _check_fidelity(c: Config) -> None:
    """The released world's options are the Turtlebot worlds' (``qdrl_torchrl.fidelity``)."""
    if c.env.kind != "turtlebot":
        for key in ("env.robot", "env.cylinders", "env.reset", "env.physics"):
            value = getattr(c.env, key.split(".")[1])
            if value != OPTIONS[key][0]:
                raise ConfigError(f"{key}={value} is not allowed with env={c.env.name}; expected "
                                  f"{key}={OPTIONS[key][0]} (the option is the Turtlebot worlds')")


def _check_seams(c: Config) -> None:
    """``logger.extra`` and ``buffer``: their builders' rules (``training.components.check_logger``,
    ``check_buffer``)."""
    for entry in c.logger.extra:
        try:
            check_logger(entry)
        except ValueError as exc:
            reason = str(exc)
            joint = " is not allowed; " if reason.startswith("expected") else " "
            raise ConfigError(f"logger.extra=[{entry}]{joint}{reason}") from None
    if len(set(c.logger.extra)) != len(c.logger.extra):
        raise ConfigError(f"logger.extra=[{','.join(c.logger.extra)}] is not allowed; expected each logger once")
    b = c.buffer
    try:
        check_buffer(b.kind, b.alpha, b.beta)
    except ValueError as exc:
        key, _, reason = str(exc).partition(": ")
        raise ConfigError(f"buffer.{key}={getattr(b, key)!r} is not allowed; {reason.split('; got ')[0]}") from None
    if b.kind != "uniform" and c.algo.boundary != "none":
        raise ConfigError(f"algo.boundary={c.algo.boundary} needs buffer.kind=uniform (the released buffer is "
                          f"uniform; its boundary pairs carry no priority); got buffer.kind={b.kind}")


#: The largest lockstep group: K members are K run dirs, K pybullet worlds (and K evaluation
#: worlds) in one process; a group of more gains nothing on the core it runs on (docs/TRAINING.md).
LOCKSTEP_MAX = 64


def _check_lockstep(lockstep, seed, run_dir) -> None:
    """``lockstep=K``: the K seeds ``seed..seed+K-1``, each in its own run directory."""
    if not _is_int(lockstep) or not 1 <= lockstep <= LOCKSTEP_MAX:
        raise ConfigError(f"lockstep={lockstep!r} is not allowed; expected an integer in 1..{LOCKSTEP_MAX} "
                          "(1: a single run)")
    if lockstep > 1 and seed is None:
        raise ConfigError(f"lockstep={lockstep} needs seed=N: the group trains the seeds N..N+{lockstep - 1}")
    if lockstep > 1 and seed + lockstep > 2**31:
        raise ConfigError(f"lockstep={lockstep} with seed={seed} reaches seed {seed + lockstep - 1}; expected "
                          f"seed + lockstep <= {2**31}")
    if lockstep > 1 and run_dir is not None:
        raise ConfigError(f"lockstep={lockstep} writes one run directory per seed under out_dir; expected "
                          f"run_dir=null (got run_dir={run_dir})")


def check_gym_env(gym_id: str) -> None:
    """Your own env (``env=gym``): it makes, acts in ``Discrete(n)`` and observes a flat float32
    ``Box``, the two spaces the Q-network is shaped from."""
    try:
        env = gym.make(gym_id)
    except Exception as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"env.gym_id={gym_id!r} does not make an env ({first}); expected a registered "
                          "gymnasium id, e.g. my_pkg:MyEnv-v0 (gymnasium imports my_pkg)") from None
    actions, observations = env.action_space, env.observation_space
    env.close()
    if not isinstance(actions, gym.spaces.Discrete):
        raise ConfigError(f"env.gym_id={gym_id!r} has action space {actions}; expected Discrete(n)")
    if not (isinstance(observations, gym.spaces.Box) and observations.dtype == np.float32
            and len(observations.shape) == 1):
        raise ConfigError(f"env.gym_id={gym_id!r} has observation space {observations}; expected a "
                          "one-dimensional float32 Box")


#: The config keys whose value can name a Python module that using the value imports (so runs
#: its code): a logger factory (``module:function``), a gymnasium id (``module:Env-v0``),
#: Hydra's callbacks (their ``_target_``). Their value is used only when the key is set on the
#: command line of the run; a config file (a received run's config.yaml, a sweep or circuit file,
#: a config directory of one's own) cannot set it alone.
CODE_KEYS = ("logger.extra", "env.gym_id", "hydra.callbacks")


def code_named(cfg, hydra_cfg=None) -> list[tuple[str, str]]:
    """``(key, value)`` of each value in ``cfg`` (and Hydra's config) that names a module."""
    found = [("logger.extra", e) for e in (OmegaConf.select(cfg, "logger.extra", default=None,
                                                            throw_on_missing=False) or [])
             if isinstance(e, str) and ":" in e]
    gym_id = OmegaConf.select(cfg, "env.gym_id", default=None, throw_on_missing=False)
    if isinstance(gym_id, str) and ":" in gym_id:
        found.append(("env.gym_id", gym_id))
    callbacks = hydra_cfg.get("callbacks") if hydra_cfg is not None else None
    for name in callbacks or {}:
        found.append(("hydra.callbacks", str(OmegaConf.select(callbacks, f"{name}._target_", default=name))))
    return found


def check_code_on_command_line(cfg, overrides: list[str], hydra_cfg=None) -> None:
    """Refuse, in one line, a value that names a module (:data:`CODE_KEYS`) unless its key is
    set on the command line: what a config file says is data, never code to import."""
    said = {o.lstrip("+~").split("=", 1)[0] for o in overrides}
    for key, value in code_named(cfg, hydra_cfg):
        if key not in said and not any(s.startswith(f"{key}.") for s in said):
            module = value.split(":", 1)[0].rsplit(".", 1)[0] if key == "hydra.callbacks" else value.split(":", 1)[0]
            raise ConfigError(f"{key} names {value!r}, which would import {module} and run its code, and only a "
                              f"config file says so; expected {key} on the command line of this run to allow it "
                              f"(e.g. '{key}=...' with that value): a config file never imports a module")


def check_words(argv: list[str]) -> None:
    """A word that is no flag and no ``key=value`` is most often a value with a space that the
    shell split (``out_dir=/tmp/my runs``): say how to quote it."""
    for i, arg in enumerate(argv):
        if "=" in arg or arg.startswith("-") or (i and argv[i - 1] in FLAGS_WITH_VALUE):
            continue
        before = argv[i - 1] if i and "=" in argv[i - 1] else None
        hint = (f"a value with spaces needs quotes: '{before} {arg}'" if before
                else "expected key=value, e.g. arch=pqc1 layers=36 env=5x5")
        raise ConfigError(f"{arg!r} is not key=value; {hint}")


def circuit_file_error(overrides: list[str], dirs: list[Path]) -> str | None:
    """When composing failed on a circuit file: its own error, naming the file, line and key."""
    names = [o.split("=", 1)[1] for o in overrides if o.lstrip("+").startswith("circuit=")]
    for name in names:
        for d in dirs:
            path = d / "circuit" / f"{name}.yaml"
            if path.is_file():
                try:
                    read_circuit_file(path)
                except ValueError as exc:
                    return str(exc)
    return None


def with_sweeper_params(params, overrides: list[str]) -> list[str]:
    """The overrides Hydra's basic sweeper sweeps: a config's ``hydra.sweeper.params`` (``key:
    values``), then the command line's, one per key, a later one replacing an earlier one in its
    place (as ``BasicSweeper.split_arguments`` does)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    merged: dict[str, str] = {}
    for text in [f"{k}={v}" for k, v in (params or {}).items()] + list(overrides):
        (override,) = parser.parse_overrides([text])
        merged[override.get_key_element()] = text
    return list(merged.values())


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
    if "Could not override 'hydra.launcher." in text:  # joblib's keys need the joblib launcher
        given = next((o for o in overrides if o.startswith("hydra.launcher.")), "hydra.launcher...")
        return (f"{given} is a key of a sweep launcher, and this command has none; add "
                f"hydra/launcher=local (joblib, -m runs) or hydra/launcher=slurm, e.g. "
                f"-m hydra/launcher=local {given}")
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip() and not ln.startswith(" ")]
    if len(lines) > 1 and lines[0].startswith("Error merging override "):
        return f"{lines[0].removeprefix('Error merging override ')} is not allowed: {lines[1]}"
    return lines[0] if lines else type(exc).__name__
