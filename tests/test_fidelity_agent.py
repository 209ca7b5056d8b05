"""The released code's agent as options (qdrl_torchrl.fidelity): Keras's NN init, the released
evaluation, the preset, and the run names and analysis labels that keep them apart."""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from torchrl.modules import MLP as TorchRLMLP

from qdrl_torchrl.config import to_config
from qdrl_torchrl.fidelity import OPTIONS, PRESET_TOKEN, tokens
from qdrl_torchrl.models import make_qnet
from qdrl_torchrl.models.mlp import MLP
from qdrl_torchrl.resources import CONF_DIR


def test_keras_init_is_glorot_uniform_weights_and_zero_biases():
    torch.manual_seed(0)
    net = MLP(3, 3, (256, 128), init="keras")
    for layer, (fan_in, fan_out) in zip((net[0], net[2], net[4]), ((3, 256), (256, 128), (128, 3))):
        limit = math.sqrt(6.0 / (fan_in + fan_out))
        w = layer.weight.detach()
        assert w.abs().max() <= limit
        assert w.abs().max() > 0.9 * limit  # spread over the whole range, not a narrower one
        # variance of U(-a, a) is a^2 / 3 = 2 / (fan_in + fan_out)
        assert abs(w.var().item() / (2.0 / (fan_in + fan_out)) - 1.0) < 0.15
        assert torch.count_nonzero(layer.bias) == 0


def test_torch_init_is_unchanged_pytorch_linear():
    torch.manual_seed(7)
    ours = MLP(3, 3, (16, 8), init="torch")
    torch.manual_seed(7)
    reference = TorchRLMLP(in_features=3, out_features=3, num_cells=[16, 8], activation_class=torch.nn.ReLU)
    for a, b in zip(ours.parameters(), reference.parameters()):
        assert torch.equal(a, b)
    # PyTorch's bound for the first layer's biases: 1/sqrt(3), far from Keras's zeros
    assert ours[0].bias.abs().max() > 0.2


def test_init_values_are_checked():
    with pytest.raises(ValueError, match="init: expected one of torch, keras; got 'xavier'"):
        MLP(3, 3, (8, 8), init="xavier")
    module, n = make_qnet("nn", 3, 3, units=[8, 8], init="keras")
    assert n == 131 and torch.count_nonzero(module.net[0].bias) == 0
    with pytest.raises(ValueError, match="init: expected one of torch, keras"):
        make_qnet("pqc1", 3, 3, layers=2, init="glorot")


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def test_the_preset_turns_on_every_released_option_and_names_the_run():
    from qdrl_torchrl.plan import make_plan

    cfg = to_config(compose_cfg("+fidelity=released", "env=5x5", "arch=nn", "units=[256,128]", "seed=0"))
    assert (cfg.arch.init, cfg.env.robot, cfg.env.cylinders, cfg.env.reset, cfg.eval.mode, cfg.algo.boundary) == \
        tuple(OPTIONS[k][1] for k in ("arch.init", "env.robot", "env.cylinders", "env.reset", "eval.mode",
                                      "algo.boundary"))
    plan = make_plan(cfg)
    assert plan.size == f"256x128-{PRESET_TOKEN}" and plan.eval_mode == "released"
    default = make_plan(to_config(compose_cfg("env=5x5", "arch=nn", "units=[256,128]", "seed=0")))
    assert default.size == "256x128" and default.eval_mode == "single-deterministic"


@pytest.mark.parametrize("overrides, expected", [
    (["arch.init=keras"], ("keras",)),
    (["env.robot=released"], ("robot-released",)),
    (["env.physics=released"], ("physics-released",)),
    (["env.robot=released", "env.physics=fast"], ("robot-released", "physics-fast")),
    (["env.reset=released"], ("reset-released",)),
    (["env.cylinders=sphere"], ("sphere",)),
    (["algo.boundary=released"], ("boundary",)),
])
def test_each_released_option_alone_has_a_token_of_its_own(overrides, expected):
    import dataclasses

    cfg = to_config(compose_cfg("env=5x5", "arch=nn", "seed=0", *overrides))
    assert tokens(dataclasses.asdict(cfg)) == expected


