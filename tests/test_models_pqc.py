"""ReuploadingPQC: the fast simulator against PennyLane default.qubit, shapes, dtypes, copies."""

from __future__ import annotations

import copy
import math

import pytest
import torch

try:
    import pennylane as qml  # the test extra installs it; the reference tests must not skip
except ImportError:  # pragma: no cover
    qml = None

from qdrl_torchrl.models import ReuploadingPQC
from qdrl_torchrl.models.pennylane_backend import pennylane_expectations


def _require_pennylane():
    if qml is None:
        pytest.fail("PennyLane is required for the reference tests: pip install qdrl_torchrl[test]")


def _randomise(net: ReuploadingPQC, seed: int) -> ReuploadingPQC:
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        net.theta.copy_(torch.rand(net.theta.shape, generator=g) * 2 * math.pi)
        net.input_scale.copy_(torch.rand(net.input_scale.shape, generator=g) * 3 - 1.5)
        net.output_scale.copy_(torch.rand(net.output_scale.shape, generator=g) * 4 - 2)
    return net


def _states(n, n_features, seed):
    g = torch.Generator().manual_seed(seed)
    return torch.randn(n, n_features, generator=g, dtype=torch.float64) * 3


def _reference(net: ReuploadingPQC, x64: torch.Tensor):
    """Q-values and parameter gradients of sum(Q * weights) by PennyLane default.qubit, float64."""
    ref = copy.deepcopy(net).double()
    q = pennylane_expectations(ref, x64) * ref.output_scale
    weights = torch.linspace(-1, 1, q.numel(), dtype=torch.float64).view_as(q)
    grads = torch.autograd.grad((q * weights).sum(), [ref.theta, ref.input_scale, ref.output_scale])
    return q.detach(), grads, weights


def _fast(net: ReuploadingPQC, x: torch.Tensor, weights: torch.Tensor):
    net.zero_grad(set_to_none=True)
    q = net(x)
    (q * weights.to(q.dtype)).sum().backward()
    return q.detach(), [net.theta.grad, net.input_scale.grad, net.output_scale.grad]


CASES_3Q = [
    # (n_qubits, n_layers, encoding, n_features, n_actions, readout, method)
    (3, 1, "pqc1", 3, 3, "single", "dense"),
    (3, 5, "pqc1", 3, 3, "single", "dense"),
    (3, 36, "pqc1", 3, 3, "single", "dense"),
    (3, 1, "pqc3", 3, 3, "single", "dense"),
    (3, 4, "pqc3", 3, 3, "single", "dense"),
    (3, 24, "pqc3", 3, 3, "single", "dense"),
    (3, 3, "pqc1", 3, 2, "single", "grouped"),
    (3, 3, "pqc3", 3, 3, "single", "grouped"),
    (4, 5, "pqc1", 4, 2, "pairs", "dense"),  # CartPole baseline
    (4, 3, "pqc1", 4, 4, "single", "dense"),  # FrozenLake baseline
    (4, 3, "pqc3", 4, 2, "single", "dense"),
    (2, 3, "pqc1", 2, 2, "single", "dense"),  # no ring-closing CZ for Q = 2
    (5, 2, "pqc3", 7, 3, "single", "grouped"),
]


@pytest.mark.parametrize("case", CASES_3Q, ids=lambda c: "-".join(map(str, c)))
def test_matches_pennylane_values_and_gradients(case):
    _require_pennylane()
    n_q, n_l, enc, n_f, n_a, readout, method = case
    net = _randomise(ReuploadingPQC(n_q, n_l, enc, n_f, n_a, readout=readout, method=method), 7)
    x64 = _states(5, n_f, 3)
    q_ref, g_ref, w = _reference(net, x64)
    # float32 fast backend against the float64 reference
    q, g = _fast(net, x64.float(), w)
    assert q.dtype == torch.float32
    torch.testing.assert_close(q.double(), q_ref, atol=5e-5, rtol=1e-4)
    for a, b in zip(g, g_ref):
        torch.testing.assert_close(a.double(), b, atol=2e-4 * math.sqrt(n_l), rtol=1e-3)
    # the fast backend in float64 is exact
    net64 = copy.deepcopy(net).double()
    q, g = _fast(net64, x64, w)
    torch.testing.assert_close(q, q_ref, atol=1e-12, rtol=1e-10)
    for a, b in zip(g, g_ref):
        torch.testing.assert_close(a, b, atol=1e-11, rtol=1e-9)


