"""make_qnet, parameter counts of every configuration of the paper, Adam groups, TorchRL use."""

from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict

from qdrl_torchrl.models import (
    MLP,
    QuantumValueModule,
    ReuploadingPQC,
    count_parameters,
    make_qnet,
    parameter_groups,
)

NN_UNITS = [(8, 8), (16, 8), (16, 16), (32, 16), (32, 32), (64, 32), (64, 64), (128, 64), (128, 128), (256, 128)]
NN_PARAMS = [131, 227, 387, 707, 1283, 2435, 4611, 8963, 17411, 34307]
PQC1_LAYERS = [12, 15, 18, 21, 24, 27, 30, 33, 36, 39]
PQC3_LAYERS = [8, 10, 12, 14, 16, 18, 20, 22, 24, 26]
PQC_PARAMS = [156, 192, 228, 264, 300, 336, 372, 408, 444, 480]


@pytest.mark.parametrize("units,expected", list(zip(NN_UNITS, NN_PARAMS)))
def test_nn_parameter_counts(units, expected):
    module, n = make_qnet("nn", 3, 3, units=list(units))
    assert n == expected == count_parameters(module) == MLP.n_parameters(3, 3, units)


@pytest.mark.parametrize("arch,layers,expected", [("pqc1", l, p) for l, p in zip(PQC1_LAYERS, PQC_PARAMS)]
                         + [("pqc3", l, p) for l, p in zip(PQC3_LAYERS, PQC_PARAMS)])
def test_pqc_parameter_counts_static_worlds(arch, layers, expected):
    module, n = make_qnet(arch, 3, 3, layers=layers)
    assert n == expected == count_parameters(module)
    assert module.module.n_qubits == 3
    assert ReuploadingPQC.n_parameters(3, layers, arch, 3) == expected


def test_dynamic_world_parameter_counts():
    assert make_qnet("nn", 12, 3, units=[256, 128])[1] == 36611
    for arch, layers in (("pqc1", 24), ("pqc3", 16)):
        module, n = make_qnet(arch, 12, 3, layers=layers)
        assert n == 1191
        assert module.module.n_qubits == 12 and module.module.method == "grouped"
        out = module(TensorDict({"observation": torch.rand(2, 12) * 5}, batch_size=[2]))
        assert out["action_value"].shape == (2, 3)


def test_appendix_baselines():
    cartpole, n = make_qnet("pqc1", 4, 2, layers=5, readout="pairs")
    assert n == 3 * 4 * 6 + 4 * 5 + 2
    assert cartpole.module.spec.readout == ((0, 1), (2, 3))
    frozen, _ = make_qnet("pqc1", 4, 4, layers=15)
    q = frozen(TensorDict({"observation": torch.tensor([[0.0, 3.14159, 0.0, 3.14159]])}, [1]))
    assert q["action_value"].shape == (1, 4)
    assert make_qnet("nn", 4, 2, units=[256, 128])[1] == 4 * 256 + 256 + 256 * 128 + 128 + 2 * 128 + 2


def test_pqc3_feature_mapping_of_the_dynamic_world():
    pqc = make_qnet("pqc3", 12, 3, layers=1)[0].module
    expected = [[(3 * (q % 4) + k) for k in range(3)] for q in range(12)]
    assert all(layer == tuple(map(tuple, expected)) for layer in pqc.spec.feature_table)