def test_released_resets_evaluate_on_fresh_copies_not_one_episode():
    from qdrl_torchrl.plan import make_plan

    plan = make_plan(to_config(compose_cfg("env=3x3", "arch=nn", "seed=0", "env.reset=released")))
    assert plan.eval_mode == "batched"


class CountingEnv:
    """An env whose episodes last 3 steps; records its resets (seeded or not)."""

    def __init__(self):
        import gymnasium as gym
        import numpy as np

        self.observation_space = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
        self.resets: list = []
        self.t = 0

    def reset(self, seed=None, options=None):
        import numpy as np

        self.resets.append(seed)
        self.t = 0
        return np.zeros(3, dtype=np.float32), {}

    def step(self, action):
        import numpy as np

        self.t += 1
        return np.zeros(3, dtype=np.float32), 1.0, self.t == 3, False, {"event": ""}


def test_the_released_evaluation_plays_its_episodes_in_turn_on_one_env_seeded_once():
    from tensordict import TensorDict

    from qdrl_torchrl.training.environments import EvalEnvs
    from qdrl_torchrl.training.evaluation import evaluate

    env = CountingEnv()
    envs = EvalEnvs([env], torch.device("cpu"))

    def actor(td: TensorDict) -> TensorDict:
        return TensorDict({"action": torch.zeros(td.batch_size[0], dtype=torch.long)}, batch_size=td.batch_size)

    first = evaluate(envs, actor, n_episodes=10, max_steps=200, mode="released", seed=5)
    assert env.resets == [5] + [None] * 10
    assert first.reward_mean == 3.0 and first.length_mean == 3.0 and len(first.episode_rewards) == 10
    evaluate(envs, actor, n_episodes=10, max_steps=200, mode="released", seed=6)
    assert env.resets[11:] == [None] * 10  # no second seeding: the env persists
    with pytest.raises(ValueError, match="plays 1 env"):
        evaluate(EvalEnvs([CountingEnv(), CountingEnv()], torch.device("cpu")), actor, n_episodes=10,
                 max_steps=200, mode="released", seed=5)


BASE = {"arch": {"name": "nn"}, "units": [256, 128], "env": {"name": "5x5", "kind": "turtlebot",
        "solved_threshold": 10.0}, "seed": 0, "max_iterations": 50000}
RELEASED = {**BASE, "env": {**BASE["env"], "kind": "released"},
            "reference": {"code": "released", "switches": {"init": "keras"}, "switched": {}}}


def write_run(root, name: str, config: dict, seed: int = 0, steps: int = 100):
    """A complete run dir as the training code (or reference/run_released.py) writes it."""
    import json

    import yaml

    run = root / name
    (run / "scalars" / "eval").mkdir(parents=True)
    (run / "scalars" / "eval" / "reward_mean.csv").write_text(f"0,-2.0\n{steps},10.5\n")
    (run / "config.yaml").write_text(yaml.safe_dump({**config, "seed": seed}))
    (run / "summary.json").write_text(json.dumps({
        "arch": "nn", "env": "5x5", "seed": seed, "units": [256, 128], "solved": True, "steps_to_solve": steps,
        "iterations": steps, "max_iterations": 50000, "best_eval_reward": 10.5, "complete": True}))
    return run


def test_the_analysis_labels_released_options_and_the_released_code_apart(tmp_path):
    from qdrl_torchrl.analysis.loading import load_run_record

    def label(name: str, config: dict) -> str:
        return load_run_record(write_run(tmp_path, name, config))[0]["size_label"]

    assert label("5x5-nn-256x128-seed0", BASE) == "(256;128)"
    assert label("5x5-nn-256x128-keras-seed0", {**BASE, "arch": {"name": "nn", "init": "keras"}}) == "(256;128) keras"
    assert label("5x5-nn-256x128-released-seed0", RELEASED) == "(256;128) released"
    switched = {**RELEASED, "reference": {"code": "released", "switches": {"init": "torch"}, "switched": {"init": "torch"}}}
    assert label("5x5-nn-256x128-released-init-torch-seed0", switched) == "(256;128) released init=torch"


