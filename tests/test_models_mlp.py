"""The NN baseline is TorchRL's MLP: the same layers, initialisation and outputs as the layout
written out by hand with torch.nn, plus its argument and shape checks."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from qdrl_torchrl.models import MLP


@pytest.mark.parametrize("units", [(16, 16), (256, 128)])
def test_mlp_is_the_hand_written_layout(units):
    u1, u2 = units
    torch.manual_seed(3)
    reference = nn.Sequential(nn.Linear(3, u1), nn.ReLU(), nn.Linear(u1, u2), nn.ReLU(), nn.Linear(u2, 3))
    torch.manual_seed(3)
    net = MLP(3, 3, units)
    ref_state, state = reference.state_dict(), net.state_dict()
    assert list(state) == list(ref_state)  # checkpoint keys 0.weight ... 4.bias
    assert all(torch.equal(state[k], ref_state[k]) for k in ref_state)
    assert {k: tuple(v.shape) for k, v in state.items()} == MLP.shape(3, 3, units)
    assert sum(p.numel() for p in net.parameters()) == MLP.n_parameters(3, 3, units)
    x = torch.randn(7, 3, dtype=torch.float64)  # cast to the parameters' dtype
    torch.testing.assert_close(net(x), reference(x.float()), rtol=0, atol=0)


def test_mlp_checks_its_arguments_and_input():
    with pytest.raises(ValueError, match=r"units: expected a list of 2 positive ints"):
        MLP(3, 3, (16,))
    with pytest.raises(ValueError, match=r"observation: expected shape \[\.\.\., 3\]; got \(2, 4\)"):
        MLP(3, 3, (8, 8))(torch.zeros(2, 4))
