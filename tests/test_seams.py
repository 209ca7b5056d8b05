"""The two seams of the config: ``logger.extra`` (TensorBoard, MLflow or a logger of your own beside
the CSV one, which is always written) and ``buffer`` (the paper's uniform replay by default,
TorchRL's prioritized sampler as an option). Tiny 3x3 NN runs, in this process."""

from __future__ import annotations

import importlib.util
import signal
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from qdrl_torchrl.config import CONF_DIR, ConfigError, to_config

REPO = Path(__file__).resolve().parents[1]
TINY = ["env=3x3", "arch=nn", "units=[16,16]", "max_iterations=300", "init_random_frames=100",
        "progress=false", "seed=0"]
RUN = "3x3-nn-16x16-seed0"

#: what the logger of ``recording_logger`` below received: (run_dir, run_name, [(name, value, step)])
RECORDED: list[tuple[Path, str, list]] = []


class RecordingLogger:
    """A user's own logger: anything with ``log_scalar(name, value, step)`` (``close`` optional)."""

    def __init__(self, run_dir: Path, run_name: str):
        self.scalars: list = []
        RECORDED.append((Path(run_dir), run_name, self.scalars))

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        self.scalars.append((name, float(value), step))


def recording_logger(run_dir, run_name) -> RecordingLogger:
    """The factory ``logger.extra=[test_seams:recording_logger]`` names."""
    return RecordingLogger(run_dir, run_name)


def compose_cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def train_run(out: Path, *overrides: str) -> Path:
    from qdrl_torchrl.train import run

    run(compose_cfg(*TINY, f"out_dir={out}", *overrides))
    return out / RUN


def scalars(run_dir: Path) -> dict[str, str]:
    """Every CSV's text but the wall-clock ``time/*`` ones."""
    root = run_dir / "scalars"
    return {p.relative_to(root).with_suffix("").as_posix(): p.read_text() for p in sorted(root.rglob("*.csv"))
            if p.relative_to(root).parts[0] != "time"}


def csv_pairs(text: str) -> list[tuple[int, float]]:
    return [(int(s), float(v)) for s, v in (line.split(",") for line in text.splitlines())]


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> Path:
    """The default config's tiny run: CSV only, uniform buffer."""
    return train_run(tmp_path_factory.mktemp("plain"))


# -- the config sections -----------------------------------------------------------------------

def test_the_defaults_are_csv_only_and_the_uniform_buffer_and_old_configs_compose_with_them():
    c = to_config(compose_cfg(*TINY))
    assert c.logger.extra == [] and (c.buffer.kind, c.buffer.alpha, c.buffer.beta) == ("uniform", 0.6, 0.4)
    saved = OmegaConf.load(REPO / "docs/results/repro_3x3/3x3-nn-16x16-seed0/config.yaml")
    assert "logger" not in saved and "buffer" not in saved  # written before the sections existed
    old = to_config(saved)
    assert old.logger.extra == [] and old.buffer.kind == "uniform"


REFUSED = [
    (["logger.extra=[wandb]"], "logger.extra=[wandb] is not allowed; expected tensorboard, mlflow"),
    (["logger.extra=[csv]"], "(the CSV logger is always written)"),
    (["logger.extra=[no_such_module_xyz:make]"], "logger.extra=[no_such_module_xyz:make] cannot import "
                                                 "'no_such_module_xyz'"),
    (["logger.extra=[test_seams:no_such_function]"], "test_seams has no function 'no_such_function'"),
    (["logger.extra=[test_seams]"], "logger.extra=[test_seams] is not allowed; expected"),
    (["logger.extra=[test_seams:recording_logger,test_seams:recording_logger]"], "expected each logger once"),
    (["buffer.kind=per"], "buffer.kind='per' is not allowed; expected one of uniform, prioritized"),
    (["buffer.alpha=-1"], "buffer.alpha=-1.0 is not allowed; expected a number >= 0"),
    (["buffer.beta=nan"], "buffer.beta=nan is not allowed; expected a number >= 0"),
]