@pytest.mark.parametrize(
    "args,kwargs,match",
    [
        (("cnn", 3, 3), dict(layers=2), "arch: expected one of"),
        (("pqc1", 3, 3), dict(), "n_layers: expected an int in 1..200; got None"),
        (("pqc1", 3, 3), dict(layers=0), "n_layers: expected an int in 1..200; got 0"),
        (("pqc1", 3, 3), dict(layers=201), "n_layers: expected an int in 1..200; got 201"),
        (("pqc", 3, 3), dict(layers=2, circuit={"name": "x", "encoding": "x", "n_qubits": 0}),
         "n_qubits: expected an int >= 1; got 0"),
        (("pqc1", 3, 3), dict(layers=2, n_qubits=-3), "n_qubits: expected an int >= 1; got -3"),
        (("pqc1", 3, 3), dict(layers=2, readout=[[0], [1]]), "readout: expected 3 qubit lists"),
        (("pqc1", 3, 3), dict(layers=2, readout=[[0], [1], [3]]), r"readout: expected qubits in \[0, 3\)"),
        (("pqc3", 3, 3), dict(layers=2, units=[8, 8]), "units: expected None"),
        (("nn", 3, 3), dict(layers=2, units=[8, 8]), "layers: expected None"),
        (("nn", 3, 3), dict(), "units: expected a list of 2 positive ints"),
        (("nn", 3, 3), dict(units=[8]), "units: expected a list of 2 positive ints"),
        (("nn", 3, 3), dict(units=[8, 8, 8]), "units: expected a list of 2 positive ints"),
        (("nn", 3, 3), dict(units=[8, 0]), "units: expected a list of 2 positive ints"),
        (("nn", 3, 3), dict(units=8), "units: expected a list of 2 positive ints"),
        (("pqc", 3, 3), dict(layers=2), "circuit: expected a circuit name"),
        (("pqc", 3, 3), dict(layers=2, circuit="pqc9"), "circuit: expected one of"),
        (("pqc", 3, 3), dict(layers=2, circuit={"name": "x", "encoding": "w"}), "encoding_axes"),
        (("pqc1", 3, 3), dict(layers=2, backend="tfq"), "backend: expected one of"),
        (("pqc1", 3, 3), dict(layers=2, readout="triples"), "readout: expected single or pairs or per action"),
        (("pqc1", 3, 4), dict(layers=2), "n_actions: expected <= 3"),
    ],
)
def test_make_qnet_argument_checks(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_qnet(*args, **kwargs)


def test_pennylane_backend_missing_is_explained(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def fake_import(name, *a, **k):
        if name == "pennylane" or name.startswith("pennylane."):
            raise ImportError("No module named 'pennylane'")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(ValueError, match=r"pip install qdrl_torchrl\[pennylane\]"):
        make_qnet("pqc1", 3, 3, layers=2, backend="pennylane")


def test_pennylane_backend_from_builder():
    module, n = make_qnet("pqc3", 3, 3, layers=2, backend="pennylane")
    fast, _ = make_qnet("pqc3", 3, 3, layers=2)
    fast.load_state_dict(module.state_dict())
    td = TensorDict({"observation": torch.randn(4, 3)}, [4])
    torch.testing.assert_close(module(td.clone())["action_value"], fast(td.clone())["action_value"], atol=1e-5, rtol=1e-5)


def test_parameter_groups_pqc_and_nn():
    module, _ = make_qnet("pqc1", 3, 3, layers=4)
    lrs = dict(lr_nn=1e-3, lr_input_scale=1e-2, lr_theta=1e-3, lr_output_scale=1e-1)
    for m in (module, copy.deepcopy(module)):
        groups = parameter_groups(m, **lrs)
        by_name = {g["name"]: g for g in groups}
        assert set(by_name) == {"theta", "input_scale", "output_scale"}
        assert by_name["theta"]["params"][0] is m.module.theta and by_name["theta"]["lr"] == 1e-3
        assert by_name["input_scale"]["params"][0] is m.module.input_scale and by_name["input_scale"]["lr"] == 1e-2
        assert by_name["output_scale"]["lr"] == 1e-1
        torch.optim.Adam(groups)
    nn_module, _ = make_qnet("nn", 3, 3, units=[16, 8])
    groups = parameter_groups(nn_module, **lrs)
    assert [g["name"] for g in groups] == ["nn"] and len(groups[0]["params"]) == 6
    assert groups[0]["lr"] == 1e-3


def test_value_module_with_qvalue_actor_and_tensordict_batches():
    from torchrl.data import OneHot
    from torchrl.modules import QValueActor

    module, _ = make_qnet("pqc3", 3, 3, layers=3)
    assert isinstance(module, QuantumValueModule)
    actor = QValueActor(module, spec=OneHot(3))
    for batch in ([], [1], [3], [2, 3]):
        td = TensorDict({"observation": torch.randn(*batch, 3)}, batch_size=batch)
        out = actor(td)
        assert out["action_value"].shape == (*batch, 3)
        assert out["action"].shape == (*batch, 3)
        assert out["action_value"].dtype == torch.float32
    td = TensorDict({"observation": torch.randn(5, 3, dtype=torch.float64)}, [5])
    assert module(td)["action_value"].dtype == torch.float32


@pytest.mark.parametrize("arch", ["pqc1", "pqc3", "nn"])
def test_double_dqn_loss_with_target_network(arch):
    """DQNLoss deep-copies the value network and swaps target parameters functionally."""
    from torchrl.data import OneHot
    from torchrl.modules import QValueActor
    from torchrl.objectives import DQNLoss, HardUpdate

    kwargs = dict(units=[16, 8]) if arch == "nn" else dict(layers=3)
    module, _ = make_qnet(arch, 3, 3, **kwargs)
    actor = QValueActor(module, spec=OneHot(3))
    loss_fn = DQNLoss(actor, action_space="one_hot", delay_value=True, double_dqn=True)
    updater = HardUpdate(loss_fn, value_network_update_interval=1)
    opt = torch.optim.Adam(parameter_groups(loss_fn))
    n = 8
    action = torch.nn.functional.one_hot(torch.randint(3, (n,)), 3)
    td = TensorDict(
        {
            "observation": torch.randn(n, 3),
            "action": action,
            "next": {
                "observation": torch.randn(n, 3),
                "reward": torch.randn(n, 1),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        [n],
    )
    for _ in range(4):  # HardUpdate(interval=1) copies on every second step: the 2nd and 4th
        loss = loss_fn(td.clone())["loss"]
        assert torch.isfinite(loss)
        loss.backward()
        opt.step()
        opt.zero_grad()
        updater.step()
    # after the hard update, the target network computes what the online network computes
    with loss_fn.target_value_network_params.to_module(loss_fn.value_network):
        with torch.no_grad():
            target_q = loss_fn.value_network(td.clone())["action_value"]
    with torch.no_grad():
        online_q = loss_fn.value_network(td.clone())["action_value"]
    torch.testing.assert_close(target_q, online_q)


def test_circuits_by_name_fields_or_spec_and_their_labels():
    from qdrl_torchrl.models import get_circuit, model_label

    by_alias, n_alias = make_qnet("pqc3", 3, 3, layers=4)
    by_name, n_name = make_qnet("pqc", 3, 3, circuit="pqc3", layers=4)
    spec = get_circuit("pqc3", n_layers=4, n_features=3, n_actions=3)
    by_spec, n_spec = make_qnet("pqc", 3, 3, circuit=spec)
    assert by_alias.module.spec == by_name.module.spec == by_spec.module.spec == spec
    assert n_alias == n_name == n_spec == spec.n_parameters()
    fields = {"name": "ring_yz", "encoding": "y", "variational": "yz", "entangler_gate": "cnot"}
    custom, n = make_qnet("pqc", 3, 3, circuit=fields, layers=5)
    assert custom.module.spec.name == "ring_yz" and n == 3 * 6 * 2 + 3 * 5 + 3
    assert model_label("pqc", circuit=fields, layers=5) == ("ring_yz", "L5")
    assert model_label("pqc", circuit=spec) == ("pqc3", "L4")
    assert model_label("pqc1", layers=36) == ("pqc1", "L36")
    assert model_label("nn", units=[16, 8]) == ("nn", "16x8")
    with pytest.raises(ValueError, match="circuit: expected n_actions == 2"):
        make_qnet("pqc", 3, 2, circuit=spec)


def test_one_route_from_a_name_its_fields_or_the_alias():
    """arch="pqc1", arch="pqc" with circuit="pqc1" and with the fields of conf/circuit/pqc1.yaml
    build the same spec (and, seeded alike, the same parameters)."""
    import torch

    from qdrl_torchrl.models.circuits import preset_fields

    nets = []
    for arch, circuit in (("pqc1", None), ("pqc", "pqc1"), ("pqc", preset_fields()["pqc1"])):
        torch.manual_seed(0)
        nets.append(make_qnet(arch, 4, 2, layers=3, circuit=circuit, n_qubits=4, readout="pairs")[0].module)
    assert nets[0].spec == nets[1].spec == nets[2].spec
    assert nets[0].spec.readout == ((0, 1), (2, 3))
    for other in nets[1:]:
        assert torch.equal(nets[0].theta, other.theta)


def test_readout_as_lists_of_qubit_products():
    net = make_qnet("pqc1", 3, 3, layers=2, readout=[[0, 1], [2], [1, 2]])[0].module
    assert net.spec.readout == ((0, 1), (2,), (1, 2))
    assert net(__import__("torch").zeros(3)).shape == (3,)
