"""The report's budgets, its one-line warning against the paper, its rliable and Kaplan-Meier
tables and its performance-profile figure, on hand-made sweeps whose budgets are known."""
from __future__ import annotations

import re

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

from qdrl_torchrl.analysis import load_sweep, results_table, step_statistics  # noqa: E402
from qdrl_torchrl.analysis import robust, survival  # noqa: E402
from qdrl_torchrl.analysis.__main__ import main  # noqa: E402
from qdrl_torchrl.analysis.report import build_report  # noqa: E402

try:
    from analysis_fixtures import make_fixture_sweep, write_run
except ImportError:
    from tests.analysis_fixtures import make_fixture_sweep, write_run

REPS = 200  # enough resamples for a test; the report's default is 2,000


def _group(root, size, budget, curves, arch="nn", units=(16, 8), params=227):
    """Runs of one configuration and budget; ``curves``: eval rewards every 100 iterations."""
    for seed, rewards in enumerate(curves):
        write_run(root, "3x3", arch, size, seed, rewards, units=units, params=params, eval_every=100,
                  max_iterations=budget, threshold=10.5, subdir=f"b{budget}")


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """A 300-iteration group of four runs, none solved, as a first try of a configuration would be."""
    root = tmp_path_factory.mktemp("short")
    _group(root, "16x8", 300, [[-5, -4, -3, -2]] * 4)
    return root


def test_a_300_iteration_group_says_in_one_line_that_its_budget_is_not_the_papers(short, tmp_path, capsys):
    assert main(["report", str(short), "--out", str(tmp_path / "rep"), "--reps", str(REPS)]) == 0
    out = capsys.readouterr().out.splitlines()
    expected = ("warning: runs compared with the paper at another budget: 3x3 trained for 300 iterations, "
                "the paper's 50,000")
    assert [line for line in out if "paper" in line] == [expected]
    assert "budget (max_iterations): 3x3 300 (4 runs)" in out
    md = (tmp_path / "rep" / "report.md").read_text()
    assert md.count(expected) == 1
    assert "budget (max_iterations): 3x3 300 (4 runs)." in md
    for table in ("budgets", "aggregates", "kaplan_meier"):
        assert f"**Table {table}.**" in md
    assert "![profiles](figures/profiles.png)" in md and (tmp_path / "rep" / "figures" / "profiles.png").is_file()
    # the budgets table names the group's budget beside the paper's
    assert re.search(r"\| 3x3 +\| NN +\| \(16;8\) +\| 227 +\| 4 +\| 300 +\| 50,000 +\|", md)
    # the Kaplan-Meier median of a cell that never solved lies beyond its budget
    assert re.search(r"\| 3x3 +\| NN +\| \(16;8\) +\| 227 +\| 300 +\| 0/4 +\| 0% +\| beyond 300 +\|", md)


def test_the_papers_budget_gives_no_warning(tmp_path, capsys):
    _group(tmp_path / "root", "16x8", 50000, [[-5, 11], [-5, -4, 11]])
    assert main(["report", str(tmp_path / "root"), "--out", str(tmp_path / "rep"), "--reps", str(REPS)]) == 0
    out = capsys.readouterr().out
    assert "warning" not in out and "budget (max_iterations): 3x3 50,000 (2 runs)" in out
    assert "warning" not in (tmp_path / "rep" / "report.md").read_text()


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """NN (16;8) trained for 300 iterations (unsolved) and NN (16;16) for 50,000 (solved at 200)."""
    root = tmp_path_factory.mktemp("mixed")
    _group(root, "16x8", 300, [[-5, -4, -3, -2]] * 3)
    _group(root, "16x16", 50000, [[-5, -4, 11]] * 3, units=(16, 16), params=387)
    return root


