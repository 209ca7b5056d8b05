"""Circuits as data: every preset and random specs against PennyLane default.qubit (float64,
values and gradients, both simulation methods), the presets against their written definitions,
the released feature wiring, the registry and the spec's checks."""

from __future__ import annotations

import copy
import dataclasses
import random

import pytest
import torch

try:
    import pennylane as qml  # the test extra installs it; the reference tests must not skip
except ImportError:  # pragma: no cover
    qml = None

from qdrl_torchrl.models import CircuitSpec, ReuploadingPQC, get_circuit, register_circuit
from qdrl_torchrl.models.circuits import (
    circuit_from_config,
    circuit_names,
    entangler_gates,
    preset_fields,
    released_feature_table,
)
from qdrl_torchrl.models.pennylane_backend import pennylane_expectations
from test_models_pqc import _randomise, _require_pennylane

PRESETS = tuple(preset_fields())


def _all_grads(net, x, q, weights):
    params = [net.theta, net.input_scale, net.output_scale]
    wanted = [p for p in params if p.requires_grad] + [x]
    return torch.autograd.grad((q * weights).sum(), wanted)


def _compare_with_pennylane(spec: CircuitSpec, method: str, seed: int, n_states: int = 4):
    """The fast simulator in float64 against the PennyLane QNode of the same spec."""
    net = _randomise(ReuploadingPQC(spec, method=method), seed).double()
    g = torch.Generator().manual_seed(seed + 1)
    x = (torch.randn(n_states, spec.n_features, generator=g, dtype=torch.float64) * 2).requires_grad_()
    q = net(x)
    ref = pennylane_expectations(net, x) * net.output_scale
    weights = torch.linspace(-1, 1, q.numel(), dtype=torch.float64).view_as(q)
    torch.testing.assert_close(q, ref, atol=1e-12, rtol=1e-10)
    for a, b in zip(_all_grads(net, x, q, weights), _all_grads(net, x, ref, weights)):
        torch.testing.assert_close(a, b, atol=1e-11, rtol=1e-9)
    with torch.no_grad():  # the gradient-free paths (acting: 1-4 states; larger batches)
        torch.testing.assert_close(net(x.detach()), ref.detach(), atol=1e-12, rtol=1e-10)
        torch.testing.assert_close(net(x.detach()[0]), ref.detach()[0], atol=1e-12, rtol=1e-10)


@pytest.mark.parametrize("method", ["dense", "grouped"])
@pytest.mark.parametrize("n_qubits", [3, 5])
@pytest.mark.parametrize("name", PRESETS)
def test_presets_match_pennylane(name, n_qubits, method):
    _require_pennylane()
    spec = get_circuit(name, n_qubits=n_qubits, n_layers=3, n_features=n_qubits, n_actions=3)
    _compare_with_pennylane(spec, method, seed=n_qubits)


def _random_spec(rng: random.Random, n_qubits: int) -> CircuitSpec:
    n_layers, n_features = rng.randint(1, 4), rng.randint(1, 6)
    n_enc = rng.randint(1, 3)
    axes = "xyz"
    enc = tuple("".join(rng.choice(axes) for _ in range(n_enc)) for _ in range(n_qubits))
    table = tuple(tuple(tuple(rng.randrange(n_features) for _ in range(n_enc)) for _ in range(n_qubits))
                  for _ in range(n_layers))
    gates = tuple((rng.choice(("cz", "cnot", "swap")), *rng.sample(range(n_qubits), 2))
                  for _ in range(rng.randint(0, 2 * n_qubits)))
    n_actions = rng.randint(1, 3)
    readout = tuple(tuple(rng.sample(range(n_qubits), rng.randint(1, 3))) for _ in range(n_actions))
    return CircuitSpec(
        n_qubits=n_qubits, n_layers=n_layers, n_features=n_features, encoding_axes=enc,
        feature_table=table, variational_axes="".join(rng.choice(axes) for _ in range(rng.randint(1, 3))),
        entangler=gates, readout=readout, initial_block=rng.random() < 0.7,
        activation=rng.choice(("atan", "identity")), trainable_input_scale=rng.random() < 0.8,
        name="random",
    )


RANDOM_SPECS = [(n_q, i) for n_q in (3, 5) for i in range(6)]


