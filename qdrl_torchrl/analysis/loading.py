"""Read run directories into tidy DataFrames.

A sweep root holds run directories at any depth (see ``docs/ANALYSIS.md`` for the layout the
training code writes). A run directory is one that holds ``meta.json``, ``summary.json`` or
``config.yaml``; hidden directories (``.hydra``, ``.submitit``, ...) are never searched, and the
search does not descend into a run directory once found.

:func:`load_sweep` returns a :class:`SweepData` with

* ``runs``: one row per usable run (columns in :data:`RUN_COLUMNS`),
* ``evals``: one row per (run, evaluation step) (columns in :data:`EVAL_COLUMNS`),
* ``skipped``: one row per run directory left out, with the reason.

Every file is read through :mod:`qdrl_torchrl.rundir` (typed ``Meta``, ``Summary`` and
``RunConfig``, the one CSV reader, old layouts migrated there). A run is *complete* when it has a
``summary.json``; a run with scalars but no summary is *incomplete* (still running, crashed or
killed); one whose files do not read (JSON/YAML that does not parse, a field of the wrong type, a
CSV with a step logged twice) is *broken*; a complete run whose summary contradicts its CSVs,
config or name (:func:`check_summary`) is *inconsistent*; a copy of a run already loaded (same
config and seed, or identical CSVs) is a *duplicate*: a run counts once. By default only complete
runs are kept (the statistics need ``summary.json``); ``include_incomplete=True`` keeps incomplete
runs too (their step statistics are NaN, their eval curves are kept), with a ``status`` column
telling them apart. Every run left out is in ``skipped`` with its status and reason.

Example::

    >>> data = load_sweep("runs/")            # doctest: +SKIP
    >>> print(data.describe())                # doctest: +SKIP
    48 runs loaded from runs/ (2 skipped: 1 incomplete, 1 broken)
"""
from __future__ import annotations

import hashlib
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from qdrl_torchrl.envs.worlds import WORLDS
from qdrl_torchrl.fidelity import tokens
from qdrl_torchrl.models.circuits import circuit_names
from qdrl_torchrl.models.factory import execution_variant
from qdrl_torchrl.resources import CONF_DIR
from qdrl_torchrl.rundir import Meta, RunConfig, RunDir, RunRecord, Summary, read_scalars

__all__ = [
    "notebook_sweep_root",
    "notebook_sweep_roots",
    "RUN_COLUMNS",
    "EVAL_COLUMNS",
    "SweepData",
    "find_run_dirs",
    "parse_run_name",
    "size_label",
    "read_scalar_csv",
    "read_run_scalars",
    "load_run_record",
    "load_sweep",
    "check_summary",
]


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
    "solved_threshold", "eval_every", "eval_episodes", "eval_mode", "batch_size",
    "shots", "gradient",  # config arch.shots (NaN: exact values) and arch.gradient ("exact" if unset)
    "noise",  # config arch.noise: depolarizing p after every gate (NaN: none)
    # a PQC run's circuit executions and shots as it counted them (summary.json "circuit"; NaN
    # for an NN and for runs from before the counters): see CIRCUIT_COUNTS
    "executions_act", "executions_eval", "executions_learn", "executions_learn_parameter_shift",
    "shots_total", "shots_total_parameter_shift",
    "counts_restarted",  # True: the logged counts fell at a resume, so the counted columns are NaN
    "lockstep",  # members of the run's lockstep group when it started (1: a single run)
    "n_evals",  # evaluation points logged
    "python_version", "torch_version", "torchrl_version", "started",
    "git_commit",  # the commit the run started on (meta.json code.git_commit)
    "git_commits",  # tuple of the distinct commits it ran on: the start's, then each resume's
]

#: The counts of summary.json's ``circuit`` (``models.shots.COUNT_KEYS``) kept as run columns.
CIRCUIT_COUNTS = ("executions_act", "executions_eval", "executions_learn", "executions_learn_parameter_shift",
                  "shots_total", "shots_total_parameter_shift")

#: Columns of :attr:`SweepData.evals` (one row per run and evaluation step).
EVAL_COLUMNS = [
    "run_id", "env", "arch", "arch_label", "size_label", "params", "seed", "status",
    "step",  # training iteration of the evaluation
    "reward_mean", "reward_std", "goals", "episode_length_mean",
    "wall_s",  # time/wall_s at that iteration, linearly interpolated (NaN outside its logged range)
]

