"""Steps to solve as censored data (``analysis.survival``): Kaplan-Meier, its median with an
interval and the log-rank test, against small cases computed by hand and against lifelines'
own functions called directly."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from lifelines import KaplanMeierFitter
from lifelines.statistics import logrank_test
from lifelines.utils import median_survival_times
from scipy import stats

from qdrl_torchrl.analysis import robust, survival


def _runs(steps, arch="nn", size="(16;8)", budget=4000, env="3x3"):
    return pd.DataFrame({"run_id": [f"{arch}-{i}" for i in range(len(steps))], "env": env, "arch": arch,
                         "size_label": size, "params": 227, "status": "complete", "steps": steps,
                         "solved": [s < budget for s in steps], "max_iterations": budget})


def test_kaplan_meier_of_a_cell_is_the_hand_computed_product():
    # solved at 1000, 2000, 3000, one run censored at its budget of 4000:
    # S = 3/4, 3/4 * 2/3 = 1/2, 1/2 * 1/2 = 1/4, and 1/4 up to the budget
    curve = survival.km_curves(_runs([1000, 2000, 3000, 4000]))
    assert list(curve["step"]) == [0, 1000, 2000, 3000, 4000]
    assert list(curve["solved_frac"]) == pytest.approx([0, 1 / 4, 1 / 2, 3 / 4, 3 / 4])
    [row] = survival.km_statistics(_runs([1000, 2000, 3000, 4000])).to_dict("records")
    assert (row["median"], row["solved_by_budget"], row["mean_counted"]) == (2000.0, 0.75, 2500.0)


def test_the_median_and_its_interval_are_lifelines():
    steps, solved = [1000, 1500, 2000, 2000, 3500, 4000, 4000], [True] * 5 + [False] * 2
    [row] = survival.km_statistics(_runs(steps)).to_dict("records")
    km = KaplanMeierFitter().fit(steps, event_observed=solved)
    ci = median_survival_times(km.confidence_interval_)
    assert (row["median"], row["median_lo"], row["median_hi"]) == (km.median_survival_time_, *ci.iloc[0])
    assert row["median_lo"] <= row["median"] <= row["median_hi"]
    curve = survival.km_curves(_runs(steps))
    assert list(curve["lo"]) == list(km.confidence_interval_cumulative_density_.iloc[:, 0])


def test_the_median_is_the_first_step_with_half_the_runs_solved_whatever_the_rounding():
    # 10 of the 20 runs solved by 1,000: S = 19/20 * 18/19 * ... * 10/11 = 1/2, which the product
    # rounds to 0.5000000000000002; lifelines' own median then moves on to the 11th run
    steps = list(range(100, 2100, 100))
    km = KaplanMeierFitter().fit(steps, event_observed=[True] * 20)
    assert km.survival_function_.loc[1000.0].iloc[0] > 0.5 and km.median_survival_time_ == 1100.0
    [row] = survival.km_statistics(_runs(steps, budget=5000)).to_dict("records")
    assert row["median"] == 1000.0
    # 6 runs, the same: 1/2 after the third (300), lifelines 400
    assert survival.median_steps(survival.kaplan_meier([100, 200, 300, 400, 500, 600], [True] * 6))[0] == 300.0


def test_fewer_than_half_solved_puts_the_median_beyond_the_budget():
    [row] = survival.km_statistics(_runs([1000, 4000, 4000])).to_dict("records")
    assert math.isinf(row["median"]) and math.isinf(row["median_hi"])
    assert row["mean_counted"] == 3000.0  # the paper's way: a number, though two runs never solved


def test_with_one_budget_kaplan_meier_is_the_performance_profile():
    runs = _runs([1000, 1000, 2500, 3000, 4000, 4000])
    curve = survival.km_curves(runs)
    prof = robust.performance_profiles(runs, steps=curve["step"], reps=50)
    assert list(prof["solved_frac"]) == pytest.approx(list(curve["solved_frac"]))


def test_the_log_rank_test_is_the_hand_computed_one_and_lifelines():
    # A solved at 1 and 2, B at 3 and 4: observed - expected for A = 2 - (2/4 + 1/3),
    # variance 1/4 + 2/9 (the hypergeometric variances at t = 1, 2; none at risk in A after)
    chi2, p = survival.logrank([1, 2], [True, True], [3, 4], [True, True])
    o_e, var = 2 - (1 / 2 + 1 / 3), 1 / 4 + 2 / 9
    assert chi2 == pytest.approx(o_e ** 2 / var)
    assert p == pytest.approx(stats.chi2.sf(o_e ** 2 / var, 1))
    a, b = [1000, 2000, 3000, 4000], [1000, 1000, 2000, 4000]
    r = logrank_test(a, b, event_observed_A=[1, 1, 1, 0], event_observed_B=[1, 1, 1, 0])
    assert survival.logrank(a, [1, 1, 1, 0], b, [1, 1, 1, 0]) == (r.test_statistic, r.p_value)


def test_the_log_rank_table_tests_the_papers_pairs_within_one_budget():
    runs = pd.concat([_runs([1000, 2000, 3000, 4000], "nn", "(16;8)"), _runs([1000, 1000, 2000, 4000], "pqc1", "L=36"),
                      _runs([3000, 3000], "pqc3", "L=26", budget=3000)], ignore_index=True)
    t = survival.logrank_statistics(runs)
    assert list(zip(t["a"], t["b"])) == [("PQC-1 L=36", "NN (16;8)"), ("PQC-3 L=26", "NN (16;8)"),
                                         ("PQC-3 L=26", "PQC-1 L=36")]
    chi2, p = survival.logrank([1000, 1000, 2000, 4000], [1, 1, 1, 0], [1000, 2000, 3000, 4000], [1, 1, 1, 0])
    assert (t["chi2"].iloc[0], t["p"].iloc[0]) == (chi2, p)
    assert (t["median_a"].iloc[0], t["median_b"].iloc[0]) == (1000.0, 2000.0)
    assert t["p"].iloc[1:].isna().all()  # 3,000 against 4,000 iterations: not compared


def test_bad_samples_are_refused_with_what_was_expected():
    with pytest.raises(ValueError, match=r"expected one step count >= 0 \(not NaN\) per run and as many solved "
                                         r"flags; got steps \[1000.0, nan\]"):
        survival.kaplan_meier([1000, np.nan], [True, False])
    with pytest.raises(ValueError, match="in sample B; got steps"):
        survival.logrank([1], [True], [], [])
    with pytest.raises(ValueError, match="expected a confidence between 0 and 1 .*; got 1.5"):
        survival.km_statistics(_runs([1000]), confidence=1.5)
