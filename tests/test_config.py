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
    (["arch=pqc1", "layers=0"], "layers=0 is not allowed; expected an int in 1..200; got 0"),
    (["arch=pqc3", "layers=500"], "layers=500 is not allowed; expected an int in 1..200"),
    (["arch=nn", "units=[16]"], "units=[16] is not allowed; expected a list of 2 positive ints"),
    (["arch=nn", "units=[16,-2]"], "expected a list of 2 positive ints"),
    (["arch=pqc1", "units=[16,16]"], "units=[16, 16] is for arch=nn"),
    (["arch=pqc1", "circuit=hea"], "circuit=hea needs arch=pqc: arch=pqc1 is short for arch=pqc circuit=pqc1"),
    (["algo.loss=mse"], "algo.loss='mse' is not allowed; expected one of huber, l2"),
    (["arch.readout=both"], "arch.readout: expected single or pairs or per action a non-empty list of qubit numbers"),
    (["arch.readout=[[0,1],[]]"], "arch.readout: expected single or pairs or per action a non-empty list of qubit "
                                  "numbers, e.g. [[0,1],[2],[1,2]]; got [[0, 1], []]"),
    (["torch_threads=0"], "torch_threads=0 is not allowed; expected auto or a positive integer"),
    # every hyper-parameter range, before any run dir exists
    (["algo.lr.nn=-1"], "algo.lr.nn=-1.0 is not allowed; expected a finite number > 0"),
    (["algo.lr.nn=nan"], "algo.lr.nn=nan is not allowed; expected a finite number > 0"),
    (["algo.lr.theta=0"], "algo.lr.theta=0.0 is not allowed"),
    (["algo.lr.output_scale=inf"], "algo.lr.output_scale=inf is not allowed"),
    (["algo.gamma=nan"], "algo.gamma=nan is not allowed; expected a number in (0, 1]"),
    (["algo.gamma=2"], "algo.gamma=2.0 is not allowed; expected a number in (0, 1]"),
    (["algo.gamma=0"], "algo.gamma=0.0 is not allowed"),
    (["algo.eps.start=-1"], "algo.eps.start=-1.0 is not allowed; expected a number in [0, 1]"),
    (["algo.eps.factor=1.5", "algo.eps.min=2"], "algo.eps.min=2.0 is not allowed; expected a number in [0, 1]"),
    (["algo.eps.factor=1.5"], "algo.eps.factor=1.5 is not allowed; expected a number in (0, 1]"),
    (["algo.eps.factor=0"], "algo.eps.factor=0.0 is not allowed"),
    (["algo.eps.min=0.5", "algo.eps.start=0.2"], "algo.eps.min=0.5 is not allowed; expected at most algo.eps.start=0.2"),
    (["algo.buffer_size=10"], "algo.buffer_size=10 is not allowed; expected at least algo.batch_size=64"),
    (["algo.batch_size=0"], "algo.batch_size=0 is not allowed"),
    # env.name names the run directory: a safe character set, nothing outside out_dir
    (["env.name=../../escaped"], "env.name='../../escaped' is not allowed; expected letters, digits"),
    (["env.name=a/b"], "env.name='a/b' is not allowed"),
    (["env.name=x..y"], "env.name='x..y' is not allowed"),
    (["eval.every=0"], "eval.every=0 is not allowed; expected a positive integer"),
    (["init_random_frames=10"], "init_random_frames=10 is not allowed; expected an integer >= the batch"),
    (["seed=-1"], "seed=-1 is not allowed"),
    (["arch.backend=qiskit"], "arch.backend='qiskit' is not allowed"),
    (["max_iterations=0"], "max_iterations=0 is not allowed"),
])
def test_bad_values_are_named(overrides, message):
    import re

    with pytest.raises(ConfigError, match=re.escape(message)):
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
    from qdrl_torchrl.config import sweep_probes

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


