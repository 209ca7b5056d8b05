"""Tables of the paper built from sweep statistics, rendered as Markdown and LaTeX.

Every builder returns a :class:`Table`: the numbers (``data``, a DataFrame) plus their rendering
(formatted cells, bold cells, a "Mark" column). ``Table.to_markdown()`` (pandas' ``to_markdown``)
and ``Table.to_latex()`` (pandas' ``Styler.to_latex``, booktabs) give the two text forms. Marks: ``best`` = lowest mean training steps of its
architecture in that world; ``<75%`` = fewer than 75 % of runs solved (the paper's red rows).
Bold = the best (lowest) value of a column within an architecture, as in the paper.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import pandas as pd

from . import paper_results as paper
from .loading import ARCH_LABELS, STATIC_ENVS
from .statistics import order_configs

__all__ = [
    "Table",
    "results_table",
    "results_comparison_table",
    "scaling_table",
    "scaling_comparison_table",
    "dyn_stats_table",
    "dyn_stats_comparison_table",
    "wallclock_table",
    "executions_table",
    "variants_table",
    "aggregates_table",
    "improvement_table",
    "kaplan_meier_table",
    "logrank_table",
    "budgets_table",
    "returns_table",
    "RES_TABLE_NAMES",
]

RES_TABLE_NAMES = {"3x3": "res3", "4x4": "res4", "5x5": "res5"}
STEP_STATS = ["mean", "median", "min", "max", "std"]


@dataclass
class Table:
    """A rendered table: ``headers`` (Markdown, LaTeX) per column, ``cells`` (strings), ``bold``
    (same shape, bools), ``groups`` (group id per row: a rule is drawn between groups)."""

    name: str
    caption: str
    headers: list[tuple[str, str]]
    cells: list[list[str]]
    bold: list[list[bool]]
    groups: list[str]
    data: pd.DataFrame
    notes: list[str] = field(default_factory=list)

    def _frame(self, headers: list[str], cells: list[list[str]], bold: str) -> pd.DataFrame:
        """The cells as a DataFrame of strings, bold cells wrapped in ``bold`` (a format string)."""
        rows = [[bold.format(c) if bb and c not in ("", "–") else c for c, bb in zip(row, b)]
                for row, b in zip(cells, self.bold)]
        if not rows:
            rows = [["–"] * len(headers)]
        return pd.DataFrame(rows, columns=headers)

    def to_markdown(self) -> str:
        """Caption in bold, then a pipe table (pandas' ``to_markdown``), then the notes."""
        df = self._frame([h for h, _ in self.headers], self.cells, "**{}**")
        lines = [f"**Table {self.name}.** {self.caption}", "",
                 df.to_markdown(index=False, tablefmt="pipe", disable_numparse=True, stralign="left")]
        for n in self.notes:
            lines += ["", n]
        return "\n".join(lines) + "\n"

    def to_latex(self) -> str:
        """A booktabs ``table`` (pandas' ``Styler.to_latex``), a rule between row groups."""
        cells = [[_tex_escape(c) for c in row] for row in self.cells]
        df = self._frame([t for _, t in self.headers], cells, "\\textbf{{{}}}")
        tex = df.style.hide(axis="index").to_latex(
            column_format="l" * 2 + "r" * (len(self.headers) - 2), hrules=True, environment="table",
            position="ht", position_float="centering", caption=_tex_escape(self.caption),
            label=f"tab:{self.name}")
        head, body = tex.split("\\midrule\n", 1)
        rows, tail = body.split("\\bottomrule\n", 1)
        rows = rows.splitlines()
        for i in reversed(range(1, len(self.groups))):
            if self.groups[i] != self.groups[i - 1]:
                rows.insert(i, "\\midrule")
        notes = "".join(f"\\par\\smallskip\\footnotesize {_tex_escape(n)}\n" for n in self.notes)
        tail = tail.replace("\\end{table}", notes + "\\end{table}")
        return head + "\\midrule\n" + "\n".join([*rows, ""]) + "\\bottomrule\n" + tail


def _tex_escape(s: str) -> str:
    rep = {"\\": "\\textbackslash{}", "&": "\\&", "%": "\\%", "#": "\\#", "_": "\\_",
           "–": "--", "≥": "$\\geq$", "±": "$\\pm$", "Δ": "$\\Delta$", "θ": "$\\theta$", "<": "$<$",
           ">": "$>$", "~": "\\textasciitilde{}", "^": "\\textasciicircum{}", "$": "\\$"}
    return "".join(rep.get(ch, ch) for ch in str(s))


def _fmt_int(x) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)) or pd.isna(x):
        return "–"
    return f"{int(round(float(x))):,}"


