"""Every config group, model and sweep composes, and bad values are rejected with one line."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config_checks import CONF_DIR, ConfigError, check_config, check_overrides, group_options

ENVS = ["3x3", "4x4", "5x5", "dynamic", "frozenlake", "cartpole"]


def make_cfg(*overrides: str, hydra_cfg: bool = False):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides), return_hydra_config=hydra_cfg)


def test_groups_list_the_paper_grid():
    assert group_options("arch") == ["nn", "pqc1", "pqc3"]
    assert set(group_options("env")) == set(ENVS)
    models = group_options("model")
    assert len(models) == 30
    assert sum(m.startswith("nn-") for m in models) == 10
    assert sum(m.startswith("pqc1-") for m in models) == 10


@pytest.mark.parametrize("env,arch", list(itertools.product(ENVS, ["nn", "pqc1", "pqc3"])))
def test_every_env_and_arch_composes_and_checks(env, arch):
    cfg = make_cfg(f"env={env}", f"arch={arch}")
    check_config(cfg)
    assert cfg.env.name == env and cfg.arch.name == arch
    assert (cfg.layers is None) == (arch == "nn")
    assert (cfg.units is None) == (arch != "nn")


def test_dynamic_pqc3_picks_12_qubits_and_16_layers():
    cfg = make_cfg("env=dynamic", "arch=pqc3")
    assert (cfg.env.n_qubits, cfg.layers, cfg.max_iterations, cfg.env.eps.every) == (12, 16, 100_000, 500)
    assert cfg.env.solved_threshold is None


def test_paper_run_command_composes():
    cfg = make_cfg("arch=pqc1", "layers=36", "env=5x5")
    assert (cfg.layers, cfg.env.solved_threshold, cfg.env.gym_id) == (36, 10.0, "qdrl_torchrl/Turtlebot5x5-v0")


@pytest.mark.parametrize("model", group_options("model"))
def test_every_model_composes(model):
    cfg = make_cfg(f"+model={model}")
    check_config(cfg)
    assert cfg.arch.name == model.split("-")[0]


@pytest.mark.parametrize("sweep", group_options("sweep"))
def test_every_sweep_composes(sweep):
    cfg = make_cfg(f"+sweep={sweep}", hydra_cfg=True)
    params = cfg.hydra.sweeper.params
    assert "seed" in params
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")
    assert cfg.out_dir == f"runs/{sweep}"


def test_static_sweeps_enumerate_600_runs():
    cfg = make_cfg("+sweep=static_3x3", hydra_cfg=True)
    models = cfg.hydra.sweeper.params["+model"].split(",")
    assert len(models) == 30 and cfg.hydra.sweeper.params.seed == "range(0,20)"


def test_slurm_launcher_composes():
    cfg = make_cfg("+sweep=static_5x5", "hydra/launcher=slurm", hydra_cfg=True)
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher")
    assert cfg.hydra.launcher.cpus_per_task == 1


@pytest.mark.parametrize("overrides,message", [
    (["arch=nn", "layers=36"], "layers=36 is for the PQCs"),
    (["arch=pqc1", "layers=0"], "layers=0 is out of range"),
    (["arch=pqc3", "layers=500"], "layers=500 is out of range"),
    (["arch=nn", "units=[16]"], "units=[16] is not allowed; expected two positive integers"),
    (["arch=nn", "units=[16,-2]"], "expected two positive integers"),
    (["arch=pqc1", "units=[16,16]"], "units=[16, 16] is for arch=nn"),
    (["arch=pqc1", "env=dynamic", "env.n_qubits=3"], "does not fit arch=pqc1"),
    (["loss=mse"], "loss='mse' is not allowed"),
    (["seed=-1"], "seed=-1 is not allowed"),
    (["arch.backend=qiskit"], "arch.backend='qiskit' is not allowed"),
    (["max_iterations=0"], "max_iterations=0 is not allowed"),
])
def test_bad_values_are_named(overrides, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        check_config(make_cfg(*overrides))


@pytest.mark.parametrize("overrides,message", [
    (["arch=foo"], "unknown arch 'foo'; expected one of nn, pqc1, pqc3"),
    (["env=6x6"], "unknown env '6x6'; expected one of 3x3, 4x4, 5x5, cartpole, dynamic, frozenlake"),
    (["+model=nn-1x1"], "unknown model 'nn-1x1'"),
    (["layers=[1,"], "malformed override 'layers=\\[1,'"),
    (["arch=nn,bar"], "unknown arch 'bar'"),
])
def test_bad_overrides_are_named(overrides, message):
    with pytest.raises(ConfigError, match=message):
        check_overrides(overrides)


def test_good_overrides_pass():
    check_overrides(["arch=pqc1", "layers=36", "env=5x5", "hydra/launcher=slurm", "+sweep=smoke",
                     "arch=nn,pqc1", "seed=range(0,3)"])