@pytest.mark.parametrize("n_qubits,index", RANDOM_SPECS)
def test_random_specs_match_pennylane(n_qubits, index):
    """Random axes, feature tables, entanglers and readouts (a fixed seed per case)."""
    _require_pennylane()
    spec = _random_spec(random.Random(1000 * n_qubits + index), n_qubits)
    for method in ("dense", "grouped"):
        _compare_with_pennylane(spec, method, seed=index)


def test_random_spec_float32_close_to_float64():
    spec = _random_spec(random.Random(7), 3)
    net = _randomise(ReuploadingPQC(spec), 3)
    x = torch.randn(6, spec.n_features)
    q32 = net(x)
    q64 = copy.deepcopy(net).double()(x.double())
    assert q32.dtype == torch.float32
    torch.testing.assert_close(q32.double(), q64, atol=5e-5, rtol=1e-4)


# --------------------------------------------------------------------------------------------
# presets against their written definitions (PennyLane circuits typed from the definitions)
# --------------------------------------------------------------------------------------------


def _definition(name, theta, lam, x, n_q, n_f):
    """The preset circuits as their documentation states them, gate by gate."""
    n_layers = lam.shape[0]
    atan = qml.math.arctan
    if name in ("pqc1", "pqc3"):
        def block(l):
            for q in range(n_q):
                qml.RX(theta[l, q, 0], wires=q)
                qml.RY(theta[l, q, 1], wires=q)
                qml.RZ(theta[l, q, 2], wires=q)
            for q in range(n_q - 1):
                qml.CZ(wires=[q, q + 1])
            if n_q > 2:
                qml.CZ(wires=[n_q - 1, 0])
        block(0)
        for l in range(1, n_layers + 1):
            for q in range(n_q):
                if name == "pqc1":
                    qml.RX(atan(lam[l - 1, q, 0] * x[q]), wires=q)
                else:
                    f = [(3 * q + k) % n_f for k in range(3)]
                    qml.RX(atan(lam[l - 1, q, 0] * x[f[0]]), wires=q)
                    qml.RY(atan(lam[l - 1, q, 1] * x[f[1]]), wires=q)
                    qml.RX(atan(lam[l - 1, q, 2] * x[f[2]]), wires=q)
            block(l)
    elif name == "hea":
        def block(l):
            for q in range(n_q):
                qml.RY(theta[l, q, 0], wires=q)
                qml.RZ(theta[l, q, 1], wires=q)
            for q in range(n_q - 1):
                qml.CNOT(wires=[q, q + 1])
        block(0)
        for l in range(1, n_layers + 1):
            for q in range(n_q):
                qml.RY(atan(lam[l - 1, q, 0] * x[q % n_f]), wires=q)
            block(l)
    else:  # alltoall
        def block(l):
            for q in range(n_q):
                qml.RZ(theta[l, q, 0], wires=q)
                qml.RY(theta[l, q, 1], wires=q)
            for a in range(n_q):
                for b in range(a + 1, n_q):
                    qml.CZ(wires=[a, b])
        block(0)
        for l in range(1, n_layers + 1):
            for q in range(n_q):
                qml.RY(atan(lam[l - 1, q, 0] * x[q % n_f]), wires=q)
                qml.RZ(atan(lam[l - 1, q, 1] * x[q % n_f]), wires=q)
            block(l)
    return [qml.expval(qml.PauliZ(j)) for j in range(3)]


@pytest.mark.parametrize("name,n_qubits", [("pqc1", 3), ("pqc3", 3), ("pqc3", 4), ("hea", 3), ("hea", 5),
                                           ("alltoall", 4)])
def test_presets_are_their_definitions(name, n_qubits):
    _require_pennylane()
    spec = get_circuit(name, n_qubits=n_qubits, n_layers=2, n_features=n_qubits, n_actions=3)
    net = _randomise(ReuploadingPQC(spec), 5).double()
    dev = qml.device("default.qubit", wires=n_qubits)
    theta, lam = net.theta.detach().numpy(), net.input_scale.detach().numpy()
    qnode = qml.QNode(lambda s: _definition(name, theta, lam, s, n_qubits, n_qubits), dev)
    x = torch.randn(3, n_qubits, dtype=torch.float64)
    want = torch.tensor([[float(v) for v in qnode(s.numpy())] for s in x], dtype=torch.float64)
    torch.testing.assert_close(net(x).detach(), want * net.output_scale.detach(), atol=1e-12, rtol=1e-10)


