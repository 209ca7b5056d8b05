"""The classical baseline Q-network (``docs/PAPER.md`` section 5, paper Table conf_nn)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torchrl.modules import MLP as TorchRLMLP

__all__ = ["INITS", "MLP", "check_init", "check_units"]

#: ``init``: how the weights start. ``torch``: PyTorch's ``nn.Linear`` default, weights and biases
#: U(-1/sqrt(fan_in), 1/sqrt(fan_in)); ``keras``: Keras ``Dense``'s default (the released code's),
#: Glorot-uniform weights U(-sqrt(6/(fan_in+fan_out)), +) and zero biases.
INITS = ("torch", "keras")


class MLP(TorchRLMLP):
    r"""Two-hidden-layer ReLU network ``s -> Q(s, .)``, the paper's classical baseline.

    TorchRL's ``MLP(num_cells=[u1, u2])`` with argument and shape checks. Layout:
    ``Linear(|s|, u1) - ReLU - Linear(u1, u2) - ReLU - Linear(u2, n_actions)``, so

    .. math:: |\theta| = |s| u_1 + u_1 + u_1 u_2 + u_2 + n_\text{actions} u_2 + n_\text{actions}.

    Initialisation (``init``): PyTorch's ``Linear`` default, or Keras's (:data:`INITS`). Inputs of another dtype (float64, integers) are
    cast to the parameters' dtype; any number of leading batch dimensions.

    Args:
        n_features: ``|s|``.
        n_actions: number of Q-values.
        units: ``(u1, u2)``, two positive ints.
        init: ``"torch"`` (default) or ``"keras"``, see :data:`INITS`.

    Example:
        >>> net = MLP(3, 3, (16, 8))
        >>> sum(p.numel() for p in net.parameters())
        227
    """

    def __init__(self, n_features: int, n_actions: int, units: Sequence[int] = (64, 32), init: str = "torch"):
        for name, v in (("n_features", n_features), ("n_actions", n_actions)):
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: expected an int >= 1; got {v!r}")
        units = check_units(units)
        check_init(init)
        u1, u2 = units
        super().__init__(in_features=n_features, out_features=n_actions, num_cells=[u1, u2],
                         activation_class=nn.ReLU)
        self.n_features, self.n_actions, self.units = n_features, n_actions, units
        if init == "keras":
            with torch.no_grad():
                for layer in (self[0], self[2], self[4]):
                    nn.init.xavier_uniform_(layer.weight)
                    nn.init.zeros_(layer.bias)

    @staticmethod
    def shape(n_features: int, n_actions: int, units: Sequence[int]) -> dict:
        """Parameter shapes by name (``"0.weight"``, ``"0.bias"``, ...)."""
        u1, u2 = check_units(units)
        return {
            "0.weight": (u1, n_features), "0.bias": (u1,),
            "2.weight": (u2, u1), "2.bias": (u2,),
            "4.weight": (n_actions, u2), "4.bias": (n_actions,),
        }

    @staticmethod
    def n_parameters(n_features: int, n_actions: int, units: Sequence[int]) -> int:
        u1, u2 = check_units(units)
        return n_features * u1 + u1 + u1 * u2 + u2 + n_actions * u2 + n_actions

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        obs = torch.as_tensor(observation)
        if obs.ndim == 0 or obs.shape[-1] != self.n_features:
            raise ValueError(
                f"observation: expected shape [..., {self.n_features}]; got {tuple(obs.shape)}"
            )
        return super().forward(obs.to(self[0].weight.dtype))


def check_init(init) -> str:
    """``init`` is one of :data:`INITS` (the one rule: ``MLP`` and ``make_qnet`` apply it)."""
    if init not in INITS:
        raise ValueError(f"init: expected one of {', '.join(INITS)}; got {init!r}")
    return init


def check_units(units) -> tuple[int, int]:
    """``units`` as a tuple of two positive ints, or ValueError."""
    try:
        items = list(units)
    except TypeError:
        items = None
    if (
        items is None
        or len(items) != 2
        or any(isinstance(u, bool) or not isinstance(u, int) or u < 1 for u in items)
    ):
        raise ValueError(f"units: expected a list of 2 positive ints (u1, u2); got {units!r}")
    return int(items[0]), int(items[1])