def _fmt_float(x, nd: int = 2) -> str:
    if x is None or pd.isna(x):
        return "–"
    return f"{float(x):,.{nd}f}"


def _fmt_interval(lo, hi, nd: int = 2) -> str:
    if lo is None or hi is None or pd.isna(lo) or pd.isna(hi):
        return "–"
    return f"[{float(lo):,.{nd}f}, {float(hi):,.{nd}f}]"


def _fmt_pct(ours, ref) -> str:
    if pd.isna(ours) or pd.isna(ref) or ref == 0:
        return "–"
    return f"{100.0 * (float(ours) - float(ref)) / float(ref):+.0f}%"


_CFG_HEADERS = [("Arch.", "Arch."), ("Config.", "Config."), ("\\|θ\\|", "$|\\theta|$")]


def _cfg_cells(arch: str, size: str, params) -> list[str]:
    return [ARCH_LABELS.get(arch, arch), size if arch == "nn" else str(size), _fmt_int(params)]


def _rank_groups(df: pd.DataFrame) -> list[str]:
    """Rows ranked against each other: one architecture and one budget (a configuration whose runs
    had different budgets, NaN, is ranked against none)."""
    return ["arch", "max_iterations"] if "max_iterations" in df else ["arch"]


def _best_mask(df: pd.DataFrame, cols: Sequence[str]) -> pd.DataFrame:
    """True where the value is the minimum of its column within its architecture and budget."""
    mask = pd.DataFrame(False, index=df.index, columns=list(cols))
    for _, g in df.groupby(_rank_groups(df), sort=False):
        if len(g) < 2:  # nothing to compare with
            continue
        for c in cols:
            v = pd.to_numeric(g[c], errors="coerce")
            if v.notna().any():
                mask.loc[v[v == v.min()].index, c] = True
    return mask


def _marks(stats: pd.DataFrame) -> pd.Series:
    best = pd.Series(False, index=stats.index)
    if not stats.empty:
        s = stats.sort_values(["mean", "params"], kind="stable")
        best.loc[s.groupby(_rank_groups(s), sort=False).head(1).index] = True
    marks = []
    for i, r in stats.iterrows():
        m = []
        if best[i]:
            m.append("best")
        if not bool(r["success"]):
            m.append("<75%")
        marks.append(", ".join(m))
    return pd.Series(marks, index=stats.index, dtype=object)


def results_table(stats: pd.DataFrame, env: str) -> Table:
    """Table res3/res4/res5 for one static world from :func:`.statistics.step_statistics`."""
    s = order_configs(stats[stats["env"] == env]) if not stats.empty else stats
    name = RES_TABLE_NAMES.get(env, f"res_{env}")
    headers = [*_CFG_HEADERS, ("Solved", "Solved"), ("Mean", "Mean"), ("Median", "Median"),
               ("Min", "Min"), ("Max", "Max"), ("Std.", "Std."), ("Mark", "Mark")]
    cells, bold, groups = [], [], []
    if not s.empty:
        mask = _best_mask(s, STEP_STATS)
        marks = _marks(s)
        for i, r in s.iterrows():
            cells.append([*_cfg_cells(r["arch"], r["size_label"], r["params"]),
                          f"{int(r['n_solved'])}/{int(r['n_runs'])}",
                          *[_fmt_int(r[c]) for c in STEP_STATS], marks[i]])
            bold.append([False] * 4 + [bool(mask.loc[i, c]) for c in STEP_STATS] + [False])
            groups.append(r["arch"])
    cap = (f"Training steps to solve the {env} world per configuration (unsolved runs count as "
           "max_iterations, the budget; std over runs with ddof=0). Bold: best of its architecture and budget per "
           "column (of two or more); best: lowest mean of its architecture and budget; <75%: fewer than 75% of "
           "runs solved.")
    data = s.assign(mark=_marks(s).values) if not s.empty else s
    return Table(name, cap, headers, cells, bold, groups, data)


