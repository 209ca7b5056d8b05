"""Read run directories into tidy DataFrames.

A sweep root holds run directories at any depth (see ``docs/ANALYSIS.md`` for the layout the
training code writes). A run directory is one that holds ``meta.json``, ``summary.json`` or
``config.yaml``; hidden directories (``.hydra``, ``.submitit``, ...) are never searched, and the
search does not descend into a run directory once found.

:func:`load_sweep` returns a :class:`SweepData` with

* ``runs``: one row per usable run (columns in :data:`RUN_COLUMNS`),
* ``evals``: one row per (run, evaluation step) (columns in :data:`EVAL_COLUMNS`),
* ``skipped``: one row per run directory left out, with the reason.

A run is *complete* when it has a parseable ``summary.json``; a run with scalars but no summary is
*incomplete* (still running, crashed or killed); one whose JSON/YAML files do not parse, or hold
a field of the wrong type, is *broken*. By default only complete runs are kept (the statistics need ``summary.json``);
``include_incomplete=True`` keeps incomplete runs too (their step statistics are NaN, their eval
curves are kept), with a ``status`` column telling them apart.

Example::

    >>> data = load_sweep("runs/")            # doctest: +SKIP
    >>> print(data.describe())                # doctest: +SKIP
    48 runs loaded from runs/ (2 skipped: 1 incomplete, 1 broken)
"""
from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from qdrl_torchrl.envs.worlds import WORLDS
from qdrl_torchrl.models.circuits import circuit_names
from qdrl_torchrl.resources import CONF_DIR
from qdrl_torchrl.training.scalars import read_scalars

__all__ = [
    "notebook_sweep_root",
    "RUN_COLUMNS",
    "EVAL_COLUMNS",
    "SweepData",
    "find_run_dirs",
    "parse_run_name",
    "size_label",
    "read_scalar_csv",
    "read_run_scalars",
    "load_run",
    "load_sweep",
]

RUN_MARKERS = ("meta.json", "summary.json", "config.yaml")


def arch_label(arch: str) -> str:
    """The paper's name of an architecture: ``nn`` -> ``NN``, ``pqc1`` -> ``PQC-1``,
    ``pqc1_released`` -> ``PQC-1 (released)``, ``hea`` -> ``HEA``."""
    match = re.fullmatch(r"([A-Za-z]+)(\d+)(?:_(\w+))?", str(arch))
    if match is None:
        return str(arch).upper()
    name, number, variant = match.groups()
    label = f"{name.upper()}-{number}"
    return f"{label} ({variant.replace('_', ' ')})" if variant else label


#: The architectures a run's summary can name, in display order: the NN, the registered circuits
#: (the paper's first), then circuits defined only by a ``conf/circuit`` file; and their labels.
ARCH_ORDER = list(dict.fromkeys(
    ["nn", *circuit_names(), *sorted(p.stem for p in (CONF_DIR / "circuit").glob("*.yaml"))]))
ARCH_LABELS = {a: arch_label(a) for a in ARCH_ORDER}
#: The Turtlebot worlds in their registry's order; other envs (the appendix baselines) sort after.
ENV_ORDER = list(WORLDS)


def env_rank(env: str) -> tuple[int, str]:
    """Sort key of an env: the worlds in :data:`ENV_ORDER`, then the others by name."""
    return (ENV_ORDER.index(env), "") if env in ENV_ORDER else (len(ENV_ORDER), str(env))


#: Worlds with one goal and nothing moving: deterministic, judged by training steps (Tables res3-res5).
STATIC_ENVS = [name for name, w in WORLDS.items() if w.deterministic]

