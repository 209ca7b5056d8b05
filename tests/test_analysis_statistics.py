"""Statistics on the hand-made sweep equal values computed by hand (see analysis_fixtures.py)."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from qdrl_torchrl.analysis import (
    best_configurations,
    carry_forward,
    curve_band,
    dynamic_statistics,
    load_sweep,
    mean_ci,
    scaling_statistics,
    step_statistics,
    t_quantile,
    wallclock_statistics,
)
from qdrl_torchrl.analysis import paper_results as paper

try:
    from analysis_fixtures import make_fixture_sweep
except ImportError:
    from tests.analysis_fixtures import make_fixture_sweep


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return load_sweep(make_fixture_sweep(tmp_path_factory.mktemp("sweep")))


@pytest.fixture(scope="module")
def stats(data):
    return step_statistics(data.runs).set_index(["env", "arch", "size_label"])


# Hand computation, 3x3 (steps per seed; "never" = max_iterations = 4000):
#   nn (16;8): 1000 2000 3000 4000 -> mean 2500, median 2500, pop. std sqrt((1500^2+500^2)*2/4)
#   pqc1 L=36: 1000 1000 2000 4000 -> mean 2000, median 1500, std sqrt((2*1000^2+2000^2)/4)
#   pqc1 L=39: 1000 1000 1000 2000 -> mean 1250, median 1000, std sqrt((3*250^2+750^2)/4)
#   pqc3 L=24: 2000 4000 4000 3000 -> mean 3250, median 3500, std sqrt((1250^2+2*750^2+250^2)/4)
HAND = {
    ("3x3", "nn", "(16;8)"): (3, 4, 2500, 2500, 1000, 4000, math.sqrt(1250000)),
    ("3x3", "pqc1", "L=36"): (3, 4, 2000, 1500, 1000, 4000, math.sqrt(1500000)),
    ("3x3", "pqc1", "L=39"): (4, 4, 1250, 1000, 1000, 2000, math.sqrt(187500)),
    ("3x3", "pqc3", "L=24"): (2, 4, 3250, 3500, 2000, 4000, math.sqrt(687500)),
    ("4x4", "nn", "(256;128)"): (2, 2, 2500, 2500, 2000, 3000, 500.0),
}


@pytest.mark.parametrize("key", list(HAND))
def test_step_statistics_by_hand(stats, key):
    n_solved, n_runs, mean, median, mn, mx, std = HAND[key]
    r = stats.loc[key]
    assert (r["n_solved"], r["n_runs"]) == (n_solved, n_runs)
    assert r["mean"] == pytest.approx(mean)
    assert r["median"] == pytest.approx(median)
    assert (r["min"], r["max"]) == (mn, mx)
    assert r["std"] == pytest.approx(std)


def test_success_flag_and_sample_std(data, stats):
    assert stats["success"].to_dict() == {
        ("3x3", "nn", "(16;8)"): True,  # 3/4 = 75 % counts
        ("3x3", "pqc1", "L=36"): True,
        ("3x3", "pqc1", "L=39"): True,
        ("3x3", "pqc3", "L=24"): False,  # 2/4
        ("4x4", "nn", "(256;128)"): True,
    }
    s1 = step_statistics(data.runs, ddof=1).set_index(["env", "arch", "size_label"])
    assert s1.loc[("4x4", "nn", "(256;128)"), "std"] == pytest.approx(math.sqrt(2 * 500**2))
    assert ("dynamic", "nn", "(256;128)") not in stats.index  # no steps statistics without a threshold


def test_order_nn_by_params_pqc_by_layers(data):
    s = step_statistics(data.runs)
    assert list(zip(s["env"], s["size_label"])) == [
        ("3x3", "(16;8)"), ("3x3", "L=36"), ("3x3", "L=39"), ("3x3", "L=24"), ("4x4", "(256;128)")]


def test_best_configurations(stats):
    best = best_configurations(stats.reset_index())
    got = {(r.env, r.arch): r.size_label for r in best.itertuples()}
    assert got == {("3x3", "nn"): "(16;8)", ("3x3", "pqc1"): "L=39", ("3x3", "pqc3"): "L=24",
                   ("4x4", "nn"): "(256;128)"}


def test_scaling_statistics(stats):
    sc = scaling_statistics(stats.reset_index()).set_index(["arch", "size_label"])
    assert len(sc) == 8
    assert sc.loc[("pqc1", "L=39"), "3x3_mean"] == 1250
    assert sc.loc[("nn", "(256;128)"), "4x4_mean"] == 2500
    assert math.isnan(sc.loc[("nn", "(256;128)"), "3x3_mean"])
    assert sc.loc[("nn", "(256;128)"), "params"] == 34307


def test_t_quantiles():
    assert t_quantile(3) == pytest.approx(3.182446, abs=1e-5)
    assert t_quantile(19) == pytest.approx(2.093024, abs=1e-5)
    assert t_quantile(9) == pytest.approx(2.262157, abs=1e-5)
    assert t_quantile(100) == pytest.approx(1.983972, abs=1e-5)
    assert t_quantile(5, 0.9) == pytest.approx(2.015048, abs=1e-5)
    assert math.isnan(t_quantile(0))


def test_mean_ci_by_hand():
    m, lo, hi = mean_ci([11, 11, 0, 0])
    half = 3.182446 * (5.5 * math.sqrt(4 / 3)) / 2  # t_{.975,3} * s / sqrt(n), s = 6.3509
    assert m == 5.5 and lo == pytest.approx(5.5 - half, abs=1e-4) and hi == pytest.approx(5.5 + half, abs=1e-4)
    assert math.isnan(mean_ci([3.0])[1])


def test_curve_band_carries_solved_runs_forward(data):
    ev = data.evals[(data.evals["env"] == "3x3") & (data.evals["arch"] == "nn")]
    band = curve_band(ev, "reward_mean").set_index("step")
    # seeds' rewards at 0..4000: [-2, 11], [-2, -1, 11], [-2, -1, 0, 11], [-2, -1, 0, 1, 2]
    # at 2000, carried forward: 11, 11, 0, 0 -> mean 5.5, s = 6.350853, half = 3.182446 * s / 2
    assert band.loc[2000, "n"] == 4 and band.loc[2000, "mean"] == pytest.approx(5.5)
    assert band.loc[2000, "lo"] == pytest.approx(5.5 - 10.105624, abs=1e-4)
    assert band.loc[2000, "hi"] == pytest.approx(5.5 + 10.105624, abs=1e-4)
    assert band.loc[4000, "mean"] == pytest.approx((11 + 11 + 11 + 2) / 4)
    assert band.loc[0, "lo"] == pytest.approx(-2.0)  # zero spread -> zero-width band
    raw = curve_band(ev, "reward_mean", carry=False).set_index("step")
    assert raw.loc[2000, "n"] == 3 and raw.loc[4000, "n"] == 1 and math.isnan(raw.loc[4000, "lo"])


def test_carry_forward_to_a_common_grid(data):
    ev = data.evals[(data.evals["env"] == "3x3") & (data.evals["size_label"] == "L=39")]
    assert ev["step"].max() == 2000
    long = carry_forward(ev, grid=[0, 1000, 2000, 3000, 4000])
    assert sorted(long["step"].unique()) == [0, 1000, 2000, 3000, 4000]
    at4k = long[long["step"] == 4000]["reward_mean"]
    assert len(at4k) == 4 and (at4k == 11).all()


def test_dynamic_statistics_by_hand(data):
    dyn = dynamic_statistics(data.evals).set_index("arch")
    nn = dyn.loc["nn"]
    # mean rewards over 3 seeds at 0..1000: -20, -5, 5, 10, 9 -> best at 750: rewards 9, 11, 10
    assert nn["best_step"] == 750 and nn["n_runs"] == 3
    assert nn["reward_mean"] == pytest.approx(10.0)
    assert nn["reward_std"] == pytest.approx(math.sqrt(2 / 3))  # ddof=0
    assert nn["goals_mean"] == pytest.approx(8.0) and nn["goals_std"] == pytest.approx(math.sqrt(2 / 3))
    assert (nn["final_step"], nn["final_reward_mean"], nn["final_goals_mean"]) == (1000, 9.0, 8.0)
    # 95% t-interval of the mean of 9, 11, 10: 10 +- t(0.975, 2) * 1 / sqrt(3)
    assert (nn["reward_lo"], nn["reward_hi"]) == pytest.approx((10 - 2.4841, 10 + 2.4841), abs=1e-3)
    pq = dyn.loc["pqc1"]
    assert pq["best_step"] == 1000 and pq["reward_mean"] == pytest.approx(1.0)
    assert pq["reward_std"] == pytest.approx(1.0) and pq["goals_mean"] == 5.0 and pq["goals_std"] == 1.0
    assert pq["size_label"] == "L=24" and pq["params"] == 1191


def test_dynamic_statistics_needs_all_seeds(data):
    ev = data.evals[data.evals["env"] == "dynamic"].copy()
    # drop seed 1's evaluation at 750: that step no longer counts, the best moves to 1000
    drop = ev["run_id"].str.endswith("dynamic-nn-256x128-seed1") & (ev["step"] == 750)
    dyn = dynamic_statistics(ev[~drop]).set_index("arch")
    assert dyn.loc["nn", "best_step"] == 1000 and dyn.loc["nn", "reward_mean"] == pytest.approx(9.0)


def test_wallclock_statistics(data):
    wc = wallclock_statistics(data.runs).set_index(["env", "arch", "size_label"])
    assert wc.loc[("3x3", "nn", "(16;8)"), "s_per_1k"] == pytest.approx(20.0)
    assert wc.loc[("3x3", "pqc1", "L=36"), "s_per_1k"] == pytest.approx(500.0)
    # total: 0.5 s/it * (1000 + 1000 + 2000 + 4000) iterations = 4000 s
    assert wc.loc[("3x3", "pqc1", "L=36"), "total_hours"] == pytest.approx(4000 / 3600)


def test_empty_inputs_give_empty_frames(data):
    assert step_statistics(data.runs.iloc[0:0]).empty
    assert dynamic_statistics(data.evals.iloc[0:0]).empty
    assert curve_band(data.evals.iloc[0:0]).empty
    assert best_configurations(step_statistics(data.runs.iloc[0:0])).empty


def test_paper_tables_are_self_consistent():
    """Transcription check of Tables res3-res5: order statistics, 50,000 iff unsolved runs, and the
    std conventions (res: ddof=0; printed Table scaling NN rows: ddof=1)."""
    res = paper.res_table()
    assert len(res) == 90
    assert (res["min"] <= res["median"]).all() and (res["median"] <= res["max"]).all()
    assert ((res["min"] <= res["mean"]) & (res["mean"] <= res["max"])).all()
    assert ((res["n_solved"] < 20) == (res["max"] == 50000)).all()
    expected_params = [131, 227, 387, 707, 1283, 2435, 4611, 8963, 17411, 34307] + \
        [156, 192, 228, 264, 300, 336, 372, 408, 444, 480] * 2
    for env in ("3x3", "4x4", "5x5"):
        assert list(res[res["env"] == env]["params"]) == expected_params
    r = res.set_index(["env", "arch", "size_label"])
    for (arch, size), worlds in paper.SCALING_PRINTED.items():
        for env, (mean, std) in worlds.items():
            if (env, arch, size) == ("5x5", "pqc3", "L=24"):
                assert mean == 25757 and r.loc[(env, arch, size), "mean"] == 27575  # the typo
                continue
            assert mean == r.loc[(env, arch, size), "mean"]
            src = (env, arch, "(64;64)") if (env, arch, size) == ("4x4", "nn", "(64;32)") else (env, arch, size)
            ref = r.loc[src, "std"] * (math.sqrt(20 / 19) if arch == "nn" else 1.0)
            assert std == pytest.approx(ref, abs=2.5)
    # fewer than 15 solves in 5x5: 3 NN, 2 PQC-1, 1 PQC-3 (paper, Sec. Results)
    low = res[(res["env"] == "5x5") & (res["n_solved"] < 15)]
    assert low.groupby("arch").size().to_dict() == {"nn": 3, "pqc1": 2, "pqc3": 1}


def test_reproduces_a_paper_row_from_its_runs():
    """Table res5, NN (8;8): 1/20 solved at 46,500, 19 unsolved (= 50,000). Our conventions
    (unsolved = max_iterations, population std) give the printed 49,825 / 50,000 / 762."""
    runs = pd.DataFrame({
        "env": "5x5", "arch": "nn", "size_label": "(8;8)", "params": 131.0, "status": "complete",
        "solved": [True] + [False] * 19, "steps": [46500.0] + [50000.0] * 19,
    })
    r = step_statistics(runs).iloc[0]
    ref = paper.res_table("5x5").iloc[0]
    assert (r["n_solved"], r["n_runs"]) == (ref["n_solved"], ref["n_runs"]) == (1, 20)
    assert round(r["mean"]) == ref["mean"] and r["median"] == ref["median"]
    assert (r["min"], r["max"]) == (ref["min"], ref["max"])
    assert r["std"] == pytest.approx(762.807, abs=1e-3)  # the paper prints 762 (truncated)
    assert int(r["std"]) == ref["std"] and not r["success"]


def test_compare_steps_by_hand():
    from qdrl_torchrl.analysis.statistics import compare_steps

    a, b = [5200.0, 5900, 6800, 7200, 4100], [9000.0, 12000, 8000, 15000]
    r = compare_steps(a, b)
    va, vb = np.var(a, ddof=1) / 5, np.var(b, ddof=1) / 4
    t = (np.mean(a) - np.mean(b)) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / 4 + vb ** 2 / 3)
    assert r["welch_t"] == pytest.approx(t) and r["welch_df"] == pytest.approx(df)
    half = r["diff_hi"] - r["diff"]
    assert r["diff"] - r["diff_lo"] == pytest.approx(half)
    assert half == pytest.approx(t_quantile(df) * math.sqrt(va + vb))
    assert r["mw_u"] == sum((x > y) + 0.5 * (x == y) for x in a for y in b) == 0.0
    assert r["welch_p"] < 0.05 and r["mw_p"] < 0.05
    same = compare_steps([1.0, 2, 3], [1.0, 2, 3])
    assert same["diff"] == 0 and same["welch_p"] == pytest.approx(1.0) and same["mw_u"] == 4.5
    assert math.isnan(compare_steps([1.0], [2.0, 3])["welch_p"])


def test_circuit_executions_counted_derived_and_restarted(tmp_path):
    """Counted runs give their summary's counts; runs from before the counters, and one whose
    logged counts fell at a resume, get learning counts derived from their iterations."""
    import json

    import yaml

    from qdrl_torchrl.analysis import execution_statistics, executions_table
    try:
        from analysis_fixtures import write_run
    except ImportError:
        from tests.analysis_fixtures import write_run

    common = dict(layers=24, params=444, eval_every=1000, max_iterations=4000, threshold=10.5)
    dirs = [write_run(tmp_path, "3x3", "pqc3", "L24", seed, rewards, **common)
            for seed, rewards in enumerate([[-4, 11], [-4, -3, 11], [-4, -3, -2, 11], [-4, -3, -2, -1, 0]])]
    for d in dirs:  # the batch the derivation needs
        cfg = yaml.safe_load((d / "config.yaml").read_text())
        (d / "config.yaml").write_text(yaml.safe_dump({**cfg, "algo": {"batch_size": 64}}))
    counted = {"executions_act": 2001, "executions_eval": 300, "executions_learn": 2000 * 192,
               "executions_learn_parameter_shift": 2000 * 56640, "executions_total": 2001 + 300 + 2000 * 192,
               "shots_total": 0, "shots_total_parameter_shift": 0}
    summary = json.loads((dirs[1] / "summary.json").read_text())
    (dirs[1] / "summary.json").write_text(json.dumps({**summary, "circuit": counted}))
    (dirs[1] / "scalars" / "circuit").mkdir()
    (dirs[1] / "scalars" / "circuit" / "executions_total.csv").write_text("1000,1000\n2000,386301\n")
    summary = json.loads((dirs[2] / "summary.json").read_text())  # restarted: its counts miss the start
    (dirs[2] / "summary.json").write_text(json.dumps({**summary, "circuit": {**counted, "executions_learn": 5}}))
    (dirs[2] / "scalars" / "circuit").mkdir()
    (dirs[2] / "scalars" / "circuit" / "executions_total.csv").write_text("1000,9000\n2000,100\n3000,900\n")

    runs = load_sweep(tmp_path).runs
    assert runs["counts_restarted"].tolist() == [False, False, True, False]
    assert runs["executions_learn"].tolist()[:2] == [pytest.approx(math.nan, nan_ok=True), 2000 * 192]
    ex = execution_statistics(runs)
    [row] = ex.to_dict("records")
    assert (row["n_runs"], row["n_solved"], row["source"]) == (4, 3, "counted + derived")
    # solved runs: 1000 (derived), 2000 (counted), 3000 (derived: its counts restarted)
    assert row["executions_learn"] == pytest.approx((1000 + 2000 + 3000) * 192 / 3)
    assert row["executions_learn_parameter_shift"] == pytest.approx((1000 + 2000 + 3000) * 56640 / 3)
    assert row["executions_act"] == pytest.approx((1001 + 2001 + 3001) / 3)
    assert math.isnan(row["executions_eval"])  # two solved runs never counted it
    md = executions_table(ex).to_markdown()
    assert "| 3x3     | PQC-3   | L=24      | 444     | 4      | 3        | counted + derived |" in md
    assert "3.84e+05" in md and "1.13e+08" in md

    summary = json.loads((dirs[1] / "summary.json").read_text())
    (dirs[1] / "summary.json").write_text(json.dumps({**summary, "circuit": {**counted, "executions_act": -1}}))
    data = load_sweep(tmp_path)
    assert "circuit.executions_act = -1; expected an int >= 0" in data.skipped["reason"].iloc[0]


def test_a_lockstep_members_cost_is_its_share_of_the_groups_seconds(tmp_path):
    """Members log their group's clocks; the analysis counts each its share (its phase seconds)."""
    import json

    try:
        from analysis_fixtures import write_run
    except ImportError:
        from tests.analysis_fixtures import write_run

    common = dict(units=[16, 8], params=227, eval_every=1000, max_iterations=4000, threshold=10.5)
    for seed in (0, 1):
        d = write_run(tmp_path, "3x3", "nn", "16x8", seed, [-2, -1, 11], **common)
        summary = json.loads((d / "summary.json").read_text())  # the group's 2000 s of wall, 1000 s CPU
        summary.update(wall_time_s=2000.0, cpu_time_s=1000.0, phase_s={"env": 300.0, "learn": 600.0, "eval": 100.0})
        (d / "summary.json").write_text(json.dumps(summary))
        meta = json.loads((d / "meta.json").read_text())
        (d / "meta.json").write_text(json.dumps({**meta, "lockstep": {"seeds": [0, 1], "training": [0, 1]}}))
    runs = load_sweep(tmp_path).runs
    assert runs["lockstep"].tolist() == [2, 2]
    # its share: 1000 s of the group's 2000 (so half of the group's CPU seconds), over 2000 iterations
    assert runs["wall_time_s"].tolist() == [1000.0, 1000.0]
    assert runs["s_per_1k"].tolist() == [500.0, 500.0] and runs["cpu_s_per_1k"].tolist() == [250.0, 250.0]
    wc = wallclock_statistics(runs).iloc[0]
    assert (wc["lockstep"], wc["total_hours"]) == (2, pytest.approx(2000 / 3600))


def test_derived_executions_follow_the_runs_gradient_and_leave_unknown_shots_unknown(tmp_path):
    import yaml

    from qdrl_torchrl.analysis import execution_statistics
    try:
        from analysis_fixtures import write_run
    except ImportError:
        from tests.analysis_fixtures import write_run

    d = write_run(tmp_path, "3x3", "pqc3", "L24", 0, [-4, 11], layers=24, params=444, eval_every=1000,
                  max_iterations=4000, threshold=10.5)
    cfg = yaml.safe_load((d / "config.yaml").read_text())
    cfg.update(algo={"batch_size": 64}, arch={"name": "pqc3", "shots": 100, "gradient": "parameter_shift"})
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    [row] = execution_statistics(load_sweep(tmp_path).runs).to_dict("records")
    assert row["executions_learn"] == row["executions_learn_parameter_shift"] == 1000 * 56640
    assert math.isnan(row["shots_total"])  # 100 shots per execution, but the evaluation's are unknown
