"""Analysis of sweeps: load run directories, compute the paper's statistics, make its tables
and figures (``docs/ANALYSIS.md``).

>>> from qdrl_torchrl.analysis import load_sweep, step_statistics, results_table  # doctest: +SKIP
>>> data = load_sweep("runs/")                                                      # doctest: +SKIP
>>> print(results_table(step_statistics(data.runs), "3x3").to_markdown())          # doctest: +SKIP

Command line: ``python -m qdrl_torchrl.analysis report <sweep_root> --out <dir>``.
"""
from .loading import (
    EVAL_COLUMNS,
    RUN_COLUMNS,
    SweepData,
    find_run_dirs,
    check_summary,
    load_run_record,
    load_sweep,
    notebook_sweep_root,
    notebook_sweep_roots,
    parse_run_name,
    read_scalar_csv,
    read_run_scalars,
    size_label,
)
from .statistics import (
    best_configurations,
    carry_forward,
    compare_steps,
    curve_band,
    dynamic_statistics,
    execution_statistics,
    execution_variants,
    mean_ci,
    scaling_statistics,
    step_statistics,
    t_quantile,
    variant_statistics,
    wallclock_statistics,
)
from .robust import aggregate_steps, improvement_statistics, performance_profiles, probability_of_improvement
from .survival import km_curves, km_statistics, logrank, logrank_statistics
from .budgets import budget_statistics, budget_summary, budget_warning
from .returns import bootstrap_band, return_range, returns_statistics
from .tables import (
    Table,
    dyn_stats_comparison_table,
    dyn_stats_table,
    executions_table,
    results_comparison_table,
    results_table,
    scaling_comparison_table,
    scaling_table,
    variants_table,
    wallclock_table,
)

__all__ = [
    "EVAL_COLUMNS", "RUN_COLUMNS", "SweepData", "check_summary", "find_run_dirs", "load_run_record", "load_sweep",
    "notebook_sweep_root", "notebook_sweep_roots", "parse_run_name", "read_scalar_csv", "read_run_scalars", "size_label",
    "best_configurations", "carry_forward", "compare_steps", "curve_band", "dynamic_statistics",
    "execution_statistics", "execution_variants", "mean_ci",
    "scaling_statistics", "step_statistics", "t_quantile", "variant_statistics", "wallclock_statistics",
    "aggregate_steps", "improvement_statistics", "performance_profiles", "probability_of_improvement",
    "km_curves", "km_statistics", "logrank", "logrank_statistics",
    "budget_statistics", "budget_summary", "budget_warning", "bootstrap_band", "return_range", "returns_statistics",
    "Table", "dyn_stats_comparison_table", "dyn_stats_table", "executions_table", "results_comparison_table",
    "results_table", "scaling_comparison_table", "scaling_table", "variants_table", "wallclock_table",
    "build_report", "EmptySweepError",
]


def __getattr__(name):  # report and figures import pyplot: load them on first use only
    if name in ("build_report", "EmptySweepError", "Report", "build_tables"):
        from . import report

        return getattr(report, name)
    raise AttributeError(name)
