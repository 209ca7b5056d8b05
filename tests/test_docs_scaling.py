"""docs/REPRODUCTION.md's Table scaling is what its logs in docs/results/scaling_<world>/ give.

Every configuration with runs under ``docs/results/scaling_<world>`` has a row in the page's
"Table scaling" section, recomputed here from the logs (solved, mean, 95% interval, median, std)
and compared cell by cell, with the paper's numbers beside it (Tables res3-res5); a row without
logs, or logs without a row, fails.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from qdrl_torchrl.analysis import load_sweep, mean_ci, step_statistics
from qdrl_torchrl.analysis.paper_results import SCALING_CONFIGS, res_table

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
PAGE = (ROOT / "docs" / "REPRODUCTION.md").read_text(encoding="utf-8")
WORLDS = [w for w in ("3x3", "4x4", "5x5") if (RESULTS / f"scaling_{w}").is_dir()]


def _section() -> str:
    [text] = [part for part in PAGE.split("\n## ") if part.startswith("Table scaling")] or [""]
    assert text, "no section starting 'Table scaling' in docs/REPRODUCTION.md"
    return text


def _rows(text: str) -> dict[tuple[str, str, str], list[str]]:
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and cells[0] in WORLDS:
            rows[tuple(cells[:3])] = cells
    return rows


def _steps(x: float) -> str:
    return f"{x:,.0f}"


def test_the_kept_scaling_runs_are_table_scalings_configurations_with_20_seeds():
    assert WORLDS, "no docs/results/scaling_<world> logs"
    for world in WORLDS:
        data = load_sweep(RESULTS / f"scaling_{world}")
        assert data.n_skipped == 0, data.skipped
        for (arch, size), runs in data.runs.groupby(["arch", "size_label"]):
            assert (arch, size) in SCALING_CONFIGS
            assert sorted(runs["seed"]) == list(range(20)), (world, arch, size)


@pytest.mark.parametrize("world", WORLDS)
def test_each_table_scaling_row_is_what_its_logs_give(world):
    data = load_sweep(RESULTS / f"scaling_{world}")
    stats = step_statistics(data.runs)
    paper = res_table(world)
    rows = {k: v for k, v in _rows(_section()).items() if k[0] == world}
    assert len(rows) == len(stats), (sorted(rows), len(stats))
    for r in stats.itertuples():
        cells = rows[(world, r.arch_label, r.size_label)]
        steps = data.runs[(data.runs["arch"] == r.arch) & (data.runs["size_label"] == r.size_label)]["steps"]
        _, lo, hi = mean_ci(steps)
        [p] = paper[(paper["arch"] == r.arch) & (paper["size_label"] == r.size_label)].itertuples()
        assert cells[3:] == [
            _steps(r.params), f"{r.n_solved}/{r.n_runs}", _steps(r.mean), f"{_steps(lo)} to {_steps(hi)}",
            _steps(r.median), _steps(r.std), f"{p.n_solved}/{p.n_runs}", _steps(p.mean), _steps(p.std)]
