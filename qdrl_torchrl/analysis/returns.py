"""Episode returns: the range a world allows, bootstrap bands of evaluation curves kept inside it,
and the final and best evaluation returns per configuration.

**Range of a Turtlebot world's return** (the task of :mod:`qdrl_torchrl.envs.task`; paper Sec. IV-A):
an episode of at most ``T`` actions earns -0.2 for a step without progress, +0.1 for one that
brings the robot more than ``progress_margin`` (0.1 m) closer to the goal, -1 for a collision and
+10 for reaching the goal (within 0.4 m), which ends it. The lowest return is ``T - 1`` steps
without progress and a collision: ``-0.2 (T - 1) - 1`` (-40.8 for the paper's 200 steps). The
highest: every progress step gains more than 0.1 m, and a step moves the robot at most 0.18 m
(``docs/ENVIRONMENTS.md``), so a step away from the goal, -0.2, buys back at most one progress step,
+0.1; the progress steps before the goal are then fewer than ``(d - 0.4) / 0.1`` for a start
``d`` metres from the goal, and the return is below ``10 + 0.1 (d - 0.4) / 0.1`` (12.43 in 3x3,
13.84 in 4x4, 15.26 in 5x5; in the dynamic world ``d`` is the farthest of its goals).
FrozenLake returns 0 or 1, CartPole-v1 at most its episode length; another env has no known range.

**Bands**: the mean over seeds at each evaluation step with its 95 % bootstrap interval (rliable's
``get_interval_estimates`` on the ``runs x 1 x steps`` score array, percentile method), clipped to
the world's range; runs that stopped early are carried forward at their last evaluation
(:func:`.statistics.carry_forward`).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from qdrl_torchrl.envs.task import NavigationTask
from qdrl_torchrl.envs.worlds import WORLDS

from .loading import ARCH_LABELS
from .robust import bootstrap_interval
from .statistics import CONFIG_KEYS, carry_forward, order_configs

__all__ = ["return_range", "bootstrap_band", "returns_statistics", "MAX_STEP_M"]

#: The farthest one action moves the Turtlebot (m): 0.18 m forward after forward (docs/ENVIRONMENTS.md).
MAX_STEP_M = 0.18


def return_range(env: str, max_episode_steps: int = 200, progress_margin: float = 0.1) -> tuple[float, float]:
    """(lowest, highest) episode return the world ``env`` allows (see the module docstring);
    ``(-inf, inf)`` for an env whose range is not known.

    >>> return_range("3x3")
    (-40.8, 12.43)
    """
    if env == "frozenlake":
        return 0.0, 1.0
    if env == "cartpole":
        return 0.0, float(max_episode_steps)
    if env not in WORLDS:
        return -math.inf, math.inf
    task, world = NavigationTask(progress_margin=progress_margin), WORLDS[env]
    low = task.step_reward * (max_episode_steps - 1) + min(task.step_reward, task.collision_reward)
    if progress_margin <= 0 or MAX_STEP_M * task.progress_reward / progress_margin > -task.step_reward:
        # a step away from the goal could buy back more progress than it costs: no bound this way
        high = task.goal_reward + task.progress_reward * (max_episode_steps - 1)
    else:
        d = max(math.dist(world.start[:2], g) for g in world.goals)
        high = task.goal_reward + task.progress_reward * max(d - task.goal_radius, 0.0) / progress_margin
    return round(low, 10), round(high, 2)


def bootstrap_band(evals: pd.DataFrame, value: str = "reward_mean", bounds: tuple[float, float] | None = None,
                   confidence: float = 0.95, reps: int = 2000, seed: int = 0, by: Sequence[str] = CONFIG_KEYS,
                   grid: Sequence[int] | None = None) -> pd.DataFrame:
    """Mean curve over seeds with its bootstrap band at every evaluation step, clipped to ``bounds``.

    Columns as :func:`.statistics.curve_band`: by..., arch_label, step, n, mean, std (ddof=1), lo,
    hi (NaN where fewer than two runs reach a step). ``grid``: extra steps to pad to.
    """
    cols = [*by, "arch_label", "step", "n", "mean", "std", "lo", "hi"]
    if evals.empty:
        return pd.DataFrame(columns=cols)
    long = carry_forward(evals, value, by, grid).dropna(subset=[value])
    out = []
    for key, g in long.groupby(list(by), sort=False):
        wide = g.pivot_table(index="step", columns="run_id", values=value, aggfunc="last").sort_index()
        steps = wide.index.to_numpy()
        frame = pd.DataFrame({"step": steps, "n": wide.notna().sum(axis=1).to_numpy(),
                              "mean": wide.mean(axis=1).to_numpy(), "std": wide.std(axis=1, ddof=1).to_numpy()})
        frame["lo"], frame["hi"] = math.nan, math.nan
        # the steps every run has a value at (after each run's first evaluation: carried forward)
        rows = wide.notna().all(axis=1).to_numpy()
        if rows.any() and wide.shape[1] >= 2:
            scores = wide.to_numpy(float)[rows].T[:, None, :]  # runs x 1 task x steps
            _, lo, hi = bootstrap_interval(scores, lambda s: s.mean(axis=0)[0], reps, confidence, seed)
            frame.loc[rows, "lo"], frame.loc[rows, "hi"] = lo, hi
        key = key if isinstance(key, tuple) else (key,)
        for k, v in zip(by, key):
            frame[k] = v
        out.append(frame)
    res = pd.concat(out, ignore_index=True)
    if bounds is not None:
        res["lo"] = res["lo"].clip(lower=bounds[0], upper=bounds[1])
        res["hi"] = res["hi"].clip(lower=bounds[0], upper=bounds[1])
    res["arch_label"] = res["arch"].map(lambda a: ARCH_LABELS.get(a, a)) if "arch" in res else None
    return res.sort_values([*by, "step"]).reset_index(drop=True)[cols]


def returns_statistics(runs: pd.DataFrame, reps: int = 2000, confidence: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Final and best evaluation return per configuration: the mean over runs of each run's last
    (``final_eval_reward``) and highest (``best_eval_reward``) evaluation, each with its bootstrap
    interval, the world's return range beside them. Columns: env, arch, arch_label, size_label,
    params, n_runs, final, final_lo, final_hi, best, best_lo, best_hi, range_lo, range_hi."""
    cols = ["env", "arch", "arch_label", "size_label", "params", "n_runs", "final", "final_lo", "final_hi",
            "best", "best_lo", "best_hi", "range_lo", "range_hi"]
    r = runs[(runs["status"] == "complete")].dropna(subset=["final_eval_reward", "best_eval_reward"]) \
        if len(runs) else runs
    rows = []
    for (env, arch, size), g in (r.groupby(CONFIG_KEYS, sort=False) if len(r) else []):
        scores = g[["final_eval_reward", "best_eval_reward"]].to_numpy(float)[:, None, :]  # runs x 1 x 2
        point, lo, hi = bootstrap_interval(scores, lambda s: s.mean(axis=0)[0], reps, confidence, seed)
        low, high = return_range(env)
        rows.append({"env": env, "arch": arch, "arch_label": ARCH_LABELS.get(arch, arch), "size_label": size,
                     "params": g["params"].iloc[0], "n_runs": len(g), "final": point[0], "final_lo": lo[0],
                     "final_hi": hi[0], "best": point[1], "best_lo": lo[1], "best_hi": hi[1],
                     "range_lo": low, "range_hi": high})
    return order_configs(pd.DataFrame(rows, columns=cols))
