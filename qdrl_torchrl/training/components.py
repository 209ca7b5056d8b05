"""Builders of the TorchRL pieces of double DQN. Plain arguments only (no Hydra objects)."""

from __future__ import annotations

import importlib
import importlib.util
import math
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import PrioritizedSampler, RandomSampler
from torchrl.envs import EnvBase
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, ValueEstimators

LOSS_FUNCTIONS = {"huber": "smooth_l1", "l2": "l2"}
#: ``buffer.kind``: the paper's plain uniform replay, or proportional prioritized replay.
BUFFER_KINDS = ("uniform", "prioritized")
#: ``logger.extra``: TorchRL loggers (``torchrl.record.loggers.get_logger``) written beside the
#: CSV one, each with the package it needs.
EXTRA_LOGGERS = {"tensorboard": "tensorboard", "mlflow": "mlflow"}


def make_actor(qnet: TensorDictModule, action_spec) -> QValueActor:
    """Greedy actor: ``observation -> action_value -> action`` (argmax)."""
    return QValueActor(qnet, spec=action_spec, action_space="categorical")


def make_exploration_policy(actor: QValueActor, action_spec,
                            eps_init: float) -> tuple[TensorDictSequential, EGreedyModule]:
    """Actor followed by epsilon-greedy exploration: ``(policy, egreedy)``.

    Epsilon is driven from outside by writing ``egreedy.eps`` (the paper's schedule is
    multiplicative; ``EGreedyModule.step`` is linear).
    """
    egreedy = EGreedyModule(action_spec, eps_init=float(eps_init), eps_end=0.0, annealing_num_steps=1)
    return TensorDictSequential(actor, egreedy), egreedy


def make_loss(actor: QValueActor, action_spec, *, gamma: float, loss: str = "huber",
              reduction: str = "mean") -> DQNLoss:
    """Double-DQN loss, y = r + gamma (1 - terminated) Q_target(s', argmax_a Q_online(s', a)).

    ``reduction="none"`` keeps one loss per sample (a lockstep group averages per member)."""
    if loss not in LOSS_FUNCTIONS:
        raise ValueError(f"unknown loss {loss!r}; expected one of {', '.join(LOSS_FUNCTIONS)}")
    loss_module = DQNLoss(
        actor,
        loss_function=LOSS_FUNCTIONS[loss],
        delay_value=True,
        double_dqn=True,
        action_space=action_spec,
        reduction=reduction,
    )
    loss_module.make_value_estimator(ValueEstimators.TD0, gamma=gamma)
    return loss_module


# ``algo.boundary`` (values: qdrl_torchrl.fidelity.OPTIONS): ``none``, a replay buffer of
# transitions only; ``released``, the released code's (TF-Agents' pairs of adjacent steps): at
# every episode's end the buffer also holds the pair (last step, first step of the next episode),
# sampled like any other, masked out of the loss and counted in its mean over the batch.


def with_validity(step, valid: bool):
    """``step`` with the ``"valid"`` flag of ``algo.boundary=released`` (shaped like ``done``)."""
    step.set("valid", torch.full_like(step["next", "done"], valid))
    return step


def boundary_entry(step):
    """The replay entry of an episode boundary after ``step`` (its episode's last): a copy of it
    marked invalid; the loss never reads its values."""
    return with_validity(step.clone(), False)


def masked_mean(per_sample: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """The released loss: the valid samples' losses summed over the last axis, divided by the
    batch size (boundary pairs count as zeros in the mean)."""
    valid = valid.reshape(per_sample.shape)
    return torch.where(valid, per_sample, torch.zeros_like(per_sample)).sum(-1) / per_sample.shape[-1]


def make_target_updater(loss_module: DQNLoss, every: int) -> HardUpdate:
    """Hard copy of the online weights into the target net every ``every`` optimizer steps.

    TorchRL 0.14's ``HardUpdate(interval=N)`` copies on every (N+1)-th call of ``step()``,
    hence ``every - 1`` (tested in tests/test_training_dqn.py).
    """
    check_target_update_every(every)
    return HardUpdate(loss_module, value_network_update_interval=every - 1)


def check_target_update_every(every) -> None:
    """The target update's period: an int >= 1 optimizer steps (the rule's one owner)."""
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"target_update_every: expected an int >= 1; got {every!r}")


def make_optimizer(actor: torch.nn.Module, lr: dict) -> torch.optim.Adam:
    """Adam with the paper's groups (PQC: input scaling, circuit, output scaling; NN: one)."""
    from qdrl_torchrl.models import parameter_groups

    groups = parameter_groups(
        actor,
        lr_nn=lr["nn"],
        lr_input_scale=lr["input_scale"],
        lr_theta=lr["theta"],
        lr_output_scale=lr["output_scale"],
    )
    # fused: one kernel for all parameters; halves the optimizer step on CPU (benchmarks/train_step.py)
    return torch.optim.Adam(groups, fused=True)