_RUN_NAME = re.compile(r"^(?P<env>[^-]+)-(?P<arch>[A-Za-z0-9_]+)-(?P<size>.+)-seed(?P<seed>-?\d+)$")


@dataclass
class SweepData:
    """What :func:`load_sweep` found under its sweep root (or roots: ``root`` is then the first,
    ``roots`` all of them in the order given)."""

    root: Path
    runs: pd.DataFrame
    evals: pd.DataFrame
    skipped: pd.DataFrame = field(
        default_factory=lambda: pd.DataFrame(columns=["run_id", "run_dir", "status", "reason"])
    )
    roots: tuple[Path, ...] = ()

    def __post_init__(self):
        self.roots = tuple(self.roots) or (self.root,)

    @property
    def n_skipped(self) -> int:
        return len(self.skipped)

    def describe(self, details: bool = False) -> str:
        """One line: how many runs were loaded and how many skipped, by status; with ``details``,
        then one line per skipped run directory with its reason."""
        msg = f"{len(self.runs)} runs loaded from {', '.join(map(str, self.roots))}"
        if self.n_skipped:
            counts = self.skipped["status"].value_counts()
            parts = ", ".join(f"{n} {s}" for s, n in counts.items())
            msg += f" ({self.n_skipped} skipped: {parts})"
        else:
            msg += " (0 skipped)"
        mixed = int((self.runs["git_commits"].map(len) > 1).sum()) if "git_commits" in self.runs else 0
        if mixed:  # not wrong (code may change without changing results), but worth knowing
            msg += f"; {mixed} resumed on another commit than they started on (column git_commits)"
        if details:
            msg += "".join(f"\n  skipped {r.run_id}: {r.status}: {r.reason}" for r in self.skipped.itertuples())
        return msg


# ----------------------------------------------------------------------------- discovery


def _notebook_root(root: Path) -> Path:
    """The notebooks run in ``analysis/``: a relative root that is not found there but is found
    one level up means the repository root's."""
    if not root.is_absolute() and not root.is_dir() and (Path("..") / root).is_dir():
        return Path("..") / root
    return root


def notebook_sweep_root(default: str = "runs/") -> Path:
    """The first sweep root of :func:`notebook_sweep_roots`."""
    return notebook_sweep_roots(default)[0]


def notebook_sweep_roots(default: str = "runs/") -> list[Path]:
    """The sweep roots of the analysis notebooks, read as one sweep: ``$QDRL_SWEEP_ROOT`` (else
    ``default``), several separated by ``os.pathsep`` (``:`` on Linux and macOS, ``;`` on
    Windows), each relative one tried from the working directory, then from the repository root.

    >>> os.environ["QDRL_SWEEP_ROOT"] = os.pathsep.join(["/a", "/b"])
    >>> [str(p) for p in notebook_sweep_roots()]
    ['/a', '/b']
    >>> del os.environ["QDRL_SWEEP_ROOT"]
    """
    text = os.environ.get("QDRL_SWEEP_ROOT", default)
    roots = [_notebook_root(Path(part)) for part in text.split(os.pathsep) if part.strip()]
    return roots or [_notebook_root(Path(default))]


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
        if RunDir(d).is_run():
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


def _execution_variant(arch_cfg: dict) -> tuple[str, ...]:
    """``models.factory.execution_variant`` of a run's ``arch`` config (numbers only; anything
    else was refused when the run started)."""
    number = lambda v: v if isinstance(v, (int, float)) and not isinstance(v, bool) else None  # noqa: E731
    return execution_variant(number(arch_cfg.get("shots")), arch_cfg.get("gradient") or "exact",
                             number(arch_cfg.get("noise")))


def _code_variant(config: dict) -> tuple[str, ...]:
    """A run of the released code (``reference/run_released.py``: ``released`` and its switches)
    or of this package with the released code's options (``qdrl_torchrl.fidelity.tokens``): the
    tokens that make it a configuration of its own."""
    reference = config.get("reference")
    if isinstance(reference, dict) and reference.get("code") == "released":
        switched = reference.get("switched") if isinstance(reference.get("switched"), dict) else {}
        return ("released", *(f"{k}={v}" for k, v in sorted(switched.items())))
    return tokens(config)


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
    """One scalar CSV as a float Series by step (:func:`qdrl_torchrl.rundir.read_scalars`, the one
    reader): a cut-short last line or a malformed line is dropped with a warning; a step logged
    twice raises :class:`~qdrl_torchrl.rundir.ScalarsError` (a ``ValueError``)."""
    path = Path(path)
    df = read_scalars(path)
    s = pd.Series(df["value"].to_numpy(), index=pd.Index(df["step"].to_numpy(), name="step"), name=path.stem)
    return s if s.index.is_monotonic_increasing else s.sort_index()


