"""Checkpoints are loaded safely and checked: no code runs, no wrong network is scored, no half file."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from support import run_in_process
from qdrl_torchrl.config import CONF_DIR
from qdrl_torchrl.train import run
from qdrl_torchrl.training import checkpoint as ckpt

TINY = ["seed=4", "max_iterations=40", "init_random_frames=64", "eval.every=20", "progress=false"]


def compose_cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A finished NN run and a finished PQC-1 run on the 3x3 world."""
    out = tmp_path_factory.mktemp("runs")
    run(compose_cfg("env=3x3", "+model=nn-16x16", f"out_dir={out}", *TINY))
    run(compose_cfg("env=3x3", "+model=pqc1-L12", f"out_dir={out}", *TINY))
    return {"nn": out / "3x3-nn-16x16-seed4", "pqc1": out / "3x3-pqc1-L12-seed4"}


def copy_run(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def one_error_line(proc) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and not ln.startswith("pybullet build time")]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    return lines[0]


class Payload:
    """Unpickling this runs a shell command (what a malicious shared checkpoint would do)."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_a_crafted_checkpoint_is_refused_without_running_its_code(runs, tmp_path, monkeypatch, capfd):
    run_dir = copy_run(runs["nn"], tmp_path / "run")
    marker = tmp_path / "payload-ran"
    torch.save({"loss_module": Payload(marker)}, run_dir / "checkpoint.pt")
    proc = run_in_process("qdrl_torchrl.evaluate", f"run_dir={run_dir}", cwd=tmp_path, monkeypatch=monkeypatch,
                          capfd=capfd)
    assert proc.returncode == 2
    assert "holds objects other than tensors and plain values" in one_error_line(proc)
    assert not marker.exists(), "loading the checkpoint ran its code"


def test_a_pqc_checkpoint_in_an_nn_run_is_refused_naming_the_keys(runs, tmp_path, monkeypatch, capfd):
    run_dir = copy_run(runs["nn"], tmp_path / "run")
    shutil.copy(runs["pqc1"] / "checkpoint.pt", run_dir / "checkpoint.pt")
    proc = run_in_process("qdrl_torchrl.evaluate", f"run_dir={run_dir}", cwd=tmp_path, monkeypatch=monkeypatch,
                          capfd=capfd)
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "does not fit the model this run's config.yaml builds" in line
    assert "missing value_network_params.module.0.module.0.bias" in line and "unexpected" in line


def test_renamed_parameter_keys_are_refused(runs):
    """A checkpoint whose circuit parameters sit under other names (``...circuit.theta``) is not loaded."""
    from qdrl_torchrl.config import to_config
    from qdrl_torchrl.training.environments import make_env
    from qdrl_torchrl.plan import make_plan
    from qdrl_torchrl.training.single import build_agent

    payload = ckpt.load_checkpoint(runs["pqc1"] / "checkpoint.pt")
    renamed = {k.replace("module.theta", "module.circuit.theta"): v for k, v in payload["loss_module"].items()}
    assert renamed.keys() != payload["loss_module"].keys()
    config = to_config(compose_cfg("env=3x3", "+model=pqc1-L12", *TINY))
    env = make_env(config.env.kind, config.env.gym_id, max_episode_steps=config.env.max_episode_steps)
    agent = build_agent(make_plan(config), env)
    env.close()
    expected = dict(agent.loss_module.state_dict())
    with pytest.raises(ckpt.CheckpointError, match=r"missing .*module\.theta.*unexpected .*module\.circuit\.theta"):
        ckpt.check_state_dict(expected, renamed, Path("checkpoint.pt"))
    before = {k: v.clone() for k, v in expected.items()}
    ckpt.check_state_dict(expected, dict(payload["loss_module"]), Path("checkpoint.pt"))  # the real one fits
    wrong_shape = dict(payload["loss_module"])
    key = next(k for k in wrong_shape if k.endswith("module.theta"))
    wrong_shape[key] = wrong_shape[key][:-1]
    with pytest.raises(ckpt.CheckpointError, match="shapes differ"):
        ckpt.check_state_dict(expected, wrong_shape, Path("checkpoint.pt"))
    assert all(torch.equal(before[k], v) for k, v in agent.loss_module.state_dict().items())


FIX = "a run keeps only its latest checkpoint, so delete it and rerun to train the run again from the start"


@pytest.mark.parametrize("cut", [0.5, 0.999])
def test_a_truncated_checkpoint_says_what_to_do(runs, tmp_path, cut):
    """Cut anywhere (0.999: the zip reader's seek fails with "Invalid argument"): one line with the fix."""
    path = tmp_path / "checkpoint.pt"
    data = (runs["nn"] / "checkpoint.pt").read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    with pytest.raises(ckpt.CheckpointError) as caught:
        ckpt.load_checkpoint(path)
    message = str(caught.value)
    assert message.startswith(f"{path} is corrupt or truncated (") and message.endswith(f"{FIX} (rm {path})")
    assert "\n" not in message


@pytest.mark.parametrize("data", [os.urandom(4096), b"", b"\x80\x02}q\x00."])
def test_random_bytes_are_not_a_checkpoint(tmp_path, data):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(data)
    with pytest.raises(ckpt.CheckpointError) as caught:
        ckpt.load_checkpoint(path)
    message = str(caught.value)
    assert message.startswith(f"{path} is {'empty' if not data else 'not a checkpoint'}"), message
    assert "could run code" not in message and "Unsupported operand" not in message and FIX in message


def test_a_truncated_checkpoint_is_one_line_in_evaluate_and_train(runs, tmp_path, monkeypatch, capfd):
    run_dir = copy_run(runs["nn"], tmp_path / "out" / "3x3-nn-16x16-seed4")
    data = (run_dir / "checkpoint.pt").read_bytes()
    (run_dir / "checkpoint.pt").write_bytes(data[: len(data) // 2])
    proc = run_in_process("qdrl_torchrl.evaluate", f"run_dir={run_dir}", cwd=tmp_path, monkeypatch=monkeypatch,
                          capfd=capfd)
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert f"{run_dir / 'checkpoint.pt'} is corrupt or truncated" in line and FIX in line
    (run_dir / "summary.json").unlink()  # an interrupted run: train resumes from the checkpoint
    proc = run_in_process("qdrl_torchrl.train", "env=3x3", "+model=nn-16x16", f"out_dir={tmp_path / 'out'}", *TINY,
                          cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 2
    assert "is corrupt or truncated" in one_error_line(proc)


def test_disk_full_while_writing_a_checkpoint(tmp_path, monkeypatch):
    real_fsync = os.fsync

    def fsync(fd):
        name = Path(os.readlink(f"/proc/self/fd/{fd}")).name
        if name.startswith(".checkpoint.pt.") and name.endswith(".tmp"):  # its temporary file
            raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(ckpt.CheckpointError) as caught:
        run(compose_cfg("env=3x3", "+model=nn-16x16", f"out_dir={tmp_path}", *TINY))
    run_dir = tmp_path / "3x3-nn-16x16-seed4"
    assert str(caught.value).startswith(f"no space left on {run_dir} while writing checkpoint.pt (nothing was "
                                        "written); free some space")  # there was no previous one to keep
    assert sorted(p.name for p in run_dir.iterdir() if p.name.endswith(".tmp")) == []
    assert not (run_dir / "summary.json").exists()


def test_numpy_states_round_trip_through_plain_tensors():
    import numpy as np

    state = np.random.RandomState(5).get_state()
    extra = (np.arange(6, dtype=np.float64).reshape(3, 2), np.array([True, False]))
    back = ckpt.from_plain(ckpt.to_plain({"numpy": state, "extra": extra}))
    assert back["numpy"][0] == "MT19937" and back["numpy"][1].dtype == np.uint32
    assert np.array_equal(back["numpy"][1], state[1]) and back["numpy"][2:] == state[2:]
    assert all(a.dtype == b.dtype and np.array_equal(a, b) for a, b in zip(back["extra"], extra))
