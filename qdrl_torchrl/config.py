"""The typed schema of ``conf/`` and the one validation layer of the training entry point.

The schema (``Config`` and its sections) is registered in Hydra's ConfigStore as ``schema``, the
first entry of ``conf/config.yaml``'s defaults list, so Hydra checks key names and types while it
composes. ``check_overrides`` runs before Hydra (unknown keys and choices get one line naming the
close match) and ``to_config`` after it (allowed values and the rules between sections). Every
check raises ``ConfigError`` with one line naming the key, the bad value and what is allowed; the
entry points print it and exit with status 2. Allowed values come from the registries that define
them (archs from the model factory, losses from the DQN components, ...), never from a copy.
"""

from __future__ import annotations

import difflib
import functools
import typing
import dataclasses
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from qdrl_torchrl.models.circuits import CircuitFields
from qdrl_torchrl.resources import CONF_DIR

MAX_LAYERS = 200


class ConfigError(ValueError):
    """Bad user input (config value or command-line override)."""


@dataclass
class EnvConfig:
    """The world: which gymnasium env, how long an episode lasts, when it counts as solved."""

    name: str = MISSING
    kind: str = MISSING                       # how to build it: training.environments.ENV_KINDS
    gym_id: str = MISSING
    max_episode_steps: int = 200
    solved_threshold: Optional[float] = None  # null: no solve criterion, the full budget runs
    progress_margin: float = 0.1              # Turtlebot reward: metres of progress per +0.1


@dataclass
class ArchConfig:
    """The Q-function's kind (its size is the top-level ``layers`` or ``units``)."""

    name: str = MISSING                       # models.factory.arch_names()
    backend: str = "fast"                     # PQC simulator: models.pqc.BACKENDS
    readout: str = "single"                   # PQC readout: models.circuits.READOUT_PRESETS


@dataclass
class EpsilonConfig:
    """``eps = max(min, start * factor ** (iteration // every))``."""

    start: float = 1.0
    min: float = 0.1
    factor: float = 0.99
    every: int = 250


@dataclass
class LearningRates:
    """Adam learning rate per parameter group (NN weights; PQC input scaling, angles, output)."""

    nn: float = 1.0e-3
    input_scale: float = 1.0e-2
    theta: float = 1.0e-3
    output_scale: float = 1.0e-2


@dataclass
class AlgoConfig:
    """Double DQN."""

    eps: EpsilonConfig = field(default_factory=EpsilonConfig)
    buffer_size: int = 20_000
    batch_size: int = 64
    target_update_every: int = 100
    gamma: float = 0.99
    lr: LearningRates = field(default_factory=LearningRates)
    loss: str = "huber"                       # training.components.LOSS_FUNCTIONS


@dataclass
class EvalConfig:
    """Greedy evaluation: ``episodes`` episodes every ``every`` iterations (and at iteration 0)."""

    every: int = 100
    episodes: int = 10


@dataclass
class Config:
    """One training run (``conf/config.yaml``)."""

    arch: ArchConfig = field(default_factory=ArchConfig)
    circuit: Optional[CircuitFields] = None   # arch=pqc: the ansatz (conf/circuit/<name>.yaml)
    layers: Optional[int] = None              # PQC size
    units: Optional[List[int]] = None         # NN size (u1, u2)
    env: EnvConfig = field(default_factory=EnvConfig)
    algo: AlgoConfig = field(default_factory=AlgoConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    # The paper's size per arch for the chosen world (conf/paper/<env>.yaml), read by conf/arch/.
    paper_sizes: Dict[str, Any] = field(default_factory=dict)
    seed: Optional[int] = None
    torch_threads: Any = 1                    # N >= 1 | auto (training/threads.py)
    device: str = "cpu"
    max_iterations: int = 50_000
    init_random_frames: int = 5_000
    log_every: int = 100
    checkpoint_every: int = 1_000
    progress: Any = "auto"                    # auto | true | false
    out_dir: str = "runs"
    run_dir: Optional[str] = None


ConfigStore.instance().store(name="schema", node=Config)


# -- before composition: the command line ------------------------------------------------------

def group_options(group: str, conf_dir: Path = CONF_DIR) -> list[str]:
    """The names a config group accepts (its yaml files)."""
    return sorted(p.stem for p in (conf_dir / group).glob("*.yaml"))


def user_groups(conf_dir: Path = CONF_DIR) -> list[str]:
    """Our config groups (the folders of ``conf/``; Hydra's own are checked by Hydra)."""
    return sorted(p.name for p in conf_dir.iterdir() if p.is_dir() and p.name != "hydra")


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


def check_overrides(overrides: list[str], conf_dir: Path = CONF_DIR) -> None:
    """Reject malformed overrides, unknown keys and unknown config-group choices."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException, OverrideParseException

    parser = OverridesParser.create()
    groups = user_groups(conf_dir)
    for text in overrides:
        try:
            (override,) = parser.parse_overrides([text])
        except OverrideParseException as exc:
            first = str(exc).strip().splitlines()[0]
            raise ConfigError(f"malformed override {text!r}: {first}; expected key=value, "
                              "e.g. arch=pqc1 layers=36 env=5x5") from None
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
                raise ConfigError(f"unknown {key} {value!r}{hint}; expected one of {', '.join(allowed)}")


# -- after composition: values and the rules between sections ----------------------------------

@functools.cache
def registries() -> dict[str, tuple[str, ...]]:
    """Allowed values, from the modules that define them (imported on first use: torch)."""
    from qdrl_torchrl.models.circuits import READOUT_PRESETS
    from qdrl_torchrl.models.factory import arch_names
    from qdrl_torchrl.models.pqc import BACKENDS
    from qdrl_torchrl.training.components import LOSS_FUNCTIONS
    from qdrl_torchrl.training.environments import ENV_KINDS

    return {"arch.name": arch_names(), "arch.backend": tuple(BACKENDS), "arch.readout": tuple(READOUT_PRESETS),
            "algo.loss": tuple(LOSS_FUNCTIONS), "env.kind": tuple(ENV_KINDS)}


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _positive(key: str, value) -> None:
    if not _is_int(value) or value < 1:
        raise ConfigError(f"{key}={value} is not allowed; expected a positive integer")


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
    """The composed config as a checked ``Config`` (the loop's typed input)."""
    for key in _leaf_keys(cfg):
        check_key(key)
    try:
        config = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), cfg))
    except Exception as exc:  # OmegaConf's validation errors: keep their first line
        raise ConfigError(str(exc).strip().splitlines()[0]) from None
    check(config)
    return config


