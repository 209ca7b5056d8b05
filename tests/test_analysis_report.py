"""Tables, figures and the CLI on the hand-made sweep, and on empty / broken sweep roots."""
from __future__ import annotations

import re
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

from qdrl_torchrl.analysis import (  # noqa: E402
    dyn_stats_comparison_table,
    dynamic_statistics,
    load_sweep,
    results_comparison_table,
    results_table,
    step_statistics,
)
from qdrl_torchrl.analysis.__main__ import main  # noqa: E402
from qdrl_torchrl.analysis.report import EmptySweepError, build_report  # noqa: E402

try:
    from analysis_fixtures import make_fixture_sweep, write_run, write_variant_runs, write_way_run
except ImportError:
    from tests.analysis_fixtures import make_fixture_sweep, write_run, write_variant_runs, write_way_run


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    return make_fixture_sweep(tmp_path_factory.mktemp("sweep"))


@pytest.fixture(scope="module")
def report(sweep, tmp_path_factory):
    return build_report(sweep, tmp_path_factory.mktemp("out") / "report")


def test_results_table_marks_and_bold(sweep):
    stats = step_statistics(load_sweep(sweep).runs)
    t = results_table(stats, "3x3")
    rows = {(r[0], r[1]): r for r in t.cells}
    assert rows[("PQC-1", "L=39")][3:9] == ["4/4", "1,250", "1,000", "1,000", "2,000", "433"]
    assert rows[("PQC-1", "L=39")][-1] == "best" and rows[("PQC-1", "L=36")][-1] == ""
    assert rows[("PQC-3", "L=24")][-1] == "best, <75%" and rows[("PQC-3", "L=24")][3] == "2/4"
    md = re.sub(" +", " ", t.to_markdown())  # the cells, whatever the column padding
    assert "| PQC-1 | L=39 | 480 | 4/4 | **1,250** | **1,000** | **1,000** | **2,000** | **433** | best |" in md
    assert "| PQC-1 | L=36 | 444 | 3/4 | 2,000 | 1,500 | **1,000** | 4,000 | 1,225 | |" in md  # tie on min
    assert "**2,500**" not in md  # a lone configuration of its arch is not bold
    tex = t.to_latex()
    assert "\\label{tab:res3}" in tex and "\\textbf{1,250}" in tex and "$<$75\\%" in tex
    assert tex.count("\\midrule") == 3  # header rule + 2 between the three architectures


def test_comparison_tables(sweep):
    data = load_sweep(sweep)
    c = results_comparison_table(step_statistics(data.runs), "3x3")
    rows = {(r[0], r[1]): r for r in c.cells}
    assert len(c.cells) == 30  # every configuration of the paper's res3, ours where present
    assert rows[("PQC-1", "L=39")][3:8] == ["4/4", "20/20", "1,250", "10,060", "-88%"]
    assert rows[("NN", "(8;8)")][3] == "–" and rows[("NN", "(8;8)")][6] == "29,390"
    d = dyn_stats_comparison_table(dynamic_statistics(data.evals))
    rows = {r[0]: r for r in d.cells}
    # seeds and iterations beside the paper's 10 x 100,000, then steps to best and mean reward
    assert rows["NN"][4:12] == ["3", "10", "1,000", "100,000", "750", "81,500", "10.00", "10.27"]
    assert rows["NN"][12] == "[7.52, 12.48]"  # t(0.975, 2) = 4.303; 4.303 * 1 / sqrt(3) = 2.48 around 10
    assert rows["PQC-3"][4] == "–" and rows["PQC-3"][5] == "10" and rows["PQC-3"][9] == "94,500"


