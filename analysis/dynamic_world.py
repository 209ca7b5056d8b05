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
# # Dynamic world
#
# Table dyn_stats and Figure dyn_res of Hohenfeld et al. (IEEE Access 2024) from a sweep's logs,
# beside the paper's numbers. The sweep roots come from `QDRL_SWEEP_ROOT` (default `runs/`,
# relative to the repository root; several separated by `:`, read as one sweep); nothing is
# written.

# %%
# %matplotlib inline

import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import Markdown, display

from qdrl_torchrl.analysis import (
    curve_band,
    dyn_stats_comparison_table,
    dyn_stats_table,
    dynamic_statistics,
    load_sweep,
    notebook_sweep_roots,
    wallclock_statistics,
    wallclock_table,
)
from qdrl_torchrl.analysis import figures

pd.set_option("display.width", 200)
pd.set_option("display.max_columns", 40)

ROOTS = notebook_sweep_roots()  # $QDRL_SWEEP_ROOT (several: os.pathsep between), else runs/
print("sweep root:", ", ".join(str(r.resolve()) for r in ROOTS))
MISSING = [r for r in ROOTS if not r.is_dir()]

# %%
data = load_sweep(ROOTS) if not MISSING else None
if data is None:
    print(f"{', '.join(map(str, MISSING))}: not a directory: set QDRL_SWEEP_ROOT to sweep roots")
    evals = pd.DataFrame(columns=["env"])
else:
    print(data.describe())
    display(data.skipped)
    evals = data.evals[data.evals["env"] == "dynamic"]
    print(f"{evals['run_id'].nunique()} dynamic-world runs, {len(evals)} evaluations")

# %% [markdown]
# ## Table dyn_stats
# The evaluation step with the highest mean (over seeds) eval reward; mean and std (ddof=0, over
# seeds) of the eval reward and of the eval episodes that reached the goal at that step.

# %%
dyn = dynamic_statistics(evals) if len(evals) else pd.DataFrame()
if len(dyn):
    display(Markdown(dyn_stats_table(dyn).to_markdown()))
    display(Markdown(dyn_stats_comparison_table(dyn).to_markdown()))
else:
    print("no dynamic-world runs")

# %% [markdown]
# ## Figure dyn_res
# Mean over seeds with 95 % Student-t bands; negative rewards drawn x0.1 as in the paper.

# %%
if len(evals):
    fig = figures.plot_dynamic(evals)
    display(fig)
    plt.close(fig)

# %% [markdown]
# ## The curves as numbers (last five evaluations of each configuration)

# %%
if len(evals):
    band = curve_band(evals, "reward_mean")
    display(band.groupby(["arch", "size_label"], sort=False).tail(5))

# %% [markdown]
# ## Wall-clock seconds per 1,000 training steps

# %%
if data is not None and len(data.runs):
    dyn_runs = data.runs[data.runs["env"] == "dynamic"]
    if len(dyn_runs):
        display(Markdown(wallclock_table(wallclock_statistics(dyn_runs)).to_markdown()))
