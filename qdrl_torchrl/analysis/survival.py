"""Steps to solve as censored data: Kaplan-Meier "solved by step t", its median with an interval,
and log-rank tests (lifelines).

A run that does not solve within its budget has not been measured: it would have needed more than
``max_iterations`` steps (right-censored there). The paper counts it as 50,000 steps (Tables
res3-res5, kept beside these, labelled so); survival analysis keeps it as "more than":

* **Kaplan-Meier** (``lifelines.KaplanMeierFitter``): S(t), the fraction of runs not yet solved
  after t training steps; "solved by step t" is 1 - S(t) (``cumulative_density_``), with lifelines'
  pointwise interval (exponential Greenwood, at ``confidence``). When every unsolved run of a cell
  stops at the same budget (a sweep's cell), 1 - S(t) is the plain fraction of runs solved by t,
  the performance profile of :mod:`.robust`; the estimator differs where runs are censored earlier.
* **Median steps to solve**: the first t with S(t) <= 1/2, with the interval where the estimate's
  bands reach 1/2 (what lifelines' ``median_survival_time_`` and ``median_survival_times`` read,
  with a tolerance for rounding: :func:`median_steps`); inf when fewer than half the runs solve
  (the median lies beyond the budget). With every run solved it is the lower of the two middle
  runs (NumPy's median averages them).
* **Log-rank test** (``lifelines.statistics.logrank_test``): are two configurations' "solved by
  step t" curves the same? Two-sided p of the chi-square statistic (1 degree of freedom).

Cells (world, configuration, budget) are those of :func:`.robust.cells`: runs of different
budgets are never pooled or compared.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from .loading import ARCH_LABELS
from .paper_results import CLAIM_PAIRS
from .robust import cell_pairs, cells, pair_label

__all__ = ["kaplan_meier", "median_steps", "km_statistics", "km_curves", "logrank", "logrank_statistics"]


def _check(confidence: float) -> None:
    if not 0 < confidence < 1:
        raise ValueError(f"expected a confidence between 0 and 1 (exclusive); got {confidence}")


def kaplan_meier(steps: Sequence[float], solved: Sequence[bool], confidence: float = 0.95):
    """lifelines' Kaplan-Meier fit of one cell: ``steps`` per run (the solving step, or the budget
    for an unsolved run), ``solved`` the event flags.

    >>> km = kaplan_meier([1000, 2000, 3000, 4000], [True, True, True, False])
    >>> float(km.median_survival_time_), float(km.survival_function_.loc[3000.0].iloc[0])
    (2000.0, 0.25)
    """
    from lifelines import KaplanMeierFitter

    _check(confidence)
    d = np.asarray(steps, dtype=float)
    e = np.asarray(solved, dtype=bool)
    if d.ndim != 1 or len(d) == 0 or len(d) != len(e) or np.isnan(d).any() or (d < 0).any():
        raise ValueError(f"expected one step count >= 0 (not NaN) per run and as many solved flags; got steps "
                         f"{d.tolist()} and solved {e.tolist()}")
    return KaplanMeierFitter(alpha=1 - confidence).fit(d, event_observed=e)


#: How far above 1/2 a survival estimate may be and still count as 1/2: the product-limit estimate
#: of 10 of 20 runs solved is 0.5000000000000002 in floating point.
HALF_TOLERANCE = 1e-9


def _first_at_most_half(curve: pd.Series) -> float:
    """The first step at which ``curve`` (an estimate of S(t), or a band of it) is at most 1/2; inf if
    it never is (the median lies beyond the budget)."""
    hit = curve.index[curve.to_numpy(float) <= 0.5 + HALF_TOLERANCE]
    return float(hit[0]) if len(hit) else math.inf


def median_steps(km) -> tuple[float, float, float]:
    """(median, lower, upper) of a fitted Kaplan-Meier: the first step with S(t) <= 1/2, and where
    the interval's bands reach 1/2 (lifelines' ``median_survival_time_`` and
    ``median_survival_times`` read the same curves, but compare with 1/2 exactly, so that 10 of 20
    runs solved, 0.5000000000000002 after rounding, moves the median to the next run).

    >>> median_steps(kaplan_meier(range(100, 2100, 100), [True] * 20))[0]
    1000.0
    """
    ci = km.confidence_interval_
    return (_first_at_most_half(km.survival_function_.iloc[:, 0]), _first_at_most_half(ci.iloc[:, 0]),
            _first_at_most_half(ci.iloc[:, 1]))


def km_statistics(runs: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """One row per cell: the Kaplan-Meier median steps to solve with its interval, the fraction
    solved by the budget, and beside it the mean with unsolved runs counted as the budget.

    Columns: env, arch, arch_label, size_label, params, max_iterations, n_runs, n_solved,
    median, median_lo, median_hi (inf: beyond the budget), solved_by_budget, mean_counted.
    """
    cols = ["env", "arch", "arch_label", "size_label", "params", "max_iterations", "n_runs", "n_solved",
            "median", "median_lo", "median_hi", "solved_by_budget", "mean_counted"]
    rows = []
    for (env, arch, size, budget), g in cells(runs):
        km = kaplan_meier(g["steps"], g["solved"].astype(bool), confidence)
        median, lo, hi = median_steps(km)
        rows.append({"env": env, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch), "size_label": size,
                     "params": g["params"].iloc[0], "max_iterations": budget, "n_runs": len(g),
                     "n_solved": int(g["solved"].astype(bool).sum()), "median": median,
                     "median_lo": lo, "median_hi": hi,
                     "solved_by_budget": float(1 - km.predict(float(budget))),
                     "mean_counted": float(g["steps"].mean())})
    return pd.DataFrame(rows, columns=cols)


def km_curves(runs: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """"Solved by step t" of every cell at each step where it changes (and 0 and the budget), with
    its pointwise interval. Long DataFrame: env, arch, arch_label, size_label, max_iterations,
    step, solved_frac, lo, hi."""
    cols = ["env", "arch", "arch_label", "size_label", "max_iterations", "step", "solved_frac", "lo", "hi"]
    out = []
    for (env, arch, size, budget), g in cells(runs):
        km = kaplan_meier(g["steps"], g["solved"].astype(bool), confidence)
        cd, ci = km.cumulative_density_, km.confidence_interval_cumulative_density_
        out.append(pd.DataFrame({"env": env, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch),
                                 "size_label": size, "max_iterations": budget, "step": cd.index.to_numpy(float),
                                 "solved_frac": cd.iloc[:, 0].to_numpy(float), "lo": ci.iloc[:, 0].to_numpy(float),
                                 "hi": ci.iloc[:, 1].to_numpy(float)}))
    return pd.concat(out, ignore_index=True)[cols] if out else pd.DataFrame(columns=cols)


def logrank(a_steps: Sequence[float], a_solved: Sequence[bool], b_steps: Sequence[float],
            b_solved: Sequence[bool]) -> tuple[float, float]:
    """Log-rank test of two cells' "solved by step t": (chi-square statistic, two-sided p)."""
    from lifelines.statistics import logrank_test

    for name, (d, e) in (("A", (a_steps, a_solved)), ("B", (b_steps, b_solved))):
        d = np.asarray(d, dtype=float)
        if len(d) == 0 or len(d) != len(np.asarray(e)) or np.isnan(d).any():
            raise ValueError(f"expected one step count (not NaN) per run and as many solved flags in sample {name}; "
                             f"got steps {d.tolist()} and solved {np.asarray(e).tolist()}")
    r = logrank_test(np.asarray(a_steps, float), np.asarray(b_steps, float),
                     event_observed_A=np.asarray(a_solved, bool), event_observed_B=np.asarray(b_solved, bool))
    return float(r.test_statistic), float(r.p_value)


