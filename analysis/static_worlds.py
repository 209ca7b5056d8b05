# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Static worlds (3x3, 4x4, 5x5)
#
# Tables res3, res4, res5 and scaling, Figures box and best_20, and the wall-clock table of
# Hohenfeld et al. (IEEE Access 2024), computed from a sweep's logs with `qdrl_torchrl.analysis`,
# each beside the paper's published numbers; then the statistics the paper does not give: IQM
# with stratified-bootstrap intervals, probability of improvement and performance profiles
# (rliable), Kaplan-Meier medians and log-rank tests (lifelines).
#
# The sweep roots come from the environment variable `QDRL_SWEEP_ROOT` (default `runs/`,
# relative to the repository root; several separated by `:`, read as one sweep). Nothing is written; everything is displayed. The same output
# as files: `python -m qdrl_torchrl.analysis report <sweep_root> --out <dir>`.

# %%
# %matplotlib inline

import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import Markdown, display

from qdrl_torchrl.analysis import (
    aggregate_steps,
    best_configurations,
    budget_summary,
    budget_warning,
    improvement_statistics,
    km_statistics,
    logrank_statistics,
    performance_profiles,
    load_sweep,
    notebook_sweep_roots,
    results_comparison_table,
    results_table,
    scaling_comparison_table,
    scaling_statistics,
    scaling_table,
    step_statistics,
    wallclock_statistics,
    wallclock_table,
)
from qdrl_torchrl.analysis import figures, tables

pd.set_option("display.width", 200)
pd.set_option("display.max_columns", 40)

ROOTS = notebook_sweep_roots()  # $QDRL_SWEEP_ROOT (several: os.pathsep between), else runs/
print("sweep root:", ", ".join(str(r.resolve()) for r in ROOTS))
MISSING = [r for r in ROOTS if not r.is_dir()]

# %% [markdown]
# ## Load the runs
# One row per run (`data.runs`) and one per (run, evaluation step) (`data.evals`); runs without
# `summary.json` (incomplete or crashed) and unreadable ones are skipped and listed.

# %%
data = load_sweep(ROOTS) if not MISSING else None
if data is None:
    print(f"{', '.join(map(str, MISSING))}: not a directory: set QDRL_SWEEP_ROOT to sweep roots")
else:
    print(data.describe())
    print(budget_summary(data.runs))
    print(budget_warning(data.runs) or "every budget is the paper's")
    display(data.skipped)
    static = data.runs[data.runs["env"].isin(["3x3", "4x4", "5x5"])]
    display(static.groupby(["env", "arch", "size_label"], sort=False).size().rename("runs").to_frame())

# %% [markdown]
# ## Tables res3, res4, res5
# Training steps to solve per configuration (unsolved runs count as `max_iterations`; std with
# ddof=0 as in the paper). **Bold**: best of its architecture per column; *best*: lowest mean of
# its architecture; *<75%*: fewer than 75 % of runs solved (the paper's red rows).

# %%
stats = step_statistics(data.runs) if data is not None else pd.DataFrame()
for env in ["3x3", "4x4", "5x5"]:
    if len(stats) and (stats["env"] == env).any():
        display(Markdown(results_table(stats, env).to_markdown()))
        display(Markdown(results_comparison_table(stats, env).to_markdown()))
    else:
        print(f"no complete {env} runs")

# %% [markdown]
# ## Table scaling: the paper's eight selected configurations

# %%
if len(stats):
    sc = scaling_statistics(stats)
    display(Markdown(scaling_table(sc).to_markdown()))
    display(Markdown(scaling_comparison_table(sc).to_markdown()))
    display(best_configurations(stats))

# %% [markdown]
# ## Figure box: training steps per configuration (worlds x architectures)

# %%
if len(stats):
    fig = figures.plot_box(data.runs)
    display(fig)
    plt.close(fig)

# %% [markdown]
# ## Figure best_20: eval reward of the best configuration per architecture
# Mean over seeds with a 95 % Student-t band; runs that solved early are carried forward at
# their last evaluation; negative rewards drawn x0.1 as in the paper.

# %%
if len(stats):
    thresholds = data.runs.dropna(subset=["solved_threshold"]).groupby("env")["solved_threshold"].first().to_dict()
    fig = figures.plot_best(data.evals, stats, thresholds=thresholds)
    display(fig)
    plt.close(fig)

# %% [markdown]
# ## Wall-clock seconds per 1,000 training steps

# %%
if data is not None and len(data.runs):
    display(Markdown(wallclock_table(wallclock_statistics(data.runs)).to_markdown()))

# %% [markdown]
# ## Beyond the paper: IQM, probability of improvement, performance profiles (rliable)
# Interquartile mean, median and mean of training steps with 95 % stratified-bootstrap
# intervals; unsolved runs count as the budget, a censored value (the run needed more), so
# these are lower bounds where a cell has unsolved runs. P(A < B): the probability that a run of
# A needs fewer steps than a run of B, for the paper's pairs of Sec. V. Profiles: the fraction of
# runs solved by step t.

# %%
if len(stats):
    display(Markdown(tables.aggregates_table(aggregate_steps(data.runs)).to_markdown()))
    display(Markdown(tables.improvement_table(improvement_statistics(data.runs)).to_markdown()))
    fig = figures.plot_profiles(performance_profiles(data.runs))
    display(fig)
    plt.close(fig)

# %% [markdown]
# ## Beyond the paper: Kaplan-Meier and log-rank (lifelines)
# Steps to solve as censored data: the median with its interval ("beyond" the budget when fewer
# than half the runs solve), beside the paper's mean with unsolved runs counted as the budget.

# %%
if len(stats):
    display(Markdown(tables.kaplan_meier_table(km_statistics(data.runs)).to_markdown()))
    display(Markdown(tables.logrank_table(logrank_statistics(data.runs)).to_markdown()))
