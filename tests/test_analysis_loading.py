"""The loader against hand-made run directories (tests/analysis_fixtures.py)."""
from __future__ import annotations

import math

import pytest

from qdrl_torchrl.analysis import (
    EVAL_COLUMNS,
    RUN_COLUMNS,
    find_run_dirs,
    load_sweep,
    parse_run_name,
    read_scalar_csv,
    read_run_scalars,
    size_label,
)

try:
    from analysis_fixtures import make_fixture_sweep, write_run, write_variant_runs
except ImportError:  # tests/ as a package
    from tests.analysis_fixtures import make_fixture_sweep, write_run, write_variant_runs


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    return make_fixture_sweep(tmp_path_factory.mktemp("sweep"))


def test_read_scalar_csv_headerless_exponents_and_cut_short_line(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("0,1\n100,2\n200,1e-05\n300,10.5\n300,")  # a cut-off last line
    with pytest.warns(UserWarning, match="cut-short"):
        s = read_scalar_csv(p)
    assert list(s.index) == [0, 100, 200, 300]
    assert s[200] == pytest.approx(1e-05)
    assert s[300] == 10.5  # the truncated duplicate line is dropped, not kept as NaN
    empty = tmp_path / "e.csv"
    empty.write_text("")
    assert read_scalar_csv(empty).empty


def test_run_name_and_size_labels():
    assert parse_run_name("3x3-pqc1-L36-seed7") == {"env": "3x3", "arch": "pqc1", "size": "L36", "seed": 7}
    assert parse_run_name("dynamic-pqc3-L16-seed3")["env"] == "dynamic"
    assert parse_run_name("not-a-run") == {}
    assert size_label("nn", units=[256, 128]) == "(256;128)"
    assert size_label("pqc3", layers=24) == "L=24"
    assert size_label("nn", size="16x8") == "(16;8)"
    assert size_label("pqc1", size="L36") == "L=36"


def test_a_circuit_executed_with_noise_or_shots_is_a_configuration_of_its_own(tmp_path):
    from qdrl_torchrl.analysis import step_statistics

    write_variant_runs(tmp_path)
    runs = load_sweep(tmp_path).runs
    stats = step_statistics(runs).set_index("size_label")
    assert sorted(stats.index) == ["L=24", "L=24 N1000 shift", "L=24 p0.001"]
    assert list(stats["n_runs"]) == [2, 2, 2]
    assert stats.loc["L=24", "mean"] == 1000 and stats.loc["L=24 p0.001", "mean"] == 2000
    assert stats.loc["L=24 N1000 shift", "n_solved"] == 0
    assert sorted(runs["noise"].dropna()) == [0.001, 0.001]
    assert sorted(runs["shots"].dropna()) == [1000, 1000]


def test_find_run_dirs_ignores_hidden_and_nested(sweep):
    dirs = find_run_dirs(sweep)
    names = {d.name for d in dirs}
    assert len(dirs) == 16 + 2 + 2 + 5  # 16 3x3 + 2 4x4 + incomplete + broken + 5 dynamic
    assert "123" not in names and ".hydra" not in names  # .submitit/123/config.yaml, .hydra/config.yaml
    assert all(".hydra" not in d.parts and ".submitit" not in d.parts for d in dirs)


def test_load_sweep_counts_and_skips(sweep):
    data = load_sweep(sweep)
    assert len(data.runs) == 23
    assert list(data.runs.columns) == RUN_COLUMNS
    assert list(data.evals.columns) == EVAL_COLUMNS
    sk = data.skipped.set_index("status")
    assert sorted(data.skipped["status"]) == ["broken", "incomplete"]
    assert "seed4" in sk.loc["incomplete", "run_id"] and "seed5" in sk.loc["broken", "run_id"]
    assert "summary.json" in sk.loc["broken", "reason"]
    assert "2 skipped: 1 incomplete, 1 broken" in data.describe()


def test_run_rows(sweep):
    runs = load_sweep(sweep).runs.set_index("run_name")
    r = runs.loc["3x3-nn-16x8-seed3"]
    assert (r["env"], r["arch"], r["size_label"], r["params"], r["seed"]) == ("3x3", "nn", "(16;8)", 227, 3)
    assert r["units"] == (16, 8) and math.isnan(r["layers"])
    assert r["solved"] is False or r["solved"] == False  # noqa: E712
    assert r["steps"] == 4000 and r["max_iterations"] == 4000  # unsolved -> max_iterations
    assert r["solved_threshold"] == 10.5 and r["eval_every"] == 1000 and r["eval_episodes"] == 10
    assert r["torch_version"] == "2.13.0" and r["eval_mode"] == "greedy"
    assert r["s_per_1k"] == pytest.approx(20.0)  # 0.02 s per iteration
    assert r["train_s_per_1k"] == pytest.approx(16.0) and r["eval_s_per_1k"] == pytest.approx(4.0)
    p = runs.loc["3x3-pqc1-L36-seed2"]
    assert p["size_label"] == "L=36" and p["layers"] == 36 and p["steps"] == 2000 and bool(p["solved"])
    d = runs.loc["dynamic-nn-256x128-seed1"]
    assert math.isnan(d["steps"]) and math.isnan(d["steps_to_solve"])  # no threshold in the dynamic world
    # sorted: world, arch, NN by params / PQC by L, seed
    assert list(runs.index[:4]) == [f"3x3-nn-16x8-seed{i}" for i in range(4)]
    assert list(runs["env"].unique()) == ["3x3", "4x4", "dynamic"]


def test_a_step_logged_twice_is_refused_with_one_line(tmp_path):
    """A restart that appended to the CSVs (``0,100,200,0,100``): refused, never read as a run."""
    from qdrl_torchrl.rundir import ScalarsError, read_scalars

    p = tmp_path / "reward_mean.csv"
    p.write_text("0,-1.0\n100,2.0\n200,3.0\n0,-1.0\n100,2.5\n")
    with pytest.raises(ScalarsError) as caught:
        read_scalars(p)
    assert "\n" not in str(caught.value)
    assert str(caught.value).startswith(f"{p}: step 0 appears 2 times (entries 1, 4); a run logs each step once")
    write_run(tmp_path / "sweep", "3x3", "nn", "16x8", 3, [-2, -1, 0, 1, 2], units=[16, 8], params=227,
                  eval_every=1000, max_iterations=4000, threshold=10.5, duplicate=(2000, 99.0))
    data = load_sweep(tmp_path / "sweep")
    assert data.runs.empty
    [row] = data.skipped.itertuples()
    assert row.status == "broken" and row.reason.startswith("scalars/eval/reward_mean.csv: step 2000 appears 2 times")


def test_eval_rows(sweep):
    ev = load_sweep(sweep).evals
    e = ev[ev["run_id"].str.endswith("3x3-nn-16x8-seed3")].set_index("step")
    assert list(e.index) == [0, 1000, 2000, 3000, 4000]
    assert e.loc[2000, "reward_mean"] == 0.0
    assert e.loc[4000, "wall_s"] == pytest.approx(80.0)
    d = ev[ev["run_id"].str.endswith("dynamic-pqc1-L24-seed1")].set_index("step")
    assert list(d["goals"]) == [0, 1, 2, 4, 6]
    assert (d["reward_std"] == 1.5).all() and (d["episode_length_mean"] == 50.0).all()


def test_include_incomplete(sweep):
    data = load_sweep(sweep, include_incomplete=True)
    assert len(data.runs) == 24 and list(data.skipped["status"]) == ["broken"]
    inc = data.runs[data.runs["status"] == "incomplete"].iloc[0]
    assert inc["seed"] == 4 and math.isnan(inc["steps"]) and inc["n_evals"] == 2
    assert inc["iterations"] == 1000  # from the last time/wall_s step


def test_empty_and_missing_roots(tmp_path):
    data = load_sweep(tmp_path)
    assert data.runs.empty and data.evals.empty and data.n_skipped == 0
    assert list(data.runs.columns) == RUN_COLUMNS
    with pytest.raises(FileNotFoundError):
        load_sweep(tmp_path / "nope")


def test_several_roots_read_as_one_sweep_and_a_copy_in_both_counts_once(sweep, tmp_path):
    import shutil

    other = tmp_path / "extension"
    other.mkdir()
    shutil.copytree(sweep / "static/3x3/3x3-nn-16x8-seed0", other / "3x3-nn-16x8-seed0")  # the same run again
    shutil.copytree(sweep / "static/4x4/4x4-nn-256x128-seed1", other / "runs" / "4x4-nn-256x128-seed7")
    cfg = other / "runs" / "4x4-nn-256x128-seed7" / "config.yaml"  # a new seed (7), otherwise the same
    cfg.write_text(cfg.read_text().replace("seed: 1", "seed: 7"))
    for name in ("summary.json", "meta.json"):
        f = other / "runs" / "4x4-nn-256x128-seed7" / name
        f.write_text(f.read_text().replace('"seed": 1', '"seed": 7'))
    (other / "runs" / "4x4-nn-256x128-seed7" / "scalars" / "eval" / "goals.csv").write_text("0,0\n")

    one = load_sweep(sweep)
    both = load_sweep([sweep, other])
    assert len(both.runs) == len(one.runs) + 1 and both.roots == (sweep, other)
    new = both.runs[both.runs["seed"] == 7]
    assert new["run_id"].tolist() == [f"{other.as_posix()}/runs/4x4-nn-256x128-seed7"]
    assert set(both.evals["run_id"]) == set(both.runs["run_id"])  # evals carry the same ids
    dup = both.skipped[both.skipped["status"] == "duplicate"]
    assert dup["run_id"].tolist() == [f"{other.as_posix()}/3x3-nn-16x8-seed0"]
    assert f"{sweep.as_posix()}/static/3x3/3x3-nn-16x8-seed0" in dup["reason"].iloc[0]
    assert f"from {sweep}, {other}" in both.describe()
    assert len(load_sweep([sweep, sweep / "static"]).runs) == len(one.runs)  # nested: read once
    with pytest.raises(FileNotFoundError, match="nope is not a directory"):
        load_sweep([sweep, tmp_path / "nope"])


def test_run_with_only_config_is_broken(tmp_path):
    d = tmp_path / "3x3-nn-8x8-seed0"
    d.mkdir()
    (d / "config.yaml").write_text("seed: 0\n")
    (tmp_path / "4x4-nn-8x8-seed0").mkdir()
    (tmp_path / "4x4-nn-8x8-seed0" / "config.yaml").write_text("seed: [unclosed\n")
    data = load_sweep(tmp_path)
    assert data.runs.empty and data.n_skipped == 2
    reasons = " ".join(data.skipped["reason"])
    assert "never started" in reasons and "config.yaml is not valid YAML" in reasons


def test_read_run_scalars_names(sweep):
    d = next(p for p in find_run_dirs(sweep) if p.name == "3x3-nn-16x8-seed0")
    names = set(read_run_scalars(d))
    assert {"eval/reward_mean", "eval/goals", "time/wall_s", "train/loss"} <= names
    assert read_run_scalars(d)["train/loss"].iloc[0] == pytest.approx(1e-05)


def test_wall_clock_interpolated_and_phase_s_from_summary(tmp_path):
    d = write_run(tmp_path, "3x3", "nn", "16x8", 0, [-2, -1, 11], units=[16, 8], params=227,
                  eval_every=1000, max_iterations=4000, threshold=10.5)
    # time/wall_s logged every 500 iterations from 500 on (not at the eval steps' schedule)
    (d / "scalars" / "time" / "wall_s.csv").write_text("500,10\n1500,40\n2000,50\n")
    import json

    summ = json.loads((d / "summary.json").read_text())
    summ["phase_s"] = {"env": 6.0, "learn": 10.0, "eval": 4.0}
    (d / "summary.json").write_text(json.dumps(summ))
    data = load_sweep(tmp_path)
    ev = data.evals.set_index("step")["wall_s"]
    assert math.isnan(ev[0]) and ev[1000] == pytest.approx(25.0) and ev[2000] == pytest.approx(50.0)
    r = data.runs.iloc[0]
    assert r["train_s_per_1k"] == pytest.approx(16.0 / 2000 * 1000)
    assert r["eval_s_per_1k"] == pytest.approx(2.0)
    assert math.isnan(r["cpu_s_per_1k"])  # a run from before time/cpu_s


def test_cpu_seconds_from_the_summary_else_the_last_logged_value(tmp_path):
    import json

    done = write_run(tmp_path, "3x3", "nn", "16x8", 0, [-2, -1, 11], units=[16, 8], params=227,
                     eval_every=1000, max_iterations=4000, threshold=10.5)
    summ = json.loads((done / "summary.json").read_text())
    (done / "summary.json").write_text(json.dumps({**summ, "cpu_time_s": 30.0}))
    (done / "scalars" / "time" / "cpu_s.csv").write_text("1000,5\n2000,29\n")
    stopped = write_run(tmp_path, "3x3", "nn", "16x8", 1, [-2, -1], units=[16, 8], params=227,
                        eval_every=1000, max_iterations=4000, threshold=10.5, summary=False)
    (stopped / "scalars" / "time" / "cpu_s.csv").write_text("500,4\n1000,9\n")
    meta = json.loads((stopped / "meta.json").read_text())
    (stopped / "meta.json").write_text(json.dumps({**meta, "params": 227}))
    runs = load_sweep(tmp_path, include_incomplete=True).runs.set_index("seed")
    assert runs.loc[0, "cpu_s_per_1k"] == pytest.approx(30.0 / summ["iterations"] * 1000)
    assert runs.loc[1, "cpu_s_per_1k"] == pytest.approx(9.0)  # 9 s over its 1,000 iterations
    assert runs.loc[1, "params"] == 227  # an incomplete run's parameter count, from meta.json


def test_the_commits_a_run_ran_on_start_then_resumes(tmp_path):
    import json

    def run_on(seed: int, **meta_fields) -> None:
        d = write_run(tmp_path, "3x3", "nn", "16x8", seed, [-2, -1, 11], units=[16, 8], params=227,
                      eval_every=1000, max_iterations=4000, threshold=10.5)
        meta = json.loads((d / "meta.json").read_text())
        (d / "meta.json").write_text(json.dumps({**meta, **meta_fields}))

    code = lambda sha: {"version": "0.1.0", "git_commit": sha, "git_dirty": False}  # noqa: E731
    run_on(0, code=code("aaa"))
    run_on(1, code=code("aaa"), resumes=[{"iteration": 900, "code": code("aaa")}])
    run_on(2, code=code("aaa"), resumes=[{"iteration": 900, "code": code("bbb")},
                                         {"iteration": 1900, "code": code("aaa")}])
    run_on(3, resumes=5)
    data = load_sweep(tmp_path)
    runs = data.runs.set_index("seed")
    assert runs.loc[0, "git_commits"] == ("aaa",) and runs.loc[1, "git_commits"] == ("aaa",)
    assert runs.loc[2, "git_commits"] == ("aaa", "bbb") and runs.loc[2, "git_commit"] == "aaa"
    assert "1 resumed on another commit than they started on" in data.describe()
    [reason] = data.skipped["reason"]
    assert "resumes" in reason and "a list of mappings" in reason