def logrank_statistics(runs: pd.DataFrame, pairs: Sequence[tuple[tuple[str, str], tuple[str, str]]] | None = None,
                  confidence: float = 0.95) -> pd.DataFrame:
    """Log-rank tests for pairs of cells of the same world and budget (``pairs`` as in
    :func:`.robust.cell_pairs`: default the paper's pairs present, else every pair of a world's
    cells). Columns: env, a, b, claim, budget_a, budget_b, median_a, median_b, chi2, p
    (NaN where the budgets differ: not compared)."""
    cols = ["env", "a", "b", "claim", "budget_a", "budget_b", "median_a", "median_b", "chi2", "p"]
    rows = []
    for env, a, b, ga, gb in cell_pairs(runs, pairs):
        budget_a, budget_b = ga["max_iterations"].iloc[0], gb["max_iterations"].iloc[0]
        chi2, p = (logrank(ga["steps"], ga["solved"].astype(bool), gb["steps"], gb["solved"].astype(bool))
                   if budget_a == budget_b else (math.nan, math.nan))
        med = [median_steps(kaplan_meier(g["steps"], g["solved"].astype(bool), confidence))[0] for g in (ga, gb)]
        rows.append({"env": env, "a": pair_label(a), "b": pair_label(b), "claim": (a, b) in CLAIM_PAIRS,
                     "budget_a": budget_a, "budget_b": budget_b, "median_a": med[0], "median_b": med[1],
                     "chi2": chi2, "p": p})
    return pd.DataFrame(rows, columns=cols)
