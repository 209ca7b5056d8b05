"""All tables and figures of a sweep, from its logs alone, written to one output directory.

Layout written by :func:`build_report` (``out``)::

    report.md                 index: what was loaded/skipped, every table, links to figures
    runs.csv, evals.csv       the tidy DataFrames (one row per run / per run and eval step)
    skipped.csv               run directories left out, with the reason
    tables/<name>.md, .tex    budgets; res3 res4 res5 (+ _vs_paper), scaling (+ _vs_paper),
                              aggregates, improvement, kaplan_meier, logrank (worlds with a solve
                              threshold), returns (final and best evaluation returns),
                              dyn_stats (+ _vs_paper), wallclock, executions
                              (PQC runs), variants (a circuit run more than one way) -- those the
                              sweep has data for
    figures/<name>.png, .pdf  box, best_20, curves (every configuration), profiles, dyn_res, variants

The report states the budget (``max_iterations``) of every configuration it reads and, when runs
of a budget other than the paper's are set beside the paper, says so in one line (``Report.warnings``,
the top of report.md, the command's output). Bootstrap intervals are seeded (``seed``): the same
logs give the same report.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from . import budgets, figures, returns, robust, statistics, survival, tables
from .loading import STATIC_ENVS, SweepData, load_sweep

__all__ = ["EmptySweepError", "Report", "build_tables", "build_report"]


class EmptySweepError(RuntimeError):
    """No usable run under the sweep root (the message says what was found instead)."""


@dataclass
class Report:
    out: Path
    data: SweepData
    tables: dict[str, tables.Table] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    budget: str = ""
    warnings: list[str] = field(default_factory=list)

    def describe(self) -> str:
        return (f"{self.data.describe()}; wrote {len(self.tables)} tables and "
                f"{sum(p.suffix == '.png' for p in self.files)} figures to {self.out}")


def build_tables(data: SweepData, reps: int = robust.REPS, seed: int = 0) -> dict[str, tables.Table]:
    """Every table the sweep has data for, keyed by name (see the module docstring); ``reps`` and
    ``seed``: the bootstrap's replications and seed (:mod:`.robust`)."""
    runs, evals = data.runs, data.evals
    out: dict[str, tables.Table] = {}
    bs = budgets.budget_statistics(runs)
    if len(bs):
        out["budgets"] = tables.budgets_table(bs)
    stats = statistics.step_statistics(runs)
    for env in STATIC_ENVS:
        if len(stats) and (stats["env"] == env).any():
            t = tables.results_table(stats, env)
            out[t.name] = t
            c = tables.results_comparison_table(stats, env)
            out[c.name] = c
    if len(stats) and stats["env"].isin(STATIC_ENVS).any():
        sc = statistics.scaling_statistics(stats)
        out["scaling"] = tables.scaling_table(sc)
        out["scaling_vs_paper"] = tables.scaling_comparison_table(sc)
    agg = robust.aggregate_steps(runs, reps=reps, seed=seed)
    if len(agg):
        out["aggregates"] = tables.aggregates_table(agg)
        out["improvement"] = tables.improvement_table(robust.improvement_statistics(runs, reps=reps, seed=seed))
        out["kaplan_meier"] = tables.kaplan_meier_table(survival.km_statistics(runs))
        out["logrank"] = tables.logrank_table(survival.logrank_statistics(runs))
    ret = returns.returns_statistics(runs, reps=reps, seed=seed)
    if len(ret):
        out["returns"] = tables.returns_table(ret)
    dyn = statistics.dynamic_statistics(evals)
    if len(dyn):
        out["dyn_stats"] = tables.dyn_stats_table(dyn)
        out["dyn_stats_vs_paper"] = tables.dyn_stats_comparison_table(dyn)
    wc = statistics.wallclock_statistics(runs)
    if len(wc):
        out["wallclock"] = tables.wallclock_table(wc)
    ex = statistics.execution_statistics(runs)
    if len(ex):
        out["executions"] = tables.executions_table(ex)
    vs = statistics.variant_statistics(runs)
    if len(vs):
        out["variants"] = tables.variants_table(vs)
    return out


def _thresholds(runs: pd.DataFrame) -> dict[str, float]:
    t = runs.dropna(subset=["solved_threshold"]).groupby("env")["solved_threshold"].first()
    return t.to_dict()