def test_a_new_circuit_and_a_new_world_are_one_file_each(tmp_path):
    """A new Q-network is one circuit file (a name no file had), a new world one env file (an env
    kind of its own: a gymnasium id with 6 features, not a variant of a world we have); both
    compose with everything else and plan (the circuit built on the world's sizes)."""
    from qdrl_torchrl.plan import make_plan

    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    assert not (conf / "circuit" / "ring_yz.yaml").exists() and not (conf / "env" / "acrobot.yaml").exists()
    (conf / "circuit" / "ring_yz.yaml").write_text(
        "name: ring_yz\nencoding: yz\nvariational: yz\nentangler: ring\nentangler_gate: cnot\n")
    (conf / "env" / "acrobot.yaml").write_text(
        "name: acrobot\nkind: gym\ngym_id: Acrobot-v1\nmax_episode_steps: 500\nsolved_threshold: null\n")
    for env in [*ENVS, "acrobot"]:
        for arch in [["arch=nn"], ["arch=pqc1"], ["arch=pqc3"], ["arch=pqc", "circuit=ring_yz"]]:
            assert compose_from(conf, f"env={env}", *arch).env.name == env
    new = compose_from(conf, "env=acrobot", "arch=pqc", "circuit=ring_yz")
    assert (new.env.max_episode_steps, new.layers, new.max_iterations) == (500, 12, 50_000)
    plan = make_plan(new)
    assert (plan.arch, plan.size, plan.n_features, plan.n_actions) == ("ring_yz", "L12", 6, 3)
    assert (plan.circuit.n_qubits, plan.circuit.encoding_axes[0]) == (6, "yz")
    assert new.algo == compose_from(conf, "env=3x3", "arch=nn").algo  # no paper file: the defaults


def _leaves(node, prefix=""):
    for key, value in node.items():
        if isinstance(value, dict):
            yield from _leaves(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def _yaml_defaults() -> dict:
    """The values conf/config.yaml and conf/algo/dqn.yaml state (no defaults list, no hydra)."""
    main = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "config.yaml"))
    main.pop("defaults"), main.pop("hydra")
    return {**main, "algo": OmegaConf.to_container(OmegaConf.load(CONF_DIR / "algo" / "dqn.yaml"))}


@pytest.mark.parametrize("world", group_options("paper"))
def test_paper_files_state_only_what_differs(world):
    """Each paper value is written once: a paper file never restates a default it inherits."""
    paper = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "paper" / f"{world}.yaml"))
    defaults = OmegaConf.to_container(OmegaConf.merge(OmegaConf.structured(Config), _yaml_defaults()))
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


def test_each_default_is_written_once():
    """A value conf/config.yaml, conf/algo/ or conf/arch/ states is MISSING in the dataclasses, and
    a dataclass default is stated in none of those files."""
    schema = dict(_leaves(OmegaConf.to_container(OmegaConf.structured(Config))))
    written = dict(_leaves(_yaml_defaults()))
    twice = sorted(k for k in written if schema.get(k, "???") != "???")
    assert not twice, f"written in the YAML and in the dataclass: {twice}"
    for name in group_options("arch"):  # an arch file sets its own values (its size), not the defaults
        arch = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "arch" / f"{name}.yaml"))
        arch.pop("defaults", None)
        same = sorted(k for k, v in _leaves(arch) if k in schema and schema[k] == v)
        assert not same, f"arch/{name}.yaml restates the dataclass defaults of {same}"
        written.update(_leaves(arch))
    unset = sorted(k for k, v in schema.items() if v == "???" and k not in written
                   and not k.startswith(("env.", "arch.name")))
    assert not unset, f"MISSING in the dataclass and in no YAML: {unset}"
    assert len([k for k, v in schema.items() if v == "???"]) >= 25  # the ones that were in both