def results_comparison_table(stats: pd.DataFrame, env: str) -> Table:
    """Ours beside the paper's Table res3/res4/res5 (configurations of either side; – where absent)."""
    ours = stats[stats["env"] == env] if not stats.empty else stats
    ref = paper.res_table(env) if env in paper.RES_TABLES else paper.res_table("3x3").iloc[0:0]
    m = pd.merge(ours, ref, on=["env", "arch", "size_label"], how="outer", suffixes=("", "_paper"))
    m["params"] = m["params"].fillna(m["params_paper"])
    m = order_configs(m)
    headers = [*_CFG_HEADERS, ("Solved", "Solved"), ("Solved (paper)", "Solved (paper)"),
               ("Mean", "Mean"), ("Mean (paper)", "Mean (paper)"), ("ΔMean", "$\\Delta$Mean"),
               ("Median", "Median"), ("Median (paper)", "Median (paper)"),
               ("Min", "Min"), ("Min (paper)", "Min (paper)"),
               ("Max", "Max"), ("Max (paper)", "Max (paper)"),
               ("Std.", "Std."), ("Std. (paper)", "Std. (paper)")]
    cells, groups = [], []
    for _, r in m.iterrows():
        solved = f"{int(r['n_solved'])}/{int(r['n_runs'])}" if not pd.isna(r.get("n_solved")) else "–"
        solved_p = (f"{int(r['n_solved_paper'])}/{int(r['n_runs_paper'])}"
                    if not pd.isna(r.get("n_solved_paper")) else "–")
        row = [*_cfg_cells(r["arch"], r["size_label"], r["params"]), solved, solved_p,
               _fmt_int(r.get("mean")), _fmt_int(r.get("mean_paper")),
               _fmt_pct(r.get("mean"), r.get("mean_paper"))]
        for c in ("median", "min", "max", "std"):
            row += [_fmt_int(r.get(c)), _fmt_int(r.get(f"{c}_paper"))]
        cells.append(row)
        groups.append(r["arch"])
    bold = [[False] * len(headers) for _ in cells]
    name = RES_TABLE_NAMES.get(env, f"res_{env}") + "_vs_paper"
    cap = (f"{env} world: this sweep beside the paper's Table {RES_TABLE_NAMES.get(env, '?')} "
           "(20 seeds). ΔMean = (ours - paper) / paper.")
    return Table(name, cap, headers, cells, bold, groups, m)


def scaling_table(scaling: pd.DataFrame, envs: Sequence[str] = STATIC_ENVS) -> Table:
    """Table scaling from :func:`.statistics.scaling_statistics`."""
    headers = list(_CFG_HEADERS)
    for e in envs:
        headers += [(f"{e} Mean", f"{e} Mean"), (f"{e} Std.", f"{e} Std.")]
    cells, groups = [], []
    for _, r in scaling.iterrows():
        row = _cfg_cells(r["arch"], r["size_label"], r["params"])
        for e in envs:
            row += [_fmt_int(r.get(f"{e}_mean")), _fmt_int(r.get(f"{e}_std"))]
        cells.append(row)
        groups.append(r["arch"])
    bold = [[False] * len(headers) for _ in cells]
    cap = ("Mean and std (ddof=0) of training steps of the paper's eight selected configurations "
           "in the three static worlds (– where the sweep has no runs).")
    return Table("scaling", cap, headers, cells, bold, groups, scaling)