def test_report_tables_the_released_code_alone_and_beside_ours(tmp_path):
    from qdrl_torchrl.analysis.report import build_report

    switched = {**RELEASED, "reference": {"code": "released", "switches": {"init": "torch"}, "switched": {"init": "torch"}}}
    for seed in range(3):
        write_run(tmp_path / "released", f"5x5-nn-256x128-released-seed{seed}", RELEASED, seed, 20000 + 100 * seed)
        write_run(tmp_path / "released", f"5x5-nn-256x128-released-init-torch-seed{seed}", switched, seed, 12000)
    build_report([tmp_path / "released"], tmp_path / "alone")  # two ways, neither the default one
    alone = (tmp_path / "alone" / "report.md").read_text()
    assert "(256;128) released" in alone and "(256;128) released init=torch" in alone
    for seed in range(3):
        write_run(tmp_path / "ours", f"5x5-nn-256x128-seed{seed}", BASE, seed, 10000 + 100 * seed)
    build_report([tmp_path / "released", tmp_path / "ours"], tmp_path / "both")
    both = (tmp_path / "both" / "report.md").read_text()
    assert "(256;128) released" in both and "20,100" in both and "10,100" in both


def test_the_released_loss_counts_masked_boundary_pairs_in_its_mean():
    from qdrl_torchrl.training.components import masked_mean

    per_sample = torch.tensor([[1.0, 2.0, 3.0, 4.0], [2.0, 2.0, 2.0, float("nan")]])
    valid = torch.tensor([[True, False, True, True], [True, True, True, False]])
    # (1 + 3 + 4) / 4, not the valid mean 8 / 3; a masked NaN never leaks into the loss
    assert masked_mean(per_sample, valid).tolist() == [2.0, 1.5]


def _stored(run_dir):
    """The ``valid`` and ``("next", "done")`` flags of the entries a run's last checkpoint's replay
    buffer holds, in storage order (a single run's TorchRL buffer, or a lockstep member's)."""
    from qdrl_torchrl.training.checkpoint import load_checkpoint

    buffer = load_checkpoint(run_dir / "checkpoint.pt")["buffer"]
    if "member_axis" in buffer:
        part = buffer["member_axis"]
        n, store = part["length"], part["store"]
        return store["valid"].reshape(-1)[:n], store["next"]["done"].reshape(-1)[:n]
    n, store = buffer["_storage"]["_len"], buffer["_storage"]["_storage"]
    return store["valid"].reshape(-1)[:n], store["next.done"].reshape(-1)[:n]


@pytest.mark.parametrize("lockstep", [1, 2])
def test_with_released_boundaries_every_episode_end_is_followed_by_a_masked_pair(tmp_path, lockstep):
    from support import REPO, run_module

    out = run_module("qdrl_torchrl.train", "env=3x3", "arch=nn", "units=[16,16]", "algo.boundary=released",
                     "seed=0", f"lockstep={lockstep}", "max_iterations=200", "init_random_frames=300",
                     "eval.every=100", "progress=false", f"out_dir={tmp_path}", cwd=REPO, timeout=600)
    assert out.returncode == 0, out.stderr
    run = tmp_path / "3x3-nn-16x16-boundary-seed0"
    valid, done = _stored(run)
    ends = torch.nonzero(done & valid).flatten()
    assert len(ends) > 10  # random episodes in 3x3 last about 18 actions
    # in storage order (no wrap in 500 steps): each episode's end is followed by its boundary entry
    assert ends.max() + 1 < len(valid) and (~valid[ends + 1]).all()
    assert int((~valid).sum()) == len(ends)


def test_released_boundaries_need_the_uniform_buffer(tmp_path):
    from support import REPO, run_module

    out = run_module("qdrl_torchrl.train", "env=3x3", "arch=nn", "algo.boundary=released", "buffer.kind=prioritized",
                     f"out_dir={tmp_path}", cwd=REPO, timeout=120)
    assert out.returncode != 0
    [line] = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert "algo.boundary=released needs buffer.kind=uniform" in line
