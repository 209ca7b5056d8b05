"""Circuit drawing and export to a PennyLane QNode."""

from __future__ import annotations

import numpy as np
import pytest
import torch

try:
    import pennylane as qml
except ImportError:  # pragma: no cover
    qml = None

from qdrl_torchrl.models import ReuploadingPQC, draw_circuit, make_qnet, to_pennylane_qnode


def _require_pennylane():
    if qml is None:
        pytest.fail("PennyLane is required for the export tests: pip install qdrl_torchrl[test]")


def test_draw_pqc1():
    text = draw_circuit(ReuploadingPQC(3, 1, "pqc1", 3, 3))
    lines = text.splitlines()
    assert len(lines) == 3
    assert lines[0].startswith("0: ──RX──RY──RZ──╭●")
    assert "RX[s1]" in lines[1] and lines[1].count("RX") == 3
    assert all(line.endswith("┤  <Z>") for line in lines)
    assert lines[2].count("╰●") == 2  # the ring-closing CZ (2, 0), in both CZ blocks


def test_draw_pqc3_pairs_values_and_truncation():
    net = ReuploadingPQC(4, 5, "pqc3", 4, 2, readout="pairs")
    text = draw_circuit(net, layers=1, decimals=2)
    lines = text.splitlines()
    assert len(lines) == 4 and "···" in lines[0]
    assert "RY[1.00*s0]" in lines[1]  # qubit 1 encodes features 3, 0, 1
    assert f"RX({net.theta[0, 0, 0].item():.2f})" in lines[0]
    assert lines[0].endswith("╭<Z@Z>") and lines[1].endswith("╰<Z@Z>")
    value_module, _ = make_qnet("pqc3", 12, 3, layers=16)
    lines = draw_circuit(value_module, layers=0).splitlines()
    assert len(lines) == 12 and lines[0].startswith(" 0: ")
    assert lines[2].endswith("<Z>") and lines[3].endswith("┤")


def test_draw_rejects_classical_network():
    module, _ = make_qnet("nn", 3, 3, units=[8, 8])
    with pytest.raises(ValueError, match="net: expected a ReuploadingPQC"):
        draw_circuit(module)


@pytest.mark.parametrize("encoding,readout,n_q,n_a", [("pqc1", "single", 3, 3), ("pqc3", "single", 3, 3), ("pqc1", "pairs", 4, 2)])
def test_export_to_qnode_matches(encoding, readout, n_q, n_a):
    _require_pennylane()
    torch.manual_seed(0)
    module, _ = make_qnet(encoding, n_q, n_a, layers=3, readout=readout)
    with torch.no_grad():
        module.module.output_scale.uniform_(-2, 2)
        module.module.input_scale.uniform_(-2, 2)
    qnode = to_pennylane_qnode(module)
    x = torch.randn(4, n_q).double()
    q_fast = module.module.double()(x).detach().numpy()
    assert np.allclose(qnode.q_values(x.numpy()), q_fast, atol=1e-10)
    ev = np.stack([np.asarray(e) for e in qnode(x[0].numpy())])
    assert np.allclose(ev * qnode.output_scale, q_fast[0], atol=1e-10)
    assert "RX" in qml.draw(qnode)(x[0].numpy())


def test_export_runs_on_a_device_with_shots():
    _require_pennylane()
    net = ReuploadingPQC(3, 2, "pqc1", 3, 3)
    qnode = to_pennylane_qnode(net, qml.device("default.qubit", wires=3, seed=1), shots=20000)
    x = np.array([0.5, -1.0, 2.0])
    exact = net.double()(torch.tensor(x)).detach().numpy()
    assert np.allclose(qnode.q_values(x), exact, atol=0.05)


