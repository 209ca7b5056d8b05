"""The paper's figures from sweep DataFrames (matplotlib, Agg backend; no seaborn).

* :func:`plot_box` -- Figure box: training steps per configuration, worlds (rows) x
  architectures (columns); box = quartiles and median, whiskers 1.5 IQR, fliers.
* :func:`plot_best` -- Figure best_20: mean eval reward with a 95 % bootstrap band of the best
  configuration (lowest mean steps) of each architecture, one panel per static world.
* :func:`plot_dynamic` -- Figure dyn_res: eval reward (left) and goals reached (right) over
  training in the dynamic world, mean and 95 % band over seeds (the goals band is clipped to 0..episodes).
* :func:`plot_curves` -- Figure curves (beyond the paper): the mean eval reward and band of every
  configuration, worlds (rows) x architectures (columns).
* :func:`plot_profiles` -- Figure profiles (beyond the paper): the fraction of runs solved by
  step t per configuration with bootstrap bands (rliable's performance profiles).
* :func:`plot_variants` -- Figure variants (beyond the paper): a circuit executed more than one
  way (exact values, finite shots, parameter shift, gate noise), the mean eval reward and band
  of each way, one panel per world and circuit.

Bands are the 95 % bootstrap interval of the mean over seeds (:func:`.returns.bootstrap_band`),
clipped to the return range the world allows (:func:`.returns.return_range`). As in the paper,
negative rewards are drawn scaled by ``negative_scale`` (default 0.1) for readability; pass 1.0
for raw values. Runs that stopped early are carried forward (see
:func:`.statistics.carry_forward`); in best_20 all curves of a panel are padded to the panel's last
evaluation step, as the paper's were. Every function returns the Figure; :func:`save_figure` writes
PNG and PDF. The backend is left to the caller (the CLI selects Agg; notebooks keep inline).
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .loading import ARCH_LABELS, ARCH_ORDER, STATIC_ENVS
from .returns import bootstrap_band, return_range
from .statistics import best_configurations, execution_variants, order_configs

__all__ = ["plot_box", "plot_best", "plot_curves", "plot_dynamic", "plot_variants", "plot_profiles", "execution_variants", "save_figure", "scale_negative",
           "ARCH_COLORS"]

#: One colour of matplotlib's default cycle per architecture, in the architectures' order.
ARCH_COLORS = {arch: f"C{i}" for i, arch in enumerate(ARCH_ORDER)}


def scale_negative(y, factor: float = 0.1):
    """Multiply negative values by ``factor`` (the paper's display convention)."""
    y = np.asarray(y, dtype=float)
    return np.where(y < 0, y * factor, y)


def save_figure(fig: plt.Figure, out_dir: str | Path, name: str) -> list[Path]:
    """Write ``<out_dir>/<name>.png`` (150 dpi) and ``.pdf``; returns both paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.png", out_dir / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=150, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight")
    return paths


def _archs(df: pd.DataFrame) -> list[str]:
    present = list(dict.fromkeys(df["arch"]))
    return [a for a in ARCH_ORDER if a in present] + [a for a in present if a not in ARCH_ORDER]


def plot_box(runs: pd.DataFrame, envs: Sequence[str] | None = None) -> plt.Figure:
    """Figure box: distribution over seeds of training steps for every configuration."""
    r = runs[(runs["status"] == "complete") & runs["steps"].notna()]
    if envs is None:
        envs = [e for e in STATIC_ENVS if e in set(r["env"])] or list(dict.fromkeys(r["env"]))
    archs = _archs(r) if len(r) else ARCH_ORDER
    fig, axes = plt.subplots(max(len(envs), 1), len(archs), squeeze=False, sharey=True,
                             figsize=(4.2 * len(archs), 3.0 * max(len(envs), 1)))
    ymax = float(r["max_iterations"].max()) if len(r) and r["max_iterations"].notna().any() else None
    for i, env in enumerate(envs):
        for j, arch in enumerate(archs):
            ax = axes[i, j]
            g = r[(r["env"] == env) & (r["arch"] == arch)]
            cfgs = order_configs(g.drop_duplicates("size_label")[["env", "arch", "size_label", "params"]])
            data = [g.loc[g["size_label"] == s, "steps"].to_numpy() for s in cfgs["size_label"]]
            if data:
                ax.boxplot(data, tick_labels=[str(s).replace("L=", "") for s in cfgs["size_label"]],
                           patch_artist=True, boxprops={"facecolor": ARCH_COLORS.get(arch, "grey"), "alpha": 0.5},
                           medianprops={"color": "black"}, flierprops={"markersize": 3})
                ax.tick_params(axis="x", labelrotation=45, labelsize=7)
            else:
                ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)
                ax.set_xticks([])
            if ymax:
                ax.set_ylim(0, ymax * 1.05)
            if i == 0:
                ax.set_title(ARCH_LABELS.get(arch, arch))
            if j == 0:
                ax.set_ylabel(f"{env}\ntraining steps")
            if i == len(envs) - 1:
                ax.set_xlabel("units (u1;u2)" if arch == "nn" else "layers L")
            ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return fig


def _band(ax, band: pd.DataFrame, label: str, color: str, scale: float, lower: float | None = None,
          upper: float | None = None) -> None:
    x = band["step"].to_numpy(float)
    ax.plot(x, scale_negative(band["mean"], scale), color=color, label=label, lw=1.2)
    if band["lo"].notna().any():
        lo, hi = scale_negative(band["lo"], scale), scale_negative(band["hi"], scale)
        if lower is not None:
            lo = np.maximum(lo, lower)
        if upper is not None:
            hi = np.minimum(hi, upper)
        ax.fill_between(x, lo, hi, color=color, alpha=0.25, lw=0)


def _reward_band(evals: pd.DataFrame, env: str, confidence: float = 0.95, grid=None) -> pd.DataFrame:
    """The mean eval reward with its bootstrap band, inside the world's return range."""
    return bootstrap_band(evals, "reward_mean", return_range(env), confidence, grid=grid)


def plot_best(evals: pd.DataFrame, stats: pd.DataFrame, negative_scale: float = 0.1,
              confidence: float = 0.95, thresholds: dict[str, float] | None = None) -> plt.Figure:
    """Figure best_20: mean eval reward and band of each architecture's best configuration.

    ``stats`` is :func:`.statistics.step_statistics` output (it defines "best");
    ``thresholds`` (world -> solved threshold) draws a dashed line where given.
    """
    best = best_configurations(stats) if len(stats) else stats
    envs = [e for e in STATIC_ENVS if len(best) and e in set(best["env"])]
    fig, axes = plt.subplots(1, max(len(envs), 1), squeeze=False, figsize=(5 * max(len(envs), 1), 3.6))
    for j, env in enumerate(envs):
        ax = axes[0, j]
        bw = best[best["env"] == env]
        sel = [evals[(evals["env"] == env) & (evals["arch"] == b["arch"]) & (evals["size_label"] == b["size_label"])]
               for _, b in bw.iterrows()]
        grid = sorted(set().union(*[set(e["step"]) for e in sel])) if sel else None  # pad to a common length
        for (_, b), ev in zip(bw.iterrows(), sel):
            band = _reward_band(ev, env, confidence, grid=grid)
            label = f"{ARCH_LABELS.get(b['arch'], b['arch'])} {b['size_label']} (n={int(b['n_runs'])})"
            _band(ax, band, label, ARCH_COLORS.get(b["arch"], "grey"), negative_scale)
        if thresholds and env in thresholds and thresholds[env] is not None and not pd.isna(thresholds[env]):
            ax.axhline(thresholds[env], color="k", ls="--", lw=0.8, label="threshold")
        ax.set_title(env)
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    if not envs:
        axes[0, 0].text(0.5, 0.5, "no static-world runs", ha="center", va="center",
                        transform=axes[0, 0].transAxes)
    ylabel = "mean eval reward" + (f" (negatives x{negative_scale:g})" if negative_scale != 1 else "")
    axes[0, 0].set_ylabel(ylabel)
    fig.tight_layout()
    return fig


def plot_dynamic(evals: pd.DataFrame, env: str = "dynamic", negative_scale: float = 0.1,
                 confidence: float = 0.95, episodes: int | None = None) -> plt.Figure:
    """Figure dyn_res: eval reward (left) and number of goals reached (right) over training.

    The goals band is clipped to what can happen: 0 to ``episodes`` (the episodes per evaluation)."""
    ev = evals[evals["env"] == env] if len(evals) else evals
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    if len(ev):
        cfgs = order_configs(ev.drop_duplicates(["env", "arch", "size_label"])[["env", "arch", "size_label", "params"]])
        for _, c in cfgs.iterrows():
            g = ev[(ev["arch"] == c["arch"]) & (ev["size_label"] == c["size_label"])]
            n = g["run_id"].nunique()
            label = f"{ARCH_LABELS.get(c['arch'], c['arch'])} {c['size_label']} (n={n})"
            color = ARCH_COLORS.get(c["arch"], "grey")
            _band(axes[0], _reward_band(g, env, confidence), label, color, negative_scale)
            _band(axes[1], bootstrap_band(g, "goals", (0.0, episodes if episodes else np.inf), confidence), label,
                  color, 1.0, lower=0.0, upper=episodes)
    else:
        for ax in axes:
            ax.text(0.5, 0.5, f"no {env} runs", ha="center", va="center", transform=ax.transAxes)
    axes[0].set_ylabel("mean eval reward" + (f" (negatives x{negative_scale:g})" if negative_scale != 1 else ""))
    axes[1].set_ylabel("eval episodes reaching the goal")
    for ax in axes:
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        if len(ev):
            ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def plot_variants(evals: pd.DataFrame, runs: pd.DataFrame, negative_scale: float = 0.1, confidence: float = 0.95,
                  thresholds: dict[str, float] | None = None) -> plt.Figure | None:
    """Figure variants: for every circuit run more than one way (:func:`execution_variants`), the
    mean eval reward and 95 % band of each way, one panel per circuit; None when there is none.
    Each way keeps its colour across the panels (exact values: C0), so that, e.g., ``N1000 shift``
    of one circuit reads against the same way of another."""
    groups = execution_variants(runs)
    if not groups:
        return None
    def way(size: str, label: str) -> str:  # the execution_variant tokens after the size ("" exact)
        return label[len(size):].strip()

    ways = [way(size, label) for _, _, size, labels in groups for label in labels]
    colour = {w: f"C{i}" for i, w in enumerate(sorted(dict.fromkeys(ways), key=lambda w: (w != "", w)))}
    fig, axes = plt.subplots(1, len(groups), squeeze=False, figsize=(5 * len(groups), 3.6))
    for ax, (env, arch, size, labels) in zip(axes[0], groups):
        sel = [evals[(evals["env"] == env) & (evals["arch"] == arch) & (evals["size_label"] == label)]
               for label in labels]
        grid = sorted(set().union(*[set(e["step"]) for e in sel]))
        for label, ev in zip(labels, sel):
            _band(ax, _reward_band(ev, env, confidence, grid=grid), f"{label} (n={ev['run_id'].nunique()})",
                  colour[way(size, label)], negative_scale)
        if thresholds and thresholds.get(env) is not None and not pd.isna(thresholds[env]):
            ax.axhline(thresholds[env], color="k", ls="--", lw=0.8, label="threshold")
        ax.set_title(f"{env}, {ARCH_LABELS.get(arch, arch)} {size}")
        ax.set_xlabel("training steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0, 0].set_ylabel("mean eval reward" + (f" (negatives x{negative_scale:g})" if negative_scale != 1 else ""))
    fig.tight_layout()
    return fig


def plot_profiles(profiles: pd.DataFrame) -> plt.Figure:
    """Figure profiles (beyond the paper): the fraction of runs solved by training step t per
    configuration, one panel per world, with the 95 % stratified-bootstrap bands, drawn by rliable's
    ``plot_utils.plot_performance_profiles``. ``profiles``: :func:`.robust.performance_profiles`.
    An unsolved run never counts as solved, so a curve ends at the cell's fraction solved by its
    budget; a configuration trained for another budget than the rest of its world says so in its label."""
    from rliable import plot_utils

    envs = [e for e in STATIC_ENVS if e in set(profiles["env"])] + sorted(set(profiles["env"]) - set(STATIC_ENVS))
    fig, axes = plt.subplots(1, max(len(envs), 1), squeeze=False, figsize=(5 * max(len(envs), 1), 3.8))
    for ax, env in zip(axes[0], envs):
        p = profiles[profiles["env"] == env]
        cfgs = order_configs(p.drop_duplicates(["env", "arch", "size_label", "max_iterations"]).assign(params=np.nan))
        several = p["max_iterations"].nunique() > 1
        curves, bands, colours = {}, {}, {}
        longest = p[p["max_iterations"] == p["max_iterations"].max()]
        steps = longest[(longest["arch"] == longest["arch"].iloc[0])
                        & (longest["size_label"] == longest["size_label"].iloc[0])]["step"].to_numpy(float)
        for i, c in enumerate(cfgs.itertuples()):
            g = p[(p["arch"] == c.arch) & (p["size_label"] == c.size_label) & (p["max_iterations"] == c.max_iterations)]
            label = f"{ARCH_LABELS.get(c.arch, c.arch)} {c.size_label}" + (
                f" (budget {int(c.max_iterations):,})" if several else "")
            grid = np.interp(steps, g["step"], g["solved_frac"], right=np.nan)
            curves[label] = grid
            bands[label] = (np.interp(steps, g["step"], g["lo"], right=np.nan),
                            np.interp(steps, g["step"], g["hi"], right=np.nan))
            colours[label] = f"C{i % 10}"
        plot_utils.plot_performance_profiles(curves, steps, performance_profile_cis=bands, ax=ax, colors=colours,
                                             xlabel="training steps t", ylabel="fraction of runs solved by t",
                                             labelsize="medium", ticklabelsize="small")
        ax.set_title(env)
        ax.legend(fontsize=7, loc="lower right")
    if not envs:
        axes[0, 0].text(0.5, 0.5, "no runs with a solve threshold", ha="center", va="center",
                        transform=axes[0, 0].transAxes)
    fig.tight_layout()
    return fig


def plot_curves(evals: pd.DataFrame, negative_scale: float = 0.1, confidence: float = 0.95,
                thresholds: dict[str, float] | None = None) -> plt.Figure:
    """Figure curves: the mean eval reward of every configuration present with its bootstrap band
    inside the world's return range, worlds (rows) x architectures (columns), each panel's curves
    padded to its last evaluation."""
    envs = [e for e in STATIC_ENVS if e in set(evals["env"])] + sorted(set(evals["env"]) - set(STATIC_ENVS)) \
        if len(evals) else []
    archs = _archs(evals) if len(evals) else ARCH_ORDER[:1]
    fig, axes = plt.subplots(max(len(envs), 1), len(archs), squeeze=False, sharey="row",
                             figsize=(4.6 * len(archs), 3.2 * max(len(envs), 1)))
    for i, env in enumerate(envs):
        for j, arch in enumerate(archs):
            ax = axes[i, j]
            ev = evals[(evals["env"] == env) & (evals["arch"] == arch)]
            cfgs = order_configs(ev.drop_duplicates("size_label")[["env", "arch", "size_label", "params"]])
            grid = sorted(set(ev["step"])) if len(ev) else None
            for k, size in enumerate(cfgs["size_label"]):
                g = ev[ev["size_label"] == size]
                _band(ax, _reward_band(g, env, confidence, grid=grid), f"{size} (n={g['run_id'].nunique()})",
                      f"C{k % 10}", negative_scale)
            if thresholds and thresholds.get(env) is not None and not pd.isna(thresholds[env]):
                ax.axhline(thresholds[env], color="k", ls="--", lw=0.8)
            if not len(ev):
                ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)
            else:
                ax.legend(fontsize=6, loc="lower right")
            if i == 0:
                ax.set_title(ARCH_LABELS.get(arch, arch))
            if j == 0:
                ax.set_ylabel(f"{env}\nmean eval reward" + (f" (neg. x{negative_scale:g})" if negative_scale != 1 else ""))
            if i == len(envs) - 1:
                ax.set_xlabel("training steps")
            ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