def read_run_scalars(run_dir: str | Path) -> dict[str, pd.Series]:
    """All scalars of a run: ``{"eval/reward_mean": Series, ...}`` (names relative to ``scalars/``)."""
    rd = RunDir(run_dir)
    return {name: rd.read_scalar(name) for name in rd.scalar_names()}


# ----------------------------------------------------------------------------- one run


class Inconsistent(ValueError):
    """A complete run whose summary.json contradicts its CSVs, its config.yaml or its name."""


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


def check_summary(record: RunRecord, threshold: float | None, max_iterations: Any) -> None:
    """Raise :class:`Inconsistent` (the reason) unless the summary agrees with the rest of the run.

    * the seed: the summary's, the config's, meta.json's and the directory name's are one seed;
    * with a solve threshold: ``steps_to_solve`` is an iteration >= 0; a solved run's is the
      first evaluation whose ``eval/reward_mean`` is above the threshold, an unsolved run's is
      ``max_iterations`` and no evaluation is above it (``solved`` consistent with the CSV).
    """
    s = record.summary
    name_seed = parse_run_name(record.path.name).get("seed")
    seeds = {"summary.json": s.seed, "config.yaml": record.config.seed if record.config else None,
             "meta.json": record.meta.seed if record.meta else None, "the directory name": name_seed}
    given = {k: v for k, v in seeds.items() if v is not None}
    if len(set(given.values())) > 1:
        raise Inconsistent("seeds differ: " + ", ".join(f"{v} in {k}" for k, v in given.items()))
    steps = s.steps_to_solve
    if steps is not None and (steps < 0 or steps != int(steps)):
        raise Inconsistent(f"summary.json: steps_to_solve = {steps!r}; expected an iteration >= 0")
    if threshold is None or s.solved is None:
        return
    rewards = record.scalars.get("eval/reward_mean")
    if rewards is None or rewards.empty:
        raise Inconsistent(f"summary.json says solved={s.solved} but scalars/eval/reward_mean.csv is missing or "
                           "empty")
    above = rewards.index[rewards.to_numpy() > threshold]
    first = int(above[0]) if len(above) else None
    if s.solved and first is None:
        raise Inconsistent(f"summary.json says solved at {steps} but no evaluation in scalars/eval/reward_mean.csv "
                           f"is above the threshold {threshold:g}")
    if s.solved and steps != first:
        raise Inconsistent(f"summary.json: steps_to_solve = {steps!r}, but the first evaluation above the threshold "
                           f"{threshold:g} is at iteration {first} (scalars/eval/reward_mean.csv)")
    if not s.solved and first is not None:
        raise Inconsistent(f"summary.json says not solved, but the evaluation at iteration {first} is above the "
                           f"threshold {threshold:g} (scalars/eval/reward_mean.csv)")
    if not s.solved and steps is not None and max_iterations is not None and steps != max_iterations:
        raise Inconsistent(f"summary.json: steps_to_solve = {steps!r} for a run that did not solve; expected "
                           f"max_iterations ({max_iterations})")


EVAL_SCALARS = {col: col for col in ("reward_mean", "reward_std", "goals", "episode_length_mean")}
_READ = (*(f"eval/{n}" for n in EVAL_SCALARS), "time/wall_s", "time/env_s", "time/learn_s", "time/eval_s",
         "time/cpu_s", "circuit/executions_total")


def load_run_record(run_dir: str | Path, root: str | Path | None = None) -> tuple[dict, pd.DataFrame]:
    """Read one run directory: (run row as a dict with :data:`RUN_COLUMNS`, evals DataFrame).

    Raises ``ValueError`` with the reason when the directory is broken (a ``summary.json``,
    ``meta.json`` or ``config.yaml`` that does not parse, a field of the wrong type such as
    ``"units": 5`` or ``"solved": "yes"``, a CSV with a step logged twice), holds nothing usable,
    or (:class:`Inconsistent`) when its summary contradicts its CSVs, config or name
    (:func:`check_summary`).
    """
    row, evals, _ = _load_run(Path(run_dir), Path(root) if root is not None else Path(run_dir).parent)
    return row, evals


