"""The numbers docs/REPRODUCTION.md publishes are the ones its logs in docs/results/ give.

Each table row below is recomputed from the committed logs with the analysis package and
compared cell by cell with the row in the page, so a rerun whose numbers are not copied into
the page, or a page edited without its logs, fails here.
"""
from __future__ import annotations

import functools
from pathlib import Path

import pytest

from qdrl_torchrl.analysis import dynamic_statistics, load_sweep, mean_ci, step_statistics

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
PAGE = (ROOT / "docs" / "REPRODUCTION.md").read_text(encoding="utf-8")


@functools.cache
def kept(name: str):
    """``docs/results/<name>`` loaded once for the module (the tables share their roots), every
    run directory in it usable."""
    data = load_sweep(RESULTS / name)
    assert data.n_skipped == 0, data.skipped
    return data


def kept_runs(*names: str):
    """The runs of several kept roots, as one table."""
    import pandas as pd

    return pd.concat([kept(n).runs for n in names], ignore_index=True)


def section(title_start: str) -> str:
    """The text of the page's ``## <title_start>...`` section."""
    [head, *_] = [part for part in PAGE.split("\n## ") if part.startswith(title_start)] or [None]
    assert head is not None, f"no section starting {title_start!r} in docs/REPRODUCTION.md"
    return head


def table_row(text: str, *first: str) -> list[str]:
    """The cells of the table row in ``text`` whose first cells are ``first``."""
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.replace("\\|", "¦").strip().strip("|").split("|")]
            if tuple(cells[:len(first)]) == first:
                return cells
    raise AssertionError(f"no row starting {' | '.join(first)}")


def steps(x: float) -> str:
    return f"{x:,.0f}"


def step_row(stats, arch: str, size: str):
    [row] = stats[(stats["arch"] == arch) & (stats["size_label"] == size)].itertuples()
    return row


@pytest.fixture(scope="module")
def dynamic():
    data = load_sweep(RESULTS / "dynamic")
    assert data.n_skipped == 0, data.skipped
    return dynamic_statistics(data.evals)


@pytest.mark.parametrize("label,arch,size", [("NN", "nn", "(256;128)"), ("PQC-1", "pqc1", "L=24"),
                                             ("PQC-3", "pqc3", "L=16")])
def test_the_dynamic_table_is_what_its_logs_give(dynamic, label, arch, size):
    r = step_row(dynamic, arch, size)
    cells = table_row(section("The dynamic world"), label, size)
    assert cells[2:7] == [steps(r.params), str(r.n_runs), steps(r.final_step), steps(r.best_step),
                          f"{r.reward_mean:.2f}"]
    if r.n_runs > 1:
        assert cells[7:10] == [f"{r.reward_lo:.2f} to {r.reward_hi:.2f}", f"{r.reward_std:.2f}",
                               f"{r.goals_mean:.2f} ({r.goals_std:.2f})"]


def test_the_released_wiring_table_is_what_its_logs_give():
    data = kept("released_wiring")
    stats = step_statistics(data.runs)
    text = section("The released code's feature wiring")
    for first, arch in [("PQC-1 (`circuit=pqc1`, the paper's wiring)", "pqc1"),
                        ("PQC-1 (`circuit=pqc1_released`)", "pqc1_released")]:
        r = step_row(stats, arch, "L=36")
        cells = table_row(text, first)
        runs = data.runs[data.runs["arch"] == arch]["steps"]
        half = mean_ci(runs)[2] - r.mean
        assert cells[3:] == [f"{r.n_solved}/{r.n_runs}", steps(r.mean), f"± {steps(half)}", steps(r.median),
                             steps(r.min), steps(r.max), steps(r.std)]


def test_the_3x3_table_is_what_its_logs_give():
    # PQC-1 L=36 is the released-wiring experiment's faithful arm (same config, same seeds 0-9)
    import pandas as pd

    runs = pd.concat([kept("repro_3x3").runs, kept("released_wiring").runs.query("arch == 'pqc1'")])
    stats = step_statistics(runs)
    text = section("Results: 3x3")
    configs = set(zip(stats["arch"], stats["size_label"]))
    assert {("nn", "(256;128)"), ("pqc1", "L=36"), ("pqc3", "L=24")} <= configs
    for arch, size in configs:
        r = step_row(stats, arch, size)
        cells = table_row(text, r.arch_label, size)
        assert [cells[3], cells[5], cells[8], cells[10], cells[12], cells[14]] == [
            f"{r.n_solved}/{r.n_runs}", steps(r.mean), steps(r.median), steps(r.min), steps(r.max), steps(r.std)]


def test_the_executions_table_is_what_the_kept_pqc_runs_give():
    from qdrl_torchrl.analysis import execution_statistics, executions_table

    runs = kept_runs("repro_3x3", "released_wiring", "scaling_3x3", "scaling_4x4", "scaling_5x5")
    table = executions_table(execution_statistics(runs))
    text = section("Finite shots and gate noise")
    assert table.cells, "no PQC runs in the kept logs"
    for cells in table.cells:
        assert table_row(text, *cells[:3]) == cells
    shown = [ln for ln in text.splitlines() if ln.startswith("| ") and ln.split("|")[1].strip() in ("3x3", "4x4", "5x5")]
    assert len(shown) == len(table.cells)  # no row without its runs


# the exact runs of the paper's 3x3 circuits, beside which the variants are kept
EXACT_3X3 = ("repro_3x3", "scaling_3x3", "released_wiring")


def assert_variants_table(title_start: str, variants: str) -> None:
    """The variants table of the section: each circuit of ``docs/results/<variants>`` (run with
    shots or noise) against the same circuit with exact values (its 20 Table scaling runs)."""
    from qdrl_torchrl.analysis import variant_statistics, variants_table

    ways = kept(variants).runs
    assert len(ways), f"no runs in docs/results/{variants}"
    table = variants_table(variant_statistics(kept_runs(variants, *EXACT_3X3)))
    text = section(title_start)
    circuits = {(a, s.split()[0]) for a, s in zip(ways["arch"], ways["size_label"])}
    rows = [c for c, (_, r) in zip(table.cells, table.data.iterrows())
            if (r["arch"], str(r["size_label"]).split()[0]) in circuits]
    assert len(rows) == len(ways.groupby(["arch", "size_label"])) + len(circuits)  # each way, and exact
    for cells in rows:
        assert table_row(text, *cells[:3]) == cells
    shown = [ln for ln in text.splitlines() if ln.startswith("| 3x3 ")]
    assert len(shown) == len(rows)  # no row without its runs


def test_the_gate_noise_table_is_what_its_logs_give():
    assert_variants_table("Gate noise", "noise_3x3")


def test_the_finite_shots_table_is_what_its_logs_give():
    assert_variants_table("Finite shots, stages B and C", "shots_3x3")


def test_the_portable_kept_run_is_what_training_md_says():
    """TRAINING.md's emulated-CPU check names a kept run made with portable kernels that solved at
    the iteration its summary says (the rerun itself: scripts/rerun-on-emulated-cpu.sh)."""
    import json
    import re

    import yaml

    page = (RESULTS.parent / "TRAINING.md").read_text(encoding="utf-8")
    [name, solved] = re.findall(r"kept run `docs/results/portable/([\w-]+)` \(the\s+command above, solved at "
                                r"([\d,]+) iterations", page)[0]
    run = RESULTS / "portable" / name
    summary = json.loads((run / "summary.json").read_text())
    assert yaml.safe_load((run / "config.yaml").read_text())["kernels"] == "portable"
    assert summary["complete"] and summary["solved"] and summary["steps_to_solve"] == int(solved.replace(",", ""))