def scaling_comparison_table(scaling: pd.DataFrame, envs: Sequence[str] = STATIC_ENVS) -> Table:
    """Table scaling beside the paper (paper values from Tables res3-res5, see paper_results)."""
    ref = paper.res_table().set_index(["env", "arch", "size_label"])
    headers = list(_CFG_HEADERS)
    for e in envs:
        headers += [(f"{e} Mean", f"{e} Mean"), (f"{e} Mean (paper)", f"{e} Mean (paper)"),
                    (f"{e} Std.", f"{e} Std."), (f"{e} Std. (paper)", f"{e} Std. (paper)")]
    cells, groups = [], []
    data = scaling.copy()
    for i, r in scaling.iterrows():
        row = _cfg_cells(r["arch"], r["size_label"], r["params"])
        for e in envs:
            key = (e, r["arch"], r["size_label"])
            pm = ref.loc[key, "mean"] if key in ref.index else math.nan
            ps = ref.loc[key, "std"] if key in ref.index else math.nan
            data.loc[i, f"{e}_mean_paper"] = pm
            data.loc[i, f"{e}_std_paper"] = ps
            row += [_fmt_int(r.get(f"{e}_mean")), _fmt_int(pm), _fmt_int(r.get(f"{e}_std")), _fmt_int(ps)]
        if pd.isna(r["params"]):
            p = [ref.loc[(e, r["arch"], r["size_label"]), "params"] for e in envs
                 if (e, r["arch"], r["size_label"]) in ref.index]
            row[2] = _fmt_int(p[0]) if p else "–"
        cells.append(row)
        groups.append(r["arch"])
    bold = [[False] * len(headers) for _ in cells]
    cap = ("Table scaling beside the paper. Paper values are taken from its Tables res3-res5: its "
           "printed Table scaling uses ddof=1 std for the NN rows and has a typo (25,757 for "
           "PQC-3 L=24 in 5x5; res5 gives 27,575).")
    return Table("scaling_vs_paper", cap, headers, cells, bold, groups, data)


def dyn_stats_table(dyn: pd.DataFrame) -> Table:
    """Table dyn_stats from :func:`.statistics.dynamic_statistics`."""
    headers = [*_CFG_HEADERS, ("Seeds", "Seeds"), ("Iterations", "Iterations"), ("Steps", "Steps"),
               ("Reward mean", "Reward mean"), ("Reward 95% CI", "Reward 95\\% CI"), ("Reward std.", "Reward std."),
               ("Solved mean", "Solved mean"), ("Solved std.", "Solved std."), ("Final reward", "Final reward"),
               ("Final solved", "Final solved")]
    cells, groups = [], []
    for _, r in dyn.iterrows():
        cells.append([*_cfg_cells(r["arch"], r["size_label"], r["params"]), str(int(r["n_runs"])),
                      _fmt_int(r["final_step"]), _fmt_int(r["best_step"]), _fmt_float(r["reward_mean"]),
                      _fmt_interval(r["reward_lo"], r["reward_hi"]), _fmt_float(r["reward_std"]),
                      _fmt_float(r["goals_mean"]), _fmt_float(r["goals_std"]),
                      _fmt_float(r["final_reward_mean"]), _fmt_float(r["final_goals_mean"])])
        groups.append(r["arch"])
    bold = [[False] * len(headers) for _ in cells]
    cap = ("Dynamic world: the evaluation step with the highest mean (over seeds) eval reward, and "
           "the mean and std (ddof=0, over seeds) of the eval reward and of the number of eval "
           "episodes that reached the goal at that step, with the 95% t-interval of the mean reward; "
           "iterations and final = the last evaluation all seeds reached.")
    return Table("dyn_stats", cap, headers, cells, bold, groups, dyn)