def test_report_writes_everything(report):
    out = report.out
    for name in ["res3", "res3_vs_paper", "res4", "res4_vs_paper", "scaling", "scaling_vs_paper",
                 "dyn_stats", "dyn_stats_vs_paper", "wallclock"]:
        assert (out / "tables" / f"{name}.md").stat().st_size > 100
        assert (out / "tables" / f"{name}.tex").read_text().startswith("\\begin{table}")
    assert not (out / "tables" / "res5.md").exists()  # no 5x5 runs in the fixture
    for name in ["box", "best_20", "dyn_res"]:
        assert (out / "figures" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
        assert (out / "figures" / f"{name}.pdf").read_bytes()[:4] == b"%PDF"
    text = (out / "report.md").read_text()
    assert "23 runs loaded" in text and "1 incomplete, 1 broken" in text and "![box]" in text
    assert (out / "runs.csv").exists() and (out / "evals.csv").exists() and (out / "skipped.csv").exists()
    assert "| dynamic | PQC-1 | L=24 | 1,191 | 2 | 1 | 500.0 |" in re.sub(" +", " ", (out / "tables" / "wallclock.md").read_text())


def test_report_on_empty_root(tmp_path):
    with pytest.raises(EmptySweepError, match="no usable runs"):
        build_report(tmp_path, tmp_path / "out")


def test_cli_empty_broken_and_missing_roots(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["report", str(empty), "--out", str(tmp_path / "o1")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: no usable runs under") and "Traceback" not in err

    broken = tmp_path / "broken"
    common = dict(units=[16, 8], params=227, eval_every=1000, max_iterations=4000, threshold=10.5)
    write_run(broken, "3x3", "nn", "16x8", 0, [-2, -1], summary=False, **common)
    write_run(broken, "3x3", "nn", "16x8", 1, [-2, 11], summary="broken", **common)
    assert main(["report", str(broken), "--out", str(tmp_path / "o2")]) == 1
    err = capsys.readouterr().err
    assert "2 skipped: 1 incomplete, 1 broken" in err and "summary.json is not valid JSON" in err

    assert main(["report", str(tmp_path / "missing"), "--out", str(tmp_path / "o3")]) == 1
    assert "is not a directory" in capsys.readouterr().err


def test_cli_partly_broken_root_succeeds(sweep, tmp_path, capsys):
    assert main(["report", str(sweep), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "2 skipped" in out and "skipped static/3x3/3x3-nn-16x8-seed5: broken" in out
    assert main(["summary", str(sweep)]) == 0
    assert "23 runs loaded" in capsys.readouterr().out


def test_cli_report_on_two_roots_reads_them_as_one_sweep(sweep, tmp_path, capsys):
    (tmp_path / "ext").mkdir()
    write_run(tmp_path / "ext", "4x4", "nn", "256x128", 2, [-5, 11.5], units=[256, 128], params=34307,
              eval_every=1000, max_iterations=4000, threshold=11.0)
    assert main(["report", str(sweep), str(tmp_path / "ext"), "--out", str(tmp_path / "out")]) == 0
    assert f"24 runs loaded from {sweep}, {tmp_path / 'ext'}" in capsys.readouterr().out
    res4 = (tmp_path / "out" / "tables" / "res4.md").read_text()
    # the 4x4 NN row counts seeds 0 and 1 (2,000 and 3,000 steps) and the new seed 2 (1,000)
    assert "| 3/3      | 2,000  | 2,000    | 1,000 | 3,000 |" in res4
    assert main(["report", str(sweep), str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 1
    assert "nope is not a directory" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_cli_entry_point(tmp_path):
    """``python -m qdrl_torchrl.analysis`` as a user runs it (empty root: message, exit 1)."""
    p = subprocess.run([sys.executable, "-m", "qdrl_torchrl.analysis", "report", str(tmp_path), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 1 and "no usable runs" in p.stderr and "Traceback" not in p.stderr


def test_dyn_res_goals_band_stays_within_the_episodes_of_an_evaluation(tmp_path):
    from qdrl_torchrl.analysis.figures import plot_dynamic

    from qdrl_torchrl.analysis import curve_band

    # two seeds far apart (goals 0 and 10): the Student-t 95% band of their mean spans about -60 to
    # +70; the drawn band (the bootstrap's, clipped) stays within 0..10 with or without `episodes`
    for seed, goals in ((0, [0, 0, 0]), (1, [10, 10, 10])):
        write_run(tmp_path, "dynamic", "nn", "256x128", seed, [-20, 5, 9], goals=goals, units=[256, 128],
                  params=36611, eval_every=500, max_iterations=1000, threshold=None)
    evals = load_sweep(tmp_path).evals
    assert curve_band(evals, "goals")["hi"].max() > 60
    for fig in (plot_dynamic(evals, episodes=10), plot_dynamic(evals)):
        ys = [p.vertices[:, 1] for c in fig.axes[1].collections for p in c.get_paths()]
        assert ys and min(y.min() for y in ys) == 0.0 and max(y.max() for y in ys) == 10.0


def test_the_report_draws_a_circuit_run_several_ways_in_one_panel(tmp_path, sweep, report):
    write_variant_runs(tmp_path / "runs")
    rep = build_report(tmp_path / "runs", tmp_path / "report")
    assert (tmp_path / "report" / "figures" / "variants.png").is_file()
    assert "![variants](figures/variants.png)" in (tmp_path / "report" / "report.md").read_text()
    from qdrl_torchrl.analysis.figures import plot_variants

    fig = plot_variants(rep.data.evals, rep.data.runs)
    [ax] = fig.axes
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "L=24 (n=2)", "L=24 N1000 shift (n=2)", "L=24 p0.001 (n=2)"]
    # exact runs only: no figure
    assert plot_variants(load_sweep(sweep).evals, load_sweep(sweep).runs) is None
    assert (report.out / "figures").is_dir() and not (report.out / "figures" / "variants.png").exists()


def test_a_way_of_running_has_one_colour_in_every_panel_of_the_variants_figure(tmp_path):
    from qdrl_torchrl.analysis.figures import plot_variants

    # PQC-3 L=24 three ways (exact, N1000 shift, p0.001); PQC-1 L=36 two (exact, p0.001): p0.001
    # is the third way of one panel and the second of the other
    write_variant_runs(tmp_path)
    for size, way in (("L36", {}), ("L36-p0.001", {"noise": 0.001})):
        write_way_run(tmp_path, "pqc1", 36, size, 0, [-2, 11], way)
    data = load_sweep(tmp_path)
    fig = plot_variants(data.evals, data.runs)
    colours = [{t.get_text().split(" (n=")[0]: line.get_color() for t, line in
                zip(ax.get_legend().get_texts(), ax.get_legend().get_lines())} for ax in fig.axes]
    pqc1, pqc3 = sorted(colours, key=len)
    assert list(pqc1) == ["L=36", "L=36 p0.001"] and len(pqc3) == 3
    assert pqc1["L=36"] == pqc3["L=24"] and pqc1["L=36 p0.001"] == pqc3["L=24 p0.001"]
    assert len(set(pqc3.values())) == 3


def test_the_variants_table_compares_each_way_with_the_exact_one(tmp_path):
    """Table variants: each way of a circuit against its exact way, checked against scipy's
    Welch test and t-interval computed here from the steps the runs were written with."""
    import math

    import yaml
    from scipy import stats

    from qdrl_torchrl.analysis import variant_statistics, variants_table

    # steps to solve: exact 1000, 2000, 2000; p0.001 2000, 4000, 5000; N1000 never (the cap 6000)
    ways = {"L24": ({}, [1, 2, 2]), "L24-p0.001": ({"noise": 0.001}, [2, 4, 5]),
            "L24-N1000-shift": ({"shots": 1000, "gradient": "parameter_shift"}, [None, None])}
    for size, (arch, solve_at) in ways.items():
        for seed, k in enumerate(solve_at):
            rewards = [-2] * (k or 6) + ([11] if k else [])
            d = write_run(tmp_path, "3x3", "pqc3", size, seed, rewards, layers=24, params=444, eval_every=1000,
                          max_iterations=6000, threshold=10.5)
            cfg = yaml.safe_load((d / "config.yaml").read_text())
            cfg["arch"].update(arch)
            (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    vs = variant_statistics(load_sweep(tmp_path).runs).set_index("size_label")
    assert list(vs.index) == ["L=24", "L=24 N1000 shift", "L=24 p0.001"]
    assert vs.loc["L=24 p0.001", ["n_solved", "n_runs", "mean"]].tolist() == [3, 3, pytest.approx(11000 / 3)]
    assert vs.loc["L=24 N1000 shift", ["n_solved", "mean"]].tolist() == [0, 6000]
    exact, noisy = [1000, 2000, 2000], [2000, 4000, 5000]
    welch = stats.ttest_ind(noisy, exact, equal_var=False)
    assert vs.loc["L=24 p0.001", "welch_p"] == pytest.approx(welch.pvalue)
    half = stats.t.ppf(0.975, 2) * stats.sem(noisy)
    assert vs.loc["L=24 p0.001", ["ci_lo", "ci_hi"]].tolist() == pytest.approx([11000 / 3 - half, 11000 / 3 + half])
    assert vs.loc["L=24 p0.001", "diff"] == pytest.approx(11000 / 3 - 5000 / 3)
    assert math.isnan(vs.loc["L=24", "diff"]) and math.isnan(vs.loc["L=24 N1000 shift", "executions_learn"])
    md = variants_table(variant_statistics(load_sweep(tmp_path).runs)).to_markdown()
    assert "| 3x3     | PQC-3   | L=24 N1000 shift | 444     | 0/2      | 6,000  |" in md
    # the report writes it
    build_report(tmp_path, tmp_path / "report")
    assert "L=24 p0.001" in (tmp_path / "report" / "tables" / "variants.md").read_text()
