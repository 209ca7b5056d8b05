"""``env=gym env.gym_id=...`` trains any registered gymnasium env through the real pipeline."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR, ConfigError, to_config
from qdrl_torchrl.train import run


class Corridor(gym.Env):
    """Walk right along a corridor of 5 cells: +1 at the end, -0.1 per other step."""

    def __init__(self):  # no keyword arguments: any project-specific one would raise TypeError
        self.action_space = gym.spaces.Discrete(2)  # 0 left, 1 right
        self.observation_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)
        self.cell = 0

    def _obs(self):
        return np.array([self.cell / 4, 1.0], dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.cell = 0
        return self._obs(), {}

    def step(self, action):
        self.cell = min(4, max(0, self.cell + (1 if action == 1 else -1)))
        done = self.cell == 4
        return self._obs(), 1.0 if done else -0.1, done, False, {}


class Continuous(Corridor):
    def __init__(self):
        super().__init__()
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)


for env_id, entry in (("test_own_env/Corridor-v0", Corridor), ("test_own_env/Continuous-v0", Continuous)):
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=entry)


def compose_cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=["env=gym", *overrides])


def test_own_env_trains_with_shapes_from_its_spaces(tmp_path):
    cfg = compose_cfg("env.gym_id=test_own_env/Corridor-v0", "env.max_episode_steps=30", "arch=nn",
                      "units=[8,8]", "seed=0", f"out_dir={tmp_path}", "max_iterations=60",
                      "init_random_frames=64", "eval.every=30", "eval.episodes=3", "progress=false")
    summary = run(cfg)
    assert summary["params"] == 2 * 8 + 8 + 8 * 8 + 8 + 8 * 2 + 2  # 2 features in, 2 actions out
    assert summary["iterations"] == 60 and summary["eval_mode"] == "batched"
    run_dir = tmp_path / "gym-nn-8x8-seed0"
    rewards = [float(ln.split(",")[1]) for ln in (run_dir / "scalars/train/episode_reward.csv").read_text().split()]
    assert rewards and all(-0.1 * 30 <= r <= 1.0 for r in rewards)
    assert json.loads((run_dir / "meta.json").read_text())["eval_mode"] == "batched"


def test_pqc_on_own_env_uses_one_qubit_per_feature(tmp_path):
    cfg = compose_cfg("env.gym_id=test_own_env/Corridor-v0", "arch=pqc1", "layers=2", "seed=0",
                      f"out_dir={tmp_path}", "max_iterations=5", "init_random_frames=64", "progress=false")
    assert run(cfg)["params"] == 3 * 2 * (2 + 1) + 2 * 2 + 2  # 2 qubits: theta, lambda, w


@pytest.mark.parametrize("gym_id,message", [
    ("test_own_env/Continuous-v0", r"expected Discrete\(n\)"),
    ("test_own_env/Nothing-v0", "does not make an env"),
])
def test_unusable_own_env_is_refused(gym_id, message):
    with pytest.raises(ConfigError, match=message):
        to_config(compose_cfg(f"env.gym_id={gym_id}", "arch=nn"))


def test_own_env_needs_an_id():
    with pytest.raises(ConfigError, match="gym_id"):
        to_config(compose_cfg("arch=nn"))
