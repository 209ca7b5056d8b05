"""A circuit defined only in a YAML file trains through the real pipeline, names its run, and
``evaluate`` rebuilds exactly that circuit from the run's own config."""

from __future__ import annotations

import json
import shutil

import pytest
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR, ConfigError, load_run_config, to_config
from qdrl_torchrl.models.circuits import circuit_from_config
from qdrl_torchrl.plan import make_plan
from qdrl_torchrl.train import run

ANSATZ = """\
# a test ansatz: mixed encoding axes per qubit, an explicit entangler, no initial block
name: yaml_ansatz
n_qubits: 3
encoding: [yx, xz, zy]
features: cyclic
activation: identity
variational: zy
entangler: [[cnot, 0, 1], [cz, 1, 2], [swap, 0, 2]]
initial_block: false
"""
FIELDS = {"name": "yaml_ansatz", "n_qubits": 3, "encoding": ["yx", "xz", "zy"], "features": "cyclic",
          "activation": "identity", "variational": "zy",
          "entangler": [["cnot", 0, 1], ["cz", 1, 2], ["swap", 0, 2]], "initial_block": False}


@pytest.fixture(scope="module")
def conf_dir(tmp_path_factory):
    conf = tmp_path_factory.mktemp("conf") / "conf"
    shutil.copytree(CONF_DIR, conf)
    (conf / "circuit" / "yaml_ansatz.yaml").write_text(ANSATZ)
    return conf


def compose_in(conf, *overrides):
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.fixture(scope="module")
def trained(conf_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    cfg = compose_in(conf_dir, "arch=pqc", "circuit=yaml_ansatz", "layers=3", "env=3x3", "seed=5",
                     f"out_dir={out}", "max_iterations=40", "init_random_frames=64", "eval.every=20",
                     "progress=false")
    return out, run(cfg)


def test_yaml_ansatz_trains_and_names_its_run(trained):
    out, summary = trained
    (run_dir,) = list(out.iterdir())
    assert run_dir.name == "3x3-yaml_ansatz-L3-seed5"
    on_disk = json.loads((run_dir / "summary.json").read_text())
    assert (on_disk["arch"], on_disk["size"], on_disk["iterations"]) == ("yaml_ansatz", "L3", 40)
    spec = circuit_from_config(FIELDS, n_layers=3, n_features=3, n_actions=3)
    # theta (3, 3, 2) without the initial block, input_scale (3, 3, 2), output_scale (3,)
    assert on_disk["params"] == spec.n_parameters() == 18 + 18 + 3


def test_evaluate_rebuilds_the_trained_circuit(trained):
    from qdrl_torchrl import evaluate
    from qdrl_torchrl.training.environments import make_env
    from qdrl_torchrl.plan import make_plan
    from qdrl_torchrl.training.single import build_agent

    out, summary = trained
    run_dir = out / "3x3-yaml_ansatz-L3-seed5"
    cfg = load_run_config(run_dir / "config.yaml")
    env = make_env(cfg.env.kind, cfg.env.gym_id, max_episode_steps=cfg.env.max_episode_steps)
    net = build_agent(make_plan(cfg), env).actor.module[0].module
    env.close()
    assert net.spec == circuit_from_config(FIELDS, n_layers=3, n_features=3, n_actions=3)
    result = evaluate.main([f"run_dir={run_dir}"])
    # the 3x3 world is deterministic: the checkpoint's greedy return is the last evaluation's
    assert result["reward_mean"] == pytest.approx(summary["final_eval_reward"], abs=1e-9)


def test_pqc1_alias_and_generic_pqc_compose_to_the_same_network(conf_dir):
    alias = to_config(compose_in(conf_dir, "arch=pqc1", "layers=36"))
    generic = to_config(compose_in(conf_dir, "arch=pqc", "circuit=pqc1"))
    assert alias.circuit == generic.circuit and generic.circuit.name == "pqc1"  # arch=pqc1 is the circuit
    assert generic.layers == 36  # the paper's 3x3 size of the named circuit
    assert make_plan(alias).circuit == make_plan(generic).circuit


@pytest.mark.parametrize("overrides,message", [
    (["arch=pqc", "circuit.encoding=w"], "arch=pqc on env=3x3: encoding_axes"),
    (["arch=pqc", "circuit.entangler=star"], "entangler: expected one of"),
    (["arch=pqc", "circuit.features=diagonal"], "features: expected one of"),
    (["arch=pqc1", "circuit=hea"], "circuit=hea needs arch=pqc"),
])
def test_bad_circuit_configs_are_named(conf_dir, overrides, message):
    """Refused by the config check or, for what only the circuit's builder knows, by the plan
    (before a run dir exists)."""
    with pytest.raises(ConfigError, match=message):
        make_plan(to_config(compose_in(conf_dir, *overrides)))


def test_a_circuit_that_does_not_fit_the_world_writes_no_run_dir(conf_dir, tmp_path):
    """Qubit 5 on a 3-feature world (3 qubits): refused in one line before a run dir is made."""
    cfg = compose_in(conf_dir, "arch=pqc", "circuit.entangler=[[cz,0,5]]", "env=3x3", "seed=1",
                     f"out_dir={tmp_path}", "progress=false")
    with pytest.raises(ConfigError, match=r"arch=pqc on env=3x3: entangler: expected"):
        run(cfg)
    assert list(tmp_path.iterdir()) == []
