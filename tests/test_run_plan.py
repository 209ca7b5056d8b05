"""The run plan: a run's config is checked once and its circuit built once, and the kept logs in
docs/results rerun through it with the same CSVs (outside ``time/*``; the mean training loss to
float32 rounding, which depends on the CPU's kernels)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

import qdrl_torchrl.config as config_module
import qdrl_torchrl.models.circuits as circuits_module
import qdrl_torchrl.models.factory as factory_module
import qdrl_torchrl.train as train_module
from qdrl_torchrl.config import to_config
from qdrl_torchrl.plan import make_plan

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
TINY = ["max_iterations=100", "init_random_frames=64", "eval.every=50", "progress=false", "seed=3"]


def _count_calls(monkeypatch, module, name: str, *also) -> list:
    """Wrap ``module.name`` (and the same function imported by name into ``also``) to count calls."""
    calls = []
    original = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(name)
        return original(*args, **kwargs)

    for target in (module, *also):
        if hasattr(target, name):
            monkeypatch.setattr(target, name, counted)
    return calls


@pytest.mark.parametrize("model", [["arch=pqc1", "layers=2"], ["arch=pqc", "circuit=hea", "layers=2"]])
def test_a_single_run_checks_its_config_once_and_builds_its_circuit_once(monkeypatch, tmp_path, model):
    checks = _count_calls(monkeypatch, config_module, "to_config", train_module)
    builds = _count_calls(monkeypatch, circuits_module, "circuit_from_config", factory_module)
    monkeypatch.setattr(sys, "argv", ["train", "env=3x3", *model, *TINY, f"out_dir={tmp_path}"])
    train_module.main()
    [run_dir] = [d for d in tmp_path.iterdir() if d.is_dir()]
    assert (run_dir / "summary.json").is_file()
    assert checks == ["to_config"]
    assert builds == ["circuit_from_config"]


def test_the_plan_carries_what_the_run_needs():
    cfg = OmegaConf.load(RESULTS / "repro_3x3" / "3x3-pqc3-L24-seed0" / "config.yaml")
    plan = make_plan(to_config(cfg))
    assert (plan.n_features, plan.n_actions, plan.arch, plan.size) == (3, 3, "pqc3", "L24")
    assert (plan.circuit.n_layers, plan.n_qubits, plan.eval_mode) == (24, 3, "single-deterministic")
    assert plan.run_dir is None
    fixed = plan.with_run(Path("somewhere"), 7)
    assert (fixed.seed, fixed.run_dir, plan.seed) == (7, Path("somewhere"), 0)


def _scalars(run_dir: Path, up_to: int) -> dict[str, list[str]]:
    """Every scalar CSV of a run outside ``time/*``, cut at iteration ``up_to``."""
    out = {}
    for path in sorted((run_dir / "scalars").rglob("*.csv")):
        rel = path.relative_to(run_dir / "scalars").as_posix()
        if rel.startswith("time/"):
            continue
        out[rel] = [line for line in path.read_text().splitlines() if int(line.split(",")[0]) <= up_to]
    return out


@pytest.mark.slow
@pytest.mark.parametrize("kept", ["repro_3x3/3x3-nn-16x16-seed0", "repro_3x3/3x3-pqc3-L24-seed1"])
def test_a_kept_log_reruns_byte_identical_for_its_first_1000_iterations(tmp_path, kept):
    original = RESULTS / kept
    cfg = OmegaConf.load(original / "config.yaml")
    cfg.max_iterations, cfg.out_dir, cfg.progress = 1000, str(tmp_path), False
    summary = train_module.run(cfg)
    assert summary["iterations"] == 1000
    rerun = tmp_path / original.name
    want, got = _scalars(original, 1000), _scalars(rerun, 1000)
    # a PQC run now also logs its circuit executions (circuit/*), which the kept logs predate
    assert set(want) <= set(got) and {k for k in set(got) - set(want) if not k.startswith("circuit/")} == set()
    got = {k: v for k, v in got.items() if k in want}
    # The mean loss of a log window is a float64 mean of float32 losses: another CPU's kernels
    # (summation order in the BLAS) move its last float32 digit, nothing else.
    want_loss, got_loss = want.pop("train/loss.csv"), got.pop("train/loss.csv")
    assert [line.split(",")[0] for line in got_loss] == [line.split(",")[0] for line in want_loss]
    assert [float(line.split(",")[1]) for line in got_loss] == pytest.approx(
        [float(line.split(",")[1]) for line in want_loss], rel=1e-5)
    assert got == want
    assert len(got["eval/reward_mean.csv"]) == 11