#: Columns of :attr:`SweepData.runs` (one row per run).
RUN_COLUMNS = [
    "run_id",  # path of the run directory relative to the sweep root (unique key)
    "run_dir",  # absolute path
    "run_name",  # directory name, e.g. "3x3-pqc1-L36-seed7"
    "status",  # "complete" | "incomplete"
    "env", "arch", "arch_label", "size", "size_label", "layers", "units", "params", "seed",
    "solved",  # bool (NaN/None if incomplete)
    "steps_to_solve",  # summary value: first solving eval, max_iterations if never; NaN dynamic
    "steps",  # training steps in the paper's convention: steps_to_solve, unsolved = max_iterations
    "best_eval_reward", "best_eval_iteration", "best_eval_goals", "final_eval_reward",
    "iterations", "max_iterations", "wall_time_s",
    "s_per_1k",  # wall-clock seconds per 1,000 training iterations (whole run, evals included)
    "train_s_per_1k",  # (time/env_s + time/learn_s) per 1,000 iterations (NaN if not logged)
    "eval_s_per_1k",  # time/eval_s per 1,000 iterations (NaN if not logged)
    "cpu_s_per_1k",  # the process's CPU seconds (summary, else time/cpu_s) per 1,000 iterations
    "solved_threshold", "eval_every", "eval_episodes", "eval_mode",
    "n_evals",  # evaluation points logged
    "python_version", "torch_version", "torchrl_version", "started",
    "git_commit",  # the commit the run started on (meta.json code.git_commit)
    "git_commits",  # tuple of the distinct commits it ran on: the start's, then each resume's
]

#: Columns of :attr:`SweepData.evals` (one row per run and evaluation step).
EVAL_COLUMNS = [
    "run_id", "env", "arch", "arch_label", "size_label", "params", "seed", "status",
    "step",  # training iteration of the evaluation
    "reward_mean", "reward_std", "goals", "episode_length_mean",
    "wall_s",  # time/wall_s at that iteration, linearly interpolated (NaN outside its logged range)
]

_EVAL_SCALARS = {
    "reward_mean": "eval/reward_mean",
    "reward_std": "eval/reward_std",
    "goals": "eval/goals",
    "episode_length_mean": "eval/episode_length_mean",
}

_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_RUN_NAME = re.compile(r"^(?P<env>[^-]+)-(?P<arch>[A-Za-z0-9_]+)-(?P<size>.+)-seed(?P<seed>-?\d+)$")


@dataclass
class SweepData:
    """What :func:`load_sweep` found under one sweep root."""

    root: Path
    runs: pd.DataFrame
    evals: pd.DataFrame
    skipped: pd.DataFrame = field(
        default_factory=lambda: pd.DataFrame(columns=["run_id", "run_dir", "status", "reason"])
    )

    @property
    def n_skipped(self) -> int:
        return len(self.skipped)

    def describe(self) -> str:
        """One line: how many runs were loaded and how many skipped, by reason."""
        msg = f"{len(self.runs)} runs loaded from {self.root}"
        if self.n_skipped:
            counts = self.skipped["status"].value_counts()
            parts = ", ".join(f"{n} {s}" for s, n in counts.items())
            msg += f" ({self.n_skipped} skipped: {parts})"
        else:
            msg += " (0 skipped)"
        mixed = int((self.runs["git_commits"].map(len) > 1).sum()) if "git_commits" in self.runs else 0
        if mixed:  # not wrong (code may change without changing results), but worth knowing
            msg += f"; {mixed} resumed on another commit than they started on (column git_commits)"
        return msg


# ----------------------------------------------------------------------------- discovery


def notebook_sweep_root(default: str = "runs/") -> Path:
    """The sweep root of the analysis notebooks: ``$QDRL_SWEEP_ROOT`` (else ``default``).  The
    notebooks run in ``analysis/``, so a relative root that is not found there but is found one
    level up means the repository root's."""
    root = Path(os.environ.get("QDRL_SWEEP_ROOT", default))
    if not root.is_absolute() and not root.is_dir() and (Path("..") / root).is_dir():
        root = Path("..") / root
    return root


def find_run_dirs(root: str | Path) -> list[Path]:
    """All run directories below ``root`` (``root`` itself included), sorted.

    A run directory holds one of ``meta.json``, ``summary.json``, ``config.yaml``. Hidden
    directories (``.hydra``, ``.submitit``, ...) are skipped, and run directories are not searched
    further (their ``scalars/`` or checkpoints are not runs).
    """
    root = Path(root)
    if not root.is_dir():
        return []
    found: list[Path] = []
    stack = [root]
    while stack:
        d = stack.pop()
        try:
            names = {p.name for p in d.iterdir()}
        except OSError:
            continue
        if any(m in names for m in RUN_MARKERS):
            found.append(d)
            continue
        for name in names:
            if name.startswith(".") or name.startswith("_"):
                continue
            p = d / name
            if p.is_dir() and not p.is_symlink():
                stack.append(p)
    return sorted(found)


