"""Statistics of a sweep, computed from the DataFrames of :mod:`qdrl_torchrl.analysis.loading`.

Conventions (the paper's, see ``docs/ANALYSIS.md``):

* **Training steps** of a static run: the iteration of the first evaluation whose mean reward
  exceeds the world's threshold; a run that never solves counts as ``max_iterations`` (50,000)
  (column ``steps`` of the runs table).
* **Std** of training steps: population std (``ddof=0``) by default, as in the paper's Tables
  res3-res5 (see :mod:`.paper_results` for how this was established).
* **Success**: a configuration succeeds when at least 75 % of its runs solve (15 of 20).
* **Best configuration** of an architecture in a world: the lowest mean training steps (ties:
  fewer parameters).
* **Curves**: a run that stopped early (solved) is carried forward at its last evaluation value up
  to the last evaluation step of its configuration (the paper padded its curves the same way).
  The 95 % band is the Student-t interval of the mean over seeds at each evaluation step:
  ``mean +/- t_{0.975, n-1} * std(ddof=1) / sqrt(n)``; no band where n < 2.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from qdrl_torchrl.envs.robot import WHEEL_VELOCITIES
from qdrl_torchrl.envs.worlds import WORLDS
from qdrl_torchrl.models.circuits import circuit_names, get_circuit
from qdrl_torchrl.models.shots import update_executions

from .loading import ARCH_LABELS, ARCH_ORDER, STATIC_ENVS, env_rank
from .paper_results import SCALING_CONFIGS

__all__ = [
    "CONFIG_KEYS",
    "t_quantile",
    "mean_ci",
    "compare_steps",
    "step_statistics",
    "best_configurations",
    "scaling_statistics",
    "carry_forward",
    "curve_band",
    "dynamic_statistics",
    "wallclock_statistics",
    "execution_statistics",
    "execution_variants",
    "variant_statistics",
    "order_configs",
]

CONFIG_KEYS = ["env", "arch", "size_label"]

def t_quantile(df: float, confidence: float = 0.95) -> float:
    """Two-sided Student-t critical value t_{(1+confidence)/2, df} (scipy's ``stats.t.ppf``); NaN if df < 1.

    >>> round(t_quantile(19), 4)
    2.093
    """
    if df < 1:
        return math.nan
    from scipy import stats  # here: scipy.stats takes a second to import, most callers never need it

    return float(stats.t.ppf(0.5 + confidence / 2, df))


def mean_ci(values: Sequence[float] | np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """(mean, lower, upper) of the Student-t confidence interval of the mean; NaN bounds if n < 2."""
    x = np.asarray(values, dtype=float)
    x = x[~np.isnan(x)]
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if n < 2:
        return m, math.nan, math.nan
    half = t_quantile(n - 1, confidence) * float(x.std(ddof=1)) / math.sqrt(n)
    return m, m - half, m + half


def compare_steps(a: Sequence[float], b: Sequence[float], confidence: float = 0.95) -> dict:
    """Two samples of training steps (or any per-seed value), ``a`` against ``b``: learning
    results are too noisy to compare by their means alone.

    Returns ``n_a``, ``n_b``, ``mean_a``, ``mean_b``, ``diff`` (``mean_a - mean_b``), ``diff_lo``
    and ``diff_hi`` (Welch's interval of the difference at ``confidence``), ``welch_t``,
    ``welch_df`` (Welch-Satterthwaite), ``welch_p`` (two-sided), ``mw_u`` (Mann-Whitney U of
    ``a``: pairs where ``a`` is larger, ties counted half) and ``mw_p`` (two-sided, scipy's
    default method). NaN where a sample has fewer than two values.

    >>> r = compare_steps([1, 2, 3, 4], [3, 4, 5, 6])
    >>> r["diff"], r["mw_u"]
    (-2.0, 2.0)
    """
    x, y = (np.asarray(v, dtype=float) for v in (a, b))
    x, y = x[~np.isnan(x)], y[~np.isnan(y)]
    out = {"n_a": len(x), "n_b": len(y), "mean_a": float(x.mean()) if len(x) else math.nan,
           "mean_b": float(y.mean()) if len(y) else math.nan}
    out["diff"] = out["mean_a"] - out["mean_b"]
    nan = dict.fromkeys(["diff_lo", "diff_hi", "welch_t", "welch_df", "welch_p", "mw_u", "mw_p"], math.nan)
    if len(x) < 2 or len(y) < 2:
        return {**out, **nan}
    from scipy import stats

    va, vb = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    se = math.sqrt(va + vb)
    df = float((va + vb) ** 2 / (va ** 2 / (len(x) - 1) + vb ** 2 / (len(y) - 1))) if se > 0 else math.nan
    welch = stats.ttest_ind(x, y, equal_var=False)
    half = t_quantile(df, confidence) * se if se > 0 else math.nan
    mw = stats.mannwhitneyu(x, y, alternative="two-sided")
    return {**out, "diff_lo": out["diff"] - half, "diff_hi": out["diff"] + half,
            "welch_t": float(welch.statistic), "welch_df": df, "welch_p": float(welch.pvalue),
            "mw_u": float(mw.statistic), "mw_p": float(mw.pvalue)}


def _size_key(arch: str, params: float, size_label: str) -> float:
    if arch == "nn":
        return params if not pd.isna(params) else math.inf
    try:
        return float(str(size_label).split("=")[1])
    except (IndexError, ValueError):
        return params if not pd.isna(params) else math.inf


def order_configs(df: pd.DataFrame) -> pd.DataFrame:
    """Sort rows by world, architecture and size (NN by parameter count, PQC by L)."""
    if df.empty:
        return df
    key = pd.DataFrame(index=df.index)
    key["e"] = df["env"].map(env_rank) if "env" in df else 0
    key["a"] = df["arch"].map(lambda a: ARCH_ORDER.index(a) if a in ARCH_ORDER else 99)
    params = df["params"] if "params" in df else pd.Series(math.nan, index=df.index)
    key["s"] = [_size_key(a, p, s) for a, p, s in zip(df["arch"], params, df["size_label"])]
    return df.loc[key.sort_values(["e", "a", "s"], kind="stable").index].reset_index(drop=True)


def step_statistics(runs: pd.DataFrame, ddof: int = 0, success_fraction: float = 0.75) -> pd.DataFrame:
    """Training-step statistics per configuration (Tables res3-res5).

    Uses complete runs with a finite ``steps`` (static worlds). Columns: env, arch, arch_label,
    size_label, params, n_runs, n_solved, solved_frac, success (n_solved >= success_fraction *
    n_runs), mean, median, min, max, std (with ``ddof``), max_iterations (the configuration's
    budget; NaN when its runs had different ones: such a configuration is ranked against none).
    The mean and the other statistics count an unsolved run as its budget, as the paper does.
    """
    cols = ["env", "arch", "arch_label", "size_label", "params", "n_runs", "n_solved",
            "solved_frac", "success", "mean", "median", "min", "max", "std", "max_iterations"]
    if runs.empty:
        return pd.DataFrame(columns=cols)
    r = runs[(runs["status"] == "complete") & runs["steps"].notna()]
    if r.empty:
        return pd.DataFrame(columns=cols)
    rows = []
    for (env, arch, size), g in r.groupby(CONFIG_KEYS, sort=False):
        x = g["steps"].to_numpy(float)
        n = len(x)
        n_solved = int(g["solved"].astype(bool).sum())
        rows.append({
            "env": env, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch), "size_label": size,
            "params": g["params"].iloc[0], "n_runs": n, "n_solved": n_solved,
            "solved_frac": n_solved / n, "success": n_solved >= success_fraction * n - 1e-9,
            "mean": x.mean(), "median": float(np.median(x)), "min": x.min(), "max": x.max(),
            "std": float(x.std(ddof=ddof)) if n > ddof else math.nan,
            "max_iterations": _one_budget(g),
        })
    return order_configs(pd.DataFrame(rows, columns=cols))


def _one_budget(runs: pd.DataFrame) -> float:
    """The runs' common ``max_iterations``; NaN if they differ (or the column is absent)."""
    budgets = runs["max_iterations"].dropna().unique() if "max_iterations" in runs else []
    return float(budgets[0]) if len(budgets) == 1 and runs["max_iterations"].notna().all() else math.nan


def best_configurations(stats: pd.DataFrame) -> pd.DataFrame:
    """The best configuration per (env, arch): the lowest mean training steps, ties by fewer params.

    Only configurations of one budget are ranked: the best among those with the most common
    ``max_iterations`` of the (env, arch) (a configuration trained for fewer iterations is never
    "best" against one trained for more, nor the other way round)."""
    if stats.empty:
        return stats.copy()
    s = stats.sort_values(["mean", "params"], kind="stable")
    if "max_iterations" in s:
        s = s[s["max_iterations"].notna()]
        common = s.groupby(["env", "arch"])["max_iterations"].agg(lambda b: b.mode().max())
        s = s[[b == common.get((e, a)) for e, a, b in zip(s["env"], s["arch"], s["max_iterations"])]]
    best = s.groupby(["env", "arch"], sort=False).head(1)
    return order_configs(best)


def scaling_statistics(stats: pd.DataFrame, configs: Sequence[tuple[str, str]] = SCALING_CONFIGS,
                       envs: Sequence[str] = STATIC_ENVS) -> pd.DataFrame:
    """Table scaling: mean and std of training steps of selected configurations in each world.

    One row per (arch, size_label) of ``configs`` (default: the paper's 8), columns arch,
    arch_label, size_label, params, then ``<env>_mean``, ``<env>_std``, ``<env>_n_solved``,
    ``<env>_n_runs`` for each world (NaN where the sweep has no such runs).
    """
    rows = []
    idx = stats.set_index(["env", "arch", "size_label"]) if not stats.empty else None
    for arch, size in configs:
        row: dict = {"arch": arch, "arch_label": ARCH_LABELS.get(arch, arch), "size_label": size,
                     "params": math.nan}
        for env in envs:
            key = (env, arch, size)
            if idx is not None and key in idx.index:
                st = idx.loc[key]
                row["params"] = st["params"] if pd.isna(row["params"]) else row["params"]
                for c in ("mean", "std", "n_solved", "n_runs"):
                    row[f"{env}_{c}"] = st[c]
            else:
                for c in ("mean", "std", "n_solved", "n_runs"):
                    row[f"{env}_{c}"] = math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def carry_forward(evals: pd.DataFrame, value: str = "reward_mean",
                  by: Sequence[str] = CONFIG_KEYS, grid: Sequence[int] | None = None) -> pd.DataFrame:
    """Curves per group on a common step grid, runs that ended early carried forward.

    For each group of ``by``, the grid is the union of the group's evaluation steps (and of
    ``grid`` when given, e.g. to pad several configurations to the same length); a run that
    ended early keeps its last value up to the grid's last step (steps before a run's first
    evaluation stay NaN). Returns a long DataFrame: by..., step, run_id, value.
    """
    out = []
    if evals.empty:
        return pd.DataFrame(columns=[*by, "step", "run_id", value])
    for key, g in evals.groupby(list(by), sort=False):
        wide = g.pivot_table(index="step", columns="run_id", values=value, aggfunc="last", dropna=False)
        if grid is not None:
            wide = wide.reindex(wide.index.union(pd.Index(grid, dtype=wide.index.dtype)).rename("step"))
        wide = wide.sort_index().ffill()
        long = wide.stack(future_stack=True).rename(value).reset_index()
        key = key if isinstance(key, tuple) else (key,)
        for k, v in zip(by, key):
            long[k] = v
        out.append(long)
    df = pd.concat(out, ignore_index=True)
    return df[[*by, "step", "run_id", value]]


def curve_band(evals: pd.DataFrame, value: str = "reward_mean", confidence: float = 0.95,
               by: Sequence[str] = CONFIG_KEYS, carry: bool = True,
               grid: Sequence[int] | None = None) -> pd.DataFrame:
    """Mean curve over seeds with a Student-t confidence band at every evaluation step.

    Columns: by..., arch_label, step, n, mean, std (ddof=1), lo, hi. With ``carry`` (default),
    runs that stopped early are carried forward (see :func:`carry_forward`); without it, each
    step uses only the runs evaluated there. ``grid``: extra steps to pad to (see carry_forward).
    """
    cols = [*by, "arch_label", "step", "n", "mean", "std", "lo", "hi"]
    if evals.empty:
        return pd.DataFrame(columns=cols)
    long = carry_forward(evals, value, by, grid) if carry else evals[[*by, "step", "run_id", value]]
    long = long.dropna(subset=[value])
    grp = long.groupby([*by, "step"], sort=False)[value]
    res = grp.agg(n="count", mean="mean", std=lambda x: x.std(ddof=1)).reset_index()
    tq = res["n"].map(lambda n: t_quantile(n - 1, confidence) if n >= 2 else math.nan)
    half = tq * res["std"] / np.sqrt(res["n"])
    res["lo"] = res["mean"] - half
    res["hi"] = res["mean"] + half
    res["arch_label"] = res["arch"].map(lambda a: ARCH_LABELS.get(a, a)) if "arch" in res else None
    return res.sort_values([*by, "step"]).reset_index(drop=True)[cols]


def dynamic_statistics(evals: pd.DataFrame, env: str = "dynamic", ddof: int = 0) -> pd.DataFrame:
    """Table dyn_stats: for each configuration of ``env``, the evaluation step at which the mean
    (over seeds) eval reward is highest, and the mean and std over seeds of the eval reward and of
    the number of goals reached at that step.

    Only steps at which every seed of the configuration was evaluated count, so ``final_step``
    is the last iteration all seeds reached (runs stopped early count up to where they stopped).
    ``ddof`` of the stds (the paper does not say; 0 as in its other tables); ``reward_lo`` and
    ``reward_hi`` bound the 95 % Student-t interval of the mean reward at ``best_step`` over
    seeds (NaN for one seed). Columns: env, arch, arch_label, size_label, params, n_runs,
    best_step, reward_mean, reward_std, reward_lo, reward_hi, goals_mean, goals_std,
    final_step, final_reward_mean, final_goals_mean.
    """
    cols = ["env", "arch", "arch_label", "size_label", "params", "n_runs", "best_step",
            "reward_mean", "reward_std", "reward_lo", "reward_hi", "goals_mean", "goals_std",
            "final_step", "final_reward_mean", "final_goals_mean"]
    ev = evals[evals["env"] == env] if not evals.empty else evals
    if ev.empty:
        return pd.DataFrame(columns=cols)
    rows = []
    for (e, arch, size), g in ev.groupby(CONFIG_KEYS, sort=False):
        rw = g.pivot_table(index="step", columns="run_id", values="reward_mean", aggfunc="last")
        gl = g.pivot_table(index="step", columns="run_id", values="goals", aggfunc="last",
                           dropna=False).reindex(index=rw.index, columns=rw.columns)
        n_runs = rw.shape[1]
        full = rw.notna().sum(axis=1) == n_runs
        rw_f = rw[full]
        if rw_f.empty:
            continue
        m = rw_f.mean(axis=1)
        best = m.idxmax()
        last = rw_f.index.max()
        _, lo, hi = mean_ci(rw.loc[best].to_numpy())
        rows.append({
            "env": e, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch), "size_label": size,
            "params": g["params"].iloc[0], "n_runs": n_runs, "best_step": int(best),
            "reward_mean": float(rw.loc[best].mean()), "reward_std": float(rw.loc[best].std(ddof=ddof)),
            "reward_lo": lo, "reward_hi": hi,
            "goals_mean": float(gl.loc[best].mean()), "goals_std": float(gl.loc[best].std(ddof=ddof)),
            "final_step": int(last), "final_reward_mean": float(rw.loc[last].mean()),
            "final_goals_mean": float(gl.loc[last].mean()),
        })
    return order_configs(pd.DataFrame(rows, columns=cols))


def wallclock_statistics(runs: pd.DataFrame) -> pd.DataFrame:
    """Wall-clock cost per configuration: seconds per 1,000 training iterations.

    Columns: env, arch, arch_label, size_label, params, n_runs, lockstep (the largest group its
    runs trained in; 1: single runs), s_per_1k (mean over runs), s_per_1k_std (ddof=0),
    train_s_per_1k, eval_s_per_1k, cpu_s_per_1k (the processes' CPU seconds; means; NaN if not
    logged), total_hours (sum of the runs' wall time). A lockstep member's seconds are its share
    of its group's (see ``loading``).
    """
    cols = ["env", "arch", "arch_label", "size_label", "params", "n_runs", "lockstep", "s_per_1k",
            "s_per_1k_std", "train_s_per_1k", "eval_s_per_1k", "cpu_s_per_1k", "total_hours"]
    if runs.empty:
        return pd.DataFrame(columns=cols)
    rows = []
    for (env, arch, size), g in runs.groupby(CONFIG_KEYS, sort=False):
        rows.append({
            "env": env, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch), "size_label": size,
            "params": g["params"].iloc[0], "n_runs": len(g), "lockstep": int(g["lockstep"].max()),
            "s_per_1k": g["s_per_1k"].mean(), "s_per_1k_std": g["s_per_1k"].std(ddof=0),
            "train_s_per_1k": g["train_s_per_1k"].mean(), "eval_s_per_1k": g["eval_s_per_1k"].mean(),
            "cpu_s_per_1k": g["cpu_s_per_1k"].mean(), "total_hours": g["wall_time_s"].sum() / 3600.0,
        })
    return order_configs(pd.DataFrame(rows, columns=cols))