def _load_run(run_dir: Path, root: Path):
    """:func:`load_run_record`'s row and evals, and the run's :class:`RunConfig` (None without a
    config.yaml), which :func:`load_sweep` keys copies by without reading the file again."""
    record = RunDir(run_dir).load(_READ)
    summary, meta, cfg, scalars = record.summary, record.meta, record.config, record.scalars
    logged = any(n.startswith("eval/") or n == "time/wall_s" for n in scalars)
    if summary is not None and not summary.is_complete:  # not a finished run's summary: incomplete
        if not logged:
            raise ValueError(f"summary.json lacks {', '.join(summary.missing)} (not a finished run's) and there "
                             "are no scalars")
        summary = None
    if summary is None and not logged:
        raise ValueError("no summary.json and no scalars (run never started logging)")

    name = run_dir.name
    parsed = parse_run_name(name)
    s = summary or Summary()
    c = cfg or RunConfig(raw={})
    m = meta or Meta()
    arch = _first(s.arch, c.arch, parsed.get("arch"))
    env = _first(s.env, c.env, parsed.get("env"))
    layers = _first(s.layers, c.layers)
    units = _first(s.units, c.units)
    size = _first(s.size, parsed.get("size"))
    seed = _first(s.seed, m.seed, c.seed, parsed.get("seed"))
    max_it = _first(s.max_iterations, c.max_iterations)
    threshold = c.solved_threshold
    complete = summary is not None
    if complete:
        check_summary(record, threshold if threshold is not None or env not in STATIC_ENVS else None, max_it)
    status = "complete" if complete else "incomplete"

    wall = scalars.get("time/wall_s")
    last_step, last_wall = _last(wall)
    iterations = _num(s.iterations) if complete else last_step
    wall_time = _num(s.wall_time_s) if complete else last_wall
    if math.isnan(iterations):
        iterations = _last(scalars.get("eval/reward_mean"))[0]

    def per_1k(total: float) -> float:
        return total / iterations * 1000.0 if iterations and iterations > 0 and not math.isnan(total) else math.nan

    group = m.extra.get("lockstep")
    group_size = len(group["seeds"]) if isinstance(group, dict) and isinstance(group.get("seeds"), list) else 1

    env_s, learn_s, eval_s = (_last(scalars.get(f"time/{n}_s"))[1] for n in ("env", "learn", "eval"))
    cpu_time = _num(s.cpu_time_s) if complete else math.nan
    if math.isnan(cpu_time):  # an incomplete run, or a complete one from before time/cpu_s
        cpu_time = _last(scalars.get("time/cpu_s"))[1]
    phase = s.phase_s or {}
    if phase:  # the summary's final per-phase seconds, when it has them, beat the last logged ones
        env_s, learn_s, eval_s = (_num(phase.get(n, v)) for n, v in
                                  (("env", env_s), ("learn", learn_s), ("eval", eval_s)))
    if group_size > 1:
        # A lockstep member's clocks are its group's; its phase seconds are its share (each
        # stretch of the group's time divided among the members stepping then). Its cost is that
        # share, and the group's CPU seconds in the same proportion.
        share = env_s + learn_s + eval_s
        cpu_time = cpu_time * share / wall_time if wall_time and wall_time > 0 else math.nan
        wall_time = share

    solved = s.solved if complete else None
    steps_to_solve = _num(s.steps_to_solve) if complete else math.nan
    # The paper's "training steps": the solving iteration, max_iterations for a run that never
    # solved. NaN for worlds without a threshold (dynamic) and for incomplete runs.
    has_threshold = threshold is not None or env in STATIC_ENVS
    steps = steps_to_solve if has_threshold else math.nan
    if complete and solved is False and has_threshold:
        steps = _num(max_it)

    evals = _evals_frame(scalars, wall)
    versions = m.versions or {}
    counts = _circuit_counts(s.extra.get("circuit"))
    logged = scalars.get("circuit/executions_total")
    # a cumulative count that falls was restarted (a resume that did not carry it, before the
    # checkpoints held the counts): the summary's counts then miss the work before the restart
    restarted = logged is not None and bool((np.diff(logged.to_numpy()) < 0).any())
    if restarted:
        counts = {}
    algo = c.raw.get("algo") if isinstance(c.raw.get("algo"), dict) else {}
    arch_cfg = c.raw.get("arch") if isinstance(c.raw.get("arch"), dict) else {}
    row = {
        "run_id": run_dir.relative_to(root).as_posix() if run_dir != root else run_dir.name,
        "run_dir": str(run_dir.resolve()),
        "run_name": name,
        "status": status,
        "env": env,
        "arch": arch,
        "arch_label": arch_label(arch),
        "size": size,
        # a circuit executed with shots or noise is a configuration of its own ("L=24 p0.001")
        "size_label": " ".join((size_label(arch, layers, units, size), *_execution_variant(arch_cfg),
                                *_code_variant(c.raw))),
        "layers": _num(layers),
        "units": tuple(int(u) for u in units) if units is not None else None,
        "params": _num(_first(s.params, m.params)),  # meta: runs still going
        "seed": seed if seed is None else int(seed),
        "solved": solved,
        "steps_to_solve": steps_to_solve,
        "steps": steps,
        "best_eval_reward": _num(s.best_eval_reward),
        "best_eval_iteration": _num(s.best_eval_iteration),
        "best_eval_goals": _num(s.best_eval_goals),
        "final_eval_reward": _num(s.final_eval_reward),
        "iterations": iterations,
        "max_iterations": _num(max_it),
        "wall_time_s": wall_time,
        "s_per_1k": per_1k(wall_time),
        "cpu_s_per_1k": per_1k(cpu_time),
        "train_s_per_1k": per_1k(env_s + learn_s),
        "eval_s_per_1k": per_1k(eval_s),
        "solved_threshold": _num(threshold),
        "eval_every": _num(c.eval_every),
        "eval_episodes": _num(c.eval_episodes),
        "eval_mode": _first(m.eval_mode, s.eval_mode),
        "batch_size": _num(algo.get("batch_size")),
        "shots": _num(arch_cfg.get("shots")),
        "gradient": arch_cfg.get("gradient") or "exact",
        "noise": _num(arch_cfg.get("noise")),
        **{k: _num(counts.get(k)) for k in CIRCUIT_COUNTS},
        "counts_restarted": restarted,
        "lockstep": group_size,
        "n_evals": len(evals),
        "python_version": versions.get("python"),
        "torch_version": versions.get("torch"),
        "torchrl_version": versions.get("torchrl"),
        "started": m.started,
        "git_commit": (m.code or {}).get("git_commit"),
        "git_commits": m.commits(),
    }
    for col in reversed(["run_id", "env", "arch", "arch_label", "size_label", "params", "seed", "status"]):
        evals.insert(0, col, row[col])
    return row, evals[EVAL_COLUMNS], cfg


