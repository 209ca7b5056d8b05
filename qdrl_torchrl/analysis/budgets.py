"""The budget (``max_iterations``) of every configuration a sweep holds, and the one-line warning
when runs of a budget other than the paper's are compared with the paper.

A run's training steps are capped by its budget: an unsolved run counts as ``max_iterations``
(the paper's 50,000 in the static worlds, 100,000 in the dynamic one; Table hyper). A sweep trained
for 3,000 iterations has smaller means than the paper's for that reason alone, so every report
states its budgets, warns when it sets them beside the paper's, and never ranks configurations of
different budgets against each other (:mod:`.tables`, :mod:`.robust`).

>>> import pandas as pd
>>> runs = pd.DataFrame({"env": "3x3", "arch": "nn", "size_label": "(16;8)", "params": 227,
...                      "max_iterations": [300, 300]})
>>> budget_warning(runs)
"warning: runs compared with the paper at another budget: 3x3 trained for 300 iterations, the paper's 50,000"
"""
from __future__ import annotations

import math

import pandas as pd

from .paper_results import PAPER_BUDGETS
from .statistics import CONFIG_KEYS, order_configs

__all__ = ["budget_statistics", "budget_summary", "budget_warning"]


def _fmt(x) -> str:
    return f"{int(x):,}"


def budget_statistics(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration: env, arch, size_label, params, n_runs, budgets (its runs'
    distinct ``max_iterations``, as text: ``"300"``, ``"300, 50,000"``; ``"–"`` unknown),
    max_iterations (the one budget; NaN if several), paper_budget (NaN for a world not in the paper)."""
    cols = ["env", "arch", "size_label", "params", "n_runs", "budgets", "max_iterations", "paper_budget"]
    if runs.empty:
        return pd.DataFrame(columns=cols)
    rows = []
    for (env, arch, size), g in runs.groupby(CONFIG_KEYS, sort=False):
        b = sorted(g["max_iterations"].dropna().unique())
        rows.append({"env": env, "arch": arch, "size_label": size, "params": g["params"].iloc[0], "n_runs": len(g),
                     "budgets": ", ".join(map(_fmt, b)) or "–",
                     "max_iterations": float(b[0]) if len(b) == 1 else math.nan,
                     "paper_budget": PAPER_BUDGETS.get(env, math.nan)})
    return order_configs(pd.DataFrame(rows, columns=cols))


def _by_world(runs: pd.DataFrame) -> dict[str, list[int]]:
    return {env: sorted(int(b) for b in g["max_iterations"].dropna().unique())
            for env, g in runs.groupby("env", sort=False)}


def budget_summary(runs: pd.DataFrame) -> str:
    """One line: each world's budgets, with how many runs had each."""
    parts = []
    for env, g in runs.groupby("env", sort=False):
        counts = g["max_iterations"].value_counts().sort_index()
        parts.append(f"{env} " + ", ".join(f"{_fmt(b)} ({n} run{'s' * (n != 1)})" for b, n in counts.items()))
    return "budget (max_iterations): " + "; ".join(parts) if parts else "budget (max_iterations): no runs"


def budget_warning(runs: pd.DataFrame) -> str | None:
    """The one warning line when some world of the paper has runs of another budget (the report
    sets every such world beside the paper); None when every budget is the paper's."""
    worlds: dict[tuple[str, int], list[str]] = {}  # (other budgets, paper's) -> worlds
    for env, budgets in _by_world(runs).items():
        paper = PAPER_BUDGETS.get(env)
        other = [b for b in budgets if paper is not None and b != paper]
        if other:
            worlds.setdefault((" and ".join(map(_fmt, other)), paper), []).append(env)
    parts = [f"{' and '.join(envs)} trained for {other} iterations, the paper's {_fmt(paper)}"
             for (other, paper), envs in worlds.items()]
    return "warning: runs compared with the paper at another budget: " + "; ".join(parts) if parts else None