def dyn_stats_comparison_table(dyn: pd.DataFrame) -> Table:
    """Table dyn_stats beside the paper's (matched by architecture)."""
    ref = paper.dyn_stats_table()
    m = pd.merge(dyn, ref, on="arch", how="outer", suffixes=("", "_paper"))
    m["size_label"] = m["size_label"].fillna(m["size_label_paper"])
    m["params"] = m["params"].fillna(m["params_paper"])
    m = order_configs(m)
    headers = [*_CFG_HEADERS, ("Config. (paper)", "Config. (paper)"),
               ("Seeds", "Seeds"), ("Seeds (paper)", "Seeds (paper)"),
               ("Iterations", "Iterations"), ("Iterations (paper)", "Iterations (paper)"),
               ("Steps", "Steps"), ("Steps (paper)", "Steps (paper)"),
               ("Reward mean", "Reward mean"), ("Reward mean (paper)", "Reward mean (paper)"),
               ("Reward 95% CI", "Reward 95\\% CI"),
               ("Reward std.", "Reward std."), ("Reward std. (paper)", "Reward std. (paper)"),
               ("Solved mean", "Solved mean"), ("Solved mean (paper)", "Solved mean (paper)"),
               ("Solved std.", "Solved std."), ("Solved std. (paper)", "Solved std. (paper)")]
    cells, groups = [], []
    for _, r in m.iterrows():
        cells.append([*_cfg_cells(r["arch"], r["size_label"], r["params"]),
                      str(r["size_label_paper"]) if not pd.isna(r.get("size_label_paper")) else "–",
                      _fmt_int(r.get("n_runs")), _fmt_int(r.get("n_runs_paper")),
                      _fmt_int(r.get("final_step")), _fmt_int(r.get("final_step_paper")),
                      _fmt_int(r.get("best_step")), _fmt_int(r.get("best_step_paper")),
                      _fmt_float(r.get("reward_mean")), _fmt_float(r.get("reward_mean_paper")),
                      _fmt_interval(r.get("reward_lo"), r.get("reward_hi")),
                      _fmt_float(r.get("reward_std")), _fmt_float(r.get("reward_std_paper")),
                      _fmt_float(r.get("goals_mean")), _fmt_float(r.get("goals_mean_paper")),
                      _fmt_float(r.get("goals_std")), _fmt_float(r.get("goals_std_paper"))])
        groups.append(r["arch"])
    bold = [[False] * len(headers) for _ in cells]
    cap = ("Dynamic world beside the paper's Table dyn_stats; iterations = the last evaluation all "
           "seeds reached; the interval is the 95% t-interval of the mean reward over seeds.")
    return Table("dyn_stats_vs_paper", cap, headers, cells, bold, groups, m)


def wallclock_table(wc: pd.DataFrame) -> Table:
    """Wall-clock seconds per 1,000 training iterations, beside the paper's where it gives one."""
    headers = [("World", "World"), *_CFG_HEADERS, ("Runs", "Runs"), ("Lockstep", "Lockstep"),
               ("s / 1k steps", "s / 1k steps"),
               ("Std.", "Std."), ("train s / 1k", "train s / 1k"), ("eval s / 1k", "eval s / 1k"),
               ("CPU s / 1k", "CPU s / 1k"), ("Total h", "Total h"), ("Paper s / 1k", "Paper s / 1k")]
    cells, groups = [], []
    data = wc.copy()
    data["paper_s_per_1k"] = [paper.paper_wallclock(e, a, s)
                              for e, a, s in zip(wc["env"], wc["arch"], wc["size_label"])] if len(wc) else []
    for _, r in data.iterrows():
        cells.append([str(r["env"]), *_cfg_cells(r["arch"], r["size_label"], r["params"]),
                      str(int(r["n_runs"])), str(int(r["lockstep"])), _fmt_float(r["s_per_1k"], 1), _fmt_float(r["s_per_1k_std"], 1),
                      _fmt_float(r["train_s_per_1k"], 1), _fmt_float(r["eval_s_per_1k"], 1),
                      _fmt_float(r["cpu_s_per_1k"], 1), _fmt_float(r["total_hours"], 2), _fmt_float(r["paper_s_per_1k"], 0)])
        groups.append(str(r["env"]))
    bold = [[False] * len(headers) for _ in cells]
    cap = ("Wall-clock seconds per 1,000 training iterations (whole run incl. evaluation; train = "
           "env + learn phases; CPU = the process's CPU seconds, which other jobs on a shared machine do not "
           "inflate), mean over runs. Lockstep: the size of the group the runs trained in (1: one process per "
           "run); a member's seconds are its share of its group's, each stretch divided among the members "
           "stepping then. Paper: Threadripper 3975WX + RTX A6000, TFQ.")
    return Table("wallclock", cap, headers, cells, bold, groups, data)


def _fmt_count(x) -> str:
    """A count in three significant digits: 6,421, 2.90e+06."""
    if x is None or pd.isna(x):
        return "–"
    return f"{float(x):,.0f}" if abs(x) < 1e5 else f"{float(x):.2e}"