def _circuit_counts(circuit: Any) -> dict:
    """summary.json's ``circuit`` (absent: ``{}``), each count checked to be an int >= 0."""
    if circuit is None:
        return {}
    if not isinstance(circuit, dict):
        raise ValueError(f"summary.json: circuit = {circuit!r}; expected an object of counts")
    for k, v in circuit.items():
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"summary.json: circuit.{k} = {v!r}; expected an int >= 0")
    return circuit


def _evals_frame(scalars: dict[str, pd.Series], wall: pd.Series | None) -> pd.DataFrame:
    cols = {col: scalars[f"eval/{col}"] for col in EVAL_SCALARS if f"eval/{col}" in scalars}
    if "reward_mean" in cols:
        steps = cols["reward_mean"].index
    elif cols:
        steps = pd.Index(sorted(set().union(*[c.index for c in cols.values()])))
    else:
        steps = pd.Index([], dtype=np.int64)
    df = pd.DataFrame({"step": np.asarray(steps, dtype=np.int64)})
    for col in EVAL_SCALARS:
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


def _copy_keys(run_dir: Path, row: dict, config) -> list[tuple]:
    """Keys under which two run directories hold one run: its seed and the same config (but the
    volatile keys), or its label (world, architecture, size, seed) and the same bytes in every
    scalar CSV (a copy whose config.yaml was edited). ``config``: the run's :class:`RunConfig`
    as loaded with it (None without a config.yaml)."""
    seed = row["seed"]
    rd = RunDir(run_dir)
    keys = []
    if config is not None and config.raw:
        keys.append(("config", config.identity(), seed))
    digest = hashlib.sha256()
    names = rd.scalar_names()
    for name in names:
        digest.update(name.encode() + b"\0" + rd.scalar_path(name).read_bytes() + b"\0")
    if names:
        keys.append(("scalars", digest.hexdigest(), seed, row["env"], row["arch"], row["size_label"]))
    return keys


