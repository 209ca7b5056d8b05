"""K MLPs of one shape with a leading member axis: one batched matmul per layer evaluates the
classical Q-functions of K lockstep members (same config, different seeds)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from qdrl_torchrl.models.mlp import MLP

__all__ = ["StackedMLP"]

LAYERS = (0, 2, 4)  # the Linear layers of MLP (ReLU between them)


class StackedMLP(nn.Module):
    r"""K :class:`~qdrl_torchrl.models.mlp.MLP` of one shape as one module.

    Member ``k`` computes ``Linear_k(|s|, u1) - ReLU - Linear_k(u1, u2) - ReLU - Linear_k(u2, |A|)``
    with its own weights; each layer is one ``torch.baddbmm`` over the members.

    ================ ============================
    name             shape
    ================ ============================
    ``weight_<i>``   ``(K, out_i, in_i)``
    ``bias_<i>``     ``(K, out_i)``
    ================ ============================

    with ``i`` in 0, 2, 4 (the single MLP's layer indices; ``member(k)`` gives the MLP whose
    ``<i>.weight``, ``<i>.bias`` are member ``k``'s).

    Shapes: ``forward(obs)`` takes ``[K, *batch, n_features]`` (``[K, n_features]`` for acting)
    and returns ``[K, *batch, n_actions]``, in the parameters' dtype.

    Example:
        >>> singles = [MLP(3, 3, (16, 8)) for _ in range(4)]
        >>> net = StackedMLP.from_modules(singles)
        >>> net(torch.zeros(4, 64, 3)).shape, net(torch.zeros(4, 3)).shape
        (torch.Size([4, 64, 3]), torch.Size([4, 3]))
        >>> torch.allclose(net(torch.ones(4, 3))[2], singles[2](torch.ones(3)), atol=1e-6)
        True
    """

    def __init__(self, n_members: int, n_features: int, n_actions: int, units: Sequence[int]):
        super().__init__()
        if isinstance(n_members, bool) or not isinstance(n_members, int) or n_members < 1:
            raise ValueError(f"n_members: expected an int >= 1; got {n_members!r}")
        shapes = MLP.shape(n_features, n_actions, units)
        self.n_members, self.n_features, self.n_actions = n_members, n_features, n_actions
        self.units = tuple(int(u) for u in units)
        for i in LAYERS:
            self.register_parameter(f"weight_{i}", nn.Parameter(torch.empty(n_members, *shapes[f"{i}.weight"])))
            self.register_parameter(f"bias_{i}", nn.Parameter(torch.empty(n_members, *shapes[f"{i}.bias"])))

    @classmethod
    def from_modules(cls, modules: Sequence[MLP]) -> StackedMLP:
        """The members ``modules`` (MLPs of one shape) stacked, their parameters copied."""
        first = modules[0]
        if any((m.n_features, m.n_actions, m.units) != (first.n_features, first.n_actions, first.units)
               for m in modules):
            raise ValueError("modules: expected MLPs of one shape; got "
                             f"{sorted({(m.n_features, m.units, m.n_actions) for m in modules})}")
        net = cls(len(modules), first.n_features, first.n_actions, first.units)
        with torch.no_grad():
            for i in LAYERS:
                getattr(net, f"weight_{i}").copy_(torch.stack([m[i].weight for m in modules]))
                getattr(net, f"bias_{i}").copy_(torch.stack([m[i].bias for m in modules]))
        return net.to(first[0].weight.dtype)

    def member(self, k: int) -> MLP:
        """Member ``k`` as a single :class:`MLP` (its parameters copied)."""
        net = MLP(self.n_features, self.n_actions, self.units).to(self.weight_0.dtype)
        net.load_state_dict(self.member_state_dict(k))
        return net

    def member_state_dict(self, k: int) -> dict[str, torch.Tensor]:
        """Member ``k``'s parameters under the single MLP's names (``"0.weight"``, ...)."""
        out = {}
        for i in LAYERS:
            out[f"{i}.weight"] = getattr(self, f"weight_{i}")[k].detach().clone()
            out[f"{i}.bias"] = getattr(self, f"bias_{i}")[k].detach().clone()
        return out

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        x = torch.as_tensor(observation)
        if x.ndim < 2 or x.shape[0] != self.n_members or x.shape[-1] != self.n_features:
            raise ValueError(f"observation: expected shape [{self.n_members}, ..., {self.n_features}]; "
                             f"got {tuple(x.shape)}")
        batch = x.shape[1:-1]
        h = x.to(self.weight_0.dtype).reshape(self.n_members, -1, self.n_features)
        for n, i in enumerate(LAYERS):
            weight, bias = getattr(self, f"weight_{i}"), getattr(self, f"bias_{i}")
            h = torch.baddbmm(bias.unsqueeze(1), h, weight.transpose(1, 2))
            if n < len(LAYERS) - 1:
                h = torch.relu(h)
        return h.reshape(self.n_members, *batch, self.n_actions)
