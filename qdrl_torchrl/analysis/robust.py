"""Aggregates of training steps with stratified-bootstrap intervals (rliable; Agarwal et al.,
"Deep Reinforcement Learning at the Edge of the Statistical Precipice", NeurIPS 2021).

Every statistic here is computed by ``rliable`` (``rliable.metrics`` for the aggregates and the
probability of improvement, ``rliable.library`` for the stratified bootstrap and the score
distributions); this module only arranges the runs of a sweep into its score matrices
(``num_runs x num_tasks``, one task: a cell is one world and configuration).

Conventions:

* **Score**: training steps to solve (lower is better), in the paper's convention: an unsolved run
  counts as its budget (``max_iterations``). That value is *censored* (the run would have needed
  more), so an IQM, median or mean that includes unsolved runs is a lower bound of what the
  configuration needs; :mod:`.survival` treats the censoring properly.
* **Cell**: one world, configuration and budget (:data:`CELL_KEYS`): runs with different budgets
  are never pooled, compared or ranked together.
* **Intervals**: percentile stratified bootstrap (rliable's default) at ``confidence`` with
  ``reps`` replications, seeded per cell (``seed``: NumPy's global generator, which rliable draws
  from, set for the call and restored after it) so that a cell's interval does not depend on the
  other cells of the sweep.
* **IQM**: the mean of the middle 50 % of runs (``rliable.metrics.aggregate_iqm``, scipy's
  ``trim_mean(..., 0.25)``). **Median**: of the runs (rliable's ``aggregate_median`` is the median
  over tasks of per-task means, which for one task is the mean). **Mean**:
  ``rliable.metrics.aggregate_mean``.
* **Probability of improvement** P(A < B): the probability that a run of A needs fewer steps
  than a run of B, ties counted half (``rliable.metrics.probability_of_improvement`` on the
  negated steps; a Mann-Whitney U / (n_A n_B)); 0.5 means no difference.
* **Performance profile**: the fraction of runs solved by step t (``rliable.library.
  score_distributions``: the fraction of scores above tau, with score = -steps of a solved run,
  -inf for an unsolved one, and tau = -(t + 1/2)), with bootstrap bands.

>>> import pandas as pd
>>> runs = pd.DataFrame({"env": "3x3", "arch": "nn", "size_label": "(16;8)", "params": 227,
...     "status": "complete", "steps": [1000, 2000, 3000, 4000], "solved": [True, True, True, False],
...     "max_iterations": 4000})
>>> float(aggregate_steps(runs, reps=100)["iqm"].iloc[0])
2500.0
"""
from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence

import numpy as np
import pandas as pd

from .loading import ARCH_LABELS
from .paper_results import CLAIM_PAIRS
from .statistics import CONFIG_KEYS, order_configs

__all__ = [
    "CELL_KEYS",
    "REPS",
    "ALL_PAIRS_UP_TO",
    "bootstrap_interval",
    "cells",
    "cell_pairs",
    "pair_label",
    "aggregate_steps",
    "probability_of_improvement",
    "improvement_statistics",
    "performance_profiles",
]

#: A cell: one world, configuration and budget.
CELL_KEYS = [*CONFIG_KEYS, "max_iterations"]
#: Bootstrap replications (rliable's examples use 2,000 for intervals of aggregates).
REPS = 2000
#: A world without the paper's pairs compares every pair of its configurations up to this many.
ALL_PAIRS_UP_TO = 8


def _check_confidence(confidence: float, reps: int) -> None:
    if not 0 < confidence < 1:
        raise ValueError(f"expected a confidence between 0 and 1 (exclusive); got {confidence}")
    if int(reps) != reps or reps < 10:
        raise ValueError(f"expected at least 10 bootstrap replications (an integer); got {reps}")


def _scored(runs: pd.DataFrame) -> pd.DataFrame:
    """Complete runs with training steps (static worlds), their budget checked."""
    if runs.empty:
        return runs
    r = runs[(runs["status"] == "complete") & runs["steps"].notna()]
    bad = r[r["max_iterations"].isna() | (r["steps"] > r["max_iterations"]) | (r["steps"] < 0)
            | (~r["solved"].astype(bool) & (r["steps"] != r["max_iterations"]))]
    if len(bad):
        b = bad.iloc[0]
        raise ValueError(f"run {b.get('run_id', '?')}: expected steps between 0 and max_iterations "
                         f"({b['max_iterations']}), equal to it when unsolved; got steps {b['steps']}, "
                         f"solved {b['solved']}")
    return r