def load_sweep(root: str | Path | Sequence[str | Path], include_incomplete: bool = False) -> SweepData:
    """Load every run directory below ``root``, or below each of several roots (a list: one
    table from, say, a sweep's first seeds and the sweep that extended them; a run id is then
    ``<root as given>/<path below it>``).

    Never raises for bad runs: each run directory left out goes to ``skipped`` with its status
    and reason: ``broken`` (a file that does not read, nothing logged), ``inconsistent`` (a
    summary that contradicts its CSVs, config or name: :func:`check_summary`), ``duplicate`` (a
    copy of a run already loaded: same config and seed, or identical CSVs; a run counts once)
    and, unless ``include_incomplete``, ``incomplete`` (no ``summary.json``).
    A copy found under two roots counts once, like a copy under one.
    Raises ``FileNotFoundError`` only when a root is not a directory (before reading anything).
    """
    roots = [Path(root)] if isinstance(root, (str, os.PathLike)) else [Path(r) for r in root]
    several = len(roots) > 1
    if not roots:
        raise FileNotFoundError("no sweep root given: expected at least one directory")
    for r in roots:
        if not r.is_dir():
            raise FileNotFoundError(f"sweep root {r} is not a directory")
    rows, evals, skipped = [], [], []
    seen: dict[tuple, str] = {}
    loaded = []
    found, listed = [], set()
    for r in roots:  # nested or repeated roots: a directory is read once, under the first root
        for d in find_run_dirs(r):
            if d.resolve() not in listed:
                listed.add(d.resolve())
                found.append((r, d))
    for r, d in found:
        rid = d.relative_to(r).as_posix() if d != r else d.name
        if several:
            rid = f"{r.as_posix()}/{rid}"
        try:
            row, ev, cfg = _load_run(d, r)
            if several:
                row["run_id"] = rid
                ev["run_id"] = rid
        except Inconsistent as e:
            skipped.append({"run_id": rid, "run_dir": str(d), "status": "inconsistent", "reason": str(e)})
            continue
        except (ValueError, OSError) as e:  # the reason names the run's files relative to its directory
            skipped.append({"run_id": rid, "run_dir": str(d), "status": "broken",
                            "reason": str(e).replace(f"{d}{os.sep}", "")})
            continue
        loaded.append((d, rid, row, ev, cfg))
    # complete runs first, so that a copy is never kept in place of the finished run
    for d, rid, row, ev, cfg in sorted(loaded, key=lambda t: t[2]["status"] != "complete"):
        keys = _copy_keys(d, row, cfg)
        original = next((seen[k] for k in keys if k in seen), None)
        if original is not None:
            skipped.append({"run_id": rid, "run_dir": str(d), "status": "duplicate",
                            "reason": f"a copy of {original} (same config and seed, or the same CSVs): "
                                      "a run counts once"})
            continue
        if row["status"] != "complete" and not include_incomplete:
            skipped.append({"run_id": rid, "run_dir": str(d), "status": "incomplete",
                            "reason": f"no summary.json ({row['n_evals']} evaluations logged)"})
            continue
        seen.update({k: rid for k in keys})
        rows.append(row)
        evals.append(ev)
    runs = pd.DataFrame(rows, columns=RUN_COLUMNS)
    if len(runs):
        runs = _order(runs).reset_index(drop=True)
    ev = pd.concat(evals, ignore_index=True) if evals else pd.DataFrame(columns=EVAL_COLUMNS)
    sk = pd.DataFrame(skipped, columns=["run_id", "run_dir", "status", "reason"])
    if len(sk):
        sk = sk.sort_values("run_id", kind="stable").reset_index(drop=True)
    return SweepData(root=roots[0], runs=runs, evals=ev, skipped=sk, roots=tuple(roots))


def _order(runs: pd.DataFrame) -> pd.DataFrame:
    """Sort by world, arch, parameter count (NN) / L (PQC), seed."""
    env_key = runs["env"].map(env_rank)
    arch_key = runs["arch"].map(lambda a: ARCH_ORDER.index(a) if a in ARCH_ORDER else len(ARCH_ORDER))
    size_key = runs["layers"].where(runs["arch"] != "nn", runs["params"]).fillna(-1)
    key = pd.DataFrame({"e": env_key, "a": arch_key, "s": size_key, "seed": runs["seed"].fillna(-1)})
    return runs.loc[key.sort_values(["e", "a", "s", "seed"], kind="stable").index]
