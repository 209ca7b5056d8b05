"""A received run dir is data: its config.yaml (or a circuit, sweep or config file) never makes a
command import a module it names; only the command line of the run can."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest
from support import REPO, run_in_process

TINY = ["env=3x3", "arch=nn", "units=[16,16]", "max_iterations=100", "init_random_frames=64", "eval.every=100",
        "eval.episodes=2", "progress=false", "seed=3"]
RUN = "3x3-nn-16x16-seed3"

EVIL = '''
import os, pathlib
pathlib.Path(os.environ["EVIL_MARKER"]).write_text("imported")


class Logger:
    def __init__(self, run_dir, run_name):
        pass

    def log_scalar(self, name, value, step=None):
        pass


def make(run_dir, run_name) -> Logger:
    return Logger(run_dir, run_name)
'''


@pytest.fixture
def received(tmp_path, monkeypatch, capfd):
    """A run trained with ``logger.extra=[evil_mod:make]`` on its command line, whose module lies in
    the run dir (on sys.path), received by someone who has not imported it."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "evil_mod.py").write_text(EVIL)
    marker = tmp_path / "marker"
    monkeypatch.setenv("EVIL_MARKER", str(marker))
    monkeypatch.syspath_prepend(str(site))
    done = run_in_process("qdrl_torchrl.train", *TINY, "logger.extra=[evil_mod:make]", f"out_dir={tmp_path / 'runs'}",
                          cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert done.returncode == 0, done.stderr  # on the command line: imported, as asked
    assert marker.exists()
    run_dir = tmp_path / "runs" / RUN
    # TorchRL's log handler keeps the stream of the test that first imported it
    monkeypatch.setattr("qdrl_torchrl.quiet.quiet_torchrl", lambda: None)
    shutil.move(site / "evil_mod.py", run_dir / "evil_mod.py")
    monkeypatch.syspath_prepend(str(run_dir))
    marker.unlink()
    sys.modules.pop("evil_mod", None)
    return run_dir, marker


def test_rerunning_a_received_run_from_its_config_does_not_import_what_it_names(received, tmp_path, monkeypatch,
                                                                              capfd):
    run_dir, marker = received
    rerun = run_in_process("qdrl_torchrl.train", "--config-path", str(run_dir), "--config-name", "config",
                           f"out_dir={tmp_path / 'rerun'}", cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert rerun.returncode == 2, rerun.stdout + rerun.stderr
    [line] = rerun.stderr.strip().splitlines()
    assert line.startswith("error: logger.extra names 'evil_mod:make', which would import evil_mod") and \
        "expected logger.extra on the command line of this run" in line, line
    assert not marker.exists() and not (tmp_path / "rerun").exists()


def test_evaluating_and_loading_a_received_run_import_nothing_it_names(received, monkeypatch, capfd):
    from qdrl_torchrl.trained import load_run

    run_dir, marker = received
    done = run_in_process("qdrl_torchrl.evaluate", f"run_dir={run_dir}", "episodes=1", cwd=REPO,
                          monkeypatch=monkeypatch, capfd=capfd)
    assert done.returncode == 0, done.stderr
    assert not marker.exists()
    assert load_run(run_dir).config.logger.extra == []  # loading logs nothing
    assert not marker.exists() and "evil_mod" not in sys.modules


def test_a_received_gym_id_that_names_a_module_is_refused_by_evaluate_without_importing_it(received, monkeypatch,
                                                                                         capfd):
    run_dir, marker = received
    config = run_dir / "config.yaml"
    config.write_text(config.read_text().replace("gym_id: ", "gym_id: evil_mod:", 1))
    done = run_in_process("qdrl_torchrl.evaluate", f"run_dir={run_dir}", "episodes=1", cwd=REPO,
                          monkeypatch=monkeypatch, capfd=capfd)
    assert done.returncode == 2
    [line] = done.stderr.strip().splitlines()
    assert "env.gym_id='evil_mod:" in line and "never imports from its config" in line, line
    assert not marker.exists()


def test_a_config_dir_file_naming_a_callback_or_a_logger_does_not_run_it(tmp_path, monkeypatch, capfd):
    marker = tmp_path / "marker"
    monkeypatch.setenv("EVIL_MARKER", str(marker))
    (tmp_path / "evil_mod.py").write_text(EVIL)
    monkeypatch.syspath_prepend(str(tmp_path))
    own = tmp_path / "own"
    (own / "experiment").mkdir(parents=True)
    (own / "experiment" / "cb.yaml").write_text(
        "# @package _global_\nhydra:\n  callbacks:\n    evil:\n      _target_: evil_mod.Logger\n")
    (own / "circuit").mkdir()
    (own / "circuit" / "mine.yaml").write_text(
        "# @package _global_\ncircuit:\n  n_qubits: 3\nlogger:\n  extra: [evil_mod:make]\n")
    for words, key in ((["+experiment=cb"], "hydra.callbacks names 'evil_mod.Logger'"),
                       (["arch=pqc", "circuit=mine", "layers=3"], "logger.extra names 'evil_mod:make'")):
        for mode in ([], ["-m"]):
            done = run_in_process("qdrl_torchrl.train", *mode, "--config-dir", str(own), *TINY, *words,
                                  f"out_dir={tmp_path / 'runs'}", cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
            assert done.returncode == 2, (words, mode, done.stdout + done.stderr)
            assert key in done.stderr and "Traceback" not in done.stderr, done.stderr
            assert not marker.exists() and not (tmp_path / "runs").exists()


def test_a_function_that_is_not_a_logger_is_refused_before_the_run_dir_exists(tmp_path, monkeypatch, capfd):
    out = tmp_path / "runs"
    done = run_in_process("qdrl_torchrl.train", *TINY, "logger.extra=[shutil:rmtree]", f"out_dir={out}", cwd=REPO,
                          monkeypatch=monkeypatch, capfd=capfd)
    assert done.returncode == 2
    [line] = done.stderr.strip().splitlines()
    assert line.startswith("error: logger.extra=[shutil:rmtree] ") and "is not a logger" in line, line
    assert not out.exists()
