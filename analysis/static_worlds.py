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
# each beside the paper's published numbers.
#
# The sweep root comes from the environment variable `QDRL_SWEEP_ROOT` (default `runs/`,
# relative to the repository root). Nothing is written; everything is displayed. The same output
# as files: `python -m qdrl_torchrl.analysis report <sweep_root> --out <dir>`.

# %%
# %matplotlib inline

import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import Markdown, display

from qdrl_torchrl.analysis import (
    best_configurations,
    load_sweep,
    notebook_sweep_root,
    results_comparison_table,
    results_table,
    scaling_comparison_table,
    scaling_statistics,
    scaling_table,
    step_statistics,
    wallclock_statistics,
    wallclock_table,
)
from qdrl_torchrl.analysis import figures

pd.set_option("display.width", 200)
pd.set_option("display.max_columns", 40)

ROOT = notebook_sweep_root()  # $QDRL_SWEEP_ROOT, else runs/ (relative: the repo root's)
print("sweep root:", ROOT.resolve())

# %% [markdown]
# ## Load the runs
# One row per run (`data.runs`) and one per (run, evaluation step) (`data.evals`); runs without
# `summary.json` (incomplete or crashed) and unreadable ones are skipped and listed.

# %%
data = load_sweep(ROOT) if ROOT.is_dir() else None
if data is None:
    print(f"{ROOT} is not a directory: set QDRL_SWEEP_ROOT to a sweep root")
else:
    print(data.describe())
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