def composed_configs() -> dict:
    """The composed, resolved config of every env x arch, env x circuit, model, sweep and the
    quickstart: what tests/data/composed_configs.json.gz holds for commit 7551a91 (the code before
    each default was written once and arch=pqc1 became arch=pqc circuit=pqc1)."""
    def cases():
        for env in group_options("env"):
            extra = ["env.gym_id=CartPole-v1"] if env == "gym" else []
            for arch in group_options("arch"):
                yield [f"env={env}", f"arch={arch}", *extra]
            for circuit in group_options("circuit"):
                yield [f"env={env}", "arch=pqc", f"circuit={circuit}", *extra]
        yield from ([f"+model={m}"] for m in group_options("model"))
        yield from ([f"+sweep={s}"] for s in group_options("sweep"))
        yield ["+experiment=quickstart"]

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return {" ".join(o): OmegaConf.to_container(compose("config", overrides=o), resolve=True) for o in cases()}


def test_every_composed_config_stays_as_it_was():
    """Removing the second copy of each default changed no composed config; the one change is
    arch=pqc1/pqc3's circuit section: null before, now the circuit of that name (the same fields
    as arch=pqc circuit=pqc1 on that world had). Keys added to the schema since are allowed."""
    import gzip
    import json

    before = json.loads(gzip.open(Path(__file__).parent / "data" / "composed_configs.json.gz", "rt").read())
    now = composed_configs()
    assert set(before) <= set(now)
    for case, old in before.items():
        old = dict(old)
        if old["arch"]["name"] in ("pqc1", "pqc3") and old["circuit"] is None:
            env = case.split()[0] if case.startswith("env=") else "env=3x3"
            explicit = [k for k in before if k.startswith(f"{env} arch=pqc circuit={old['arch']['name']}")]
            old["circuit"] = before[explicit[0]]["circuit"]
        new_leaves = dict(_leaves(now[case]))
        for key, value in _leaves(old):
            assert new_leaves.get(key, "<absent>") == value, (case, key)


def test_arch_pqc1_is_arch_pqc_circuit_pqc1_for_every_override():
    """arch=pqc1 composes to the config of arch=pqc circuit=pqc1 but for arch.name (which keeps
    run names, labels and summaries pqc1), and circuit overrides work the same on a 4-feature
    world; the plans are the same network."""
    from qdrl_torchrl.plan import make_plan

    world = ["env=gym", "env.gym_id=CartPole-v1"]
    for extra in ([], ["circuit.n_qubits=4"], ["circuit.n_qubits=6", "layers=3"], ["arch.readout=pairs"]):
        alias = OmegaConf.to_container(make_cfg(*world, "arch=pqc1", *extra), resolve=True)
        explicit = OmegaConf.to_container(make_cfg(*world, "arch=pqc", "circuit=pqc1", *extra), resolve=True)
        assert alias.pop("arch")["name"] == "pqc1" and explicit.pop("arch")["name"] == "pqc"
        assert alias == explicit, extra
        a = make_plan(to_config(make_cfg(*world, "arch=pqc1", *extra)))
        b = make_plan(to_config(make_cfg(*world, "arch=pqc", "circuit=pqc1", *extra)))
        assert a.circuit == b.circuit and (a.arch, a.size) == (b.arch, b.size) == ("pqc1", f"L{alias['layers']}")
    assert make_plan(to_config(make_cfg(*world, "arch=pqc1", "circuit.n_qubits=4"))).circuit.n_qubits == 4


def test_a_kept_config_of_the_old_layout_is_the_same_network():
    """Logs kept from before (arch.name: pqc3 with circuit: null) load with the circuit of that name."""
    saved = CONF_DIR.parent / "docs" / "results" / "repro_3x3" / "3x3-pqc3-L24-seed0" / "config.yaml"
    if not saved.is_file():
        pytest.skip("docs/results is in the source checkout only")
    raw = OmegaConf.load(saved)
    assert raw.arch.name == "pqc3" and raw.circuit is None
    config = to_config(raw)
    assert dataclasses.asdict(config.circuit) == dataclasses.asdict(to_config(make_cfg("arch=pqc3")).circuit)