def test_configurations_of_different_budgets_are_not_ranked_against_each_other(mixed):
    stats = step_statistics(load_sweep(mixed).runs)
    assert dict(zip(stats["size_label"], stats["max_iterations"])) == {"(16;8)": 300, "(16;16)": 50000}
    rows = {r[1]: r for r in results_table(stats, "3x3").cells}
    # each is the best of its own budget only; nothing is bold, as nothing has a rival of its budget
    assert rows["(16;8)"][-1] == "best, <75%" and rows["(16;16)"][-1] == "best"
    table_rows = [line for line in results_table(stats, "3x3").to_markdown().splitlines() if line.startswith("|")]
    assert len(table_rows) == 4 and not any("**" in line for line in table_rows)
    poi = robust.improvement_statistics(load_sweep(mixed).runs, reps=REPS)
    assert poi["poi"].isna().all() and list(zip(poi["budget_a"], poi["budget_b"])) == [(50000, 300)]
    assert survival.logrank_statistics(load_sweep(mixed).runs)["p"].isna().all()


def test_the_report_does_not_compare_two_budgets(mixed, tmp_path, capsys):
    assert main(["report", str(mixed), "--out", str(tmp_path / "rep"), "--reps", str(REPS)]) == 0
    out = capsys.readouterr().out
    assert "budget (max_iterations): 3x3 300 (3 runs), 50,000 (3 runs)" in out
    assert ("warning: runs compared with the paper at another budget: 3x3 trained for 300 iterations, "
            "the paper's 50,000") in out
    md = (tmp_path / "rep" / "report.md").read_text()
    assert re.search(r"\| 3x3 +\| NN \(16;16\) +\| NN \(16;8\) +\| yes +\| 50,000 vs 300 +\| not compared +\|", md)


def test_the_report_tables_are_the_statistics_of_its_runs(tmp_path_factory):
    sweep = make_fixture_sweep(tmp_path_factory.mktemp("sweep"))
    rep = build_report(sweep, tmp_path_factory.mktemp("out"), reps=REPS, seed=1)
    runs = rep.data.runs
    agg = robust.aggregate_steps(runs, reps=REPS, seed=1)
    assert rep.tables["aggregates"].data.equals(agg)
    km = survival.km_statistics(runs)
    assert rep.tables["kaplan_meier"].data.equals(km)
    # 3x3 PQC-1 L=39: steps 1000, 1000, 1000, 2000 (tests/analysis_fixtures.py): IQM of the middle two
    row = agg[(agg["env"] == "3x3") & (agg["size_label"] == "L=39")].iloc[0]
    assert (row["iqm"], row["median"], row["mean"]) == (1000.0, 1000.0, 1250.0)
    # the paper's pairs present in 3x3: every circuit against NN (16;8), PQC-3 L=24 against both PQC-1
    poi = rep.tables["improvement"].data
    assert list(zip(poi["a"], poi["b"])) == [("PQC-1 L=36", "NN (16;8)"), ("PQC-1 L=39", "NN (16;8)"),
                                             ("PQC-3 L=24", "NN (16;8)"), ("PQC-3 L=24", "PQC-1 L=36"),
                                             ("PQC-3 L=24", "PQC-1 L=39")]
    assert "**Table logrank.**" in (rep.out / "report.md").read_text()


def test_bad_bootstrap_options_get_one_line(short, tmp_path, capfd):
    with pytest.raises(SystemExit) as e:
        main(["report", str(short), "--out", str(tmp_path / "rep"), "--reps", "3"])
    assert e.value.code == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert err == ["error: --reps: expected at least 10 bootstrap resamples; got 3 "
                   "(see python -m qdrl_torchrl.analysis report --help)"]


def test_a_median_beyond_the_budget_with_its_whole_interval_reads_once(short, tmp_path):
    rep = build_report(short, tmp_path / "rep", reps=REPS)
    [row] = rep.tables["kaplan_meier"].cells
    assert row[-3:-1] == ["beyond 300", "beyond the budget"]


def test_a_reader_that_goes_away_is_no_traceback(short, tmp_path):
    """``report ... | head -1``: the command stops quietly when its stdout closes."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "qdrl_torchrl.analysis", "report", str(short), "--out",
                             str(tmp_path / "rep"), "--reps", str(REPS)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # before the command prints its first line
    err = proc.stderr.read()
    assert proc.wait(timeout=300) == 0 and "Traceback" not in err, err
