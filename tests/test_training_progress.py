"""Progress off a terminal: one plain line every 30 s of wall-clock (iteration, rate, last
evaluation, ETA), whatever the budget, so a log of a day-long run shows where it is."""
from __future__ import annotations

import re

from support import run_module
from qdrl_torchrl.training.single import LINE_EVERY_S, ProgressLines


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_line_is_due_every_30_seconds_not_every_few_percent():
    clock = FakeClock()
    p = ProgressLines(1_000_000, clock=clock)
    p.start(0)
    printed = []
    for it in range(1, 2001):  # 2,000 iterations at 0.1 s each: 200 s, 0.2 % of the budget
        clock.t += 0.1
        if p.due():
            printed.append(p.line(it, "eps 1.000, last eval reward -3.00"))
    assert LINE_EVERY_S == 30.0
    assert len(printed) == 6  # at 30, 60, ..., 180 s; the first: 999,700 left at 10 steps/s = 99,970 s
    assert printed[0] == "iteration 300/1000000 (0%): 10 steps/s, eps 1.000, last eval reward -3.00, ETA 1 day, 3:46:10"


def test_the_rate_is_since_the_last_line_and_the_eta_since_the_start():
    clock = FakeClock()
    p = ProgressLines(10_000, clock=clock)
    p.start(1_000)  # a resume at iteration 1,000
    clock.t = 30.0
    assert p.line(4_000, "x") == "iteration 4000/10000 (40%): 100 steps/s, x, ETA 0:01:00"
    clock.t = 60.0  # slower since: 50 steps/s now, 75 on average since the start
    assert p.line(5_500, "x") == "iteration 5500/10000 (55%): 50 steps/s, x, ETA 0:01:00"


def test_no_progress_yet_gives_an_unknown_eta():
    clock = FakeClock()
    p = ProgressLines(100, clock=clock)
    clock.t = 31.0
    assert p.due() and p.line(0, "x") == "iteration 0/100 (0%): 0 steps/s, x, ETA unknown"


def test_a_lockstep_group_in_a_log_prints_the_same_line_for_the_group(tmp_path):
    proc = run_module("qdrl_torchrl.train", "env=3x3", "arch=nn", "units=[8,8]", "seed=0", "lockstep=2",
                      "max_iterations=40", "init_random_frames=64", "eval.every=20", f"out_dir={tmp_path / 'runs'}",
                      "progress=auto", cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("lockstep group of 2: ")]
    assert len(lines) == 1, proc.stderr  # a run of seconds: the line at the end only
    assert re.fullmatch(r"lockstep group of 2: iteration 40/40 \(100%\): [0-9.e+]+ steps/s, 2 done, eps 1\.000, "
                        r"last eval reward -?[0-9.]+ \(members' mean\), ETA 0:00:00", lines[0]), lines
