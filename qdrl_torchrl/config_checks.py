"""Checks of the user's input, run before anything is built or written.

Every check raises ``ConfigError`` with one line naming the key, the bad value and what is
allowed; the entry points print it and exit with status 2.
"""

from __future__ import annotations

from pathlib import Path

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
ARCHES = ("nn", "pqc1", "pqc3")
BACKENDS = ("fast", "pennylane")
LOSSES = ("huber", "l2")
MAX_LAYERS = 200
# Config groups of our own; Hydra's (hydra/launcher, ...) are checked by Hydra.
USER_GROUPS = ("arch", "env", "model", "sweep", "experiment")


class ConfigError(ValueError):
    """Bad user input (config value or command-line override)."""


def group_options(group: str, conf_dir: Path = CONF_DIR) -> list[str]:
    """The names a config group accepts (its yaml files)."""
    return sorted(p.stem for p in (conf_dir / group).glob("*.yaml"))


def check_overrides(overrides: list[str], conf_dir: Path = CONF_DIR) -> None:
    """Reject malformed overrides and unknown config-group choices before Hydra sees them."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import OverrideParseException

    parser = OverridesParser.create()
    for text in overrides:
        try:
            (override,) = parser.parse_overrides([text])
        except OverrideParseException as exc:
            first = str(exc).strip().splitlines()[0]
            raise ConfigError(f"malformed override {text!r}: {first}; expected key=value, "
                              "e.g. arch=pqc1 layers=36 env=5x5") from None
        key = override.key_or_group
        if key not in USER_GROUPS or override.is_delete():
            continue
        allowed = group_options(key, conf_dir)
        if override.is_sweep_override():
            values = list(override.sweep_string_iterator())
        else:
            values = [str(override.value())]
        for value in values:
            if value not in allowed:
                raise ConfigError(f"unknown {key} {value!r}; expected one of {', '.join(allowed)}")


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_config(cfg) -> None:
    """Validate a composed config (an OmegaConf object or nested dict)."""
    arch, env = cfg["arch"]["name"], cfg["env"]
    layers, units = cfg["layers"], cfg["units"]
    if arch not in ARCHES:
        raise ConfigError(f"unknown arch {arch!r}; expected one of {', '.join(ARCHES)}")
    if arch == "nn":
        if layers is not None:
            raise ConfigError(f"layers={layers} is for the PQCs; arch=nn is sized by "
                              "units=[u1,u2] (e.g. units=[64,32])")
        units = list(units) if units is not None else None
        if units is None or len(units) != 2 or not all(_is_int(u) and u >= 1 for u in units):
            raise ConfigError(f"units={units} is not allowed; expected two positive integers, "
                              "e.g. units=[256,128]")
    else:
        if units is not None:
            raise ConfigError(f"units={list(units)} is for arch=nn; arch={arch} is sized by layers=L")
        if not _is_int(layers) or not 1 <= layers <= MAX_LAYERS:
            raise ConfigError(f"layers={layers} is out of range; expected an integer in 1..{MAX_LAYERS}")
        n_qubits, n_features = env["n_qubits"], env["n_features"]
        if arch == "pqc1" and n_qubits != n_features:
            raise ConfigError(f"env.n_qubits={n_qubits} does not fit arch=pqc1 on env={env['name']}: "
                              f"PQC-1 encodes one feature per qubit; expected env.n_qubits={n_features}")
        if not _is_int(n_qubits) or n_qubits < env["n_actions"]:
            raise ConfigError(f"env.n_qubits={n_qubits} is not allowed; expected an integer >= "
                              f"{env['n_actions']} (one measured qubit per action)")
    backend = cfg["arch"]["backend"]
    if backend not in BACKENDS:
        raise ConfigError(f"arch.backend={backend!r} is not allowed; expected one of {', '.join(BACKENDS)}")
    if cfg["loss"] not in LOSSES:
        raise ConfigError(f"loss={cfg['loss']!r} is not allowed; expected one of {', '.join(LOSSES)}")
    seed = cfg["seed"]
    if seed is not None and (not _is_int(seed) or not 0 <= seed < 2**31):
        raise ConfigError(f"seed={seed} is not allowed; expected null or an integer in 0..{2**31 - 1}")
    for key in ("max_iterations", "log_every", "checkpoint_every", "torch_threads"):
        if not _is_int(cfg[key]) or cfg[key] < 1:
            raise ConfigError(f"{key}={cfg[key]} is not allowed; expected a positive integer")
    if not _is_int(cfg["init_random_frames"]) or cfg["init_random_frames"] < env["batch_size"]:
        raise ConfigError(f"init_random_frames={cfg['init_random_frames']} is not allowed; expected an "
                          f"integer >= the batch size ({env['batch_size']})")
    if cfg["progress"] not in ("auto", True, False):
        raise ConfigError(f"progress={cfg['progress']!r} is not allowed; expected auto, true or false")
