"""Bad run files: wrong types are skipped and listed, cut-short CSV lines are never numbers."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from qdrl_torchrl.analysis import load_sweep, read_scalar_csv
from qdrl_torchrl.rundir import ScalarsWarning, read_scalars

try:
    from analysis_fixtures import write_run
except ImportError:  # tests/ as a package
    from tests.analysis_fixtures import write_run

REPO = Path(__file__).resolve().parent.parent


def _sweep(root: Path) -> list[Path]:
    """Three complete 3x3 NN runs (seeds 0-2)."""
    return [write_run(root, "3x3", "nn", "16x8", seed, [-2, 5, 11], units=[16, 8], params=227,
                      eval_every=1000, max_iterations=4000, threshold=10.5) for seed in range(3)]


def _edit(path: Path, **changes) -> None:
    d = json.loads(path.read_text())
    d.update(changes)
    path.write_text(json.dumps(d))


@pytest.mark.parametrize("field, value", [("units", 5), ("solved", "yes"), ("seed", "7"), ("layers", True)])
def test_summary_field_of_wrong_type_is_skipped_and_listed(tmp_path, field, value):
    runs = _sweep(tmp_path)
    _edit(runs[1] / "summary.json", **{field: value})
    data = load_sweep(tmp_path)
    assert sorted(data.runs["seed"]) == [0, 2]
    (row,) = data.skipped.itertuples()
    assert row.run_id == runs[1].name and row.status == "broken"
    assert row.reason == f"summary.json: {field} = {value!r}; expected " + {
        "units": "a list of integers", "solved": "true or false", "seed": "an integer", "layers": "an integer"}[field]


def test_config_field_of_wrong_type_is_skipped_and_listed(tmp_path):
    runs = _sweep(tmp_path)
    cfg = runs[0] / "config.yaml"
    cfg.write_text(cfg.read_text().replace("solved_threshold: 10.5", "solved_threshold: high"))
    data = load_sweep(tmp_path)
    assert sorted(data.runs["seed"]) == [1, 2]
    assert "config.yaml: env.solved_threshold = 'high'; expected a number" in set(data.skipped["reason"])


def test_report_cli_lists_the_bad_run_and_still_writes_the_tables(tmp_path):
    runs = _sweep(tmp_path / "sweep")
    _edit(runs[2] / "summary.json", units=5)
    proc = subprocess.run([sys.executable, "-m", "qdrl_torchrl.analysis", "report", str(tmp_path / "sweep"),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert f"skipped {runs[2].name}: broken: summary.json: units = 5; expected a list of integers" in proc.stdout
    assert (tmp_path / "out" / "report.md").is_file()


def test_cut_short_last_line_is_dropped_with_a_warning(tmp_path):
    p = tmp_path / "reward_mean.csv"
    p.write_text("100,1.5\n200,2.5\n300,4.")
    with pytest.warns(ScalarsWarning, match=r"cut-short last line '300,4\.'"):
        df = read_scalars(p)
    assert df["step"].tolist() == [100, 200] and df["value"].tolist() == [1.5, 2.5]
    assert str(df["step"].dtype) == "int64" and str(df["value"].dtype) == "float64"
    with pytest.warns(ScalarsWarning):
        assert 300 not in read_scalar_csv(p).index


def test_complete_file_reads_every_line_without_warning(tmp_path, recwarn):
    p = tmp_path / "loss.csv"
    p.write_text("1,-4.700000762939453\n14,1e-05\n30,nan\n")
    df = read_scalars(p)
    assert df["step"].tolist() == [1, 14, 30]
    assert df["value"].iloc[1] == pytest.approx(1e-05) and df["value"].isna().tolist() == [False, False, True]
    assert not [w for w in recwarn if issubclass(w.category, ScalarsWarning)]
    assert read_scalars(tmp_path / "missing.csv").empty


def test_malformed_lines_are_dropped_with_a_warning(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("100,1.5\nxx,2\n300\n400,3,4\n500,2.5\n")
    with pytest.warns(ScalarsWarning, match="dropped 3 malformed"):
        df = read_scalars(p)
    assert df["step"].tolist() == [100, 500] and df["value"].tolist() == [1.5, 2.5]


def test_eval_curve_of_a_killed_run_ends_at_its_last_complete_line(tmp_path):
    run = _sweep(tmp_path)[0]
    (run / "summary.json").unlink()
    csv = run / "scalars" / "eval" / "reward_mean.csv"
    csv.write_text(csv.read_text() + "3000,4.")
    with pytest.warns(ScalarsWarning):
        data = load_sweep(tmp_path, include_incomplete=True)
    ev = data.evals[data.evals["seed"] == 0]
    assert ev["step"].tolist() == [0, 1000, 2000] and ev["reward_mean"].tolist() == [-2, 5, 11]


def test_allowed_values_come_from_the_registries():
    from qdrl_torchrl.analysis.figures import ARCH_COLORS
    from qdrl_torchrl.analysis.loading import ARCH_LABELS, ARCH_ORDER, ENV_ORDER, STATIC_ENVS, env_rank
    from qdrl_torchrl.config import group_options
    from qdrl_torchrl.envs.worlds import WORLDS

    from qdrl_torchrl.models.circuits import circuit_names

    # what a summary's arch can be: nn, every registered circuit, every circuit file
    assert ARCH_ORDER[:3] == ["nn", "pqc1", "pqc3"]
    assert set(ARCH_ORDER) == {"nn", *circuit_names(), *group_options("circuit")}
    assert {a: ARCH_LABELS[a] for a in ("nn", "pqc1", "pqc3")} == {"nn": "NN", "pqc1": "PQC-1", "pqc3": "PQC-3"}
    assert [ARCH_LABELS[a] for a in ("pqc1_released", "hea")] == ["PQC-1 (released)", "HEA"]
    assert set(ARCH_COLORS) == set(ARCH_ORDER) and len(set(ARCH_COLORS.values())) == len(ARCH_ORDER)
    assert ENV_ORDER == list(WORLDS)
    assert STATIC_ENVS == [w for w in WORLDS if w != "dynamic"]
    assert sorted(["cartpole", "dynamic", "frozenlake", "3x3"], key=env_rank) == [
        "3x3", "dynamic", "cartpole", "frozenlake"]


# ----------------------------------------------------------------------------- a summary checked against its run


@pytest.mark.parametrize("changes, reason", [
    ({"steps_to_solve": -5}, "summary.json: steps_to_solve = -5; expected an iteration >= 0"),
    ({"steps_to_solve": 1000}, "summary.json: steps_to_solve = 1000, but the first evaluation above the threshold "
                               "10.5 is at iteration 2000"),
    ({"solved": False, "steps_to_solve": 4000}, "summary.json says not solved, but the evaluation at iteration 2000 "
                                                "is above the threshold 10.5"),
    ({"seed": 7}, "seeds differ: 7 in summary.json, 1 in config.yaml, 1 in meta.json, 1 in the directory name"),
])
def test_a_summary_that_contradicts_its_csvs_or_config_is_skipped_and_listed(tmp_path, changes, reason):
    runs = _sweep(tmp_path)
    _edit(runs[1] / "summary.json", **changes)
    data = load_sweep(tmp_path)
    assert sorted(data.runs["seed"]) == [0, 2]
    (row,) = data.skipped.itertuples()
    assert (row.run_id, row.status) == (runs[1].name, "inconsistent")
    assert row.reason.startswith(reason)
    assert "2 runs loaded" in data.describe() and "1 skipped: 1 inconsistent" in data.describe()
    assert f"skipped {runs[1].name}: inconsistent: {reason}" in data.describe(details=True)


def test_a_seed_that_is_not_the_directory_names_is_inconsistent(tmp_path):
    runs = _sweep(tmp_path)
    renamed = runs[2].rename(tmp_path / "3x3-nn-16x8-seed9")
    (row,) = load_sweep(tmp_path).skipped.itertuples()
    assert row.run_id == renamed.name and row.status == "inconsistent"
    assert row.reason == "seeds differ: 2 in summary.json, 2 in config.yaml, 2 in meta.json, 9 in the directory name"


def test_copies_of_one_run_count_once(tmp_path):
    import shutil

    runs = _sweep(tmp_path / "a")
    shutil.copytree(runs[0], tmp_path / "b" / runs[0].name)  # the same run under another folder
    edited = shutil.copytree(runs[1], tmp_path / "b" / "elsewhere" / runs[1].name)
    cfg = edited / "config.yaml"  # a copy whose config.yaml was edited: its CSVs still say who it is
    cfg.write_text(cfg.read_text().replace("eval_episodes: 10", "eval_episodes: 11"))
    data = load_sweep(tmp_path)
    assert sorted(data.runs["seed"]) == [0, 1, 2]
    skipped = {r.run_id: r for r in data.skipped.itertuples()}
    assert set(skipped) == {f"b/{runs[0].name}", f"b/elsewhere/{runs[1].name}"}
    assert {r.status for r in skipped.values()} == {"duplicate"}
    assert skipped[f"b/{runs[0].name}"].reason.startswith(f"a copy of a/{runs[0].name} (same config and seed")
    assert "2 skipped: 2 duplicate" in data.describe()


def test_report_into_a_read_only_directory_is_one_line(tmp_path, capsys):
    from qdrl_torchrl.analysis.__main__ import main

    _sweep(tmp_path / "sweep")
    out = Path("/proc/self/report")  # read-only for every user, root included
    assert main(["report", str(tmp_path / "sweep"), "--out", str(out)]) == 1
    [line] = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"error: --out {out} cannot be written (") and line.endswith(
        "; expected a directory you can write to")
