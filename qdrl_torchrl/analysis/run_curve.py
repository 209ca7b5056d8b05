"""The learning curve of one run, drawn from its scalars: ``<run_dir>/curve.png``.

Four panels against the training iteration: the greedy evaluation reward (mean and +-1 std over
the evaluation episodes) with the world's solve threshold, the training episode reward (each
episode and a moving mean), the TD loss (log scale) and epsilon. Redraw it with
``python -m qdrl_torchrl.analysis plot <run_dir>``. Uses matplotlib's object API only (no pyplot
state, no backend choice), so a training process can call it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from qdrl_torchrl.rundir import RunDir

from .loading import load_run_record

PANELS = ("eval/reward_mean", "train/episode_reward", "train/loss", "train/epsilon")


def plot_run(run_dir: str | Path) -> Figure:
    """The four-panel learning curve of ``run_dir``; raises ``ValueError`` for a run without scalars."""
    run_dir = Path(run_dir)
    row, _ = load_run_record(run_dir)
    rd = RunDir(run_dir)
    series = {name: rd.read_scalar(name) for name in (*PANELS, "eval/reward_std")}
    # fixed margins: matplotlib's constrained layout would double the cost of every run's savefig
    fig = Figure(figsize=(7.0, 8.0))
    axes = fig.subplots(len(PANELS), 1, sharex=True,
                        gridspec_kw=dict(left=0.14, right=0.97, top=0.95, bottom=0.06, hspace=0.1))
    ev, std = series["eval/reward_mean"], series["eval/reward_std"].reindex(series["eval/reward_mean"].index)
    ax = axes[0]
    if len(ev):
        ax.plot(ev.index, ev.to_numpy(), "o-", ms=3, color="tab:blue", label="greedy evaluation (mean)")
        ax.fill_between(ev.index, ev - std.fillna(0), ev + std.fillna(0), color="tab:blue", alpha=0.2,
                        label="+-1 std over episodes")
    if not np.isnan(row["solved_threshold"]):
        ax.axhline(row["solved_threshold"], color="tab:red", ls="--", lw=1,
                   label=f"solve threshold {row['solved_threshold']:g}")
    ax.set_ylabel("eval reward")
    ax.legend(loc="lower right", fontsize=7)
    ep = series["train/episode_reward"]
    ax = axes[1]
    if len(ep):
        ax.plot(ep.index, ep.to_numpy(), ".", ms=2, color="grey", alpha=0.5, label="episode")
        ax.plot(ep.index, ep.rolling(20, min_periods=1).mean().to_numpy(), color="black", lw=1,
                label="mean of 20 episodes")
        ax.legend(loc="lower right", fontsize=7)
    ax.set_ylabel("episode reward")
    loss = series["train/loss"]
    ax = axes[2]
    if len(loss):
        ax.plot(loss.index, loss.to_numpy(), color="tab:purple", lw=1)
        if (loss > 0).all():
            ax.set_yscale("log")
    ax.set_ylabel("loss")
    eps = series["train/epsilon"]
    axes[3].plot(eps.index, eps.to_numpy(), color="tab:green", lw=1)
    axes[3].set_ylabel("epsilon")
    axes[3].set_xlabel("training iteration")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.align_ylabels(axes)
    status = ("solved at iteration %d" % row["steps_to_solve"] if row["solved"] is True
              else "not solved" if row["solved"] is False else row["status"])
    fig.suptitle(f"{row['run_name']}: {status}", fontsize=10)
    return fig


def save_run_curve(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Draw :func:`plot_run` to ``out`` (default ``<run_dir>/curve.png``, 120 dpi); returns the path."""
    out = Path(out) if out is not None else RunDir(run_dir).curve_path
    if out.is_symlink():  # never written through: the link's target may be anywhere
        raise ValueError(f"{out} is a symbolic link; expected a file or nothing there (remove the link)")
    plot_run(run_dir).savefig(out, dpi=120)
    return out