def _derived_per_update(arch: str, layers: float, env: str, batch_size: float) -> dict[str, int] | None:
    """Executions of one update of a paper circuit in a pose world (3 features, 3 actions), for
    runs logged before the counters; None where that cannot be known (a user's circuit, the
    lidar world, a missing size or batch)."""
    world = WORLDS.get(env)
    if arch not in circuit_names() or world is None or world.lidar or pd.isna(layers) or pd.isna(batch_size):
        return None
    spec = get_circuit(arch, n_layers=int(layers), n_features=3, n_actions=len(WHEEL_VELOCITIES))
    return update_executions(spec, int(batch_size))


def execution_statistics(runs: pd.DataFrame) -> pd.DataFrame:
    """Circuit executions per solved run of each PQC configuration, and what parameter-shift
    gradients would have needed.

    A run that counted them (summary.json ``circuit``) gives its counts; a run of a paper circuit
    from before the counters, or whose counts restarted at a resume (column ``counts_restarted``),
    gets its learning counts derived from its updates (one per iteration: ``iterations`` x
    :func:`~qdrl_torchrl.models.shots.update_executions`, under its ``gradient``) and its acting
    count from its steps (one execution per iteration, and one when the collector is built); its
    evaluation count stays NaN, and so do its shots if it used shots.
    In a world without a solve threshold (the dynamic one) the means are over all runs.
    Columns: env, arch, arch_label, size_label, params, n_runs, n_solved, source ("counted",
    "derived" or "counted + derived"), then the mean over solved runs of executions_act,
    executions_eval, executions_learn (with the run's gradient), executions_learn_parameter_shift,
    shots_total (NaN unless every solved run has it). NN configurations have no row.
    """
    cols = ["env", "arch", "arch_label", "size_label", "params", "n_runs", "n_solved", "source",
            "executions_act", "executions_eval", "executions_learn", "executions_learn_parameter_shift",
            "shots_total"]
    pqc = runs[(runs["arch"] != "nn") & (runs["status"] == "complete")] if len(runs) else runs
    rows = []
    for (env, arch, size), g in pqc.groupby(CONFIG_KEYS, sort=False):
        counted = g["executions_learn"].notna()
        per_run = g.copy()
        for i, r in g[~counted].iterrows():
            per_update = _derived_per_update(arch, r["layers"], env, r["batch_size"])
            if per_update is None:
                continue
            shift = r["gradient"] == "parameter_shift"
            per_run.loc[i, "executions_learn"] = r["iterations"] * per_update[
                "executions_learn_parameter_shift" if shift else "executions_learn"]
            per_run.loc[i, "executions_learn_parameter_shift"] = (
                r["iterations"] * per_update["executions_learn_parameter_shift"])
            per_run.loc[i, "executions_act"] = r["iterations"] + 1
            # no shots with exact values; with shots the total needs the evaluation's count
            per_run.loc[i, "shots_total"] = 0.0 if pd.isna(r["shots"]) else math.nan
        derived = per_run["executions_learn"].notna() & ~counted
        source = " + ".join(n for n, any_ in (("counted", counted.any()), ("derived", derived.any())) if any_)
        # per solved run; per run in a world without a solve threshold (the dynamic one)
        thresholded = g["solved_threshold"].notna().any() or env in STATIC_ENVS
        solved = per_run[per_run["solved"] == True] if thresholded else per_run  # noqa: E712 (True/False/None)
        rows.append({
            "env": env, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch), "size_label": size,
            "params": g["params"].iloc[0], "n_runs": len(g),
            "n_solved": len(solved) if thresholded else math.nan, "source": source or "none",
            # NaN unless every solved run has the number (a mean over some runs would mislead)
            **{k: solved[k].mean(skipna=False) if len(solved) else math.nan
               for k in ("executions_act", "executions_eval", "executions_learn",
                         "executions_learn_parameter_shift", "shots_total")},
        })
    return order_configs(pd.DataFrame(rows, columns=cols))