def test_hea_shapes():
    spec = get_circuit("hea", n_qubits=3, n_layers=20, n_features=3, n_actions=3)
    assert spec.shapes() == {"theta": (21, 3, 2), "input_scale": (20, 3, 1), "output_scale": (3,)}
    assert spec.entangler == (("cnot", 0, 1), ("cnot", 1, 2))
    assert spec.readout == ((0,), (1,), (2,))


@pytest.mark.parametrize("name,layers,n_params", [("pqc1", 36, 444), ("pqc3", 24, 444), ("pqc1", 12, 156),
                                                  ("pqc3", 26, 480)])
def test_paper_parameter_counts(name, layers, n_params):
    spec = get_circuit(name, n_layers=layers, n_features=3, n_actions=3)
    assert spec.n_parameters() == n_params == sum(p.numel() for p in ReuploadingPQC(spec).parameters())
    for n in (name, name + "_released"):
        assert get_circuit(n, n_qubits=12, n_layers=24 if name == "pqc1" else 16, n_features=12,
                           n_actions=3).n_parameters() == 1191


# --------------------------------------------------------------------------------------------
# the released wiring
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name,n_qubits,layers,changed,total", [
    ("pqc1", 3, 36, 75, 108), ("pqc3", 3, 24, 0, 216), ("pqc1", 12, 24, 264, 288), ("pqc3", 12, 16, 420, 576),
])
def test_released_wiring_counts(name, n_qubits, layers, changed, total):
    kw = dict(n_qubits=n_qubits, n_layers=layers, n_features=n_qubits, n_actions=3)
    faithful = torch.tensor(get_circuit(name, **kw).feature_table)
    released = torch.tensor(get_circuit(name + "_released", **kw).feature_table)
    assert faithful.numel() == total
    assert int((faithful != released).sum()) == changed


def test_released_table_by_hand():
    """PQC-1, 3 qubits, 2 layers, worked by hand: symbols in_train_{q}_{l}_0 in slot order
    0_1, 1_1, 2_1, 0_2, 1_2, 2_2 sort as 0_1, 0_2, 1_1, 1_2, 2_1, 2_2, so r = (0, 2, 4, 1, 3, 5),
    r(r(j)) = (0, 4, 3, 2, 1, 5) and the features read are r(r(j)) mod 3."""
    assert released_feature_table(3, 2, 1, 3) == (((0,), (1,), (0,)), ((2,), (1,), (2,)))


# --------------------------------------------------------------------------------------------
# registry and checks
# --------------------------------------------------------------------------------------------


def test_register_a_circuit_and_train_step(monkeypatch):
    # the registry is process-wide: a copy for this test, so no later test sees "my_ring_yz"
    import qdrl_torchrl.models.circuits as circuits

    monkeypatch.setattr(circuits, "_REGISTRY", dict(circuits._REGISTRY))

    def my_builder(*, n_qubits=None, n_layers, n_features, n_actions):
        return circuit_from_config(
            {"name": "my_ring_yz", "encoding": "y", "variational": "yz", "entangler": "ring",
             "entangler_gate": "cnot"},
            n_qubits=n_qubits, n_layers=n_layers, n_features=n_features, n_actions=n_actions)

    assert "my_ring_yz" not in circuit_names()
    register_circuit("my_ring_yz", my_builder)
    with pytest.raises(ValueError, match="expected a new circuit name"):
        register_circuit("my_ring_yz", my_builder)
    net = ReuploadingPQC(3, 4, "my_ring_yz", 3, 3)
    assert net.spec.name == "my_ring_yz" and net.theta.shape == (5, 3, 2)
    net(torch.randn(8, 3)).sum().backward()
    assert net.theta.grad.abs().sum() > 0


def test_spec_round_trips_through_plain_fields():
    spec = get_circuit("pqc3_released", n_qubits=4, n_layers=3, n_features=4, n_actions=2)
    assert CircuitSpec(**spec.to_config()) == spec


