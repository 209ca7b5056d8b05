"""Every config group, model and sweep composes into the typed schema, the layout's rules hold,
and bad values are rejected with one line."""

from __future__ import annotations

import dataclasses
import itertools
import shutil
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from qdrl_torchrl.config import CONF_DIR, Config, ConfigError, EnvConfig, check_overrides, group_options, to_config

ENVS = ["3x3", "4x4", "5x5", "dynamic", "frozenlake", "cartpole"]


def make_cfg(*overrides: str, hydra_cfg: bool = False):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides), return_hydra_config=hydra_cfg)


def test_groups_list_the_paper_grid():
    assert group_options("arch") == ["nn", "pqc", "pqc1", "pqc3"]
    assert set(group_options("env")) == {*ENVS, "gym"}  # gym: your own env (test_train_own_env.py)
    assert set(group_options("paper")) <= set(ENVS)
    models = group_options("model")
    assert len(models) == 30
    assert sum(m.startswith("nn-") for m in models) == 10
    assert sum(m.startswith("pqc1-") for m in models) == 10


@pytest.mark.parametrize("env,arch", list(itertools.product(ENVS, ["nn", "pqc1", "pqc3"])))
def test_every_env_and_arch_composes_and_checks(env, arch):
    config = to_config(make_cfg(f"env={env}", f"arch={arch}"))
    assert isinstance(config, Config)
    assert config.env.name == env and config.arch.name == arch
    assert (config.layers is None) == (arch == "nn")
    assert (config.units is None) == (arch != "nn")


def test_dynamic_pqc3_gets_the_papers_16_layers_and_budget():
    cfg = make_cfg("env=dynamic", "arch=pqc3")
    assert (cfg.layers, cfg.max_iterations, cfg.algo.eps.every) == (16, 100_000, 500)
    assert cfg.env.solved_threshold is None


# The paper's per-world settings (Table hyper and the appendix), each stated once in conf/paper/.
PAPER = {
    "3x3": dict(pqc1=36, pqc3=24, nn=[256, 128], max_iterations=50_000, eps_every=250, threshold=10.5),
    "4x4": dict(pqc1=39, pqc3=26, nn=[256, 128], max_iterations=50_000, eps_every=250, threshold=11.0),
    "5x5": dict(pqc1=39, pqc3=26, nn=[256, 128], max_iterations=50_000, eps_every=250, threshold=10.0),
    "dynamic": dict(pqc1=24, pqc3=16, nn=[256, 128], max_iterations=100_000, eps_every=500, threshold=None),
    "frozenlake": dict(pqc1=15, pqc3=5, nn=[128, 64], max_iterations=2_000, eps_every=50, threshold=0.949),
    "cartpole": dict(pqc1=5, pqc3=5, nn=[256, 128], max_iterations=10_000, eps_every=100, threshold=475.0),
}


@pytest.mark.parametrize("env", ENVS)
def test_paper_settings_per_world(env):
    paper = PAPER[env]
    for arch in ("nn", "pqc1", "pqc3"):
        cfg = make_cfg(f"env={env}", f"arch={arch}")
        assert (cfg.units if arch == "nn" else cfg.layers) == paper[arch], arch
        assert cfg.max_iterations == paper["max_iterations"] and cfg.algo.eps.every == paper["eps_every"]
        assert cfg.env.solved_threshold == paper["threshold"]


def test_cartpole_reads_pairs_and_has_its_own_learning_rates():
    cfg = make_cfg("env=cartpole", "arch=pqc1")
    assert cfg.arch.readout == "pairs" and cfg.eval.episodes == 100 and cfg.algo.target_update_every == 10
    assert dict(cfg.algo.lr) == {"nn": 1e-2, "input_scale": 1e-3, "theta": 5e-3, "output_scale": 1e-1}
    assert make_cfg("env=3x3", "arch=pqc1").arch.readout == "single"


def test_paper_run_command_composes():
    cfg = make_cfg("arch=pqc1", "layers=36", "env=5x5")
    assert (cfg.layers, cfg.env.solved_threshold, cfg.env.gym_id) == (36, 10.0, "qdrl_torchrl/Turtlebot5x5-v0")


@pytest.mark.parametrize("model", group_options("model"))
def test_every_model_composes(model):
    config = to_config(make_cfg(f"+model={model}"))
    arch, size = model.split("-")
    assert config.arch.name == arch
    assert (size == f"L{config.layers}") if arch != "nn" else (size == "x".join(map(str, config.units)))


@pytest.mark.parametrize("sweep", group_options("sweep"))
def test_every_sweep_composes(sweep):
    cfg = make_cfg(f"+sweep={sweep}", hydra_cfg=True)
    params = cfg.hydra.sweeper.params
    assert "seed" in params
    assert cfg.hydra.launcher._target_.endswith("JoblibLauncher")
    assert cfg.out_dir == f"runs/{sweep}"