@pytest.mark.parametrize("name", ["c[a]", "../x", "a b"])
def test_a_quoted_unsafe_env_name_is_refused(name):
    with pytest.raises(ConfigError, match="env.name=.* is not allowed; expected letters, digits"):
        to_config(make_cfg(f'env.name="{name}"'))


def test_safe_env_names_keep_every_run_inside_out_dir(tmp_path):
    from qdrl_torchrl.rundir import run_name

    for name in ("3x3", "my_env.v2", "A-b", ".", "-x"):
        config = to_config(make_cfg(f"env.name={name}" if not name.startswith("-") else f"env.name='{name}'"))
        run = (tmp_path / "runs" / run_name(config.env.name, "nn", "8x8", 0)).resolve()
        assert run.parent == (tmp_path / "runs").resolve(), name


def test_readout_as_lists_of_qubit_products():
    from qdrl_torchrl.plan import make_plan

    config = to_config(make_cfg("arch=pqc1", "arch.readout=[[0,1],[2],[1,2]]"))
    assert config.arch.readout == [[0, 1], [2], [1, 2]]
    assert make_plan(config).circuit.readout == ((0, 1), (2,), (1, 2))
    with pytest.raises(ConfigError, match="readout: expected 3 qubit lists"):
        make_plan(to_config(make_cfg("arch=pqc1", "arch.readout=[[0,1],[2]]")))
    with pytest.raises(ConfigError, match=r"readout: expected qubits in \[0, 3\)"):
        make_plan(to_config(make_cfg("arch=pqc1", "arch.readout=[[0,1],[2],[3]]")))


@pytest.mark.parametrize("n_qubits", [0, -3])
def test_a_bad_n_qubits_is_refused_by_name(n_qubits):
    from qdrl_torchrl.plan import make_plan

    config = to_config(make_cfg("arch=pqc", f"circuit.n_qubits={n_qubits}"))
    with pytest.raises(ConfigError, match=f"n_qubits: expected an int >= 1; got {n_qubits}") as info:
        make_plan(config)
    assert "n_features" not in str(info.value)


def test_a_sweep_files_own_params_are_probed_with_the_command_lines(tmp_path):
    """``hydra.sweeper.params`` of a sweep file take part in the multirun check as Hydra's basic
    sweeper takes them: a command-line key replaces the file's, the other keys stay (the noise
    sweep's ``seed: 0`` is what its lockstep groups need), and a bad value in the file is refused
    with one line before anything launches."""
    from qdrl_torchrl.command_line import check_command_line
    from qdrl_torchrl.config import with_sweeper_params

    assert with_sweeper_params({"+model": "a,b", "seed": 0, "arch.noise": "1e-4,1e-3"},
                               ["+model=b", "out_dir=x"]) == ["+model=b", "seed=0", "arch.noise=1e-4,1e-3", "out_dir=x"]
    assert check_command_line(["-m", "+sweep=noise_3x3", "+model=pqc1-L36", "arch.noise=1e-3"]) is None
    sweeps = tmp_path / "sweep"
    sweeps.mkdir()
    (sweeps / "mine.yaml").write_text("# @package _global_\nlockstep: 5\nhydra:\n  sweeper:\n    params:\n"
                                      "      seed: 0\n      arch.noise: 1e-3,2.0\n")
    with pytest.raises(ConfigError, match=r"arch.noise: expected .*; got 2.0"):
        check_command_line(["-m", "--config-dir", str(tmp_path), "+sweep=mine", "arch=pqc1"])
    with pytest.raises(ConfigError, match=r"lockstep=5 needs seed=N"):
        check_command_line(["-m", "--config-dir", str(tmp_path), "+sweep=mine", "arch=pqc1", "seed=null"])
