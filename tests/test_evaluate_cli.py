"""`python -m qdrl_torchrl.evaluate` reloads a checkpoint and replays the greedy policy."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from support import run_in_process, run_module
from qdrl_torchrl.config import CONF_DIR
from qdrl_torchrl.train import run


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["env=3x3", "+model=pqc1-L12", "seed=4", f"out_dir={out}",
                                            "max_iterations=50", "init_random_frames=64", "eval.every=25",
                                            # short episodes: the animation renders one frame a step
                                            "env.max_episode_steps=60", "progress=false"])
    summary = run(cfg)
    return out / "3x3-pqc1-L12-seed4", summary


def test_evaluate_reproduces_the_final_evaluation(trained, tmp_path):
    run_dir, summary = trained
    png = tmp_path / "traj.png"
    proc = run_module("qdrl_torchrl.evaluate", f"run_dir={run_dir}", f"out={png}", cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    # the static world is deterministic, so the checkpoint's greedy return equals the last eval's
    assert f"greedy reward {summary['final_eval_reward']:.3f}" in proc.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((run_dir / "summary.json").read_text())["iterations"] == 50


def test_evaluate_writes_an_animation_of_the_greedy_episode(trained, tmp_path):
    from PIL import Image

    run_dir, summary = trained
    gif = tmp_path / "episode.gif"
    proc = run_module("qdrl_torchrl.evaluate", "--run-dir", str(run_dir), "--episodes", "1", f"out={gif}",
                      cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    actions = int(proc.stdout.split("animation of ")[1].split()[0])
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == actions + 1  # the reset, then one per action
        assert im.size == (480, 480)
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert first.std() > 0 and not np.array_equal(first, last)  # a picture, and the robot moved
    assert "pybullet build time" not in proc.stdout + proc.stderr


def test_analysis_plot_draws_the_runs_curve(trained, tmp_path):
    run_dir, _ = trained
    out = tmp_path / "curve.png"
    proc = run_module("qdrl_torchrl.analysis", "plot", str(run_dir), "--out", str(out), cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


@pytest.mark.parametrize("args,message", [
    ([], "the following arguments are required: --run-dir"),
    (["run_dir=/nonexistent"], "run_dir=/nonexistent holds no checkpoint.pt"),
    (["run_dir=.", "rundir=x"], "unrecognized arguments: rundir=x"),
    (["run_dir=.", "episodes=0"], "expected an integer >= 1; got 0"),
])
def test_evaluate_bad_input(tmp_path, monkeypatch, capfd, args, message):
    """In this process (``evaluate.main``); the real command line: the test below."""
    proc = run_in_process("qdrl_torchrl.evaluate", *args, cwd=tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 2 and message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_evaluate_bad_input_from_the_real_command_line_is_one_line(tmp_path):
    proc = run_module("qdrl_torchrl.evaluate", "run_dir=/nonexistent", cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and "run_dir=/nonexistent holds no checkpoint.pt" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_evaluate_bad_out_suffix(trained, tmp_path, monkeypatch, capfd):
    run_dir, _ = trained
    proc = run_in_process("qdrl_torchrl.evaluate", f"run_dir={run_dir}", "out=x.mp4", cwd=tmp_path,
                          monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 2 and "out=x.mp4: expected a file ending in .png or .gif" in proc.stderr


def evaluate_in_process(capsys, *args: str) -> tuple[int, list[str]]:
    """``python -m qdrl_torchrl.evaluate args`` in this process: (exit status, stderr lines)."""
    from qdrl_torchrl.evaluate import main

    capsys.readouterr()
    with pytest.raises(SystemExit) as stopped:
        main(list(args))
    return stopped.value.code, [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def copy_of(run_dir, tmp_path):
    import shutil

    return shutil.copytree(run_dir, tmp_path / run_dir.name)


def test_a_checkpoint_is_refused_in_another_world_by_name(trained, tmp_path, capsys):
    """config.yaml edited to the 5x5 world: the 3x3 weights fit its shapes, but the checkpoint
    records what it was trained on."""
    import yaml

    run_dir = copy_of(trained[0], tmp_path)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        five = compose("config", overrides=["env=5x5", "+model=pqc1-L12"])
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    cfg["env"] = dict(five.env)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg))
    status, err = evaluate_in_process(capsys, f"run_dir={run_dir}")
    assert status == 2 and len(err) == 1, err
    assert err[0].startswith(f"error: {run_dir / 'checkpoint.pt'} was trained on another run than this run "
                             "directory's config.yaml describes (env.name 3x3 (checkpoint) vs 5x5 (config.yaml)")
    assert "expected the config.yaml it was trained with" in err[0]


def test_a_corrupt_config_yaml_is_one_line(trained, tmp_path, capsys):
    run_dir = copy_of(trained[0], tmp_path)
    (run_dir / "config.yaml").write_text("seed: [4\narch: {name: pqc1\n")
    status, err = evaluate_in_process(capsys, f"run_dir={run_dir}")
    assert status == 2 and len(err) == 1 and err[0].startswith(f"error: {run_dir / 'config.yaml'} is not valid YAML")


@pytest.mark.parametrize("args,message", [
    (["seed=-1"], "argument --seed: expected an integer >= 0; got -1"),
    (["out=/nonexistent/folder/x.gif"], "out=/nonexistent/folder/x.gif: the folder /nonexistent/folder does not "
                                        "exist; expected a path in an existing folder"),
])
def test_bad_seed_and_out_folder_are_refused_before_scoring(trained, capsys, args, message):
    status, err = evaluate_in_process(capsys, f"run_dir={trained[0]}", *args)
    assert status == 2 and len(err) == 1 and message in err[0], err


def test_load_run_gives_the_trained_qnet_and_its_expectation_values(trained):
    """``qdrl_torchrl.load_run``: typed config, the trained TensorDictModule, its circuit spec, and
    expectation values equal to an independent PennyLane circuit with the same parameters."""
    pytest.importorskip("pennylane")
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule

    import qdrl_torchrl
    from qdrl_torchrl.models.circuits import CircuitSpec
    from qdrl_torchrl.models.pennylane_backend import to_pennylane_qnode
    from qdrl_torchrl.training.checkpoint import load_checkpoint

    run_dir, summary = trained
    run = qdrl_torchrl.load_run(run_dir)
    assert run.config.env.name == "3x3" and run.config.layers == 12 and run.summary.iterations == 50
    assert isinstance(run.qnet, TensorDictModule) and isinstance(run.circuit, CircuitSpec)
    assert run.qnet.in_keys == ["observation"] and run.qnet.out_keys == ["action_value"]
    saved = load_checkpoint(run_dir / "checkpoint.pt")["loss_module"]
    theta = next(v for k, v in saved.items() if k.endswith("module.theta") and not k.startswith("target"))
    assert torch.equal(run.network.theta.detach(), theta)  # the trained parameters, not a fresh init
    x = torch.rand(5, 3, generator=torch.Generator().manual_seed(0)) * 2 - 1
    expectations = run.expectations(x)
    qnode = to_pennylane_qnode(run.qnet)
    reference = torch.stack([torch.as_tensor(qnode(xi.double().numpy()), dtype=torch.float64).reshape(-1)
                             for xi in x])
    assert expectations.shape == (5, 3)
    assert torch.allclose(expectations.double(), reference, atol=1e-5)
    td = run.qnet(TensorDict({"observation": x}, batch_size=[5]))
    assert torch.allclose(td["action_value"], run.network.output_scale.detach() * expectations, atol=1e-6)


def test_evaluate_names_the_iteration_of_the_checkpoint_it_scores(trained, tmp_path, monkeypatch, capfd):
    run_dir, summary = trained
    proc = run_in_process("qdrl_torchrl.evaluate", f"run_dir={run_dir}", "episodes=1", cwd=tmp_path,
                          monkeypatch=monkeypatch, capfd=capfd)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"3x3-pqc1-L12-seed4: checkpoint of iteration {summary['iterations']}: greedy reward ")
    assert summary["iterations"] == 50


def test_predict_takes_a_numpy_or_tensor_observation_and_gives_the_greedy_actions(trained):
    import torch

    import qdrl_torchrl

    run_dir, summary = trained
    run = qdrl_torchrl.load_run(run_dir)
    assert run.iteration == summary["iterations"] == 50
    x = np.random.default_rng(0).uniform(-1, 1, size=(6, 3)).astype(np.float32)
    expected = run.q_values(torch.as_tensor(x)).argmax(dim=-1)
    actions = run.predict(x)
    assert isinstance(actions, np.ndarray) and actions.dtype == np.int64 and actions.shape == (6,)
    assert actions.tolist() == expected.tolist()
    one = run.predict(x[2])
    assert isinstance(one, np.ndarray) and one.shape == () and int(one) == int(expected[2])
    assert run.predict(x[2].tolist()) == one  # a plain list, as an env of another library may give
    t = run.predict(torch.as_tensor(x))
    assert isinstance(t, torch.Tensor) and torch.equal(t, expected)
    with pytest.raises(ValueError, match=r"expected an observation of shape \(3,\) or a batch \(B, 3\) for the 3x3 "
                                         r"world; got shape \(2, 5\)"):
        run.predict(np.zeros((2, 5)))


def test_a_shot_trained_run_gives_sampled_or_exact_expectations_as_asked(trained, tmp_path):
    """``load_run(...).expectations(obs, shots=...)``: the run's N-shot estimates by default, exact
    values with ``shots=None``, another N on request; a run without shots refuses an N."""
    import torch

    import qdrl_torchrl

    out = tmp_path / "runs"
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["env=3x3", "+model=pqc1-L12", "arch.shots=100", "seed=0", f"out_dir={out}",
                                            "max_iterations=20", "init_random_frames=64", "eval.every=20",
                                            "eval.episodes=1", "progress=false"])
    run(cfg)
    shot_run = qdrl_torchrl.load_run(out / "3x3-pqc1-L12-N100-seed0")
    assert shot_run.shots == 100
    x = torch.rand(4, 3, generator=torch.Generator().manual_seed(1)) * 2 - 1
    exact = shot_run.expectations(x, shots=None)
    assert torch.equal(exact, shot_run.expectations(x, shots=None))  # exact: the same on every call
    sampled = shot_run.expectations(x)
    assert torch.allclose(sampled * 100, (sampled * 100).round(), atol=1e-4)  # single readouts: k/100 per value
    assert (sampled - exact).abs().max() < 0.5 and not torch.equal(sampled, exact)
    assert shot_run.network.shots == 100  # left as the run had it
    assert torch.allclose(shot_run.expectations(x, shots=10_000_000), exact, atol=2e-3)
    with pytest.raises(ValueError, match=r"expected shots='run', None \(exact\) or an integer >= 1; got 0"):
        shot_run.expectations(x, shots=0)
    exact_run = qdrl_torchrl.load_run(trained[0])
    assert exact_run.shots is None
    assert torch.equal(exact_run.expectations(x, shots=None), exact_run.expectations(x))
    with pytest.raises(ValueError, match=r"shots=100: this run's circuit computes exact values only"):
        exact_run.expectations(x, shots=100)