@pytest.mark.parametrize("world", ["3x3", "4x4", "5x5"])
def test_static_sweeps_enumerate_600_runs_of_the_one_grid(world):
    cfg = make_cfg(f"+sweep=static_{world}", hydra_cfg=True)
    models = cfg.hydra.sweeper.params["+model"].split(",")
    assert sorted(models) == group_options("model") and cfg.hydra.sweeper.params.seed == "range(0,20)"
    assert cfg.env.name == world
    text = (CONF_DIR / "sweep" / f"static_{world}.yaml").read_text()
    assert "nn-8x8" not in text  # the grid is referenced (conf/grid/paper.yaml), not pasted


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
    (["algo.loss=mse"], "algo.loss='mse' is not allowed; expected one of huber, l2"),
    (["arch.readout=both"], "arch.readout='both' is not allowed; expected one of single, pairs"),
    (["eval.every=0"], "eval.every=0 is not allowed; expected a positive integer"),
    (["init_random_frames=10"], "init_random_frames=10 is not allowed; expected an integer >= the batch"),
    (["seed=-1"], "seed=-1 is not allowed"),
    (["arch.backend=qiskit"], "arch.backend='qiskit' is not allowed"),
    (["max_iterations=0"], "max_iterations=0 is not allowed"),
])
def test_bad_values_are_named(overrides, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        to_config(make_cfg(*overrides))


@pytest.mark.parametrize("overrides,message", [
    (["arch=foo"], "unknown arch 'foo'; expected one of nn, pqc, pqc1, pqc3"),
    (["env=6x6"], "unknown env '6x6'; expected one of 3x3, 4x4, 5x5, cartpole, dynamic, frozenlake"),
    (["+model=nn-1x1"], "unknown model 'nn-1x1'"),
    (["layers=[1,"], "malformed override 'layers=\\[1,'"),
    (["arch=nn,bar"], "unknown arch 'bar'"),
    (["lyers=36"], "unknown key 'lyers'; did you mean 'layers'?"),
    (["+lyers=36"], "unknown key 'lyers'; did you mean 'layers'?"),
    (["algo.eps.evry=3"], "unknown key 'algo.eps.evry'; did you mean 'algo.eps.every'?"),
    (["+layers=3"], "adds a key the config already has; expected layers=3"),
    (["env=5x6"], "unknown env '5x6' \\(did you mean '5x5'\\?\\)"),
])
def test_bad_overrides_are_named(overrides, message):
    with pytest.raises(ConfigError, match=message):
        check_overrides(overrides)


def test_good_overrides_pass():
    check_overrides(["arch=pqc1", "layers=36", "env=5x5", "hydra/launcher=slurm", "+sweep=smoke",
                     "arch=nn,pqc1", "seed=range(0,3)", "algo.eps.every=500", "paper_sizes.pqc1=3",
                     "hydra.launcher.n_jobs=2", "+model=pqc1-L36", "env=glob(3*)"])


def test_a_multirun_is_probed_once_per_value_not_per_combination():
    from qdrl_torchrl.train import sweep_probes

    assert sweep_probes(["a=1,2", "+b=x,y,x", "c=3", "d=range(0,2)"]) == [
        ["a=1", "+b=x", "c=3", "d=0"],
        ["a=2", "+b=x", "c=3", "d=0"],
        ["a=1", "+b=y", "c=3", "d=0"],
        ["a=1", "+b=x", "c=3", "d=1"],
    ]
    assert sweep_probes(["env=glob(3*)", "seed=1"]) == [["seed=1"]]  # glob() is Hydra's to match


def test_unknown_key_in_a_saved_config_is_refused():
    cfg = make_cfg()
    cfg_dict = OmegaConf.to_container(cfg)
    cfg_dict["algo"]["gama"] = 0.9
    with pytest.raises(ConfigError, match="unknown key 'algo.gama'; did you mean 'algo.gamma'"):
        to_config(OmegaConf.create(cfg_dict))


def compose_from(conf_dir: Path, *overrides: str):
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
        return to_config(compose("config", overrides=list(overrides)))


def test_a_new_arch_and_a_new_world_are_one_file_each(tmp_path):
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    (conf / "arch" / "pqc3_exact.yaml").write_text(
        "# @package _global_\narch:\n  name: pqc3\n  backend: pennylane\n"
        "layers: ${oc.select:paper_sizes.pqc3,8}\nunits: null\n")
    (conf / "env" / "cartpole_long.yaml").write_text(
        "name: cartpole_long\nkind: cartpole\ngym_id: CartPole-v1\nmax_episode_steps: 1000\n"
        "solved_threshold: 950.0\n")
    for env in [*ENVS, "cartpole_long"]:
        for arch in ["nn", "pqc1", "pqc3", "pqc3_exact"]:
            config = compose_from(conf, f"env={env}", f"arch={arch}")
            assert config.env.name == env
    new_arch = compose_from(conf, "env=5x5", "arch=pqc3_exact")
    assert (new_arch.arch.backend, new_arch.layers) == ("pennylane", 26)  # the paper's 5x5 PQC-3 size
    new_world = compose_from(conf, "env=cartpole_long", "arch=pqc1")
    assert (new_world.env.max_episode_steps, new_world.layers, new_world.max_iterations) == (1000, 12, 50_000)
    assert new_world.algo == Config().algo  # no paper file: the algorithm's defaults


def _leaves(node, prefix=""):
    for key, value in node.items():
        if isinstance(value, dict):
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


@pytest.mark.parametrize("world", group_options("paper"))
def test_paper_files_state_only_what_differs(world):
    """Each paper value is written once: a paper file never restates a default it inherits."""
    paper = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "paper" / f"{world}.yaml"))
    defaults = OmegaConf.to_container(OmegaConf.merge(
        OmegaConf.structured(Config), {"algo": OmegaConf.load(CONF_DIR / "algo" / "dqn.yaml")}))
    defaults_flat = dict(_leaves(defaults))
    for key, value in _leaves(paper):
        assert not key.startswith("env."), f"{key}: world facts live in conf/env/{world}.yaml"
        if not key.startswith("paper_sizes."):
            assert key in defaults_flat and defaults_flat[key] != value, f"{world}: {key}={value} restated"


def test_env_files_hold_only_the_world():
    world_keys = {f.name for f in dataclasses.fields(EnvConfig)}
    for name in group_options("env"):
        keys = set(OmegaConf.load(CONF_DIR / "env" / f"{name}.yaml"))
        assert keys <= world_keys, (name, keys - world_keys)