def cells(runs: pd.DataFrame) -> Iterator[tuple[tuple, pd.DataFrame]]:
    """(env, arch, size_label, max_iterations) and the cell's runs, in the tables' order."""
    r = _scored(runs)
    if r.empty:
        return
    r = r.reset_index(drop=True)
    keys = order_configs(r.drop_duplicates(CELL_KEYS)[[*CELL_KEYS, "params"]])
    for key in keys[CELL_KEYS].itertuples(index=False, name=None):
        mask = np.logical_and.reduce([r[k] == v for k, v in zip(CELL_KEYS, key)])
        yield key, r[mask]


@contextlib.contextmanager
def _numpy_seeded(seed: int):
    """NumPy's global generator seeded for the block, then put back as it was: rliable 1.2's
    stratified bootstraps draw their resampling indices from ``np.random.choice`` whatever
    ``random_state`` they are given, so only the global generator makes them reproducible."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def bootstrap_interval(scores, func, reps: int = REPS, confidence: float = 0.95, seed: int = 0):
    """rliable's stratified bootstrap of ``func`` on ``scores`` (an array ``runs x tasks x ...``, or
    a list of arrays resampled independently), seeded; returns (point estimate, lower, upper) arrays."""
    from rliable import library

    with _numpy_seeded(seed):
        point, interval = library.get_interval_estimates({"x": scores}, func, reps=int(reps),
                                                         confidence_interval_size=confidence)
    interval = np.asarray(interval["x"], dtype=float).reshape(2, -1)
    return np.ravel(point["x"]).astype(float), interval[0], interval[1]


def _aggregates(scores: np.ndarray) -> np.ndarray:
    from rliable import metrics

    return np.array([metrics.aggregate_iqm(scores), np.median(scores), metrics.aggregate_mean(scores)])


def aggregate_steps(runs: pd.DataFrame, reps: int = REPS, confidence: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """IQM, median and mean of training steps per cell, each with its stratified-bootstrap interval.

    Columns: env, arch, arch_label, size_label, params, max_iterations, n_runs, n_solved, iqm,
    iqm_lo, iqm_hi, median, median_lo, median_hi, mean, mean_lo, mean_hi (unsolved runs counted
    as max_iterations: censored).
    """
    _check_confidence(confidence, reps)
    cols = ["env", "arch", "arch_label", "size_label", "params", "max_iterations", "n_runs", "n_solved",
            *[f"{m}{s}" for m in ("iqm", "median", "mean") for s in ("", "_lo", "_hi")]]
    rows = []
    for (env, arch, size, budget), g in cells(runs):
        scores = g["steps"].to_numpy(float)[:, None]
        point, lo, hi = bootstrap_interval(scores, _aggregates, reps, confidence, seed)
        row = {"env": env, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch), "size_label": size,
               "params": g["params"].iloc[0], "max_iterations": budget, "n_runs": len(g),
               "n_solved": int(g["solved"].astype(bool).sum())}
        for i, m in enumerate(("iqm", "median", "mean")):
            row.update({m: float(point[i]), f"{m}_lo": float(lo[i]), f"{m}_hi": float(hi[i])})
        rows.append(row)
    return pd.DataFrame(rows, columns=cols)


def _poi(x: np.ndarray, y: np.ndarray) -> float:
    from rliable import metrics

    return metrics.probability_of_improvement(x, y)


def probability_of_improvement(a: Sequence[float], b: Sequence[float], reps: int = REPS,
                               confidence: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """P(a run of A needs fewer steps than a run of B), ties half, with its bootstrap interval
    (the two samples resampled independently): (p, lower, upper).

    >>> round(probability_of_improvement([1, 2], [3, 4], reps=100)[0], 2)
    1.0
    """
    _check_confidence(confidence, reps)
    x, y = (np.asarray(v, dtype=float) for v in (a, b))
    for name, v in (("A", x), ("B", y)):
        if len(v) < 1 or np.isnan(v).any():
            raise ValueError(f"expected at least one run's steps, none NaN, in sample {name}; got {v.tolist()}")
    point, lo, hi = bootstrap_interval([-x[:, None], -y[:, None]], _poi, reps, confidence, seed)
    return float(point[0]), float(lo[0]), float(hi[0])


def cell_pairs(runs: pd.DataFrame, pairs: Sequence[tuple[tuple[str, str], tuple[str, str]]] | None = None
               ) -> Iterator[tuple[str, tuple[str, str], tuple[str, str], pd.DataFrame, pd.DataFrame]]:
    """(env, a, b, runs of a, runs of b) for each pair of cells of a world to compare.

    ``pairs``: ``((arch, size_label), (arch, size_label))``, A before B; default: the paper's
    :data:`~.paper_results.CLAIM_PAIRS` present in a world, or where none of them is, every pair
    of that world's configurations (up to :data:`ALL_PAIRS_UP_TO` of them; with more, each against
    the one of the fewest mean steps: a bootstrap of a pair takes about a second). A configuration with runs of two budgets gives one pair per budget
    combination (the caller leaves those of different budgets uncompared).
    """
    by_env: dict[str, dict[tuple[str, str], list[pd.DataFrame]]] = {}
    for (env, arch, size, _), g in cells(runs):
        by_env.setdefault(env, {}).setdefault((arch, size), []).append(g)
    for env, present in by_env.items():
        todo = list(pairs) if pairs is not None else [p for p in CLAIM_PAIRS if p[0] in present and p[1] in present]
        if pairs is None and not todo:
            keys = list(present)
            if len(keys) <= ALL_PAIRS_UP_TO:
                todo = [(keys[i], keys[j]) for i in range(len(keys)) for j in range(i + 1, len(keys))]
            else:  # many configurations: each against the one of the fewest mean steps
                best = min(keys, key=lambda k: float(present[k][0]["steps"].mean()))
                todo = [(k, best) for k in keys if k != best]
        for a, b in todo:
            for ga in present.get(a, []):
                for gb in present.get(b, []):
                    yield env, a, b, ga, gb


def pair_label(key: tuple[str, str]) -> str:
    """``("pqc1", "L=36")`` -> ``"PQC-1 L=36"``."""
    return f"{ARCH_LABELS.get(key[0], key[0])} {key[1]}"


def improvement_statistics(runs: pd.DataFrame, pairs: Sequence[tuple[tuple[str, str], tuple[str, str]]] | None = None,
                      reps: int = REPS, confidence: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Probability of improvement P(A < B) with its interval for the pairs of :func:`cell_pairs`.

    Columns: env, a, b, claim (a pair of the paper's), n_a, n_b, budget_a, budget_b, poi, poi_lo,
    poi_hi (NaN where the budgets differ: not compared).
    """
    cols = ["env", "a", "b", "claim", "n_a", "n_b", "budget_a", "budget_b", "poi", "poi_lo", "poi_hi"]
    rows = []
    for env, a, b, ga, gb in cell_pairs(runs, pairs):
        budget_a, budget_b = ga["max_iterations"].iloc[0], gb["max_iterations"].iloc[0]
        p = (probability_of_improvement(ga["steps"], gb["steps"], reps, confidence, seed) if budget_a == budget_b
             else (math.nan,) * 3)
        rows.append({"env": env, "a": pair_label(a), "b": pair_label(b), "claim": (a, b) in CLAIM_PAIRS,
                     "n_a": len(ga), "n_b": len(gb), "budget_a": budget_a, "budget_b": budget_b,
                     "poi": p[0], "poi_lo": p[1], "poi_hi": p[2]})
    return pd.DataFrame(rows, columns=cols)


