"""Single runs and lockstep groups keep their results: the CSVs of a short run per architecture
(and of one short group of two) are byte-identical to the goldens made by the code before the
loops were unified (commit d745340), kept under ``tests/data/loop_golden/``.

Every CSV outside ``time/`` (the clocks are the only scalars that vary between reruns) and the
deterministic fields of ``summary.json`` (all but the clocks) are compared. The runs use
``kernels=portable``, so the goldens do not depend on the CPU's vector extensions (docs/TRAINING.md,
"CPU kernels").

Regenerate (only when a result is meant to change, and say why in the commit):
``python tests/test_loop_golden.py --write``.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from support import REPO, run_module  # noqa: E402

GOLDEN = REPO / "tests" / "data" / "loop_golden"

# 400 iterations after a 100-step warm-up; evaluations every 100, checkpoints every 200
SHORT = ["env=3x3", "max_iterations=400", "init_random_frames=100", "eval.every=100", "log_every=50",
         "checkpoint_every=200", "progress=false", "kernels=portable", "seed=7"]
RUNS = {
    "nn": ["arch=nn", "units=[32,16]"],
    "pqc1": ["arch=pqc1", "layers=3"],
    "pqc3": ["arch=pqc3", "layers=3"],
    # a group of two: seeds 7 and 8, each member's CSVs kept
    "group-nn": ["arch=nn", "units=[32,16]", "lockstep=2"],
}
# the summary's clocks differ on every rerun; the rest is the run's result
CLOCK_FIELDS = ("wall_time_s", "cpu_time_s", "phase_s")


def kept_files(run_dir: Path) -> dict[str, str]:
    """What a golden keeps of one run directory: each CSV outside ``time/`` by its path under
    ``scalars/``, and ``summary.json`` without its clocks (as sorted JSON)."""
    scalars = run_dir / "scalars"
    out = {p.relative_to(scalars).as_posix(): p.read_text() for p in sorted(scalars.rglob("*.csv"))
           if not p.relative_to(scalars).as_posix().startswith("time/")}
    summary = json.loads((run_dir / "summary.json").read_text())
    for key in CLOCK_FIELDS:
        summary.pop(key, None)
    out["summary.json"] = json.dumps(summary, indent=1, sort_keys=True) + "\n"
    return out


def train_short(name: str, out_dir: Path) -> dict[str, dict[str, str]]:
    """Train the short run ``name`` under ``out_dir``; each run dir's kept files by its name."""
    done = run_module("qdrl_torchrl.train", *SHORT, *RUNS[name], f"out_dir={out_dir}", cwd=REPO, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    dirs = sorted(p for p in out_dir.iterdir() if (p / "summary.json").is_file())
    assert dirs, f"no run directory under {out_dir}: {done.stdout[-2000:]}"
    # the run dir's name without the seed's digits would be the same for every member: keep the name
    return {d.name: kept_files(d) for d in dirs}


def golden_of(name: str) -> dict[str, dict[str, str]]:
    root = GOLDEN / name
    return {d.name: {p.relative_to(d).as_posix(): p.read_text() for p in sorted(d.rglob("*")) if p.is_file()}
            for d in sorted(root.iterdir()) if d.is_dir()}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_a_short_run_writes_the_goldens_csvs_byte_for_byte(name, tmp_path):
    want = golden_of(name)
    assert want, f"no golden for {name} under {GOLDEN}"
    got = train_short(name, tmp_path)
    assert sorted(got) == sorted(want)
    for run in want:
        assert sorted(got[run]) == sorted(want[run]), run
        for path in want[run]:
            assert got[run][path] == want[run][path], f"{run}/{path} differs from its golden"


def write_goldens(names: list[str]) -> None:
    import tempfile

    for name in names:
        with tempfile.TemporaryDirectory() as tmp:
            runs = train_short(name, Path(tmp))
        target = GOLDEN / name
        shutil.rmtree(target, ignore_errors=True)
        for run, files in runs.items():
            for path, text in files.items():
                (target / run / path).parent.mkdir(parents=True, exist_ok=True)
                (target / run / path).write_text(text)
        print(f"{name}: {', '.join(runs)} -> {target}")


if __name__ == "__main__":
    if sys.argv[1:2] != ["--write"]:
        sys.exit("usage: python tests/test_loop_golden.py --write [NAME ...]  (rewrites tests/data/loop_golden/)")
    write_goldens(sys.argv[2:] or sorted(RUNS))
