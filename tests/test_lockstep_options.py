"""Every option in a lockstep group: the prioritized buffer, finite shots and parameter-shift
gradients, which a stacked group does not take, train as the members' single runs side by side
(``loop.train_runs``, each member with random streams of its own).

A member's CSVs (outside ``time/``) and summary (outside its clocks) are byte-identical to its
single run's; both members' runs complete; a member's run dir reads like a single run's.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR, to_config
from qdrl_torchrl.plan import make_plan
from test_loop_golden import kept_files

TINY = ["env=3x3", "max_iterations=60", "init_random_frames=64", "eval.every=30", "log_every=20",
        "checkpoint_every=30", "progress=false"]
OPTIONS = {
    "prioritized": ["arch=nn", "units=[16,16]", "buffer.kind=prioritized"],
    # finite shots and parameter-shift gradients together: the slowest circuit a group can have
    "shots-parameter-shift": ["arch=pqc1", "layers=1", "arch.shots=100", "arch.gradient=parameter_shift",
                              "eval.episodes=2"],
}


def _cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def _train(out_dir: Path, *overrides) -> None:
    from qdrl_torchrl.train import run

    run(_cfg(*TINY, *overrides, f"out_dir={out_dir}"))


@pytest.mark.parametrize("option", sorted(OPTIONS))
def test_a_group_with_the_option_trains_both_members_to_their_single_runs_results(option, tmp_path):
    from qdrl_torchrl.training.lockstep import stacks

    overrides = OPTIONS[option]
    assert not stacks(make_plan(to_config(_cfg(*TINY, *overrides, "seed=3", "lockstep=2"))))
    _train(tmp_path / "group", *overrides, "seed=3", "lockstep=2")
    _train(tmp_path / "single", *overrides, "seed=4")
    members = sorted((tmp_path / "group").glob("*-seed*"))
    assert [m.name[-5:] for m in members] == ["seed3", "seed4"]
    for member in members:
        summary = json.loads((member / "summary.json").read_text())
        assert summary["complete"] and summary["iterations"] == 60, summary
        assert json.loads((member / "meta.json").read_text())["lockstep"]["seeds"] == [3, 4]
    [single] = (tmp_path / "single").glob("*-seed4")
    want, got = kept_files(single), kept_files(members[1])
    assert sorted(got) == sorted(want)
    for path in want:
        assert got[path] == want[path], path
    # the two members differ (their own seeds), so the comparison above can fail
    assert kept_files(members[0])["train/loss.csv"] != got["train/loss.csv"]


def test_a_stacked_group_takes_exact_circuits_and_the_uniform_buffer():
    from qdrl_torchrl.training.lockstep import stacks

    for overrides in (["arch=nn"], ["arch=pqc1", "layers=2"], ["arch=pqc1", "layers=2", "arch.noise=0.01"]):
        assert stacks(make_plan(to_config(_cfg(*TINY, *overrides, "seed=3", "lockstep=2"))))


def test_a_group_of_single_runs_stopped_mid_run_resumes_to_the_csvs_of_one_not_stopped(tmp_path, monkeypatch):
    """A stop checkpoints every member (each its own single-run checkpoint, mid-episode too); the
    rerun resumes each and ends with the CSVs of a group that was not stopped."""
    import signal

    from qdrl_torchrl.training import single

    overrides = [*OPTIONS["prioritized"], "seed=3", "lockstep=2"]
    _train(tmp_path / "whole", *overrides)
    update, calls = single.optimizer_step, []

    def update_then_stop(optimizer, loss):
        calls.append(1)
        if len(calls) == 2 * 37:  # both members at iteration 37, the second in its update
            signal.raise_signal(signal.SIGTERM)
        return update(optimizer, loss)

    monkeypatch.setattr(single, "optimizer_step", update_then_stop)
    with pytest.raises(SystemExit) as stopped:
        _train(tmp_path / "stopped", *overrides)
    assert stopped.value.code == 128 + signal.SIGTERM
    monkeypatch.setattr(single, "optimizer_step", update)
    stopped_dirs = sorted((tmp_path / "stopped").glob("*-seed*"))
    assert [json.loads((d / "meta.json").read_text()).get("resumes") for d in stopped_dirs] == [None, None]
    assert not any((d / "summary.json").exists() for d in stopped_dirs)
    _train(tmp_path / "stopped", *overrides)
    for whole in sorted((tmp_path / "whole").glob("*-seed*")):
        resumed = tmp_path / "stopped" / whole.name
        assert len(json.loads((resumed / "meta.json").read_text())["resumes"]) == 1
        want, got = kept_files(whole), kept_files(resumed)
        for path in want:
            assert got[path] == want[path], (whole.name, path)