def build_report(sweep_root: str | Path | Sequence[str | Path], out: str | Path,
                 include_incomplete: bool = False, reps: int = robust.REPS, seed: int = 0) -> Report:
    """Load ``sweep_root`` (one directory, or a list of them read as one sweep: see
    :func:`~qdrl_torchrl.analysis.loading.load_sweep`), write every table (Markdown + LaTeX) and
    figure (PNG + PDF) to ``out``.

    Raises :class:`EmptySweepError` when no usable run is found (with counts of what was
    skipped and why), ``FileNotFoundError`` when ``sweep_root`` is not a directory.
    """
    data = load_sweep(sweep_root, include_incomplete=include_incomplete)
    root = ", ".join(map(str, data.roots))
    if data.runs.empty:
        msg = f"no usable runs under {root}: {data.describe()}."
        if data.n_skipped:
            reasons = "; ".join(f"{r.run_id}: {r.reason}" for r in data.skipped.head(5).itertuples())
            msg += f" First skipped: {reasons}"
        else:
            msg += (" Expected run directories (containing summary.json, meta.json or config.yaml) "
                    "at any depth below it.")
        raise EmptySweepError(msg)
    out = Path(out)
    (out / "tables").mkdir(parents=True, exist_ok=True)
    rep = Report(out=out, data=data, budget=budgets.budget_summary(data.runs))
    warning = budgets.budget_warning(data.runs)
    rep.warnings = [warning] if warning else []
    files = rep.files

    data.runs.to_csv(out / "runs.csv", index=False)
    data.evals.to_csv(out / "evals.csv", index=False)
    data.skipped.to_csv(out / "skipped.csv", index=False)
    files += [out / "runs.csv", out / "evals.csv", out / "skipped.csv"]

    rep.tables = build_tables(data, reps=reps, seed=seed)
    for name, t in rep.tables.items():
        for ext, text in (("md", t.to_markdown()), ("tex", t.to_latex())):
            p = out / "tables" / f"{name}.{ext}"
            p.write_text(text)
            files.append(p)

    fig_dir = out / "figures"
    stats = statistics.step_statistics(data.runs)
    made: list[str] = []
    if len(stats):
        static = data.evals[data.evals["env"].isin(set(stats["env"]))]
        for name, fig in (("box", figures.plot_box(data.runs)),
                          ("best_20", figures.plot_best(data.evals, stats, thresholds=_thresholds(data.runs))),
                          ("curves", figures.plot_curves(static, thresholds=_thresholds(data.runs)))):
            files += figures.save_figure(fig, fig_dir, name)
            plt.close(fig)
            made.append(name)
    if len(stats):
        profiles = robust.performance_profiles(data.runs, reps=reps, seed=seed)
        if len(profiles):
            fig = figures.plot_profiles(profiles)
            files += figures.save_figure(fig, fig_dir, "profiles")
            plt.close(fig)
            made.append("profiles")
    variants = figures.plot_variants(data.evals, data.runs, thresholds=_thresholds(data.runs))
    if variants is not None:  # a circuit run with exact values and with shots or noise
        files += figures.save_figure(variants, fig_dir, "variants")
        plt.close(variants)
        made.append("variants")
    if len(data.evals) and (data.evals["env"] == "dynamic").any():
        episodes = data.runs.loc[data.runs["env"] == "dynamic", "eval_episodes"].max()
        fig = figures.plot_dynamic(data.evals, episodes=None if pd.isna(episodes) else float(episodes))
        files += figures.save_figure(fig, fig_dir, "dyn_res")
        plt.close(fig)
        made.append("dyn_res")

    lines = [f"# Sweep report: {root}", "", data.describe() + ".", "", rep.budget + ".", ""]
    lines += [*(f"**{w}**" for w in rep.warnings), ""] if rep.warnings else []
    if data.n_skipped:
        lines += ["## Skipped run directories", "", "| run | status | reason |", "|---|---|---|"]
        lines += [f"| {r.run_id} | {r.status} | {r.reason} |" for r in data.skipped.itertuples()]
        lines.append("")
    lines += ["## Tables", ""]
    for name, t in rep.tables.items():
        lines += [t.to_markdown(), f"([LaTeX](tables/{name}.tex))", ""]
    if made:
        lines += ["## Figures", ""]
        lines += [f"![{n}](figures/{n}.png) ([PDF](figures/{n}.pdf))" for n in made]
        lines.append("")
    lines += ["Bands: the mean over seeds with its 95% bootstrap interval, clipped to the returns the world "
              "allows; runs that stopped early are carried forward at their last evaluation. Negative rewards drawn x0.1 (as in the paper). "
              "Profiles: the fraction of runs solved by step t (an unsolved run is censored at its budget and "
              f"never counts as solved) with 95% stratified-bootstrap bands ({reps:,} resamples, seed {seed})."]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    files.append(out / "report.md")
    return rep