@pytest.mark.parametrize("encoding,n_layers", [("pqc1", 1), ("pqc3", 2)])
def test_matches_pennylane_12_qubits(encoding, n_layers):
    """The dynamic world's circuits (12 features, 12 qubits, first 3 measured)."""
    _require_pennylane()
    net = _randomise(ReuploadingPQC(12, n_layers, encoding, 12, 3), 11)
    x64 = _states(2, 12, 5)
    q_ref, g_ref, w = _reference(net, x64)
    q, g = _fast(net, x64.float(), w)
    torch.testing.assert_close(q.double(), q_ref, atol=5e-5, rtol=1e-4)
    for a, b in zip(g, g_ref):
        torch.testing.assert_close(a.double(), b, atol=2e-4, rtol=1e-3)


def test_dense_and_grouped_methods_agree_float64():
    for enc in ("pqc1", "pqc3"):
        a = _randomise(ReuploadingPQC(4, 6, enc, 4, 3, method="dense"), 1).double()
        b = ReuploadingPQC(4, 6, enc, 4, 3, method="grouped").double()
        b.load_state_dict(a.state_dict())
        x = _states(7, 4, 2)
        torch.testing.assert_close(a(x), b(x), atol=1e-12, rtol=1e-10)
        with torch.no_grad():
            torch.testing.assert_close(a(x[:2]), b(x[:2]), atol=1e-12, rtol=1e-10)


def test_pennylane_backend_module_gives_identical_results():
    _require_pennylane()
    fast = _randomise(ReuploadingPQC(3, 4, "pqc3", 3, 3), 2)
    slow = ReuploadingPQC(3, 4, "pqc3", 3, 3, backend="pennylane")
    slow.load_state_dict(fast.state_dict())
    x = _states(6, 3, 1).float()
    torch.testing.assert_close(slow(x), fast(x), atol=1e-5, rtol=1e-5)
    assert slow(x).dtype == torch.float32
    fast64, slow64 = fast.double(), slow.double()
    torch.testing.assert_close(slow64(x.double()), fast64(x.double()), atol=1e-12, rtol=1e-10)


@pytest.mark.parametrize("lead", [(), (1,), (3,), (2, 3)])
def test_batch_dimensions(lead):
    net = _randomise(ReuploadingPQC(3, 3, "pqc1", 3, 3), 0)
    x = torch.randn(*lead, 3)
    q = net(x)
    assert q.shape == (*lead, 3) and q.dtype == torch.float32
    flat = net(x.reshape(-1, 3)).reshape(*lead, 3)
    torch.testing.assert_close(q, flat)
    single = torch.stack([net(s) for s in x.reshape(-1, 3)]).reshape(*lead, 3)
    torch.testing.assert_close(q, single, atol=1e-6, rtol=1e-5)


def test_dtypes():
    net = ReuploadingPQC(3, 2, "pqc3", 3, 3)
    x = torch.randn(4, 3)
    assert net(x).dtype == torch.float32
    # float64 (and integer) input is cast to the parameters' dtype
    torch.testing.assert_close(net(x.double()), net(x))
    assert net(torch.ones(2, 3, dtype=torch.int64)).dtype == torch.float32
    assert net.double()(x).dtype == torch.float64
    assert net(x.double()).dtype == torch.float64


