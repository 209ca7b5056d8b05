"""Builders of the TorchRL pieces of double DQN. Plain arguments only (no Hydra objects)."""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler
from torchrl.envs import EnvBase
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, ValueEstimators

LOSS_FUNCTIONS = {"huber": "smooth_l1", "l2": "l2"}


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


def make_target_updater(loss_module: DQNLoss, every: int) -> HardUpdate:
    """Hard copy of the online weights into the target net every ``every`` optimizer steps.

    TorchRL 0.14's ``HardUpdate(interval=N)`` copies on every (N+1)-th call of ``step()``,
    hence ``every - 1`` (tested in tests/test_training_dqn.py).
    """
    if every < 1:
        raise ValueError(f"expected target_update_every >= 1; got {every}")
    return HardUpdate(loss_module, value_network_update_interval=every - 1)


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


def make_replay_buffer(capacity: int, batch_size: int) -> TensorDictReplayBuffer:
    """Plain uniform replay (no prioritisation), as in the released implementation."""
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity),
        sampler=RandomSampler(),
        batch_size=batch_size,
    )


def make_collector(env: EnvBase, policy, *, total_frames: int, init_random_frames: int) -> Collector:
    """One environment step per yield; the first ``init_random_frames`` are uniformly random."""
    return Collector(
        env,
        policy,
        frames_per_batch=1,
        total_frames=total_frames,
        init_random_frames=init_random_frames,
        track_traj_ids=False,  # the loss never reads trajectory ids; keeps them out of the buffer
        auto_register_policy_transforms=False,  # the Q-network is feed-forward: no InitTracker
    )