def executions_table(ex: pd.DataFrame) -> Table:
    """Circuit executions per solved run of each PQC configuration (``statistics.execution_statistics``)."""
    headers = [("World", "World"), *_CFG_HEADERS, ("Runs", "Runs"), ("Solved", "Solved"), ("Counts", "Counts"),
               ("Acting", "Acting"), ("Evaluation", "Evaluation"), ("Learning", "Learning"),
               ("Learning, parameter shift", "Learning, parameter shift"), ("Shots", "Shots")]
    cells, groups = [], []
    for _, r in ex.iterrows():
        cells.append([str(r["env"]), *_cfg_cells(r["arch"], r["size_label"], r["params"]), str(int(r["n_runs"])),
                      _fmt_int(r["n_solved"]), str(r["source"]),
                      *(_fmt_count(r[k]) for k in ("executions_act", "executions_eval", "executions_learn",
                                                   "executions_learn_parameter_shift", "shots_total"))])
        groups.append(str(r["env"]))
    bold = [[False] * len(headers) for _ in cells]
    cap = ("Circuit executions per solved run (mean over the solved runs; in the dynamic world, which has no "
           "solve threshold, over all runs): acting (one per training step), "
           "evaluation, learning with the run's gradient, and learning as a quantum computer would have to do "
           "it, with parameter-shift gradients (two shifted circuits per trainable rotation and input of the "
           "online Q-values); shots in all (0: exact expectation values). Counts: as the runs counted them, "
           "or derived from their updates for runs logged before the counters (evaluation then unknown: –).")
    return Table("executions", cap, headers, cells, bold, groups, ex)


def _fmt_p(p) -> str:
    if p is None or pd.isna(p):
        return "–"
    return "< 0.001" if p < 0.001 else f"{float(p):.3f}"


def variants_table(vs: pd.DataFrame) -> Table:
    """Each circuit run more than one way against its exact way (``statistics.variant_statistics``)."""
    headers = [("World", "World"), *_CFG_HEADERS, ("Solved", "Solved"), ("Mean", "Mean"),
               ("95% interval", "95\\% interval"), ("Median", "Median"), ("Std.", "Std."),
               ("vs exact: A - B", "vs exact: A $-$ B"), ("95% interval of A - B", "95\\% interval of A $-$ B"),
               ("Welch p", "Welch $p$"), ("Mann-Whitney p", "Mann-Whitney $p$"),
               ("Learning executions", "Learning executions"), ("Shots", "Shots")]
    cells, groups = [], []
    for _, r in vs.iterrows():
        between = lambda lo, hi: "–" if pd.isna(lo) else f"{_fmt_int(lo)} to {_fmt_int(hi)}"  # noqa: E731
        cells.append([str(r["env"]), *_cfg_cells(r["arch"], r["size_label"], r["params"]),
                      f"{int(r['n_solved'])}/{int(r['n_runs'])}", _fmt_int(r["mean"]), between(r["ci_lo"], r["ci_hi"]),
                      _fmt_int(r["median"]), _fmt_int(r["std"]), _fmt_int(r["diff"]),
                      between(r["diff_lo"], r["diff_hi"]), _fmt_p(r["welch_p"]), _fmt_p(r["mw_p"]),
                      _fmt_count(r["executions_learn"]), _fmt_count(r["shots_total"])])
        groups.append(f"{r['env']} {r['arch']} {str(r['size_label']).split()[0]}")
    bold = [[False] * len(headers) for _ in cells]
    cap = ("A circuit run more than one way (finite shots N, parameter-shift gradients, depolarizing noise p) "
           "against the same circuit with exact values (first row of each group): training steps to solve "
           "(mean with its 95% t-interval, median, population std; a run that never solves counts as its "
           "maximum), the difference of the means (A: the row, B: exact) with Welch's 95% interval, Welch's and "
           "Mann-Whitney's two-sided p, and per solved run the circuit executions for learning and the shots "
           "in all (0: exact expectation values; –: not counted by every solved run).")
    return Table("variants", cap, headers, cells, bold, groups, vs)


def _fmt_steps_interval(lo, hi) -> str:
    """``12,000 to 18,500``; an end beyond the budget (inf) as ``beyond``."""
    if lo is None or pd.isna(lo) or pd.isna(hi):
        return "–"
    end = lambda x: "beyond the budget" if math.isinf(float(x)) else _fmt_int(x)  # noqa: E731
    return end(lo) if math.isinf(float(lo)) else f"{end(lo)} to {end(hi)}"