def test_export_of_a_shot_circuit_estimates_with_its_shots():
    # a ShotPQC's expectations are N-shot estimates: its QNode's must be too (multiples of 2/N),
    # unless analytic values are asked for (shots=None)
    _require_pennylane()
    from qdrl_torchrl.models import get_circuit
    from qdrl_torchrl.models.shots import ShotPQC

    net = ShotPQC(get_circuit("pqc1", n_layers=2, n_features=3, n_actions=3), shots=50).double()
    x = np.array([0.5, -1.0, 2.0])
    sampled = np.stack([np.asarray(e) for e in to_pennylane_qnode(net, qml.device("default.qubit", wires=3, seed=3))(x)])
    assert np.allclose(sampled * 25, np.round(sampled * 25), atol=1e-9)
    exact = ReuploadingPQC(net.spec).double()
    exact.load_state_dict(net.state_dict())
    analytic = to_pennylane_qnode(net, shots=None).q_values(x)
    assert np.allclose(analytic, exact(torch.tensor(x)).detach().numpy(), atol=1e-10)
    assert not np.allclose(analytic * 25, np.round(analytic * 25), atol=1e-6)


@pytest.mark.parametrize("circuit,readout,n_q,n_a", [("hea", "single", 3, 3), ("alltoall", "pairs", 4, 2)])
def test_export_of_other_circuits_matches(circuit, readout, n_q, n_a):
    _require_pennylane()
    torch.manual_seed(1)
    module, _ = make_qnet("pqc", n_q, n_a, circuit=circuit, layers=2, readout=readout)
    with torch.no_grad():
        module.module.input_scale.uniform_(-2, 2)
    qnode = to_pennylane_qnode(module)
    x = torch.randn(3, n_q).double()
    assert np.allclose(qnode.q_values(x.numpy()), module.module.double()(x).detach().numpy(), atol=1e-10)


def test_draw_shows_the_spec_gates():
    from qdrl_torchrl.models import CircuitSpec

    spec = CircuitSpec(n_qubits=3, n_layers=1, n_features=2, encoding_axes=("z",) * 3,
                       feature_table=(((1,), (0,), (1,)),), variational_axes="y",
                       entangler=(("cnot", 2, 0), ("swap", 0, 1)), readout=((0, 2),), initial_block=False)
    lines = draw_circuit(ReuploadingPQC(spec)).splitlines()
    assert lines[0].startswith("0: ──RZ[s1]──RY──╭X──╭x")
    assert "RZ[s0]" in lines[1] and "╰x" in lines[1]
    assert "╰●" in lines[2]
    assert lines[0].endswith("┤ ╭<Z@Z>") and lines[2].endswith("┤ ╰<Z@Z>") and lines[1].endswith("┤")


def test_export_of_a_noisy_circuit_keeps_its_noise():
    # the export queues the channels itself; the reference is the Pauli-basis simulator, which
    # tests/test_models_noise.py checks against a hand-written default.mixed circuit
    _require_pennylane()
    from qdrl_torchrl.models import get_circuit
    from qdrl_torchrl.models.noise import NoisyPQC

    torch.manual_seed(2)
    net = NoisyPQC(get_circuit("pqc3", n_layers=2, n_features=3, n_actions=3), noise=0.05).double()
    with torch.no_grad():
        net.input_scale.uniform_(-2, 2)
    qnode = to_pennylane_qnode(net)
    assert qnode.device.name == "default.mixed"
    x = torch.randn(3, 3).double()
    noisy = net(x).detach().numpy()
    assert np.allclose(qnode.q_values(x.numpy()), noisy, atol=1e-10)
    clean = ReuploadingPQC(net.spec).double()
    clean.load_state_dict(net.state_dict())
    assert not np.allclose(noisy, clean(x).detach().numpy(), atol=1e-3)  # the noise is visible


def test_export_refuses_a_stack_and_a_classical_network():
    from qdrl_torchrl.models import StackedReuploadingPQC, get_circuit

    stack = StackedReuploadingPQC(get_circuit("pqc1", n_layers=2, n_features=3, n_actions=3), 4)
    with pytest.raises(ValueError, match=r"got a stack of 4 lockstep members \(export one with module.member\(k\)\)"):
        to_pennylane_qnode(stack)
    module, _ = make_qnet("nn", 3, 3, units=[8, 8])
    with pytest.raises(ValueError, match="module: expected a ReuploadingPQC or a module wrapping one; got"):
        to_pennylane_qnode(module)