def test_empty_batch():
    net = ReuploadingPQC(3, 2, "pqc1", 3, 3)
    assert net(torch.zeros(0, 3)).shape == (0, 3)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_cpu():  # pragma: no cover - run where a GPU is present
    for n_q, enc in ((3, "pqc1"), (3, "pqc3"), (12, "pqc3")):
        net = _randomise(ReuploadingPQC(n_q, 2, enc, n_q, 3), 0)
        x = torch.randn(5, n_q)
        gpu = copy.deepcopy(net).cuda()
        q = gpu(x.cuda())
        assert q.device.type == "cuda" and q.dtype == torch.float32
        torch.testing.assert_close(q.cpu(), net(x), atol=1e-5, rtol=1e-5)


def test_bad_observation_shape_is_explained():
    net = ReuploadingPQC(3, 1, "pqc1", 3, 3)
    with pytest.raises(ValueError, match="observation: expected shape"):
        net(torch.zeros(2, 4))


def test_parameters_names_shapes_and_initialisation():
    torch.manual_seed(0)
    net = ReuploadingPQC(3, 24, "pqc3", 3, 3)
    names = [n for n, _ in net.named_parameters()]
    assert names == ["theta", "input_scale", "output_scale"]
    assert dict((n, tuple(p.shape)) for n, p in net.named_parameters()) == ReuploadingPQC.shape(3, 24, "pqc3", 3)
    assert net.theta.shape == (25, 3, 3) and net.input_scale.shape == (24, 3, 3)
    assert 0 <= net.theta.min() and net.theta.max() <= math.pi
    assert torch.all(net.input_scale == 1) and torch.all(net.output_scale == 1)
    assert list(net.state_dict()) == names  # no derived buffers in checkpoints
    assert ReuploadingPQC.shape(12, 24, "pqc1", 3)["input_scale"] == (24, 12, 1)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(n_qubits=3, n_layers=2, encoding="pqc2", n_features=3, n_actions=3), "encoding: expected"),
        (dict(n_qubits=3, n_layers=0, encoding="pqc1", n_features=3, n_actions=3), "n_layers: expected"),
        (dict(n_qubits=3, n_layers=2, encoding="pqc1", n_features=3, n_actions=4), "n_actions: expected <= 3"),
        (dict(n_qubits=3, n_layers=2, encoding="pqc1", n_features=3, n_actions=2, readout="pairs"), "n_actions: expected <= 1"),
        (dict(n_qubits=3, n_layers=2, encoding="pqc1", n_features=3, n_actions=2, readout="x"), "readout: expected"),
        (dict(n_qubits=3, n_layers=2, encoding="pqc1", n_features=3, n_actions=2, backend="tfq"), "backend: expected"),
        (dict(n_qubits=3.0, n_layers=2, encoding="pqc1", n_features=3, n_actions=2), "n_qubits: expected an int"),
    ],
)
def test_argument_checks(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ReuploadingPQC(**kwargs)


def test_no_grad_and_inference_mode():
    net = _randomise(ReuploadingPQC(3, 4, "pqc1", 3, 3), 4)
    x = torch.randn(6, 3)
    ref = net(x).detach()
    with torch.no_grad():
        torch.testing.assert_close(net(x), ref)
        torch.testing.assert_close(net(x[0]), ref[0], atol=1e-6, rtol=1e-5)
    with torch.inference_mode():
        torch.testing.assert_close(net(x), ref)


def test_no_grad_cache_follows_parameter_updates():
    """Acting (no_grad) after an optimiser step must see the new parameters."""
    net = _randomise(ReuploadingPQC(3, 4, "pqc3", 3, 3), 4)
    opt = torch.optim.Adam(net.parameters(), lr=0.1)
    x = torch.randn(5, 3)
    for _ in range(3):
        with torch.no_grad():
            before = net(x[0])
        net(x).sum().backward()
        opt.step()
        opt.zero_grad()
        with torch.no_grad():
            after = net(x[0])
        assert not torch.allclose(before, after)
        torch.testing.assert_close(after, net(x[0]).detach())
    # in-place edits outside the optimiser, and .data swaps, are seen too
    with torch.no_grad():
        net(x[0])
        net.theta.add_(0.3)
        torch.testing.assert_close(net(x[0]), net(x[:1])[0], atol=1e-6, rtol=1e-5)
        net.theta.data = net.theta.data + 0.1
        torch.testing.assert_close(net(x[0]), net(x[:1])[0], atol=1e-6, rtol=1e-5)


def test_deepcopy_and_functional_parameter_swap():
    from tensordict import TensorDict

    src = _randomise(ReuploadingPQC(3, 4, "pqc1", 3, 3), 1)
    x = torch.randn(5, 3)
    with torch.no_grad():
        src(x[0])  # fill any acting cache before copying
    dst = copy.deepcopy(src)
    _randomise(dst, 99)
    assert not torch.allclose(dst(x), src(x))
    with torch.no_grad():
        dst(x[0])
    TensorDict.from_module(src).to_module(dst)
    torch.testing.assert_close(dst(x), src(x))
    with torch.no_grad():
        torch.testing.assert_close(dst(x[0]), src(x[0]))
    # temporary swap as a context (what TorchRL's losses do with target parameters)
    other = _randomise(copy.deepcopy(src), 5)
    params = TensorDict.from_module(other)
    with params.to_module(src):
        torch.testing.assert_close(src(x), other(x))
        with torch.no_grad():
            torch.testing.assert_close(src(x[0]), other(x[0]))
    torch.testing.assert_close(src(x), dst(x))


def test_gradients_flow_through_swapped_parameters():
    from tensordict import TensorDict

    net = _randomise(ReuploadingPQC(3, 3, "pqc3", 3, 3), 3)
    params = TensorDict.from_module(net).clone()
    for name in ("theta", "input_scale", "output_scale"):
        params[name] = params[name].detach().requires_grad_()
    with params.to_module(net):
        net(torch.randn(4, 3)).sum().backward()
    assert params["theta"].grad is not None and params["theta"].grad.abs().sum() > 0
    assert net.theta.grad is None


def test_grouped_sub_batches_and_workspace_reuse(monkeypatch):
    """The grouped method splits a CPU batch into cache-sized chunks; results must not depend
    on the split, and repeated calls (pooled buffers) must agree."""
    from qdrl_torchrl.models.simulator import grouped

    net = _randomise(ReuploadingPQC(6, 3, "pqc3", 6, 3), 8).double()
    x = _states(11, 6, 4)
    w = torch.linspace(-1, 1, 33, dtype=torch.float64).view(11, 3)
    q_one, g_one = _fast(net, x, w)
    monkeypatch.setattr(grouped, "CACHE_CHUNK_BYTES", 64 * 8 * 4)  # 4 states per chunk
    for _ in range(2):
        q, g = _fast(net, x, w)
        torch.testing.assert_close(q, q_one, atol=1e-13, rtol=1e-12)
        for a, b in zip(g, g_one):
            torch.testing.assert_close(a, b, atol=1e-12, rtol=1e-11)
    with torch.no_grad():
        torch.testing.assert_close(net(x), q_one, atol=1e-13, rtol=1e-12)
    assert len(net.workspaces) > 0
    net.workspaces.clear()
    assert len(net.workspaces) == 0


@pytest.mark.parametrize("encoding", ["pqc1", "pqc3"])
@pytest.mark.parametrize("n_layers", [1, 2, 5, 12])
def test_gradient_free_paths_match_the_training_path(encoding, n_layers):
    """Acting (1-4 states: matrix-product tree) and larger no-grad batches use other code than
    the differentiable chain; all must agree."""
    net = _randomise(ReuploadingPQC(3, n_layers, encoding, 3, 3), n_layers).double()
    x = _states(9, 3, n_layers)
    ref = net(x).detach()
    with torch.no_grad():
        for n in (1, 2, 4, 9):
            torch.testing.assert_close(net(x[:n]), ref[:n], atol=1e-12, rtol=1e-10)
        torch.testing.assert_close(net(x[3]), ref[3], atol=1e-12, rtol=1e-10)


@pytest.mark.parametrize("encoding", ["pqc1", "pqc3"])
def test_observation_gradients_match_the_grouped_method(encoding):
    """d Q / d s flows through the dense method's fused encoding, with or without trainable
    parameters (the dense method computes it by hand; the grouped one by autograd)."""
    dense = _randomise(ReuploadingPQC(4, 5, encoding, 4, 3, method="dense"), 6).double()
    grouped = ReuploadingPQC(4, 5, encoding, 4, 3, method="grouped").double()
    grouped.load_state_dict(dense.state_dict())
    x = _states(7, 4, 6).requires_grad_()

    def grad_x(net):
        return torch.autograd.grad(net(x).square().sum(), x)[0]

    ref = grad_x(grouped)
    torch.testing.assert_close(grad_x(dense), ref, atol=1e-12, rtol=1e-10)
    dense.requires_grad_(False)
    torch.testing.assert_close(grad_x(dense), ref, atol=1e-12, rtol=1e-10)


def test_dense_forwards_awaiting_backward_do_not_share_buffers():
    """The dense method pools its step buffers (taken by a forward, given back by its
    backward): two forwards in flight, then one backward of both, must give the gradients of
    two separate passes; and a second backward through the same graph is refused."""
    net = _randomise(ReuploadingPQC(3, 4, "pqc3", 3, 3), 7).double()
    x1, x2 = _states(5, 3, 1), _states(5, 3, 2)
    q1, g1 = _fast(net, x1, torch.ones(5, 3))
    q2, g2 = _fast(net, x2, 2 * torch.ones(5, 3))
    net.zero_grad(set_to_none=True)
    a, b = net(x1), net(x2)
    (a.sum() + 2 * b.sum()).backward()
    torch.testing.assert_close(a.detach(), q1)
    torch.testing.assert_close(b.detach(), q2)
    for got, one, two in zip([net.theta.grad, net.input_scale.grad, net.output_scale.grad], g1, g2):
        torch.testing.assert_close(got, one + two, atol=1e-12, rtol=1e-10)
    loss = net(x1).sum()
    loss.backward(retain_graph=True)
    with pytest.raises(RuntimeError, match="expected one backward per forward"):
        loss.backward()


def test_one_qubit_circuit():
    """Q = 1: no CZ ring, a single 2x2 Kronecker factor."""
    _require_pennylane()
    for encoding in ("pqc1", "pqc3"):
        net = _randomise(ReuploadingPQC(1, 3, encoding, 1, 1), 3)
        x64 = _states(4, 1, 3)
        q_ref, g_ref, w = _reference(net, x64)
        q, g = _fast(copy.deepcopy(net).double(), x64, w)
        torch.testing.assert_close(q, q_ref, atol=1e-12, rtol=1e-10)
        for a, b in zip(g, g_ref):
            torch.testing.assert_close(a, b, atol=1e-12, rtol=1e-10)


def test_buffer_pool_is_bounded_and_belongs_to_the_module():
    """Training with many batch sizes must not keep a pooled buffer set for each of them; the
    pool is the module's own (a copy gets an empty one, a second module does not share it)."""
    net = ReuploadingPQC(3, 2, "pqc1", 3, 3)
    pool = net.workspaces
    for batch in range(1, 3 * pool.max_shapes):
        net(torch.randn(batch, 3)).sum().backward()
    assert 0 < len(pool.shapes()) <= pool.max_shapes
    assert 0 < len(pool) <= pool.max_shapes * pool.per_shape
    other = ReuploadingPQC(3, 2, "pqc1", 3, 3)
    assert other.workspaces is not pool and len(other.workspaces) == 0
    assert len(copy.deepcopy(net).workspaces) == 0