def check_buffer(kind: str, alpha: float, beta: float) -> None:
    """``buffer.kind`` one of :data:`BUFFER_KINDS`; ``alpha``, ``beta`` numbers >= 0 (TorchRL's
    rule: priorities ``(|td| + eps) ** alpha``, importance weights ``(p_i / p_min) ** -beta``)."""
    if kind not in BUFFER_KINDS:
        raise ValueError(f"kind: expected one of {', '.join(BUFFER_KINDS)}; got {kind!r}")
    for name, value in (("alpha", alpha), ("beta", beta)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{name}: expected a number >= 0; got {value!r}")


class TensorTree:
    """What TorchRL's ``PrioritizedSampler`` asks of its C++ segment trees (items, ``query(start,
    end)``, ``scan_lower_bound(mass)``: the first index whose prefix sum reaches ``mass``) over one
    plain tensor, O(capacity) a call (tens of microseconds at 20,000 entries)."""

    def __init__(self, values: torch.Tensor, reduce: str):
        self.values, self.reduce = values, reduce

    @classmethod
    def empty(cls, capacity: int, reduce: str, dtype: torch.dtype, device=None) -> TensorTree:
        neutral = 0.0 if reduce == "sum" else math.inf
        return cls(torch.full((capacity,), neutral, dtype=dtype, device=device), reduce)

    @property
    def device(self) -> torch.device:
        return self.values.device

    def __len__(self) -> int:
        return len(self.values)

    def __getitem__(self, index):
        if isinstance(index, int):
            return float(self.values[index])
        return self.values[torch.as_tensor(index, dtype=torch.long, device=self.values.device)]

    def __setitem__(self, index, value) -> None:
        index = torch.as_tensor(index, dtype=torch.long, device=self.values.device)
        self.values[index] = torch.as_tensor(value, dtype=self.values.dtype, device=self.values.device)

    def query(self, start, end) -> float:
        part = self.values[int(start):int(end)]
        return float(part.sum(dtype=torch.float64)) if self.reduce == "sum" else float(part.min())

    def scan_lower_bound(self, mass) -> torch.Tensor:
        prefix = torch.cumsum(self.values, 0, dtype=torch.float64)
        mass = torch.as_tensor(mass, dtype=torch.float64, device=prefix.device)
        return torch.searchsorted(prefix, mass.reshape(-1)).reshape(mass.shape)


class TensorPrioritizedSampler(PrioritizedSampler):
    """TorchRL's ``PrioritizedSampler`` (proportional prioritization, importance weights
    ``priority_weight``) with its sum and min trees held as plain tensors (:class:`TensorTree`):
    the C++ trees of the TorchRL 0.14.1 wheel do not load against torch 2.13 (an undefined
    symbol), and a checkpoint, read with ``weights_only=True``, holds tensors only."""

    def __init__(self, *args, **kwargs):
        import logging

        torchrl_logger = logging.getLogger("torchrl")
        level = torchrl_logger.level
        torchrl_logger.setLevel(logging.ERROR)  # its warning that the C++ trees are missing: not used here
        try:
            super().__init__(*args, **kwargs)
        finally:
            torchrl_logger.setLevel(level)

    def _init(self) -> None:
        dtype = torch.float64 if self.dtype in (torch.double, torch.float64) else torch.float32
        self._sum_tree = TensorTree.empty(self._max_capacity, "sum", dtype, self._device)
        self._min_tree = TensorTree.empty(self._max_capacity, "min", dtype, self._device)
        self._max_priority = None

    def state_dict(self) -> dict:
        state = super().state_dict()
        state["_sum_tree"], state["_min_tree"] = state["_sum_tree"].values, state["_min_tree"].values
        return state

    def load_state_dict(self, state_dict: dict) -> None:
        super().load_state_dict({**state_dict, "_sum_tree": TensorTree(state_dict["_sum_tree"], "sum"),
                                 "_min_tree": TensorTree(state_dict["_min_tree"], "min")})


def make_replay_buffer(capacity: int, batch_size: int, *, kind: str = "uniform", alpha: float = 0.6,
                       beta: float = 0.4) -> TensorDictReplayBuffer:
    """``uniform``: plain uniform replay, as in the paper and the released implementation.
    ``prioritized``: proportional prioritized replay (Schaul et al. 2016) by TorchRL's
    ``PrioritizedSampler(alpha, beta)``: new transitions get the highest priority so far, the
    loss's ``td_error`` is written back with ``buffer.update_tensordict_priority(batch)`` after
    each update, and the batch's ``priority_weight`` (the importance weights) is what
    ``DQNLoss`` weights the per-sample losses with."""
    check_buffer(kind, alpha, beta)
    if kind == "uniform":
        return TensorDictReplayBuffer(
            storage=LazyTensorStorage(capacity),
            sampler=RandomSampler(),
            batch_size=batch_size,
        )
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity),
        sampler=TensorPrioritizedSampler(capacity, alpha=alpha, beta=beta),
        priority_key="td_error",  # what DQNLoss writes (its tensor_keys.priority)
        batch_size=batch_size,
    )