def parse_run_name(name: str) -> dict[str, Any]:
    """Split ``<env>-<arch>-<size>-seed<seed>``; returns {} when the name does not match.

    >>> parse_run_name("5x5-nn-256x128-seed0")
    {'env': '5x5', 'arch': 'nn', 'size': '256x128', 'seed': 0}
    """
    m = _RUN_NAME.match(name)
    if not m:
        return {}
    d: dict[str, Any] = m.groupdict()
    d["seed"] = int(d["seed"])
    return d


def size_label(arch: str | None, layers: Any = None, units: Any = None, size: str | None = None) -> str:
    """The paper's label of a configuration: NN ``"(16;8)"``, PQC ``"L=36"``.

    Falls back on the ``size`` token of the run name (``"16x8"``, ``"L36"``).

    >>> size_label("nn", units=[16, 8]), size_label("pqc1", layers=36), size_label("pqc3", size="L24")
    ('(16;8)', 'L=36', 'L=24')
    """
    if units is not None and not _isnan(units):
        u = list(units)
        return "(" + ";".join(str(int(x)) for x in u) + ")"
    if layers is not None and not _isnan(layers):
        return f"L={int(layers)}"
    if size:
        m = re.fullmatch(r"[Ll]=?(\d+)", size)
        if m:
            return f"L={int(m.group(1))}"
        m = re.fullmatch(r"(\d+)(?:x(\d+))+", size)
        if m:
            return "(" + ";".join(size.split("x")) + ")"
        return size
    return "?"


def _isnan(x: Any) -> bool:
    return isinstance(x, float) and math.isnan(x)


# ----------------------------------------------------------------------------- scalars


def read_scalar_csv(path: str | Path) -> pd.Series:
    """One TorchRL CSVLogger file as a float Series by step (:func:`~qdrl_torchrl.training.scalars.read_scalars`).

    Duplicate steps (a resumed run) keep their last occurrence; the result is sorted by step.
    A cut-short last line or a malformed line is dropped with a warning.
    """
    path = Path(path)
    df = read_scalars(path)
    s = pd.Series(df["value"].to_numpy(), index=pd.Index(df["step"].to_numpy(), name="step"), name=path.stem)
    if s.index.is_monotonic_increasing and s.index.is_unique:  # the usual case: nothing to sort out
        return s
    return s[~s.index.duplicated(keep="last")].sort_index()


def read_run_scalars(run_dir: str | Path) -> dict[str, pd.Series]:
    """All scalars of a run: ``{"eval/reward_mean": Series, ...}`` (names relative to ``scalars/``)."""
    base = Path(run_dir) / "scalars"
    out: dict[str, pd.Series] = {}
    if not base.is_dir():
        return out
    for p in sorted(base.rglob("*.csv")):
        name = p.relative_to(base).with_suffix("").as_posix()
        out[name] = read_scalar_csv(p)
    return out


# ----------------------------------------------------------------------------- one run


class _Broken(Exception):
    pass