def load_run_config(path: Path) -> Config:
    """A run directory's ``config.yaml`` as a checked ``Config``."""
    return to_config(OmegaConf.load(path))


def check(c: Config) -> None:
    """Allowed values and the rules between sections (``ConfigError`` on the first violation)."""
    for key, allowed in registries().items():
        section, name = key.split(".")
        value = getattr(getattr(c, section), name)
        if value not in allowed:
            raise ConfigError(f"{key}={value!r} is not allowed; expected one of {', '.join(allowed)}")
    if c.arch.name == "nn":
        if c.layers is not None:
            raise ConfigError(f"layers={c.layers} is for the PQCs; arch=nn is sized by "
                              "units=[u1,u2] (e.g. units=[64,32])")
        if c.units is None or len(c.units) != 2 or not all(_is_int(u) and u >= 1 for u in c.units):
            raise ConfigError(f"units={c.units} is not allowed; expected two positive integers, "
                              "e.g. units=[256,128]")
    else:
        if c.units is not None:
            raise ConfigError(f"units={list(c.units)} is for arch=nn; arch={c.arch.name} is sized by layers=L")
        if not _is_int(c.layers) or not 1 <= c.layers <= MAX_LAYERS:
            raise ConfigError(f"layers={c.layers} is out of range; expected an integer in 1..{MAX_LAYERS}")
    if (c.arch.name == "pqc") != (c.circuit is not None):
        raise ConfigError(f"circuit={c.circuit.name if c.circuit else None} does not fit arch={c.arch.name}; "
                          "expected a circuit (circuit=<name> of conf/circuit/) exactly with arch=pqc")
    if c.circuit is not None:
        _check_circuit(c)
    if c.seed is not None and not 0 <= c.seed < 2**31:
        raise ConfigError(f"seed={c.seed} is not allowed; expected null or an integer in 0..{2**31 - 1}")
    for key in ("max_iterations", "log_every", "checkpoint_every"):
        _positive(key, getattr(c, key))
    if c.torch_threads != "auto" and (not _is_int(c.torch_threads) or c.torch_threads < 1):
        raise ConfigError(f"torch_threads={c.torch_threads!r} is not allowed; expected auto or a "
                          "positive integer")
    for key in ("every", "episodes"):
        _positive(f"eval.{key}", getattr(c.eval, key))
    for key in ("buffer_size", "batch_size", "target_update_every"):
        _positive(f"algo.{key}", getattr(c.algo, key))
    _positive("algo.eps.every", c.algo.eps.every)
    _positive("env.max_episode_steps", c.env.max_episode_steps)
    if c.init_random_frames < c.algo.batch_size:
        raise ConfigError(f"init_random_frames={c.init_random_frames} is not allowed; expected an "
                          f"integer >= the batch size ({c.algo.batch_size})")
    if c.progress not in ("auto", True, False):
        raise ConfigError(f"progress={c.progress!r} is not allowed; expected auto, true or false")
    if c.env.kind == "gym":
        check_gym_env(c.env.gym_id)


def check_gym_env(gym_id: str) -> None:
    """Your own env (``env=gym``): it makes, acts in ``Discrete(n)`` and observes a flat float32
    ``Box``, the two spaces the Q-network is shaped from."""
    import gymnasium as gym
    import numpy as np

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


def _check_circuit(c: Config) -> None:
    """The circuit's fields build a circuit of ``layers`` layers.  The world's feature and action
    counts are not known before its env is made, so this checks on a stand-in world as large as
    the fields need (names, axes, rules, gates); the network's builder checks the real sizes."""
    from qdrl_torchrl.models.circuits import circuit_from_config

    fields = dataclasses.asdict(c.circuit)
    gates = fields["entangler"] if not isinstance(fields["entangler"], str) else []
    table = fields["features"] if not isinstance(fields["features"], str) else None
    n_qubits = fields["n_qubits"] or max([3, len(table[0]) if table else 0]
                                         + [q + 1 for g in gates for q in g[1:] if _is_int(q)])
    flat = [f for layer in table for q in layer for f in q] if table else []
    n_features = max([n_qubits] + [f + 1 for f in flat if _is_int(f)])
    try:
        circuit_from_config(fields, n_qubits=n_qubits, n_layers=c.layers, n_features=n_features, n_actions=1)
    except (ValueError, TypeError, IndexError) as exc:
        raise ConfigError(f"circuit {c.circuit.name!r}: {exc}") from None