_LOGGER_EXPECTED = ("expected tensorboard, mlflow (each with its package installed) or module:function, a "
                    "factory of your own taking (run_dir, run_name) and returning an object with "
                    "log_scalar(name, value, step)")


def logger_factory(entry: str):
    """The factory a ``module:function`` entry names (the module imported as any installed
    package is: ``my_pkg.loggers:make``); ValueError, one line, if it does not resolve."""
    module_name, _, attribute = entry.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"{_LOGGER_EXPECTED}; got {entry!r}")
    try:
        factory = importlib.import_module(module_name)
    except Exception as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ValueError(f"cannot import {module_name!r} ({first}); expected module:function with the module "
                         "installed or on PYTHONPATH") from None
    for part in attribute.split("."):
        factory = getattr(factory, part, None)
    if not callable(factory):
        raise ValueError(f"{module_name} has no function {attribute!r}; {_LOGGER_EXPECTED}")
    if not _makes_a_logger(factory):
        raise ValueError(f"{entry} is not a logger: expected a class with a log_scalar method, or a factory "
                         f"annotated to return one (def make(run_dir, run_name) -> MyLogger); got "
                         f"{type(factory).__name__} {getattr(factory, '__qualname__', attribute)}")
    return factory


def _is_logger_class(obj) -> bool:
    return isinstance(obj, type) and callable(getattr(obj, "log_scalar", None))


def _makes_a_logger(factory) -> bool:
    """Whether ``factory`` is a logger class or a function annotated to return one: told from
    what it declares, without calling it (``shutil:rmtree`` is not a logger)."""
    import inspect
    import typing

    if _is_logger_class(factory):
        return True
    if not inspect.isfunction(factory):
        return False
    try:
        returned = typing.get_type_hints(factory).get("return")
    except Exception:  # an annotation that does not resolve
        return False
    return _is_logger_class(returned)


def check_logger(entry) -> None:
    """A ``logger.extra`` entry: a name of :data:`EXTRA_LOGGERS` whose package is installed, or
    ``module:function`` naming a factory of your own. ValueError (one line, the part after the
    entry: "needs the tensorboard package ..." or "expected ...; got ...") otherwise."""
    if isinstance(entry, str) and entry in EXTRA_LOGGERS:
        package = EXTRA_LOGGERS[entry]
        if importlib.util.find_spec(package) is None:
            raise ValueError(f"needs the {package} package (pip install {package}); {_LOGGER_EXPECTED}")
        return
    if isinstance(entry, str) and ":" in entry:
        logger_factory(entry)
        return
    why = {"csv": " (the CSV logger is always written)", "wandb": " (not supported)"}.get(entry, "")
    raise ValueError(f"{_LOGGER_EXPECTED}; got {entry!r}{why}")


class Loggers:
    """A run's loggers as one: every scalar goes to each (the CSV logger, which the analysis
    reads, first), ``close`` closes each."""

    def __init__(self, loggers: list):
        self.loggers = list(loggers)

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        for logger in self.loggers:
            logger.log_scalar(name, value, step=step)

    def close(self) -> None:
        for logger in self.loggers:
            close = getattr(logger, "close", None)
            if callable(close):
                close()


def make_loggers(csv_logger, extra: list[str], run_dir: Path, run_name: str | None = None) -> Loggers:
    """The CSV logger and one logger per ``extra`` entry: ``tensorboard``/``mlflow`` by TorchRL's
    ``get_logger(kind, logger_name=run_dir, experiment_name=run_name)`` (TensorBoard's event files
    in ``<run_dir>/<run_name>/``, MLflow's store in ``<run_dir>``), ``module:function`` by your
    factory, called as ``function(run_dir, run_name)``. ``run_name``: the run dir's name."""
    from torchrl.record.loggers import get_logger

    run_dir = Path(run_dir)
    run_name = run_dir.name if run_name is None else run_name
    loggers = [csv_logger]
    for entry in extra:
        try:
            check_logger(entry)
        except ValueError as exc:
            raise ValueError(f"logger {entry!r}: {exc}") from None
        if entry in EXTRA_LOGGERS:
            loggers.append(get_logger(entry, logger_name=str(run_dir), experiment_name=run_name))
            continue
        logger = logger_factory(entry)(run_dir, run_name)
        if not callable(getattr(logger, "log_scalar", None)):
            raise TypeError(f"logger {entry!r} returned {type(logger).__name__}; expected an object with "
                            "log_scalar(name, value, step)")
        loggers.append(logger)
    return Loggers(loggers)


def make_collector(env: EnvBase, policy, *, total_frames: int, init_random_frames: int) -> Collector:
    """One environment step per yield (of every env of a batched env: a lockstep group's K
    members); the first ``init_random_frames`` are uniformly random."""
    return Collector(
        env,
        policy,
        frames_per_batch=max(1, env.batch_size.numel()),
        total_frames=total_frames,
        init_random_frames=init_random_frames,
        track_traj_ids=False,  # the loss never reads trajectory ids; keeps them out of the buffer
        auto_register_policy_transforms=False,  # the Q-network is feed-forward: no InitTracker
    )