def _cell_cells(r) -> list[str]:
    return [str(r["env"]), *_cfg_cells(r["arch"], r["size_label"], r["params"]), _fmt_int(r["max_iterations"]),
            f"{int(r['n_solved'])}/{int(r['n_runs'])}"]


_CELL_HEADERS = [("World", "World"), *_CFG_HEADERS, ("Budget", "Budget"), ("Solved", "Solved")]


def aggregates_table(agg: pd.DataFrame) -> Table:
    """IQM, median and mean of training steps with stratified-bootstrap intervals
    (:func:`.robust.aggregate_steps`)."""
    headers = [*_CELL_HEADERS, ("IQM", "IQM"), ("IQM 95% CI", "IQM 95\\% CI"), ("Median", "Median"),
               ("Median 95% CI", "Median 95\\% CI"), ("Mean", "Mean"), ("Mean 95% CI", "Mean 95\\% CI")]
    cells = [[*_cell_cells(r), *[v for m in ("iqm", "median", "mean")
                                 for v in (_fmt_int(r[m]), _fmt_steps_interval(r[f"{m}_lo"], r[f"{m}_hi"]))]]
             for _, r in agg.iterrows()]
    cap = ("Training steps to solve per world and configuration: interquartile mean (IQM, the mean of the middle "
           "50% of runs), median and mean, each with its 95% stratified-bootstrap interval (rliable, percentile "
           "method). Unsolved runs are counted as the budget (censored: the run would have needed more), so where "
           "a cell has unsolved runs these are lower bounds; see Table kaplan_meier.")
    return Table("aggregates", cap, headers, cells, [[False] * len(headers) for _ in cells],
                 [str(e) for e in agg["env"]], agg)


def _pair_cells(r) -> tuple[bool, list[str]]:
    """A pair row's first cells (world, A, B, paper's pair, budget) and whether its budgets agree."""
    same = r["budget_a"] == r["budget_b"]
    budget = _fmt_int(r["budget_a"]) if same else f"{_fmt_int(r['budget_a'])} vs {_fmt_int(r['budget_b'])}"
    return same, [str(r["env"]), str(r["a"]), str(r["b"]), "yes" if r["claim"] else "", budget]


def improvement_table(poi: pd.DataFrame) -> Table:
    """Probability of improvement of pairs of configurations (:func:`.robust.improvement_statistics`)."""
    headers = [("World", "World"), ("A", "A"), ("B", "B"), ("Paper's pair", "Paper's pair"), ("Budget", "Budget"),
               ("P(A < B)", "P(A $<$ B)"), ("95% CI", "95\\% CI")]
    cells = []
    for _, r in poi.iterrows():
        same, pair = _pair_cells(r)
        cells.append([*pair, _fmt_float(r["poi"]) if same else "not compared", _fmt_interval(r["poi_lo"], r["poi_hi"])])
    cap = ("Probability of improvement: the probability that a run of A needs fewer training steps than a run of B "
           "(ties, such as two runs unsolved at the budget, count half; 0.5: no difference), with its 95% "
           "bootstrap interval (rliable; each sample resampled on its own). Paper's pair: a comparison the paper's "
           "reading of Table scaling makes (Sec. V). Cells of different budgets are not compared.")
    return Table("improvement", cap, headers, cells, [[False] * len(headers) for _ in cells],
                 [str(e) for e in poi["env"]], poi)


def _fmt_median(x, budget) -> str:
    if x is None or pd.isna(x):
        return "–"
    return f"beyond {_fmt_int(budget)}" if math.isinf(float(x)) else _fmt_int(x)


