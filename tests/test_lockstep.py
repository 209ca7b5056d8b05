"""Seeds in lockstep: a group member is the single run of its seed.

Member ``k`` of a group draws from the same random streams as its single run (initial parameters,
warm-up actions, exploration, replay indices, evaluation resets), so the two differ only by the
rounding of batched kernels: the tests compare initial parameters and warm-up transitions
exactly, replay indices exactly, Q-values after 200 updates to 1e-5, and the CSV scalars (outside
``time/*``; the mean loss to float32 rounding). A group stopped mid-run and rerun gives the CSVs
of a group that was not stopped.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR, to_config
from qdrl_torchrl.plan import make_plan

# 200 updates after a 64-step warm-up; evaluations at 0, 100, 200
TINY = ["env=3x3", "max_iterations=200", "init_random_frames=64", "eval.every=100", "checkpoint_every=100",
        "progress=false"]
MODELS = {"nn": ["arch=nn", "units=[16,16]"], "pqc1": ["arch=pqc1", "layers=3"],
          "noisy": ["arch=pqc1", "layers=3", "arch.noise=0.01"]}  # depolarizing after every gate


def _cfg(*overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def _train(out_dir: Path, *overrides) -> None:
    from qdrl_torchrl.train import run

    run(_cfg(*TINY, *overrides, f"out_dir={out_dir}"))


def _scalars(run_dir: Path) -> dict[str, list[str]]:
    return {p.relative_to(run_dir / "scalars").as_posix(): p.read_text().splitlines()
            for p in sorted((run_dir / "scalars").rglob("*.csv")) if not p.relative_to(run_dir / "scalars")
            .as_posix().startswith("time/")}


def _assert_same_scalars(a: Path, b: Path) -> None:
    want, got = _scalars(a), _scalars(b)
    assert sorted(got) == sorted(want)
    # (a member solved at its first evaluation takes no step: no loss at all)
    want_loss, got_loss = want.pop("train/loss.csv", []), got.pop("train/loss.csv", [])
    assert [ln.split(",")[0] for ln in got_loss] == [ln.split(",")[0] for ln in want_loss]
    assert [float(ln.split(",")[1]) for ln in got_loss] == pytest.approx(
        [float(ln.split(",")[1]) for ln in want_loss], rel=1e-5)
    assert got == want


@pytest.fixture(scope="module", params=sorted(MODELS))
def group_and_single(request, tmp_path_factory):
    """A group of seeds 3 and 4, and the single run of seed 4, of one tiny config."""
    out = tmp_path_factory.mktemp(f"lockstep-{request.param}")
    model = MODELS[request.param]
    _train(out / "group", *model, "seed=3", "lockstep=2")
    _train(out / "single", *model, "seed=4")
    [member] = (out / "group").glob("*-seed4")
    [single] = (out / "single").glob("*-seed4")
    return request.param, out / "group", member, single


def test_a_member_writes_the_csvs_of_its_single_run(group_and_single):
    _, _, member, single = group_and_single
    _assert_same_scalars(single, member)


def test_a_member_has_the_q_values_of_its_single_run_after_200_updates(group_and_single):
    from qdrl_torchrl import load_run

    _, _, member, single = group_and_single
    a, b = load_run(member), load_run(single)
    obs = torch.tensor([[0.5, 0.2, -0.1], [1.0, 0.0, 0.3], [0.0, 1.5, -1.0]])
    qa, qb = a.q_values(obs), b.q_values(obs)
    assert qa.shape == (3, 3)
    assert torch.allclose(qa, qb, atol=1e-5)
    assert json.loads((member / "summary.json").read_text())["iterations"] == 200


def test_members_write_standard_run_dirs_the_analysis_and_evaluate_read(group_and_single):
    from qdrl_torchrl import evaluate
    from qdrl_torchrl.analysis import load_sweep

    _, group, member, _ = group_and_single
    data = load_sweep(group)
    assert data.n_skipped == 0, data.skipped
    assert sorted(data.runs["seed"]) == [3, 4]
    meta = json.loads((member / "meta.json").read_text())
    assert meta["lockstep"]["seeds"] == [3, 4]
    summary = json.loads((member / "summary.json").read_text())
    result = evaluate.main([f"run_dir={member}"])
    # the 3x3 world is deterministic: the checkpoint's greedy return is the last evaluation's
    assert result["reward_mean"] == pytest.approx(summary["final_eval_reward"], abs=1e-6)


def _plans(seeds, tmp_path, *model):
    config = to_config(_cfg(*TINY, *model, f"seed={seeds[0]}", f"out_dir={tmp_path}"))
    plan = make_plan(config)
    return [plan.with_run(tmp_path / f"s{s}", s) for s in seeds]


@pytest.mark.parametrize("model", sorted(MODELS))
def test_a_member_starts_from_its_single_runs_parameters_warm_up_and_replay_draws(tmp_path, model):
    import dataclasses

    from qdrl_torchrl.training.components import make_collector, make_replay_buffer
    from qdrl_torchrl.training.environments import make_env
    from qdrl_torchrl.training.lockstep import Group
    from qdrl_torchrl.training.single import build_agent, seed_everything

    plans = _plans([5, 6, 7], tmp_path, *MODELS[model])
    group = Group(plans)
    group.env.seed_members([p.seed for p in plans])
    collector = make_collector(group.env, group.policy, init_random_frames=0, total_frames=3 * 80)
    frames = iter(collector)
    group.policy.armed = True
    steps = [next(frames).squeeze(1) for _ in range(64)]
    for step in steps:
        group.buffer.extend(step)
    group_indices = group.buffer.indices()

    plan = plans[1]  # seed 6, the middle member
    cfg = plan.config
    seed_everything(plan.seed)
    env = make_env(cfg.env.kind, cfg.env.gym_id, max_episode_steps=cfg.env.max_episode_steps)
    agent = build_agent(plan, env)
    env.set_seed(plan.seed)
    buffer = make_replay_buffer(cfg.algo.buffer_size, 64)
    single = make_collector(env, agent.policy, init_random_frames=64, total_frames=80)
    single_frames = iter(single)
    single_steps = [next(single_frames) for _ in range(64)]
    for step in single_steps:
        buffer.extend(step)
    _, info = buffer.sample(return_info=True)

    member_params = dict(group.member_loss_state(1))
    for key, value in agent.loss_module.state_dict().items():
        assert torch.equal(member_params[key], value), key
    for mine, theirs in zip(steps, single_steps):
        for key in ("action", "observation", ("next", "observation"), ("next", "reward"), ("next", "done"),
                    ("next", "terminated"), ("next", "truncated"), ("next", "episode_reward")):
            assert torch.equal(mine[1][key], theirs[0][key]), key
    assert torch.equal(group_indices[1], info["index"])
    collector.shutdown()
    single.shutdown()
    assert dataclasses.replace(plan.config, seed=None) == dataclasses.replace(plans[0].config, seed=None)


def test_a_member_in_a_group_equals_it_alone_in_a_group_of_one(tmp_path):
    from qdrl_torchrl.training.loop import train_group

    model = MODELS["nn"]
    pair = _plans([8, 9], tmp_path / "pair", *model)
    alone = _plans([9], tmp_path / "alone", *model)
    for plan in pair + alone:
        plan.run_dir.mkdir(parents=True)
        (plan.run_dir / "config.yaml").write_text("seed: %d\n" % plan.seed)
        (plan.run_dir / "meta.json").write_text("{}")
    train_group(pair)
    train_group(alone)
    _assert_same_scalars(alone[0].run_dir, pair[1].run_dir)


@pytest.mark.slow
def test_a_group_stopped_mid_run_resumes_to_the_csvs_of_one_not_stopped(tmp_path):
    # a PQC: its circuit/* counts too must go on from the checkpoints' counts (the NN's resume
    # is the same code without the counters)
    model, label = MODELS["pqc1"], "pqc1-L3"
    overrides = [*TINY, *model, "max_iterations=300", "seed=0", "lockstep=2"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    base = [sys.executable, "-m", "qdrl_torchrl.train", *overrides]
    # the signal needs a process of its own; the run not stopped and the resume run in this one
    _train(tmp_path / "whole", *overrides[len(TINY):])
    stopped = subprocess.Popen([*base, f"out_dir={tmp_path / 'stopped'}"], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    checkpoints = [tmp_path / "stopped" / f"3x3-{label}-seed{s}" / "checkpoint.pt" for s in (0, 1)]
    deadline = time.monotonic() + 300
    while not all(p.is_file() for p in checkpoints) and time.monotonic() < deadline and stopped.poll() is None:
        time.sleep(0.2)
    stopped.send_signal(signal.SIGTERM)
    out, _ = stopped.communicate(timeout=300)
    assert stopped.returncode == 143, out
    assert "resume with" in out
    assert not any((tmp_path / "stopped" / f"3x3-{label}-seed{s}" / "summary.json").exists() for s in (0, 1))
    _train(tmp_path / "stopped", *overrides[len(TINY):])
    for s in (0, 1):
        name = f"3x3-{label}-seed{s}"
        _assert_same_scalars(tmp_path / "whole" / name, tmp_path / "stopped" / name)
        whole, stopped_summary = (json.loads((tmp_path / d / name / "summary.json").read_text())
                                  for d in ("whole", "stopped"))
        assert "circuit" in whole and whole["circuit"] == stopped_summary["circuit"]
        meta = json.loads((tmp_path / "stopped" / name / "meta.json").read_text())
        assert len(meta["resumes"]) == 1


@pytest.mark.slow
def test_a_group_that_goes_on_without_its_finished_members_gives_the_same_csvs(tmp_path, monkeypatch, capsys):
    import qdrl_torchrl.training.lockstep as lockstep
    from qdrl_torchrl.training.loop import train_group

    # seeds 0-3 pass -2.8 at iterations 0, 100, 200 and 100: after 100 one member goes on alone
    model = [*MODELS["nn"], "env.solved_threshold=-2.8", "max_iterations=300"]
    runs = {}
    for name, compact in (("compacted", 0.5), ("whole", 0.0)):
        monkeypatch.setattr(lockstep, "COMPACT_WHEN", compact)
        plans = _plans([0, 1, 2, 3], tmp_path / name, *model)
        for plan in plans:
            plan.run_dir.mkdir(parents=True)
            (plan.run_dir / "config.yaml").write_text("seed: %d\n" % plan.seed)
            (plan.run_dir / "meta.json").write_text("{}")
        runs[name] = [r["steps_to_solve"] if r["solved"] else None for r in train_group(plans)]
        printed = capsys.readouterr().out
        assert ("going on with the lockstep group" in printed) == (compact > 0), (runs, printed)
    assert runs["compacted"] == runs["whole"]
    for s in range(4):
        _assert_same_scalars(tmp_path / "whole" / f"s{s}", tmp_path / "compacted" / f"s{s}")


@pytest.mark.parametrize("world", ["3x3", "4x4", "5x5"])
def test_the_scaling_sweeps_train_table_scalings_configurations_as_two_groups_of_ten(world):
    from qdrl_torchrl.analysis.paper_results import SCALING_CONFIGS

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"+sweep=scaling_{world}"], return_hydra_config=True)
    params = cfg.hydra.sweeper.params
    labels = []
    for model in params["+model"].split(","):
        arch, size = model.split("-")
        labels.append((arch, f"({size.replace('x', ';')})" if arch == "nn" else f"L={size[1:]}"))
    assert sorted(labels) == sorted(SCALING_CONFIGS)
    seeds = sorted(s + k for s in map(int, str(params.seed).split(",")) for k in range(cfg.lockstep))
    assert seeds == list(range(20))
    assert cfg.env.name == world