@pytest.mark.parametrize("overrides, message", REFUSED, ids=[" ".join(o) for o, _ in REFUSED])
def test_a_bad_logger_or_buffer_is_one_line_before_a_run_dir_exists(monkeypatch, capsys, tmp_path,
                                                                     overrides, message):
    from qdrl_torchrl import train as entry

    monkeypatch.setattr(entry, "quiet_torchrl", lambda: None)
    monkeypatch.setattr(sys, "argv", ["qdrl_torchrl.train", *TINY, f"out_dir={tmp_path / 'runs'}", *overrides])
    capsys.readouterr()
    with pytest.raises(SystemExit) as exited:
        entry.main()
    err = capsys.readouterr().err
    assert exited.value.code == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "runs").exists()


def test_a_logger_whose_package_is_missing_names_the_package(monkeypatch):
    import qdrl_torchrl.training.components as components

    real = importlib.util.find_spec
    monkeypatch.setattr(components.importlib.util, "find_spec",
                        lambda name, *a: None if name in ("tensorboard", "mlflow") else real(name, *a))
    for name in ("tensorboard", "mlflow"):
        with pytest.raises(ConfigError) as refused:
            to_config(compose_cfg(*TINY, f"logger.extra=[{name}]"))
        assert str(refused.value).startswith(f"logger.extra=[{name}] needs the {name} package "
                                             f"(pip install {name}); expected ")


# -- loggers -----------------------------------------------------------------------------------

@pytest.mark.skipif(importlib.util.find_spec("tensorboard") is None, reason="tensorboard is not installed")
def test_tensorboard_and_an_own_logger_get_every_scalar_and_the_csvs_stay_the_same(plain, tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    RECORDED.clear()
    run_dir = train_run(tmp_path, "logger.extra=[tensorboard,test_seams:recording_logger]")
    assert scalars(run_dir) == scalars(plain)  # the extra loggers change nothing in the CSVs
    csvs = {p.relative_to(run_dir / "scalars").with_suffix("").as_posix(): p.read_text()
            for p in (run_dir / "scalars").rglob("*.csv")}

    # TensorBoard: event files in <run_dir>/<run name>/ with the CSVs' names, steps and values
    events = EventAccumulator(str(run_dir / RUN))
    events.Reload()
    assert sorted(events.Tags()["scalars"]) == sorted(csvs)
    for name, text in csvs.items():
        logged, want = [(e.step, e.value) for e in events.Scalars(name)], csv_pairs(text)
        assert [s for s, _ in logged] == [s for s, _ in want], name
        assert [v for _, v in logged] == pytest.approx([v for _, v in want], rel=1e-6), name  # float32 there

    # the user's own logger: made once with the run dir and its name, given every scalar
    ((own_dir, own_name, received),) = RECORDED
    assert (own_dir, own_name) == (run_dir, RUN)
    for name, text in csvs.items():
        assert [(s, v) for n, v, s in received if n == name] == csv_pairs(text), name
    assert {n for n, _, _ in received} == set(csvs)


def test_an_own_logger_from_an_installed_package_by_its_import_path(tmp_path, monkeypatch, capsys):
    """docs/TRAINING.md's ``my_pkg/loggers.py``, named ``logger.extra=[my_pkg.loggers:make]``: the
    module is imported by name, as any installed package's (here: a package on sys.path), and
    its factory is called with (run_dir, run_name)."""
    import re

    from qdrl_torchrl.rundir import ScalarLogger
    from qdrl_torchrl.training.components import make_loggers

    text = (REPO / "docs" / "TRAINING.md").read_text()
    (code,) = [b for b in re.findall(r"```python\n(.*?)```", text, re.DOTALL) if "# my_pkg/loggers.py" in b]
    assert "logger.extra=[tensorboard,my_pkg.loggers:make]" in text
    package = tmp_path / "site" / "my_pkg"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "loggers.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    assert to_config(compose_cfg(*TINY, "logger.extra=[my_pkg.loggers:make]")).logger.extra == ["my_pkg.loggers:make"]
    run_dir = tmp_path / "runs" / "a-run"
    loggers = make_loggers(ScalarLogger(run_dir, fresh=True), ["my_pkg.loggers:make"], run_dir)
    capsys.readouterr()
    loggers.log_scalar("eval/reward_mean", 1.5, step=100)
    loggers.log_scalar("train/loss", 0.25, step=100)
    loggers.close()
    assert capsys.readouterr().out == "a-run 100: 1.50\n"
    assert (run_dir / "scalars" / "eval" / "reward_mean.csv").read_text() == "100,1.5\n"


def test_a_factory_that_returns_no_logger_is_refused(tmp_path):
    from qdrl_torchrl.rundir import ScalarLogger
    from qdrl_torchrl.training.components import make_loggers

    # told from what it declares, before it is called: slice is no logger class
    with pytest.raises(ValueError, match="builtins:slice is not a logger"):
        make_loggers(ScalarLogger(tmp_path, fresh=True), ["builtins:slice"], tmp_path)


# -- the replay buffer -------------------------------------------------------------------------

def _transitions(n: int):
    from tensordict import TensorDict

    g = torch.Generator().manual_seed(1)
    obs = torch.randn(n, 3, generator=g)
    return TensorDict({"observation": obs, "action": torch.randint(0, 3, (n,), generator=g),
                       ("next", "observation"): torch.randn(n, 3, generator=g),
                       ("next", "reward"): torch.randn(n, 1, generator=g),
                       ("next", "terminated"): torch.zeros(n, 1, dtype=torch.bool),
                       ("next", "truncated"): torch.zeros(n, 1, dtype=torch.bool),
                       ("next", "done"): torch.zeros(n, 1, dtype=torch.bool)}, batch_size=[n])


def test_the_uniform_buffer_is_todays_plain_buffer():
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    from torchrl.data.replay_buffers.samplers import RandomSampler

    from qdrl_torchrl.training.components import make_replay_buffer

    ours = make_replay_buffer(100, 8)
    plain = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=RandomSampler(), batch_size=8)
    assert type(ours._sampler) is RandomSampler and ours._storage.max_size == 100
    for buffer in (ours, plain):
        buffer.extend(_transitions(50))
    torch.manual_seed(0)
    a = [ours.sample()["index"] for _ in range(5)]
    torch.manual_seed(0)
    b = [plain.sample()["index"] for _ in range(5)]
    assert all(torch.equal(x, y) for x, y in zip(a, b))


