"""Stratified-bootstrap aggregates, probability of improvement and performance profiles
(``analysis.robust``), each against a small case computed by hand and against rliable's own
functions called directly."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from rliable import library, metrics
from scipy import stats

from qdrl_torchrl.analysis import robust

A_STEPS = [1000, 2000, 3000, 4000]  # three solved, one censored at the budget of 4000
B_STEPS = [1000, 1000, 2000, 4000]


def _runs(steps, arch="nn", size="(16;8)", budget=4000, env="3x3"):
    return pd.DataFrame({"run_id": [f"{arch}-{size}-{i}" for i in range(len(steps))], "env": env, "arch": arch,
                         "size_label": size, "params": 227, "status": "complete", "steps": steps,
                         "solved": [s < budget for s in steps], "max_iterations": budget})


def _rliable(scores, func, reps=500, seed=0):
    """rliable's own call, its bootstrap seeded the one way it can be (NumPy's global generator)."""
    np.random.seed(seed)
    point, ci = library.get_interval_estimates({"x": scores}, func, reps=reps)
    return point["x"], ci["x"]


def test_iqm_median_and_mean_of_a_cell_are_the_hand_computed_ones():
    # 8 runs: the IQM drops the two lowest and the two highest, (3 + 4 + 5 + 6) * 1000 / 4
    steps = [1000, 2000, 3000, 4000, 5000, 6000, 7000, 8000]
    [row] = robust.aggregate_steps(_runs(steps, budget=8000), reps=200).to_dict("records")
    assert (row["iqm"], row["median"], row["mean"]) == (4500.0, 4500.0, 4500.0)
    [row] = robust.aggregate_steps(_runs([1000, 1000, 1000, 9000], budget=9000), reps=200).to_dict("records")
    assert (row["iqm"], row["median"], row["mean"]) == (1000.0, 1000.0, 3000.0)
    assert row["iqm_lo"] <= row["iqm"] <= row["iqm_hi"] and row["mean_lo"] <= row["mean"] <= row["mean_hi"]
    assert (row["n_runs"], row["n_solved"], row["max_iterations"]) == (4, 3, 9000)


def test_the_intervals_are_rliables_stratified_bootstrap():
    [row] = robust.aggregate_steps(_runs(A_STEPS), reps=500).to_dict("records")
    scores = np.array(A_STEPS, float)[:, None]
    iqm, ci = _rliable(scores, lambda s: np.array([metrics.aggregate_iqm(s)]))
    assert row["iqm"] == pytest.approx(float(iqm[0]))
    assert [row["iqm_lo"], row["iqm_hi"]] == pytest.approx(ci[:, 0])
    mean, ci = _rliable(scores, lambda s: np.array([metrics.aggregate_mean(s)]))
    # each statistic on its own and all three at once see the same resamples (same seed)
    assert [row["mean"], row["mean_lo"], row["mean_hi"]] == pytest.approx([float(mean[0]), *ci[:, 0]])


def test_the_bootstrap_is_seeded_and_leaves_numpys_generator_as_it_was():
    np.random.seed(7)
    expected = np.random.rand()
    np.random.seed(7)
    first = robust.aggregate_steps(_runs(A_STEPS), reps=200, seed=3)
    assert np.random.rand() == expected
    assert first.equals(robust.aggregate_steps(_runs(A_STEPS), reps=200, seed=3))
    assert not first.equals(robust.aggregate_steps(_runs(A_STEPS), reps=200, seed=4))


def test_a_cell_where_every_run_took_the_same_steps_has_no_width():
    [row] = robust.aggregate_steps(_runs([2000] * 5), reps=100).to_dict("records")
    assert row["iqm_lo"] == row["iqm_hi"] == 2000.0


def test_probability_of_improvement_is_the_hand_counted_one_and_rliables():
    # B's runs against A's: 3.5 + 3.5 + 2.5 + 0.5 of the 16 pairs need fewer steps (ties half)
    p, lo, hi = robust.probability_of_improvement(B_STEPS, A_STEPS, reps=500)
    assert p == 10 / 16
    a, b = -np.array(A_STEPS, float)[:, None], -np.array(B_STEPS, float)[:, None]
    assert p == pytest.approx(metrics.probability_of_improvement(b, a))
    # Mann-Whitney's U of A: the pairs where A's run needs more steps, ties half
    assert p == stats.mannwhitneyu(A_STEPS, B_STEPS).statistic / 16
    point, ci = _rliable([b, a], metrics.probability_of_improvement)
    assert (p, lo, hi) == pytest.approx((float(point), *np.ravel(ci)))
    # the other way round is the complement
    assert robust.probability_of_improvement(A_STEPS, B_STEPS, reps=50)[0] == 1 - p


def test_probability_of_improvement_refuses_an_empty_or_nan_sample():
    with pytest.raises(ValueError, match="expected at least one run's steps, none NaN, in sample B; got"):
        robust.probability_of_improvement([1, 2], [np.nan], reps=50)
    with pytest.raises(ValueError, match="expected a confidence between 0 and 1 .*; got 95"):
        robust.probability_of_improvement([1, 2], [3], confidence=95)


def test_the_improvement_table_compares_the_papers_pairs_and_never_two_budgets():
    runs = pd.concat([_runs(A_STEPS, "nn", "(16;8)"), _runs(B_STEPS, "pqc1", "L=36"),
                      _runs([3000, 3000], "pqc3", "L=24", budget=3000)], ignore_index=True)
    t = robust.improvement_statistics(runs, reps=100)
    # the paper's pairs among these: each circuit against NN (16;8), PQC-3 L=24 against PQC-1 L=36
    assert list(zip(t["a"], t["b"])) == [("PQC-1 L=36", "NN (16;8)"), ("PQC-3 L=24", "NN (16;8)"),
                                         ("PQC-3 L=24", "PQC-1 L=36")]
    assert t["claim"].all()
    assert t["poi"].iloc[0] == 10 / 16
    for i in (1, 2):  # 3,000 against 4,000 iterations: not compared
        assert t.iloc[i][["poi", "poi_lo", "poi_hi"]].isna().all()
        assert (t.iloc[i]["budget_a"], t.iloc[i]["budget_b"]) == (3000, 4000)
    # no pair of the paper's: every pair of the world
    t = robust.improvement_statistics(pd.concat([_runs(A_STEPS, "nn", "(8;8)"), _runs(B_STEPS, "nn", "(32;32)")]),
                                 reps=100)
    assert list(zip(t["a"], t["b"], t["claim"])) == [("NN (8;8)", "NN (32;32)", False)]
    assert t["poi"].iloc[0] == 6 / 16


def test_a_performance_profile_is_the_fraction_solved_by_each_step_with_rliables_bands():
    prof = robust.performance_profiles(_runs(A_STEPS), steps=[0, 999, 1000, 2500, 4000], reps=300)
    # the run censored at 4,000 never counts as solved, not even at the budget
    assert list(prof["solved_frac"]) == [0, 0, 0.25, 0.5, 0.75]
    assert (prof["lo"] <= prof["solved_frac"]).all() and (prof["solved_frac"] <= prof["hi"]).all()
    scores = np.array([-1000, -2000, -3000, -np.inf])[:, None]
    taus = -(np.array([0, 999, 1000, 2500, 4000]) + 0.5)
    np.random.seed(0)
    point, ci = library.create_performance_profile({"x": scores}, taus, reps=300)
    assert list(prof["lo"]) == list(ci["x"][0]) and list(prof["hi"]) == list(ci["x"][1])
    assert list(prof["solved_frac"]) == list(point["x"])
    assert np.all(ci["x"][0] <= point["x"]) and np.all(point["x"] <= ci["x"][1])


def test_runs_whose_steps_contradict_their_budget_are_refused_by_name():
    bad = _runs(A_STEPS)
    bad.loc[3, "steps"] = 3500  # unsolved, but not at its budget
    with pytest.raises(ValueError, match=r"run nn-\(16;8\)-3: expected steps between 0 and max_iterations "
                                         r"\(4000\), equal to it when unsolved; got steps 3500"):
        robust.aggregate_steps(bad, reps=50)


def test_a_world_of_many_configurations_without_the_papers_pairs_compares_each_with_the_fastest():
    sizes = [f"({u};{u})" for u in (8, 32, 64, 128)] + [f"({u};8)" for u in (16, 32, 64, 128, 256)]
    runs = pd.concat([_runs([1000 * (i + 1), 1000 * (i + 2)], "nn", size, budget=20000) for i, size in enumerate(sizes)],
                     ignore_index=True)
    assert len(sizes) > robust.ALL_PAIRS_UP_TO
    t = robust.improvement_statistics(runs, reps=20)
    assert list(t["b"]) == ["NN (8;8)"] * (len(sizes) - 1) and "NN (8;8)" not in set(t["a"])