def kaplan_meier_table(km: pd.DataFrame) -> Table:
    """Kaplan-Meier median steps to solve with its interval beside the paper's way of counting
    (:func:`.survival.km_statistics`)."""
    headers = [*_CELL_HEADERS, ("Solved by the budget (KM)", "Solved by the budget (KM)"),
               ("Median steps (KM)", "Median steps (KM)"), ("95% CI", "95\\% CI"),
               ("Mean, unsolved counted as the budget", "Mean, unsolved counted as the budget")]
    cells = [[*_cell_cells(r), f"{100 * r['solved_by_budget']:.0f}%", _fmt_median(r["median"], r["max_iterations"]),
              _fmt_steps_interval(r["median_lo"], r["median_hi"]), _fmt_int(r["mean_counted"])]
             for _, r in km.iterrows()]
    cap = ("Steps to solve as censored data: an unsolved run has needed more than its budget. Kaplan-Meier "
           "(lifelines) fraction solved by the budget and median steps to solve, with the 95% interval where the "
           "estimate's pointwise band (exponential Greenwood) crosses one half; \"beyond\": fewer than half the "
           "runs solved within the budget. Last column: the mean as the paper computes it (Tables res3-res5), an "
           "unsolved run counted as the budget.")
    return Table("kaplan_meier", cap, headers, cells, [[False] * len(headers) for _ in cells],
                 [str(e) for e in km["env"]], km)


def logrank_table(lr: pd.DataFrame) -> Table:
    """Log-rank tests of pairs of configurations (:func:`.survival.logrank_statistics`)."""
    headers = [("World", "World"), ("A", "A"), ("B", "B"), ("Paper's pair", "Paper's pair"), ("Budget", "Budget"),
               ("Median A (KM)", "Median A (KM)"), ("Median B (KM)", "Median B (KM)"), ("Chi-square", "$\\chi^2$"),
               ("p", "$p$")]
    cells = []
    for _, r in lr.iterrows():
        same, pair = _pair_cells(r)
        cells.append([*pair, _fmt_median(r["median_a"], r["budget_a"]), _fmt_median(r["median_b"], r["budget_b"]),
                      _fmt_float(r["chi2"]) if same else "not compared", _fmt_p(r["p"])])
    cap = ("Log-rank test (lifelines) of two configurations' fraction solved by step t, unsolved runs censored at "
           "the budget: two-sided p of the chi-square statistic (1 degree of freedom). Cells of different budgets "
           "are not compared.")
    return Table("logrank", cap, headers, cells, [[False] * len(headers) for _ in cells],
                 [str(e) for e in lr["env"]], lr)


def budgets_table(budgets: pd.DataFrame) -> Table:
    """The budget of every configuration read (:func:`.statistics.budget_statistics`)."""
    headers = [("World", "World"), *_CFG_HEADERS, ("Runs", "Runs"), ("Budget", "Budget"),
               ("Paper's budget", "Paper's budget")]
    cells = [[str(r["env"]), *_cfg_cells(r["arch"], r["size_label"], r["params"]), str(int(r["n_runs"])),
              str(r["budgets"]), _fmt_int(r["paper_budget"])] for _, r in budgets.iterrows()]
    cap = ("Budget (max_iterations) of the runs of each configuration, beside the paper's (Table hyper: 50,000 "
           "training steps in the static worlds, 100,000 in the dynamic one).")
    return Table("budgets", cap, headers, cells, [[False] * len(headers) for _ in cells],
                 [str(e) for e in budgets["env"]], budgets)


def returns_table(ret: pd.DataFrame) -> Table:
    """Final and best evaluation returns per configuration (:func:`.returns.returns_statistics`)."""
    headers = [("World", "World"), *_CFG_HEADERS, ("Runs", "Runs"), ("Final return", "Final return"),
               ("95% CI", "95\\% CI"), ("Best return", "Best return"), ("95% CI ", "95\\% CI "),
               ("Possible range", "Possible range")]
    cells = [[str(r["env"]), *_cfg_cells(r["arch"], r["size_label"], r["params"]), str(int(r["n_runs"])),
              _fmt_float(r["final"]), _fmt_interval(r["final_lo"], r["final_hi"]), _fmt_float(r["best"]),
              _fmt_interval(r["best_lo"], r["best_hi"]),
              "–" if math.isinf(r["range_hi"]) else f"{r['range_lo']:g} to {r['range_hi']:g}"]
             for _, r in ret.iterrows()]
    cap = ("Evaluation returns per configuration: the mean over runs of each run's last evaluation (a run that "
           "solved stops at its solving evaluation) and of its best one, each with its 95% bootstrap interval "
           "(rliable), beside the range of returns the world allows (see qdrl_torchrl.analysis.returns).")
    return Table("returns", cap, headers, cells, [[False] * len(headers) for _ in cells],
                 [str(e) for e in ret["env"]], ret)