def test_the_loss_reads_the_samplers_importance_weights_and_writes_the_td_error_back():
    """The key the sampler writes (``priority_weight``) is the one DQNLoss weights with, and its
    ``td_error`` goes back into the sampler's tree as ``(td_error + eps) ** alpha``."""
    from torchrl.data import Categorical

    from qdrl_torchrl.models import make_qnet
    from qdrl_torchrl.training.components import make_actor, make_loss, make_replay_buffer

    torch.manual_seed(0)
    spec = Categorical(3)
    qnet, _ = make_qnet(n_features=3, n_actions=3, arch="nn", units=[8, 8])
    actor = make_actor(qnet, spec)
    loss_module = make_loss(actor, spec, gamma=0.99)
    per_sample = make_loss(actor, spec, gamma=0.99, reduction="none")  # the same (online, target) parameters
    buffer = make_replay_buffer(100, 16, kind="prioritized", alpha=0.6, beta=0.4)
    buffer.extend(_transitions(50))
    sampler = buffer._sampler
    sampler.update_priority(torch.arange(50), torch.linspace(0.1, 5.0, 50))  # unequal: weights != 1
    batch = buffer.sample()
    weights = batch["priority_weight"]
    assert weights.shape == (16,) and (weights > 0).all() and not torch.allclose(weights, torch.ones(16))

    with torch.no_grad():
        weighted = float(loss_module(batch.clone())["loss"])
        unweighted = float(loss_module(batch.exclude("priority_weight"))["loss"])
        losses = per_sample(batch.exclude("priority_weight"))["loss"]
    assert unweighted == pytest.approx(float(losses.mean()))
    # TorchRL 0.14's weighted mean: sum(w l) / sum(w)
    assert weighted == pytest.approx(float((losses * weights).sum() / weights.sum()))
    assert weighted != pytest.approx(unweighted)

    loss_module(batch)  # writes batch["td_error"]
    buffer.update_tensordict_priority(batch)
    tree = sampler._sum_tree.values
    expected = (batch["td_error"].reshape(-1) + sampler._eps) ** 0.6
    assert torch.allclose(tree[batch["index"]], expected)


@pytest.fixture(scope="module")
def prioritized(tmp_path_factory) -> Path:
    return train_run(tmp_path_factory.mktemp("prioritized"), "buffer.kind=prioritized")


