"""A stop signal mid-episode: checkpoint at once, resume bit-identical; one stop however many signals."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR
from qdrl_torchrl.train import run
from qdrl_torchrl.training import single
from qdrl_torchrl.training.checkpoint import load_checkpoint
from qdrl_torchrl.training.signals import StopRequest, pass_on

ARGS = ["env=3x3", "+model=nn-16x16", "max_iterations=600", "init_random_frames=100", "eval.every=50",
        "checkpoint_every=300", "log_every=50", "progress=false", "seed=5"]
RUN = "3x3-nn-16x16-seed5"
STOP_AT = 337  # an iteration in the middle of an episode of this run (the test checks that it is)


def cfg(out: Path):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=[*ARGS, f"out_dir={out}"])


def scalars(run_dir: Path) -> dict[str, str]:
    """Every CSV's text but the wall-clock ``time/*`` ones."""
    root = run_dir / "scalars"
    return {str(p.relative_to(root)): p.read_text() for p in sorted(root.rglob("*.csv"))
            if p.relative_to(root).parts[0] != "time"}


@pytest.fixture(scope="module")
def straight(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("straight")
    run(cfg(out))
    return out / RUN


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGUSR2])
def test_a_stop_mid_episode_checkpoints_that_step_and_resumes_bit_identical(straight, tmp_path, monkeypatch,
                                                                           capsys, sig):
    update, calls = single.optimizer_step, []

    def update_then_signal_twice(optimizer, loss):
        calls.append(1)
        if len(calls) == STOP_AT:  # the stop arrives during an update, and again before it ends
            signal.raise_signal(sig)
            update(optimizer, loss)
            signal.raise_signal(sig)
            return
        update(optimizer, loss)

    monkeypatch.setattr(single, "optimizer_step", update_then_signal_twice)
    with pytest.raises(SystemExit) as stopped:
        run(cfg(tmp_path))
    assert stopped.value.code == 128 + sig
    err = capsys.readouterr().err
    assert "Traceback" not in err
    run_dir = tmp_path / RUN
    assert err.strip().splitlines()[-1].startswith(
        f"stopped by {sig.name}: checkpoint at iteration {STOP_AT} in {run_dir}; resume with: ")
    payload = load_checkpoint(run_dir / "checkpoint.pt")
    assert payload["loop"]["iteration"] == STOP_AT
    assert len(payload["env_snapshot"]["actions"]) > 0, "the stop fell on an episode end: choose another STOP_AT"

    monkeypatch.setattr(single, "optimizer_step", update)
    summary = run(cfg(tmp_path))
    assert summary["complete"]
    assert f"resuming from {run_dir / 'checkpoint.pt'} at iteration {STOP_AT}" in capsys.readouterr().out
    expected = json.loads((straight / "summary.json").read_text())
    for key in ("best_eval_reward", "best_eval_iteration", "final_eval_reward", "iterations", "episodes"):
        assert summary[key] == expected[key], key
    left, right = scalars(straight), scalars(run_dir)
    assert "train/episode_reward.csv" in left and left.keys() == right.keys()
    for name in left:
        assert left[name] == right[name], name


def test_a_stop_request_inside_another_shares_its_stop():
    with StopRequest() as outer:
        signal.raise_signal(signal.SIGTERM)  # before the inner one (the loop) starts
        with StopRequest() as inner:
            assert inner.signum == signal.SIGTERM
            signal.raise_signal(signal.SIGUSR2)
            assert (inner.signum, inner.ignored) == (signal.SIGTERM, 1)
        assert signal.getsignal(signal.SIGTERM) == outer._handle
    with StopRequest() as outer:
        with StopRequest():
            signal.raise_signal(signal.SIGUSR2)  # during the loop: the job's guard knows it too
        assert outer.signum == signal.SIGUSR2


def test_a_second_ctrl_c_stops_at_once_but_a_repeated_sigterm_is_ignored():
    with StopRequest() as stop:
        signal.raise_signal(signal.SIGINT)
        with pytest.raises(SystemExit) as now:
            signal.raise_signal(signal.SIGINT)
        assert now.value.code == 130
    with StopRequest() as stop:
        for _ in range(3):
            signal.raise_signal(signal.SIGTERM)
        assert (stop.signum, stop.ignored) == (signal.SIGTERM, 2)


def test_pass_on_calls_submitits_handler_only(monkeypatch):
    got = []

    class SignalHandler:  # stands for submitit.core.job_environment.SignalHandler
        def checkpoint_and_try_requeue(self, signum, frame):
            got.append(signum)

    previous = signal.getsignal(signal.SIGUSR2)
    try:
        signal.signal(signal.SIGUSR2, lambda signum, frame: got.append("other"))
        pass_on(signal.SIGUSR2)
        assert got == []
        monkeypatch.setattr(SignalHandler, "__module__", "submitit.core.job_environment")
        signal.signal(signal.SIGUSR2, SignalHandler().checkpoint_and_try_requeue)
        pass_on(signal.SIGUSR2)
        assert got == [signal.SIGUSR2]
    finally:
        signal.signal(signal.SIGUSR2, previous)
