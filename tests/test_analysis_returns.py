"""Evaluation returns (``analysis.returns``): the range a world allows, bootstrap bands of the
curves kept inside it, and the final and best returns per configuration; against hand-computed
cases and rliable's bootstrap called directly."""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from rliable import library  # noqa: E402

from qdrl_torchrl.analysis import curve_band  # noqa: E402
from qdrl_torchrl.analysis.returns import bootstrap_band, return_range, returns_statistics  # noqa: E402


def test_the_return_range_of_each_world_is_the_hand_computed_one():
    # lowest: 199 steps without progress (-0.2 each) and a collision (-1); highest: the goal (+10)
    # and +0.1 per 0.1 m of the start-to-goal distance beyond the goal radius (0.4 m)
    low = -0.2 * 199 - 1
    assert return_range("3x3") == (pytest.approx(low), round(10 + math.dist((0.5, 0.5), (2.5, 2.5)) - 0.4, 2))
    assert return_range("5x5")[1] == round(10 + math.dist((0.5, 0.5), (4.5, 4.5)) - 0.4, 2) == 15.26
    # the dynamic world: the farthest of its four goals from the start (5, 6)
    assert return_range("dynamic")[1] == round(10 + math.dist((5.0, 6.0), (0.5, 0.5)) - 0.4, 2)
    assert return_range("3x3", max_episode_steps=100)[0] == pytest.approx(-0.2 * 99 - 1)
    assert return_range("frozenlake") == (0.0, 1.0) and return_range("cartpole", 500) == (0.0, 500.0)
    assert return_range("my-own-env") == (-math.inf, math.inf)


def _evals(curves, env="3x3"):
    """One row per (run, step): ``curves[run]`` are the eval rewards at 0, 100, ..."""
    rows = [{"run_id": f"r{i}", "env": env, "arch": "nn", "size_label": "(16;8)", "params": 227, "step": 100 * k,
             "reward_mean": v} for i, c in enumerate(curves) for k, v in enumerate(c)]
    return pd.DataFrame(rows)


def test_a_band_stays_inside_what_the_world_allows_where_a_t_interval_leaves_it():
    # two runs at 12 and one at -30 after 100 steps: the t-interval of the mean reaches far above
    # the 3x3 world's highest return (12.43), the bootstrap band of the mean cannot
    ev = _evals([[-5, 12], [-5, 12], [-5, -30]])
    t = curve_band(ev)
    assert t["hi"].iloc[1] > 12.43 * 3
    b = bootstrap_band(ev, bounds=return_range("3x3"), reps=300)
    assert b["hi"].max() <= 12.43 and b["lo"].min() >= -40.8
    assert list(b["mean"]) == [-5.0, -2.0] and list(b["n"]) == [3, 3]


def test_the_band_is_rliables_bootstrap_of_the_mean_and_the_clip_is_applied():
    ev = _evals([[0, 3, 11], [0, 5, 11], [0, 9, 12], [0, 1, 2]])
    b = bootstrap_band(ev, reps=300, seed=2)
    scores = np.array([[0, 3, 11], [0, 5, 11], [0, 9, 12], [0, 1, 2]], float)[:, None, :]
    np.random.seed(2)  # rliable 1.2 resamples with NumPy's global generator
    _, ci = library.get_interval_estimates({"x": scores}, lambda s: s.mean(axis=0)[0], reps=300)
    assert list(b["lo"]) == pytest.approx(ci["x"][0]) and list(b["hi"]) == pytest.approx(ci["x"][1])
    clipped = bootstrap_band(ev, bounds=(0.5, 10.0), reps=300, seed=2)
    assert list(clipped["hi"]) == pytest.approx(np.minimum(np.maximum(ci["x"][1], 0.5), 10.0))
    assert list(clipped["lo"]) == pytest.approx(np.minimum(np.maximum(ci["x"][0], 0.5), 10.0))


def test_one_run_has_no_band():
    b = bootstrap_band(_evals([[0, 5]]), reps=50)
    assert b["lo"].isna().all() and list(b["mean"]) == [0.0, 5.0]


def test_final_and_best_returns_per_configuration_are_the_means_over_runs():
    runs = pd.DataFrame({"env": "3x3", "arch": "nn", "size_label": "(16;8)", "params": 227, "status": "complete",
                         "final_eval_reward": [11.0, 2.0, -4.0], "best_eval_reward": [11.0, 6.0, 1.0]})
    [row] = returns_statistics(runs, reps=300).to_dict("records")
    assert (row["n_runs"], row["final"], row["best"]) == (3, 3.0, 6.0)
    assert row["final_lo"] <= 3.0 <= row["final_hi"] and -4.0 <= row["final_lo"] and row["best_hi"] <= 11.0
    assert (row["range_lo"], row["range_hi"]) == return_range("3x3")
