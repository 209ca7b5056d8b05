"""Depolarizing gate noise in the Pauli basis (models/noise.py) against PennyLane ``default.mixed``
with ``qml.DepolarizingChannel`` after every gate; the stacked (lockstep) noisy circuit against
its members alone."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
import torch

from qdrl_torchrl.models import CircuitSpec, ReuploadingPQC, get_circuit, make_qnet
from qdrl_torchrl.models.noise import NoisyPQC

qml = pytest.importorskip("pennylane")

GATES = {"x": "RX", "y": "RY", "z": "RZ", "cz": "CZ", "cnot": "CNOT", "swap": "SWAP"}


def random_spec(seed: int, n_qubits: int, n_layers: int = 2, n_features: int = 3) -> CircuitSpec:
    rng = random.Random(seed)
    n_enc = rng.randint(1, 2)
    enc = tuple("".join(rng.choice("xyz") for _ in range(n_enc)) for _ in range(n_qubits))
    table = [[[rng.randrange(n_features) for _ in range(n_enc)] for _ in range(n_qubits)] for _ in range(n_layers)]
    gates = [(rng.choice(("cz", "cnot", "swap")), *rng.sample(range(n_qubits), 2))
             for _ in range(rng.randint(1, 4) if n_qubits > 1 else 0)]
    readout = [tuple(sorted(rng.sample(range(n_qubits), rng.randint(1, min(2, n_qubits))))) for _ in range(2)]
    return CircuitSpec(n_qubits=n_qubits, n_layers=n_layers, n_features=n_features, encoding_axes=enc,
                       feature_table=table, variational_axes="".join(rng.choice("xyz") for _ in range(rng.randint(1, 3))),
                       entangler=gates, readout=readout, initial_block=rng.random() < 0.7,
                       activation=rng.choice(("atan", "identity")))


def pennylane_noisy(spec, theta, lam, x, p, interface="numpy", probs=False):
    """The circuit typed gate by gate from ``spec.blocks()``, a DepolarizingChannel after each
    gate on each of its wires, on ``default.mixed``."""
    act = (lambda v: qml.math.arctan(v)) if spec.activation == "atan" else (lambda v: v)
    dev = qml.device("default.mixed", wires=spec.n_qubits)

    @qml.qnode(dev, interface=interface, diff_method="backprop" if interface == "torch" else "best")
    def circuit(theta, lam):
        for kind, i in spec.blocks():
            if kind == "var":
                for q in range(spec.n_qubits):
                    for k, a in enumerate(spec.variational_axes):
                        getattr(qml, GATES[a])(theta[i, q, k], wires=q)
                        qml.DepolarizingChannel(p, wires=q)
            elif kind == "enc":
                for q, axes in enumerate(spec.encoding_axes):
                    for k, a in enumerate(axes):
                        getattr(qml, GATES[a])(act(lam[i, q, k] * x[spec.feature_table[i][q][k]]), wires=q)
                        qml.DepolarizingChannel(p, wires=q)
            else:
                for g, a, b in spec.entangler:
                    getattr(qml, GATES[g])(wires=[a, b])
                    qml.DepolarizingChannel(p, wires=a)
                    qml.DepolarizingChannel(p, wires=b)
        if probs:
            return qml.probs(wires=range(spec.n_qubits))
        out = []
        for qubits in spec.readout:
            obs = qml.PauliZ(qubits[0])
            for q in qubits[1:]:
                obs = obs @ qml.PauliZ(q)
            out.append(qml.expval(obs))
        return out

    return circuit(theta, lam)


def noisy(spec, p, seed):
    torch.manual_seed(seed)
    net = NoisyPQC(spec, noise=p).double()
    with torch.no_grad():
        net.input_scale.uniform_(0.5, 1.5)
    return net


CASES = [(random_spec(s, q), p) for s, q, p in ((11, 1, 0.1), (12, 2, 0.03), (13, 3, 0.2), (14, 4, 0.05), (15, 5, 0.1), (18, 6, 0.02))]
CASES.append((get_circuit("pqc3", n_layers=2, n_features=3, n_actions=3), 1e-3))


@pytest.mark.parametrize("spec,p", CASES, ids=lambda v: f"{v.n_qubits}q" if isinstance(v, CircuitSpec) else str(v))
def test_noisy_expectations_match_pennylane_default_mixed(spec, p):
    net = noisy(spec, p, seed=spec.n_qubits)
    x = torch.randn(2, spec.n_features, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    ours = net.expectations(x).detach().numpy()
    theta, lam = net.theta.detach().numpy(), net.input_scale.detach().numpy()
    ref = np.stack([np.array(pennylane_noisy(spec, theta, lam, xi, p)) for xi in x.numpy()])
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-5)
    assert np.abs(ours - ref).max() < 1e-5


def test_noisy_probabilities_match_pennylane_default_mixed():
    spec = random_spec(16, 3)
    net = noisy(spec, 0.07, seed=3)
    x = torch.randn(2, spec.n_features, dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    theta, lam = net.theta.detach().numpy(), net.input_scale.detach().numpy()
    ref = np.stack([np.array(pennylane_noisy(spec, theta, lam, xi, 0.07, probs=True)) for xi in x.numpy()])
    np.testing.assert_allclose(net.probabilities(x).detach().numpy(), ref, rtol=0, atol=1e-10)


def test_the_rotation_of_a_quaternion_is_its_su2_elements_action_on_paulis():
    from qdrl_torchrl.models.noise import quat_to_so3
    from qdrl_torchrl.models.simulator.common import quat_to_su2

    q = torch.randn(5, 4, dtype=torch.float64)
    q = q / q.norm(dim=-1, keepdim=True)
    u = quat_to_su2(q)
    paulis = [torch.tensor(m, dtype=torch.complex128) for m in ([[0, 1], [1, 0]], [[0, -1j], [1j, 0]], [[1, 0], [0, -1]])]
    # R_ij = Tr(sigma_i U sigma_j U^dagger) / 2
    ref = torch.stack([torch.stack([torch.einsum("ab,zbc,cd,zda->z", si, u, sj, u.mH).real / 2 for sj in paulis], -1)
                       for si in paulis], -2)
    torch.testing.assert_close(quat_to_so3(q), ref, rtol=0, atol=1e-12)


def test_noisy_gradients_match_pennylane_backprop():
    spec = random_spec(17, 3)
    net = noisy(spec, 0.05, seed=4)
    x = torch.randn(1, spec.n_features, dtype=torch.float64)
    w = torch.tensor([0.3, -0.8], dtype=torch.float64)
    (net(x)[0] * w).sum().backward()
    theta = net.theta.detach().clone().requires_grad_()
    lam = net.input_scale.detach().clone().requires_grad_()
    out = pennylane_noisy(spec, theta, lam, x[0], 0.05, interface="torch")
    (torch.stack(list(out)) * w * net.output_scale.detach()).sum().backward()
    torch.testing.assert_close(net.theta.grad, theta.grad, rtol=0, atol=1e-8)
    torch.testing.assert_close(net.input_scale.grad, lam.grad, rtol=0, atol=1e-8)


def test_zero_noise_is_the_noise_free_circuit():
    spec = get_circuit("pqc1", n_layers=3, n_features=3, n_actions=3)
    net = noisy(spec, 0.0, seed=5)
    ref = ReuploadingPQC(spec).double()
    ref.load_state_dict(net.state_dict())
    x = torch.randn(4, 3, dtype=torch.float64)
    torch.testing.assert_close(net(x), ref(x), rtol=0, atol=1e-12)


def test_noise_with_shots_is_unbiased():
    spec = get_circuit("pqc3", n_layers=2, n_features=3, n_actions=3)
    net = noisy(spec, 1e-2, seed=6)
    exact_net = noisy(spec, 1e-2, seed=6)
    net.shots, net.generator = 100, torch.Generator().manual_seed(7)
    x = torch.randn(1, 3, dtype=torch.float64)
    exact = exact_net.expectations(x).detach()[0]
    reps = 3000
    with torch.no_grad():
        e = net(x.expand(reps, 3))
    assert torch.all((e.mean(0) - exact).abs() <= 3 * e.std(0) / math.sqrt(reps))


def test_noise_options_are_checked():
    with pytest.raises(ValueError, match="at most 6 qubits"):
        NoisyPQC(get_circuit("pqc1", n_qubits=7, n_layers=1, n_features=3, n_actions=3), noise=0.1)
    with pytest.raises(ValueError, match="noise: expected"):
        make_qnet("pqc1", 3, 3, layers=1, noise=1.5)
    with pytest.raises(ValueError, match="gradient: expected 'exact' with noise"):
        make_qnet("pqc1", 3, 3, layers=1, noise=0.1, gradient="parameter_shift")
    module, _ = make_qnet("pqc1", 3, 3, layers=1, noise=0.0)
    assert type(module.module) is ReuploadingPQC  # p = 0: today's module
    module, _ = make_qnet("pqc1", 3, 3, layers=1, noise=1e-3)
    assert type(module.module) is NoisyPQC


@pytest.mark.parametrize("spec", [get_circuit("pqc3", n_layers=4, n_features=3, n_actions=3), random_spec(19, 4)],
                         ids=["pqc3", "random-4q"])
def test_a_stacked_noisy_member_is_its_single_circuit_values_and_gradients(spec):
    from qdrl_torchrl.models.noise import StackedNoisyPQC

    singles = [noisy(spec, 0.02, seed=s) for s in range(3)]
    stacked = StackedNoisyPQC.from_modules(singles)
    x = torch.randn(3, 5, spec.n_features, dtype=torch.float64)
    w = torch.randn(3, 5, len(spec.readout), dtype=torch.float64)
    (stacked(x) * w).sum().backward()
    for k, single in enumerate(singles):
        torch.testing.assert_close(stacked(x)[k], single(x[k]), rtol=0, atol=1e-12)
        (single(x[k]) * w[k]).sum().backward()
        for name in ("theta", "input_scale", "output_scale"):
            torch.testing.assert_close(getattr(stacked, name).grad[k], getattr(single, name).grad, rtol=0, atol=1e-12)
        assert stacked.member(k).state_dict().keys() == single.state_dict().keys()
        torch.testing.assert_close(stacked.member(k).theta, single.theta, rtol=0, atol=0)


def test_stacking_refuses_shots_and_mixed_noise():
    from qdrl_torchrl.models.noise import StackedNoisyPQC

    spec = get_circuit("pqc3", n_layers=2, n_features=3, n_actions=3)
    with pytest.raises(ValueError, match=r"modules\[1\].noise: expected that of modules\[0\] \(0.01\); got 0.02"):
        StackedNoisyPQC.from_modules([NoisyPQC(spec, noise=0.01), NoisyPQC(spec, noise=0.02)])
    with pytest.raises(ValueError, match=r"modules\[0\].shots: expected None"):
        StackedNoisyPQC.from_modules([NoisyPQC(spec, noise=0.01, shots=100)])
    with pytest.raises(ValueError, match=r"modules\[0\]: expected a NoisyPQC; got ReuploadingPQC"):
        StackedNoisyPQC.from_modules([ReuploadingPQC(spec)])
