"""TensorDict wrapper: the Q-network as a TorchRL value module."""

from __future__ import annotations

from tensordict.nn import TensorDictModule
from torch import nn

__all__ = ["QuantumValueModule"]


class QuantumValueModule(TensorDictModule):
    """``TensorDictModule`` reading ``"observation"`` and writing ``"action_value"``.

    Wraps a :class:`~qdrl_torchrl.models.ReuploadingPQC` or an :class:`~qdrl_torchrl.models.MLP`
    (any ``nn.Module`` mapping ``[..., n_features]`` to ``[..., n_actions]``), ready for
    ``torchrl.modules.QValueActor`` (which adds the greedy ``"action"`` and ``"chosen_action_value"``).
    The wrapped network is ``.module``; its parameters are named ``module.<name>``
    (``module.theta``, ``module.input_scale``, ``module.output_scale`` for a PQC).

    Example:
        >>> from torchrl.modules import QValueActor
        >>> value = QuantumValueModule(ReuploadingPQC(3, 12, "pqc1", 3, 3))
        >>> actor = QValueActor(value, spec=env.action_spec)
    """

    def __init__(self, net: nn.Module, in_key="observation", out_key="action_value"):
        super().__init__(net, in_keys=[in_key], out_keys=[out_key])

    @property
    def net(self) -> nn.Module:
        """The wrapped network."""
        return self.module
