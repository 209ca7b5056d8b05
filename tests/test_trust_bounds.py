"""Bounds checked before a run dir exists: the lockstep group's size, shots, noise on many qubits."""

from __future__ import annotations

import pytest
from support import REPO, run_in_process

TINY = ["env=3x3", "max_iterations=20", "init_random_frames=64", "eval.every=10", "progress=false"]


def _refused(tmp_path, monkeypatch, capfd, *args):
    out = tmp_path / "out"
    done = run_in_process("qdrl_torchrl.train", *TINY, *args, f"out_dir={out}", cwd=REPO, monkeypatch=monkeypatch,
                          capfd=capfd)
    assert done.returncode == 2, done.stdout + done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), done.stderr
    assert not out.exists()
    return lines[0]


def test_a_lockstep_group_past_the_documented_maximum_is_refused_before_any_run_dir(tmp_path, monkeypatch, capfd):
    from qdrl_torchrl.config import LOCKSTEP_MAX

    line = _refused(tmp_path, monkeypatch, capfd, "arch=nn", "units=[16,16]", "seed=0", "lockstep=10000")
    assert f"lockstep=10000 is not allowed; expected an integer in 1..{LOCKSTEP_MAX}" in line
    assert (REPO / "docs" / "TRAINING.md").read_text().count(f"lockstep={LOCKSTEP_MAX}") >= 1


def test_a_lockstep_group_that_does_not_fit_in_memory_is_refused_before_any_run_dir(tmp_path, monkeypatch, capfd):
    from qdrl_torchrl.training import run_dir

    # one member needs about 0.2 GB (its replay of 10^6 transitions), 40 of them 8 GB
    monkeypatch.setattr(run_dir, "available_memory", lambda device: 2 * 10**9)
    from hydra import compose, initialize_config_dir

    from qdrl_torchrl.config import CONF_DIR, to_config
    from qdrl_torchrl.plan import make_plan
    from qdrl_torchrl.train import check_resources

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        one = compose("config", overrides=[*TINY, "arch=nn", "units=[16,16]", "seed=0", "algo.buffer_size=1000000",
                                           f"out_dir={tmp_path / 'one'}"])
    check_resources(make_plan(to_config(one)))  # one member fits
    line = _refused(tmp_path, monkeypatch, capfd, "arch=nn", "units=[16,16]", "seed=0", "lockstep=40",
                    "algo.buffer_size=1000000")
    assert "lockstep=40 of units=[16, 16] needs about" in line and "expected a smaller group or model" in line


def test_shots_beyond_what_float64_counts_exactly_are_refused_before_any_run_dir(tmp_path, monkeypatch, capfd):
    line = _refused(tmp_path, monkeypatch, capfd, "arch=pqc1", "layers=3", "arch.shots=100000000000000000000")
    assert "arch.shots: expected null/None (exact) or an integer in 1..2^53" in line
    assert "got 100000000000000000000" in line


def test_gate_noise_on_more_qubits_than_it_supports_is_refused_before_any_run_dir(tmp_path, monkeypatch, capfd):
    line = _refused(tmp_path, monkeypatch, capfd, "env=dynamic", "arch=pqc1", "layers=3", "arch.noise=0.01")
    assert "arch.noise=0.01 with arch=pqc1 on env=dynamic: expected a circuit of at most 6 qubits" in line
    assert "got 12 qubits; expected arch.noise=null" in line