def test_entangler_presets():
    assert entangler_gates("ring", 3) == (("cz", 0, 1), ("cz", 1, 2), ("cz", 2, 0))
    assert entangler_gates("ring", 2) == (("cz", 0, 1),)
    assert entangler_gates("chain", 3, "cnot") == (("cnot", 0, 1), ("cnot", 1, 2))
    assert [g[1:] for g in entangler_gates("all_to_all", 4)] == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    assert entangler_gates("none", 5) == ()


def test_input_scale_not_trainable_is_a_buffer():
    spec = dataclasses.replace(get_circuit("pqc1", n_layers=2, n_features=3, n_actions=3),
                               trainable_input_scale=False)
    net = ReuploadingPQC(spec)
    assert [n for n, _ in net.named_parameters()] == ["theta", "output_scale"]
    assert sum(p.numel() for p in net.parameters()) == spec.n_parameters() == 3 * 3 * 3 + 3


BASE = dict(n_qubits=2, n_layers=1, n_features=2, encoding_axes=("x", "x"), feature_table=(((0,), (1,)),),
            readout=((0,),))


@pytest.mark.parametrize("change,match", [
    (dict(n_qubits=0), "n_qubits: expected an int >= 1; got 0"),
    (dict(encoding_axes=("x",)), "encoding_axes: expected 2 strings"),
    (dict(encoding_axes=("x", "w")), r"encoding_axes\[1\]: expected a string of rotation axes"),
    (dict(encoding_axes=("x", "xy")), "expected the same number"),
    (dict(feature_table=(((0,), (1,)), ((0,), (1,)))), r"feature_table: expected shape \(1, 2, 1\); got \(2, 2, 1\)"),
    (dict(feature_table=(((0,), (2,)),)), r"feature_table: expected feature indices in \[0, 2\); got 2"),
    (dict(variational_axes="xq"), "variational_axes: expected"),
    (dict(entangler=(("cy", 0, 1),)), "entangler: expected"),
    (dict(entangler=(("cz", 0, 0),)), "entangler: expected"),
    (dict(entangler=(("cz", 0, 2),)), "entangler: expected"),
    (dict(readout=()), "readout: expected one list"),
    (dict(readout=((0, 0),)), "readout: expected per action"),
    (dict(readout=((3,),)), "readout: expected per action"),
    (dict(activation="tanh"), "activation: expected one of"),
    (dict(initial_block="yes"), "initial_block: expected true or false"),
])
def test_spec_checks(change, match):
    with pytest.raises(ValueError, match=match):
        CircuitSpec(**{**BASE, **change})


@pytest.mark.parametrize("fields,match", [
    ({"name": "a", "encoding": "x", "colour": 1}, r"unknown \['colour'\]"),
    ({"encoding": "x"}, "expected at least the fields name and encoding"),
    ({"name": "a", "encoding": "x", "features": "diagonal"}, "features: expected one of"),
    ({"name": "a", "encoding": "x", "entangler": "star"}, "entangler: expected one of"),
    ({"name": "a", "encoding": "x", "entangler_gate": "iswap"}, "entangler_gate: expected one of"),
    ({"name": "a", "encoding": "x", "readout": "triples"}, "readout: expected single or pairs or per action"),
    ({"name": "a", "encoding": "x", "readout": [[0]]}, "readout: expected 3 qubit lists"),
    ({"name": "a", "encoding": "x", "readout": "pairs"}, "n_actions: expected <= 1 for 3 qubits"),
])
def test_config_checks(fields, match):
    with pytest.raises(ValueError, match=match):
        circuit_from_config(fields, n_layers=2, n_features=3, n_actions=3)


def test_the_presets_are_the_circuit_files():
    """The registry's presets are read from conf/circuit/*.yaml (no second copy in the code)."""
    from omegaconf import OmegaConf

    from qdrl_torchrl.resources import CONF_DIR

    files = sorted(p.stem for p in (CONF_DIR / "circuit").glob("*.yaml"))
    assert sorted(PRESETS) == files and set(files) <= set(circuit_names())
    for name in files:
        fields = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "circuit" / f"{name}.yaml"))
        assert preset_fields()[name] == fields, name
        kw = dict(n_layers=2, n_features=3, n_actions=3)
        assert get_circuit(name, **kw) == circuit_from_config(fields, **kw), name
