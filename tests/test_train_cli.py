"""The training entry point as a user meets it: bad input, short runs, resume, sweeps."""

from __future__ import annotations

import json

import pytest

from support import run_in_process, run_module

BAD_INPUT = [
    (["arch=foo"], "unknown arch 'foo'; expected one of nn, pqc, pqc1, pqc3"),
    (["env=6x6"], "unknown env '6x6'"),
    (["arch=pqc1", "layers=0"], "layers=0 is not allowed; expected an int in 1..200; got 0"),
    (["arch=nn", "layers=36"], "layers=36 is for the PQCs"),
    (["arch=nn", "units=[16,8,4]"], "units=[16, 8, 4] is not allowed; expected a list of 2 positive ints"),
    (["lyers=36"], "unknown key 'lyers'; did you mean 'layers'?"),
    (["+lyers=36"], "unknown key 'lyers'; did you mean 'layers'?"),
    (["layers=abc"], "layers=abc is not allowed"),
    (["algo.loss=mse"], "algo.loss='mse' is not allowed; expected one of huber, l2"),
    (["layers=[1,"], "malformed override"),
    (["seed=abc"], "seed=abc is not allowed"),
    (["arch=pqc1", "circuit=hea"], "circuit=hea needs arch=pqc"),
    # a multirun is checked value by value before Hydra launches anything
    (["-m", "seed=1,2", "layers=3,abc"], "layers=abc is not allowed"),
    (["-m", "arch=nn", "units=[8,8],[8,x]"], "units=[8,x] is not allowed"),
    (["-m", "arch=pqc1,pqc", "circuit=hea"], "circuit=hea needs arch=pqc"),
]


@pytest.mark.parametrize("args,message", BAD_INPUT)
def test_bad_input_is_one_line_exit_2_and_leaves_no_run_dir(tmp_path, monkeypatch, capfd, args, message):
    """In this process (``train.main`` with its argv); the real command line: the test below."""
    out = tmp_path / "runs"
    proc = run_in_process("qdrl_torchrl.train", *args, f"out_dir={out}", cwd=tmp_path, monkeypatch=monkeypatch,
                          capfd=capfd)
    assert proc.returncode == 2, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert errors == [errors[-1]] and errors[-1].startswith("error: "), proc.stderr
    assert message in errors[-1]
    assert not out.exists()


@pytest.mark.parametrize("args,message", [BAD_INPUT[0], BAD_INPUT[12]])
def test_bad_input_from_the_real_command_line_is_one_line(tmp_path, args, message):
    """A process of its own: nothing else on stderr (no import-time banner or warning)."""
    out = tmp_path / "runs"
    proc = run_module("qdrl_torchrl.train", *args, f"out_dir={out}", cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert errors == [errors[-1]] and errors[-1].startswith("error: "), proc.stderr
    assert message in errors[-1]
    assert not out.exists()


# A killed run resuming to the same result: test_trust_resume.py::test_a_killed_run_resumes_bit_identically
# (every check this file's copy of it made, on one shared uninterrupted run).


def test_resume_with_a_different_config_is_refused(tmp_path, monkeypatch, capfd):
    out = tmp_path / "runs"
    args = ["env=frozenlake", "arch=nn", "units=[8,8]", "seed=1", "max_iterations=5", "init_random_frames=64"]
    first = run_in_process("qdrl_torchrl.train", f"out_dir={out}", *args, cwd=tmp_path, monkeypatch=monkeypatch,
                           capfd=capfd)
    assert first.returncode == 0, first.stderr
    (out / "frozenlake-nn-8x8-seed1" / "summary.json").unlink()
    second = run_in_process("qdrl_torchrl.train", f"out_dir={out}", *args[:-1], "init_random_frames=100",
                            cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert second.returncode == 2
    assert "holds a run with a different config (keys differ: init_random_frames)" in second.stderr


SWEEP_BUDGET = ["max_iterations=20", "init_random_frames=64"]  # the machinery, not the learning


@pytest.mark.slow
def test_two_job_local_multirun_end_to_end(tmp_path, monkeypatch, capfd):
    out = tmp_path / "sweep"
    proc = run_module("qdrl_torchrl.train", "-m", "+sweep=smoke", f"out_dir={out}", "hydra.launcher.n_jobs=2",
                      *SWEEP_BUDGET, cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = sorted(p.name for p in out.iterdir() if (p / "summary.json").is_file())
    assert runs == ["3x3-nn-16x16-seed0", "3x3-nn-16x16-seed1", "3x3-pqc1-L12-seed0", "3x3-pqc1-L12-seed1"]
    # each job records the command that runs it alone (not the joblib worker's command line)
    command = json.loads((out / "3x3-pqc1-L12-seed1" / "meta.json").read_text())["command"]
    assert command.split()[1:3] == ["-m", "qdrl_torchrl.train"], command
    assert {"+sweep=smoke", "+model=pqc1-L12", "seed=1", *SWEEP_BUDGET} <= set(command.split()), command
    # rerunning the sweep skips every complete run (one job at a time: no workers to start, so
    # it and the report run in this process)
    again = run_in_process("qdrl_torchrl.train", "-m", "+sweep=smoke", f"out_dir={out}", "hydra.launcher.n_jobs=1",
                           *SWEEP_BUDGET, cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert again.returncode == 0
    assert again.stdout.count("complete already, skipped") == 4, again.stdout
    # the analysis reads the real sweep (the notebooks run on hand-made sweeps in
    # test_analysis_notebooks.py, on the same loader)
    report = run_in_process("qdrl_torchrl.analysis.__main__", "report", str(out), "--out", str(tmp_path / "report"),
                            cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert report.returncode == 0, report.stderr
    assert "4 runs loaded" in report.stdout
    res3 = (tmp_path / "report" / "tables" / "res3.md").read_text()
    assert "(16;16)" in res3 and "L=12" in res3 and "0/2" in res3
