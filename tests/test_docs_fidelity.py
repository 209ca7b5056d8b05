"""docs/REPRODUCTION.md's fidelity results are what their logs in docs/results/fidelity/ give.

Each row of the section's "Results so far" table that names a configuration of ours is
recomputed from the kept logs (solved, mean, 95% interval) and compared with our 20 default runs
of Table scaling (the difference with Welch's interval, Welch's and Mann-Whitney's p, by
``compare_steps``); a row without logs, or a configuration with logs and no row, fails.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from qdrl_torchrl.analysis import compare_steps, load_sweep, mean_ci

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
PAGE = (ROOT / "docs" / "REPRODUCTION.md").read_text(encoding="utf-8")
#: a row's configuration (its option, as the page writes it) -> (world, analysis label) of its runs
LABELS = {"`arch.init=keras`": ("5x5", "(256;128) keras"), "`algo.boundary=released`": ("5x5", "(256;128) boundary"),
          "`+fidelity=released`": ("5x5", "(256;128) fidelity-released"),
          # stage 0's second arm: our agent on the released 5x5 world (reference/released_gym.py, env=gym)
          "`env=gym env.gym_id=released_gym:Released5x5-v0`": ("gym", "(256;128)")}


def _section() -> str:
    start = PAGE.index("## Why our runs need fewer steps than the paper's")
    return PAGE[start:PAGE.index("\n## ", start + 3)]


def _rows() -> dict[str, list[str]]:
    table = _section()[_section().index("**Results so far**"):]
    rows = {}
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 8 and cells[1] in LABELS:
            rows[cells[1]] = cells
    return rows


def _num(text: str) -> float:
    return float(text.replace(",", "").replace("+", ""))


def _runs():
    data = load_sweep([RESULTS / "fidelity", RESULTS / "scaling_5x5"])
    return data.runs[(data.runs["status"] == "complete") & data.runs["env"].isin(["5x5", "gym"])]


def test_every_kept_fidelity_configuration_has_its_row_and_each_row_its_logs():
    runs = _runs()
    kept = {key for key in zip(runs["env"], runs["size_label"]) if key in LABELS.values()}
    rows = _rows()
    assert kept == {LABELS[name] for name in rows}, (kept, sorted(rows))


@pytest.mark.parametrize("name", sorted(_rows()))
def test_a_fidelity_row_is_its_logs(name):
    cells = _rows()[name]
    runs = _runs()
    env, label = LABELS[name]
    mine = runs[(runs["env"] == env) & (runs["size_label"] == label)]
    ours = runs[(runs["env"] == "5x5") & (runs["size_label"] == "(256;128)")]["steps"]
    assert len(ours) == 20
    assert cells[2] == f"{int(mine['solved'].sum())}/{len(mine)}"
    mean, lo, hi = mean_ci(mine["steps"])
    assert _num(cells[3]) == round(mean)
    assert [_num(x) for x in re.findall(r"[\d,]+", cells[4])] == [round(lo), round(hi)]
    c = compare_steps(mine["steps"], ours)
    diff, diff_lo, diff_hi = (_num(x) for x in re.findall(r"[+-][\d,]+", cells[5]))
    assert (diff, diff_lo, diff_hi) == (round(c["diff"]), round(c["diff_lo"]), round(c["diff_hi"]))
    for cell, p in ((cells[6], c["welch_p"]), (cells[7], c["mw_p"])):
        assert cell == ("< 0.001" if p < 0.001 else f"{p:.3f}"), (cell, p)


def test_the_released_codes_runs_stated_are_their_logs():
    """Stage 0's sentence: the released code's run solved at the iteration its summary says."""
    import json

    [stated] = re.findall(r"released code's first 5x5 NN \(256;128\) run here \(seed 0,.*?solved at\s+([\d,]+) iterations",
                          _section(), re.S)
    summary = json.loads((RESULTS / "fidelity" / "released" / "5x5-nn-256x128-released-seed0" / "summary.json").read_text())
    assert summary["solved"] and _num(stated) == summary["steps_to_solve"]
    runs = _runs()
    assert list(runs[(runs["env"] == "5x5") & (runs["size_label"] == "(256;128) released")]["steps"]) == [
        summary["steps_to_solve"]]