def _solved_scores(g: pd.DataFrame) -> np.ndarray:
    steps = g["steps"].to_numpy(float)
    return np.where(g["solved"].astype(bool).to_numpy(), -steps, -np.inf)[:, None]


def performance_profiles(runs: pd.DataFrame, steps: Sequence[float] | None = None, reps: int = REPS,
                         confidence: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Fraction of a cell's runs solved by step t, with its stratified-bootstrap band.

    ``steps``: the t grid (default: 0 to the cell's budget in 101 points). Long DataFrame:
    env, arch, arch_label, size_label, max_iterations, step, solved_frac, lo, hi.
    """
    from rliable import library

    _check_confidence(confidence, reps)
    out = []
    for (env, arch, size, budget), g in cells(runs):
        grid = np.asarray(steps if steps is not None else np.linspace(0, budget, 101), dtype=float)
        taus = -(grid + 0.5)
        point, lo, hi = bootstrap_interval(_solved_scores(g), lambda s: library.score_distributions(s, taus),
                                            reps, confidence, seed)
        out.append(pd.DataFrame({"env": env, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch),
                                 "size_label": size, "max_iterations": budget, "step": grid,
                                 "solved_frac": point, "lo": lo, "hi": hi}))
    cols = ["env", "arch", "arch_label", "size_label", "max_iterations", "step", "solved_frac", "lo", "hi"]
    return pd.concat(out, ignore_index=True)[cols] if out else pd.DataFrame(columns=cols)
