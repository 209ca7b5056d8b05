"""Learning really happens: the paper's FrozenLake baseline solves within its budget.

FrozenLake-v1 (appendix of the paper): 5,000 random steps, then at most 2,000 iterations,
evaluated every 25; solved when the greedy return reaches the optimum 0.95 (6 moves). The paper
reports means of 510 (NN (128;64)) and 593 (PQC-1 L=15) iterations over 20 seeds.
"""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR
from qdrl_torchrl.train import run


@pytest.mark.slow
@pytest.mark.parametrize("model", ["nn-128x64", "pqc1-L15"])
def test_frozenlake_baseline_solves_within_the_papers_budget(tmp_path, model):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["env=frozenlake", f"+model={model}", "seed=0",
                                            f"out_dir={tmp_path}", "progress=false"])
    summary = run(cfg)
    assert summary["solved"], summary
    assert 0 < summary["steps_to_solve"] < 2000
    assert summary["best_eval_reward"] == pytest.approx(0.95, abs=1e-5)
    assert summary["best_eval_goals"] == 10