def _read_json(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise _Broken(f"{path.name} does not parse: {e}") from e
    if not isinstance(d, dict):
        raise _Broken(f"{path.name}: expected a JSON object; got {type(d).__name__}")
    return d


def _read_yaml(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        d = yaml.load(path.read_text(), Loader=_YAML_LOADER)
    except (OSError, yaml.YAMLError) as e:
        raise _Broken(f"{path.name} does not parse: {e}") from e
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise _Broken(f"{path.name}: expected a mapping; got {type(d).__name__}")
    return d


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


_TYPES = {  # name -> (test, what is expected); None is always allowed (the field is optional)
    "str": (lambda x: isinstance(x, str), "a string"),
    "int": (_is_int, "an integer"),
    "number": (_is_number, "a number"),
    "bool": (lambda x: isinstance(x, bool), "true or false"),
    "units": (lambda x: isinstance(x, list) and bool(x) and all(_is_int(u) for u in x), "a list of integers"),
    "dict": (lambda x: isinstance(x, dict), "a mapping"),
    "dicts": (lambda x: isinstance(x, list) and all(isinstance(d, dict) for d in x), "a list of mappings"),
}
# The fields the loader reads, with the type each must have when present.
_SUMMARY_TYPES = {
    "arch": "str", "env": "str", "size": "str", "layers": "int", "units": "units", "seed": "int",
    "params": "int", "solved": "bool", "steps_to_solve": "number", "best_eval_reward": "number",
    "best_eval_iteration": "number", "best_eval_goals": "number", "final_eval_reward": "number",
    "iterations": "number", "max_iterations": "int", "wall_time_s": "number", "cpu_time_s": "number",
    "phase_s": "dict",
    "eval_mode": "str",
}
_CONFIG_TYPES = {
    "arch.name": "str", "env.name": "str", "layers": "int", "units": "units", "seed": "int",
    "max_iterations": "int", "env.max_iterations": "int", "env.solved_threshold": "number",
    "env.eval_every": "int", "env.eval_episodes": "int", "eval.every": "int", "eval.episodes": "int",
}
_META_TYPES = {"seed": "int", "params": "int", "versions": "dict", "eval_mode": "str", "started": "str",
               "code": "dict", "resumes": "dicts"}


def _check_types(d: dict | None, types: dict[str, str], filename: str) -> None:
    """Raise :class:`_Broken` naming the first field of ``d`` whose value has the wrong type."""
    for key, kind in types.items():
        value = _get(d, key)
        test, expected = _TYPES[kind]
        if value is not None and not test(value):
            raise _Broken(f"{filename}: {key} = {value!r}; expected {expected}")


def _get(d: dict | None, dotted: str, default: Any = None) -> Any:
    cur: Any = d
    for k in dotted.split("."):
        if not isinstance(cur, dict) or k not in cur:
            return default
        cur = cur[k]
    return cur


def _first(*vals: Any) -> Any:
    for v in vals:
        if v is not None and not _isnan(v):
            return v
    return None


def _num(x: Any) -> float:
    try:
        return float(x) if x is not None else math.nan
    except (TypeError, ValueError):
        return math.nan


def _last(s: pd.Series | None) -> tuple[float, float]:
    """(step, value) of a scalar's last point, NaNs if empty."""
    if s is None or s.empty:
        return math.nan, math.nan
    return float(s.index[-1]), float(s.iloc[-1])


def load_run(run_dir: str | Path, root: str | Path | None = None) -> tuple[dict, pd.DataFrame]:
    """Read one run directory: (run row as a dict with :data:`RUN_COLUMNS`, evals DataFrame).

    Raises ``ValueError`` with the reason when the directory is broken (an unparseable
    ``summary.json``/``meta.json``/``config.yaml``, or a field in them of the wrong type, such as
    ``"units": 5`` or ``"solved": "yes"``) or holds nothing usable.
    """
    run_dir = Path(run_dir)
    root = Path(root) if root is not None else run_dir.parent
    try:
        summary = _read_json(run_dir / "summary.json")
        meta = _read_json(run_dir / "meta.json")
        cfg = _read_yaml(run_dir / "config.yaml")
        _check_types(summary, _SUMMARY_TYPES, "summary.json")
        _check_types(meta, _META_TYPES, "meta.json")
        _check_types(cfg, _CONFIG_TYPES, "config.yaml")
    except _Broken as e:
        raise ValueError(str(e)) from None
    sc_dir = run_dir / "scalars"
    scalars = {n: read_scalar_csv(sc_dir / f"{n}.csv") for n in (*_EVAL_SCALARS.values(), "time/wall_s")
               if (sc_dir / f"{n}.csv").is_file()}
    if summary is None and not scalars:
        raise ValueError("no summary.json and no scalars (run never started logging)")

    name = run_dir.name
    parsed = parse_run_name(name)
    s = summary or {}
    arch = _first(s.get("arch"), _get(cfg, "arch.name"), parsed.get("arch"))
    env = _first(s.get("env"), _get(cfg, "env.name"), parsed.get("env"))
    layers = _first(s.get("layers"), _get(cfg, "layers"))
    units = _first(s.get("units"), _get(cfg, "units"))
    size = _first(s.get("size"), parsed.get("size"))
    seed = _first(s.get("seed"), _get(meta, "seed"), _get(cfg, "seed"), parsed.get("seed"))
    max_it = _first(s.get("max_iterations"), _get(cfg, "max_iterations"), _get(cfg, "env.max_iterations"))
    threshold = _get(cfg, "env.solved_threshold")
    complete = summary is not None
    status = "complete" if complete else "incomplete"

    wall = scalars.get("time/wall_s")
    last_step, last_wall = _last(wall)
    iterations = _num(s.get("iterations")) if complete else last_step
    wall_time = _num(s.get("wall_time_s")) if complete else last_wall
    if math.isnan(iterations):
        iterations = _last(scalars.get("eval/reward_mean"))[0]

    def per_1k(total: float) -> float:
        return total / iterations * 1000.0 if iterations and iterations > 0 and not math.isnan(total) else math.nan

    env_s, learn_s, eval_s = (_last_value(sc_dir / f"time/{n}_s.csv") for n in ("env", "learn", "eval"))
    cpu_time = _num(s.get("cpu_time_s")) if complete else math.nan
    if math.isnan(cpu_time):  # an incomplete run, or a complete one from before time/cpu_s
        cpu_time = _last_value(sc_dir / "time/cpu_s.csv")
    phase = s.get("phase_s") if isinstance(s.get("phase_s"), dict) else {}
    if phase:  # the summary's final per-phase seconds, when it has them, beat the last logged ones
        env_s, learn_s, eval_s = (_num(phase.get(n, v)) for n, v in
                                  (("env", env_s), ("learn", learn_s), ("eval", eval_s)))

    solved = s.get("solved") if complete else None
    steps_to_solve = _num(s.get("steps_to_solve")) if complete else math.nan
    # The paper's "training steps": the solving iteration, max_iterations for a run that never
    # solved. NaN for worlds without a threshold (dynamic) and for incomplete runs.
    has_threshold = threshold is not None or env in STATIC_ENVS
    steps = steps_to_solve if has_threshold else math.nan
    if complete and solved is False and has_threshold:
        steps = _num(max_it)

    evals = _evals_frame(scalars, wall)
    versions = _get(meta, "versions", {}) or {}
    row = {
        "run_id": run_dir.relative_to(root).as_posix() if run_dir != root else run_dir.name,
        "run_dir": str(run_dir.resolve()),
        "run_name": name,
        "status": status,
        "env": env,
        "arch": arch,
        "arch_label": arch_label(arch),
        "size": size,
        "size_label": size_label(arch, layers, units, size),
        "layers": _num(layers),
        "units": tuple(int(u) for u in units) if units is not None else None,
        "params": _num(_first(s.get("params"), _get(meta, "params"))),  # meta: runs still going
        "seed": seed if seed is None else int(seed),
        "solved": solved,
        "steps_to_solve": steps_to_solve,
        "steps": steps,
        "best_eval_reward": _num(s.get("best_eval_reward")),
        "best_eval_iteration": _num(s.get("best_eval_iteration")),
        "best_eval_goals": _num(s.get("best_eval_goals")),
        "final_eval_reward": _num(s.get("final_eval_reward")),
        "iterations": iterations,
        "max_iterations": _num(max_it),
        "wall_time_s": wall_time,
        "s_per_1k": per_1k(wall_time),
        "cpu_s_per_1k": per_1k(cpu_time),
        "train_s_per_1k": per_1k(env_s + learn_s),
        "eval_s_per_1k": per_1k(eval_s),
        "solved_threshold": _num(threshold),
        "eval_every": _num(_first(_get(cfg, "eval.every"), _get(cfg, "env.eval_every"))),
        "eval_episodes": _num(_first(_get(cfg, "eval.episodes"), _get(cfg, "env.eval_episodes"))),
        "eval_mode": _first(_get(meta, "eval_mode"), s.get("eval_mode")),
        "n_evals": len(evals),
        "python_version": versions.get("python"),
        "torch_version": versions.get("torch"),
        "torchrl_version": versions.get("torchrl"),
        "started": _get(meta, "started"),
        "git_commit": _get(meta, "code.git_commit"),
        "git_commits": _commits_run(meta),
    }
    for c in reversed(["run_id", "env", "arch", "arch_label", "size_label", "params", "seed", "status"]):
        evals.insert(0, c, row[c])
    return row, evals[EVAL_COLUMNS]


def _commits_run(meta: dict | None) -> tuple:
    """The distinct git commits a run ran on, in order: its start's, then each resume's."""
    codes = [_get(meta, "code")] + [r.get("code") for r in (_get(meta, "resumes") or [])]
    commits = [c.get("git_commit") for c in codes if isinstance(c, dict) and c.get("git_commit")]
    return tuple(dict.fromkeys(commits))


def _last_value(path: Path) -> float:
    """Value of a scalar's last logged point; NaN if the file is missing or empty."""
    df = read_scalars(path)
    return float(df["value"].iloc[-1]) if len(df) else math.nan


def _evals_frame(scalars: dict[str, pd.Series], wall: pd.Series | None) -> pd.DataFrame:
    cols = {}
    for col, name in _EVAL_SCALARS.items():
        if name in scalars:
            cols[col] = scalars[name]
    if "reward_mean" in cols:
        steps = cols["reward_mean"].index
    elif cols:
        steps = pd.Index(sorted(set().union(*[c.index for c in cols.values()])))
    else:
        steps = pd.Index([], dtype=np.int64)
    df = pd.DataFrame({"step": np.asarray(steps, dtype=np.int64)})
    for col in _EVAL_SCALARS:
        s = cols.get(col)
        df[col] = s.reindex(steps).to_numpy(float) if s is not None else np.nan
    # time/wall_s is logged on its own schedule: interpolate it linearly at the eval steps
    # (NaN outside the logged range).
    if wall is not None and len(wall):
        x = np.asarray(steps, dtype=float)
        w = np.interp(x, wall.index.to_numpy(float), wall.to_numpy(float))
        w[(x < wall.index[0]) | (x > wall.index[-1])] = np.nan
        df["wall_s"] = w
    else:
        df["wall_s"] = np.nan
    return df


# ----------------------------------------------------------------------------- sweep


def load_sweep(root: str | Path, include_incomplete: bool = False) -> SweepData:
    """Load every run directory below ``root``.

    Never raises for bad runs: a broken run (unparseable JSON/YAML, nothing logged) or, unless
    ``include_incomplete``, a run without ``summary.json`` goes to ``skipped`` with its reason.
    Raises ``FileNotFoundError`` only when ``root`` is not a directory.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"sweep root {root} is not a directory")
    rows, evals, skipped = [], [], []
    for d in find_run_dirs(root):
        rid = d.relative_to(root).as_posix() if d != root else d.name
        try:
            row, ev = load_run(d, root)
        except ValueError as e:
            skipped.append({"run_id": rid, "run_dir": str(d), "status": "broken", "reason": str(e)})
            continue
        if row["status"] != "complete" and not include_incomplete:
            skipped.append({"run_id": rid, "run_dir": str(d), "status": "incomplete",
                            "reason": f"no summary.json ({row['n_evals']} evaluations logged)"})
            continue
        rows.append(row)
        evals.append(ev)
    runs = pd.DataFrame(rows, columns=RUN_COLUMNS)
    if len(runs):
        runs = _order(runs).reset_index(drop=True)
    ev = pd.concat(evals, ignore_index=True) if evals else pd.DataFrame(columns=EVAL_COLUMNS)
    sk = pd.DataFrame(skipped, columns=["run_id", "run_dir", "status", "reason"])
    return SweepData(root=root, runs=runs, evals=ev, skipped=sk)


def _order(runs: pd.DataFrame) -> pd.DataFrame:
    """Sort by world, arch, parameter count (NN) / L (PQC), seed."""
    env_key = runs["env"].map(env_rank)
    arch_key = runs["arch"].map(lambda a: ARCH_ORDER.index(a) if a in ARCH_ORDER else len(ARCH_ORDER))
    size_key = runs["layers"].where(runs["arch"] != "nn", runs["params"]).fillna(-1)
    key = pd.DataFrame({"e": env_key, "a": arch_key, "s": size_key, "seed": runs["seed"].fillna(-1)})
    return runs.loc[key.sort_values(["e", "a", "s", "seed"], kind="stable").index]