def test_the_prioritized_buffer_trains_3x3_and_its_priorities_change(prioritized, plain):
    import json

    summary = json.loads((prioritized / "summary.json").read_text())
    assert summary["complete"] and summary["iterations"] == 300
    assert scalars(prioritized).keys() == scalars(plain).keys()
    assert scalars(prioritized)["train/loss"] != scalars(plain)["train/loss"]  # it sampled otherwise
    payload = torch.load(prioritized / "checkpoint.pt", weights_only=True)
    sampler = payload["buffer"]["_sampler"]
    filled = sampler["_sum_tree"][:400]  # 100 random + 300 training transitions
    assert (filled > 0).all() and (sampler["_sum_tree"][400:] == 0).all()
    assert len(torch.unique(filled)) > 100  # written back from the loss's td_error, not all equal


def test_a_prioritized_run_stopped_mid_run_resumes_bit_identical(prioritized, tmp_path, monkeypatch):
    """Its checkpoint carries the sampler's trees (plain tensors), so the resumed run samples as
    the run not stopped did."""
    from qdrl_torchrl.training import single

    update, calls = single.optimizer_step, []

    def update_then_stop(optimizer, loss):
        calls.append(1)
        if len(calls) == 150:
            signal.raise_signal(signal.SIGTERM)
        return update(optimizer, loss)

    monkeypatch.setattr(single, "optimizer_step", update_then_stop)
    with pytest.raises(SystemExit) as stopped:
        train_run(tmp_path, "buffer.kind=prioritized")
    assert stopped.value.code == 128 + signal.SIGTERM
    monkeypatch.setattr(single, "optimizer_step", update)
    resumed = train_run(tmp_path, "buffer.kind=prioritized")
    assert scalars(resumed) == scalars(prioritized)


def test_a_run_whose_config_yaml_predates_the_sections_resumes(plain, tmp_path, capsys):
    """A run dir saved before ``lockstep``, ``logger`` and ``buffer`` were keys is the same config
    as today's with their defaults: its rerun resumes it instead of refusing a different config."""
    import shutil

    from qdrl_torchrl.rundir import RunDir
    from qdrl_torchrl.train import run

    old = tmp_path / RUN
    shutil.copytree(plain, old)
    (old / "summary.json").unlink()
    saved = OmegaConf.load(old / "config.yaml")
    for key in ("lockstep", "logger", "buffer"):
        saved.pop(key)
    (old / "config.yaml").write_text(OmegaConf.to_yaml(saved))
    payload = torch.load(old / "checkpoint.pt", weights_only=True)  # as that older run saved it
    shape, n_actions = payload["trained_on"]["observation_shape"], payload["trained_on"]["n_actions"]
    payload["trained_on"] = RunDir(old).trained_on(shape[0], n_actions)
    torch.save(payload, old / "checkpoint.pt")
    capsys.readouterr()
    summary = run(compose_cfg(*TINY, f"out_dir={tmp_path}"))
    assert f"resuming from {old / 'checkpoint.pt'} at iteration 300" in capsys.readouterr().out
    assert summary["iterations"] == 300 and scalars(old) == scalars(plain)
    with pytest.raises(ConfigError, match=r"holds a run with a different config \(keys differ: buffer\)"):
        run(compose_cfg(*TINY, f"out_dir={tmp_path}", "buffer.kind=prioritized"))


def test_each_lockstep_member_logs_to_its_own_extra_loggers(tmp_path):
    RECORDED.clear()
    from qdrl_torchrl.train import run

    run(compose_cfg(*TINY, f"out_dir={tmp_path}", "lockstep=2", "logger.extra=[test_seams:recording_logger]"))
    runs = {run_dir.name: received for run_dir, _, received in RECORDED}
    assert sorted(runs) == ["3x3-nn-16x16-seed0", "3x3-nn-16x16-seed1"]
    assert sorted((d, n) for d, n, _ in RECORDED) == sorted((tmp_path / name, name) for name in runs)
    for name, received in runs.items():
        csvs = {p.relative_to(tmp_path / name / "scalars").with_suffix("").as_posix(): p.read_text()
                for p in (tmp_path / name / "scalars").rglob("*.csv")}
        assert {n for n, _, _ in received} == set(csvs)
        for scalar, text in csvs.items():
            assert [(s, v) for n, v, s in received if n == scalar] == csv_pairs(text), (name, scalar)