def execution_variants(runs: pd.DataFrame) -> list[tuple[str, str, str, list[str]]]:
    """The configurations run more than one way: ``(env, arch, size, [size_label, ...])`` with the
    default way first (``size_label`` is ``size`` plus ``models.factory.execution_variant``'s
    tokens: ``"L=24"``, ``"L=24 N1000 shift"``, ``"L=24 p0.001"``, and the released code's
    options or the released code itself: ``"(256;128) keras"``, ``"(256;128) released"``)."""
    out = []
    base = runs["size_label"].astype(str).str.split(" ").str[0]
    for (env, arch, size), g in runs.assign(base=base).groupby(["env", "arch", "base"], sort=False):
        labels = sorted(dict.fromkeys(g["size_label"]), key=lambda s: (s != size, s))
        if len(labels) > 1:
            out.append((env, arch, size, labels))
    return out


def variant_statistics(runs: pd.DataFrame, confidence: float = 0.95) -> pd.DataFrame:
    """Each circuit run more than one way (:func:`execution_variants`: finite shots, parameter
    shift, gate noise) against its exact way, in a world with a solve threshold.

    One row per way, the exact way first: the :func:`step_statistics` columns, ``ci_lo`` and
    ``ci_hi`` (:func:`mean_ci` of the steps at ``confidence``), for a variant its
    :func:`compare_steps` against the exact way (``diff``, ``diff_lo``, ``diff_hi``,
    ``welch_p``, ``mw_p``; NaN on the exact row), and from :func:`execution_statistics` the
    circuit executions for learning and the shots in all, per solved run (``executions_learn``,
    ``shots_total``).
    """
    extra = ["ci_lo", "ci_hi", "diff", "diff_lo", "diff_hi", "welch_p", "mw_p", "executions_learn", "shots_total"]
    groups = execution_variants(runs)
    stats = step_statistics(runs)
    if not groups or stats.empty:
        return pd.DataFrame(columns=[*stats.columns, *extra])
    done = runs[(runs["status"] == "complete") & runs["steps"].notna()]
    executions = execution_statistics(runs).set_index(CONFIG_KEYS)
    rows = []
    for env, arch, size, labels in groups:
        steps_of = {label: done[(done["env"] == env) & (done["arch"] == arch) & (done["size_label"] == label)]["steps"]
                    for label in labels}
        for label in labels:
            [row] = stats[(stats["env"] == env) & (stats["arch"] == arch) & (stats["size_label"] == label)].to_dict(
                "records") or [None]
            if row is None:  # no complete run of this way yet
                continue
            _, row["ci_lo"], row["ci_hi"] = mean_ci(steps_of[label], confidence)
            # a variant without runs of its default way (the released code alone) has no comparison
            vs = compare_steps(steps_of[label], steps_of[size], confidence) if label != size and size in steps_of else {}
            row.update({k: vs.get(k, math.nan) for k in ("diff", "diff_lo", "diff_hi", "welch_p", "mw_p")})
            key = (env, arch, label)
            for k in ("executions_learn", "shots_total"):
                row[k] = executions.loc[key, k] if key in executions.index else math.nan
            rows.append(row)
    return pd.DataFrame(rows, columns=[*stats.columns, *extra])
