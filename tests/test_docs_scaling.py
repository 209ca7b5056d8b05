"""docs/REPRODUCTION.md's Table scaling is what its logs in docs/results/scaling_<world>/ give.

Every configuration with all 20 seeds under ``docs/results/scaling_<world>`` has a row in the
page's "Table scaling" section (a configuration with one lockstep group of ten so far has none), recomputed here from the logs (solved, mean, 95% interval, median, std)
and compared cell by cell, with the paper's numbers beside it (Tables res3-res5); a row without
logs, or logs without a row, fails. So is each row of its comparisons (``A vs B``: the two
configurations' mean steps, their difference with Welch's 95% interval, Welch's and
Mann-Whitney's p, by ``compare_steps``), the evidence for or against the paper's claims, and of
the robust statistics beside them: each cell's IQM with its stratified-bootstrap interval and
Kaplan-Meier median with its interval, and each of the paper's pairs' probability of improvement
with its interval and log-rank p.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import pytest

from qdrl_torchrl.analysis import (aggregate_steps, compare_steps, improvement_statistics, km_statistics, load_sweep,
                                   logrank_statistics, mean_ci, step_statistics)
from qdrl_torchrl.analysis.loading import ARCH_LABELS
from qdrl_torchrl.analysis.paper_results import CLAIM_PAIRS, SCALING_CONFIGS, res_table

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
PAGE = (ROOT / "docs" / "REPRODUCTION.md").read_text(encoding="utf-8")
WORLDS = [w for w in ("3x3", "4x4", "5x5") if (RESULTS / f"scaling_{w}").is_dir()]
#: Kept runs of an earlier sweep that a world's cells extend: 3x3's seeds 0-9 of four of its
#: configurations (the reduced reproduction and the feature-wiring comparison), which
#: scaling_3x3 completes with seeds 10-19.
EXTENDS = {"3x3": ("repro_3x3", "released_wiring")}


@lru_cache(maxsize=None)
def _load(world: str):
    """The kept logs of one world (with the runs it extends: Table scaling's configurations of
    them), loaded once for all the tests here."""
    data = load_sweep([RESULTS / f"scaling_{world}", *(RESULTS / name for name in EXTENDS.get(world, ()))])
    if world in EXTENDS:
        keep = [key in SCALING_CONFIGS for key in zip(data.runs["arch"], data.runs["size_label"])]
        data.runs = data.runs[keep].reset_index(drop=True)
    return data


def _section() -> str:
    [text] = [part for part in PAGE.split("\n## ") if part.startswith("Table scaling")] or [""]
    assert text, "no section starting 'Table scaling' in docs/REPRODUCTION.md"
    return text


def _rows(text: str) -> dict[tuple[str, str, str], list[str]]:
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        # the 12 cells of Table scaling's rows (the IQM table below has the same first three)
        if line.startswith("|") and len(cells) == 12 and cells[0] in WORLDS and cells[1] in ARCH_LABELS.values():
            rows[tuple(cells[:3])] = cells
    return rows


def _steps(x: float) -> str:
    return f"{x:,.0f}"


def _complete(data):
    """The configurations with all 20 seeds (a cell of the table); the others hold complete
    lockstep groups of ten (seeds 0-9) still waiting for their second group."""
    seeds = data.runs.groupby(["arch", "size_label"])["seed"].apply(sorted)
    return {key for key, s in seeds.items() if s == list(range(20))}, {key: s for key, s in seeds.items()}


def test_the_kept_scaling_runs_are_table_scalings_configurations_in_whole_groups():
    assert WORLDS, "no docs/results/scaling_<world> logs"
    for world in WORLDS:
        data = _load(world)
        assert data.n_skipped == 0, data.skipped
        _, seeds = _complete(data)
        for key, s in seeds.items():
            assert key in SCALING_CONFIGS
            assert s in (list(range(10)), list(range(20))), (world, key, s)


@pytest.mark.parametrize("world", WORLDS)
def test_each_table_scaling_row_is_what_its_logs_give(world):
    data = _load(world)
    complete, _ = _complete(data)
    keep = [key in complete for key in zip(data.runs["arch"], data.runs["size_label"])]
    data_runs = data.runs[keep]
    stats = step_statistics(data_runs)
    paper = res_table(world)
    rows = {k: v for k, v in _rows(_section()).items() if k[0] == world}
    assert len(rows) == len(stats), (sorted(rows), len(stats))
    for r in stats.itertuples():
        cells = rows[(world, r.arch_label, r.size_label)]
        steps = data_runs[(data_runs["arch"] == r.arch) & (data_runs["size_label"] == r.size_label)]["steps"]
        _, lo, hi = mean_ci(steps)
        [p] = paper[(paper["arch"] == r.arch) & (paper["size_label"] == r.size_label)].itertuples()
        assert cells[3:] == [
            _steps(r.params), f"{r.n_solved}/{r.n_runs}", _steps(r.mean), f"{_steps(lo)} to {_steps(hi)}",
            _steps(r.median), _steps(r.std), f"{p.n_solved}/{p.n_runs}", _steps(p.mean), _steps(p.std)]


def _comparisons(text: str) -> list[list[str]]:
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        # the 8 cells of a comparison (the probability-of-improvement rows below have 5)
        if line.startswith("|") and len(cells) == 8 and cells[0] in WORLDS and " vs " in cells[1]:
            rows.append(cells)
    return rows


def _p(x: float) -> str:
    return "< 0.001" if x < 0.001 else f"{x:.3f}"


def test_each_comparison_of_two_configurations_is_what_their_logs_give():
    by_label = {label: arch for arch, label in ARCH_LABELS.items()}
    rows = _comparisons(_section())
    assert rows, "no 'A vs B' comparison rows in the Table scaling section"
    for cells in rows:
        world, pair = cells[0], cells[1]
        runs = _load(world).runs
        steps = []
        for config in pair.split(" vs "):
            arch_label, size = config.split(" ", 1)
            picked = runs[(runs["arch"] == by_label[arch_label]) & (runs["size_label"] == size)]
            assert sorted(picked["seed"]) == list(range(20)), (world, config)
            steps.append(picked["steps"])
        c = compare_steps(*steps)
        assert cells[2:] == [_steps(c["mean_a"]), _steps(c["mean_b"]), _steps(c["diff"]),
                             f"{_steps(c['diff_lo'])} to {_steps(c['diff_hi'])}", _p(c["welch_p"]), _p(c["mw_p"])], pair


def _complete_runs(world: str):
    data = _load(world)
    complete, _ = _complete(data)
    return data.runs[[key in complete for key in zip(data.runs["arch"], data.runs["size_label"])]]


def _km_steps(x: float) -> str:
    return "beyond 50,000" if math.isinf(x) else _steps(x)


def _km_interval(lo: float, hi: float) -> str:
    return _km_steps(lo) if math.isinf(lo) else f"{_km_steps(lo)} to {_km_steps(hi)}"


def _robust_rows(text: str) -> dict[tuple[str, str, str], list[str]]:
    """The rows of the IQM / Kaplan-Meier table: world, arch, config, solved, IQM, its interval,
    KM median, its interval."""
    return {tuple(c[:3]): c for c in _cells(text) if len(c) == 8 and c[0] in WORLDS and c[1] in ARCH_LABELS.values()}


def _cells(text: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip().strip("|").split("|")] for line in text.splitlines() if line.startswith("|")]


@pytest.mark.parametrize("world", WORLDS)
def test_each_iqm_and_kaplan_meier_row_is_what_its_logs_give(world):
    """IQM with its stratified-bootstrap interval (rliable, the report's 2,000 resamples and seed 0)
    and the Kaplan-Meier median with its interval, for every cell of the world."""
    runs = _complete_runs(world)
    rows = {k: v for k, v in _robust_rows(_section()).items() if k[0] == world}
    agg, km = aggregate_steps(runs), km_statistics(runs)
    assert len(rows) == len(agg) == len(km), sorted(rows)
    for a, k in zip(agg.itertuples(), km.itertuples()):
        assert rows[(world, a.arch_label, a.size_label)][3:] == [
            f"{a.n_solved}/{a.n_runs}", _steps(a.iqm), f"{_steps(a.iqm_lo)} to {_steps(a.iqm_hi)}",
            _km_steps(k.median), _km_interval(k.median_lo, k.median_hi)], (a.arch_label, a.size_label)


@pytest.mark.slow
@pytest.mark.parametrize("world", WORLDS)
def test_each_probability_of_improvement_row_is_what_its_logs_give(world):
    """P(A < B) with its bootstrap interval (rliable) and the log-rank p (lifelines) of each of the
    paper's pairs (``CLAIM_PAIRS``), every one of them present in the world."""
    runs = _complete_runs(world)
    rows = [c for c in _cells(_section()) if len(c) == 5 and c[0] == world and " vs " in c[1]]
    poi, lr = improvement_statistics(runs), logrank_statistics(runs)
    assert len(poi) == len(CLAIM_PAIRS) == len(rows)
    for cells, p, r in zip(rows, poi.itertuples(), lr.itertuples()):
        assert cells == [world, f"{p.a} vs {p.b}", f"{p.poi:.2f}", f"{p.poi_lo:.2f} to {p.poi_hi:.2f}", _p(r.p)]
