"""What a run directory holds is data: a summary that is not a finished run's is not counted."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from analysis_fixtures import write_run
from qdrl_torchrl.analysis.loading import load_sweep


def _sweep(root: Path) -> list[Path]:
    return [write_run(root, "3x3", "nn", "16x8", seed, [-2, 5, 11], units=[16, 8], params=227,
                      eval_every=1000, max_iterations=4000, threshold=10.5) for seed in range(3)]


@pytest.mark.parametrize("summary", [{}, {"complete": True}, {"solved": True, "iterations": 2000},
                                     "complete: false"])
def test_a_summary_that_is_not_a_finished_runs_is_not_counted_as_complete(tmp_path, summary):
    runs = _sweep(tmp_path)
    if summary == "complete: false":
        full = json.loads((runs[1] / "summary.json").read_text())
        summary = {**full, "complete": False}
    (runs[1] / "summary.json").write_text(json.dumps(summary))
    data = load_sweep(tmp_path)
    assert sorted(data.runs["seed"]) == [0, 2]
    assert data.skipped["status"].tolist() == ["incomplete"]
    assert sorted(load_sweep(tmp_path, include_incomplete=True).runs["status"]) == ["complete", "complete",
                                                                                    "incomplete"]


def test_training_does_not_skip_a_run_whose_summary_is_empty(tmp_path):
    from qdrl_torchrl.rundir import RunDir

    (tmp_path / "summary.json").write_text("{}")
    assert RunDir(tmp_path).complete_summary() is None
    (tmp_path / "summary.json").write_text(json.dumps({"complete": True}))
    assert RunDir(tmp_path).complete_summary() is None
