"""StackedReuploadingPQC: K circuits of one spec with a member axis, against K separate
ReuploadingPQC modules (values, gradients, acting cache) and PennyLane."""

from __future__ import annotations

import copy
import dataclasses
import math

import pytest
import torch

try:
    import pennylane as qml  # the test extra installs it; the reference test must not skip
except ImportError:  # pragma: no cover
    qml = None

from qdrl_torchrl.models import ReuploadingPQC, StackedReuploadingPQC, circuit_names, parameter_groups
from qdrl_torchrl.models.pqc import spec_from_arguments

NAMES = ("theta", "input_scale", "output_scale")
TOL = {"atol": 1e-5, "rtol": 1e-5}  # float32


def _randomised(spec, method, n_members, seed, dtype=torch.float32):
    """K single modules with random parameters of wide range (seeded)."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(n_members):
        m = ReuploadingPQC(spec, method=method).to(dtype)
        with torch.no_grad():
            m.theta.copy_(torch.rand(m.theta.shape, generator=g) * 2 * math.pi)
            if spec.trainable_input_scale:
                m.input_scale.copy_(torch.rand(m.input_scale.shape, generator=g) * 3 - 1.5)
            m.output_scale.copy_(torch.rand(m.output_scale.shape, generator=g) * 4 - 2)
        out.append(m)
    return out


def _loss(q: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """``mean_b f(q_b)``, a non-linear ``f`` (a squared TD-like error) of one member's outputs."""
    return ((q * w).sum(-1) - 0.3).square().mean()


def _singles_reference(singles, x, w):
    """Outputs and gradients (parameters, observations) of each single module on its batch."""
    outs, grads = [], []
    for m, xk, wk in zip(singles, x, w):
        m.zero_grad(set_to_none=True)
        xk = xk.clone().requires_grad_(True)
        q = m(xk)
        _loss(q, wk).backward()
        outs.append(q.detach())
        grads.append([getattr(m, n).grad for n in NAMES] + [xk.grad])
    return outs, grads


def _assert_matches_singles(stacked, singles, x, w, tol=TOL):
    """``stacked`` on ``x (K, B, F)`` against the singles: values, the gradients of ``sum_k
    mean_b f(out[k])`` and the gradient-free paths (a batch per member and one state each)."""
    outs, grads = _singles_reference(singles, x, w)
    stacked.zero_grad(set_to_none=True)
    xs = x.clone().requires_grad_(True)
    q = stacked(xs)
    sum(_loss(q[k], w[k]) for k in range(len(singles))).backward()
    for k in range(len(singles)):
        torch.testing.assert_close(q[k].detach(), outs[k], **tol)
        for name, g in zip(NAMES, grads[k]):
            g_st = getattr(stacked, name).grad
            if g is None:  # a fixed input scale
                assert g_st is None, name
            else:
                torch.testing.assert_close(g_st[k], g, **tol, msg=lambda m, n=name: f"{n}: {m}")
        torch.testing.assert_close(xs.grad[k], grads[k][3], **tol)
    with torch.no_grad():
        acted = stacked(x[:, 0])  # [K, F] -> [K, n_actions]
        batch = stacked(x)
        for k, m in enumerate(singles):
            torch.testing.assert_close(acted[k], m(x[k, 0]), **tol)
            torch.testing.assert_close(batch[k], m(x[k]), **tol)


def _inputs(n_members, batch, spec, seed, dtype=torch.float32):
    g = torch.Generator().manual_seed(seed)
    x = (torch.randn(n_members, batch, spec.n_features, generator=g) * 2).to(dtype)
    w = torch.randn(n_members, batch, spec.n_actions, generator=g).to(dtype)
    return x, w


# every preset, both readouts (single on 3 qubits, pairs on 4), both methods
PRESET_SPECS = [(name, readout) for name in circuit_names() for readout in ("single", "pairs")]


def _preset_spec(name, readout, n_layers=3):
    n_qubits, n_actions = (3, 3) if readout == "single" else (4, 2)
    return spec_from_arguments(n_qubits, n_layers, name, n_qubits, n_actions, readout)


@pytest.mark.parametrize("method", ["dense", "grouped"])
@pytest.mark.parametrize("n_members", [1, 3])
@pytest.mark.parametrize("case", PRESET_SPECS, ids=lambda c: "-".join(c))
def test_matches_single_modules_for_every_preset(case, n_members, method):
    spec = _preset_spec(*case)
    singles = _randomised(spec, method, n_members, seed=11)
    stacked = StackedReuploadingPQC.from_modules(singles)
    assert stacked.method == method
    for batch in (1, 64):
        x, w = _inputs(n_members, batch, spec, seed=batch)
        _assert_matches_singles(stacked, singles, x, w)


VARIANTS = {
    "fixed_input_scale": {"trainable_input_scale": False},
    "no_initial_block": {"initial_block": False},
    "identity_activation": {"activation": "identity"},
}


@pytest.mark.parametrize("method", ["dense", "grouped"])
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_matches_single_modules_for_spec_variants(variant, method):
    spec = dataclasses.replace(_preset_spec("pqc3", "single"), **VARIANTS[variant])
    singles = _randomised(spec, method, 3, seed=5)
    stacked = StackedReuploadingPQC.from_modules(singles)
    x, w = _inputs(3, 9, spec, seed=2)
    _assert_matches_singles(stacked, singles, x, w)
    if not spec.trainable_input_scale:
        assert "input_scale" not in dict(stacked.named_parameters())


@pytest.mark.parametrize("method", ["dense", "grouped"])
def test_matches_single_modules_more_features_than_qubits(method):
    """5 qubits reading 7 features (a gathered feature table) and two qubit groups."""
    spec = spec_from_arguments(5, 2, "pqc3", 7, 3)
    singles = _randomised(spec, method, 3, seed=8)
    x, w = _inputs(3, 6, spec, seed=4)
    _assert_matches_singles(StackedReuploadingPQC.from_modules(singles), singles, x, w)


def test_a_member_depends_on_its_own_parameters_only():
    """Guard against members mixed up or summed: perturbing member 1 changes only its outputs."""
    spec = _preset_spec("pqc1", "single")
    for method in ("dense", "grouped"):
        stacked = StackedReuploadingPQC.from_modules(_randomised(spec, method, 3, seed=1))
        x, _ = _inputs(3, 4, spec, seed=0)
        before = stacked(x).detach()
        with torch.no_grad():
            stacked.theta[1].add_(0.5)
        after = stacked(x).detach()
        assert torch.equal(after[0], before[0]) and torch.equal(after[2], before[2])
        assert not torch.allclose(after[1], before[1])


def test_float64_agrees_to_rounding():
    spec = _preset_spec("pqc3", "single", n_layers=5)
    for method in ("dense", "grouped"):
        singles = _randomised(spec, method, 3, seed=3, dtype=torch.float64)
        stacked = StackedReuploadingPQC.from_modules(singles)
        assert stacked.theta.dtype == torch.float64
        x, w = _inputs(3, 7, spec, seed=3, dtype=torch.float64)
        _assert_matches_singles(stacked, singles, x, w, tol={"atol": 1e-12, "rtol": 1e-10})


def test_grouped_sub_batches_across_member_boundaries(monkeypatch):
    """CPU sub-batches of the grouped method cut through members (5 states a chunk, 7 per
    member): every member's start-state gradient must still be its own."""
    from qdrl_torchrl.models.simulator import grouped

    spec = _preset_spec("pqc1", "pairs")  # 4 qubits: 16 amplitudes
    singles = _randomised(spec, "grouped", 3, seed=6)
    stacked = StackedReuploadingPQC.from_modules(singles)
    x, w = _inputs(3, 7, spec, seed=6)
    monkeypatch.setattr(grouped, "CACHE_CHUNK_BYTES", 16 * 8 * 5)
    _assert_matches_singles(stacked, singles, x, w)


def test_dqn_shaped_update_matches_single_modules():
    """Online forwards on s and s' (both awaiting backward), a gradient-free target forward on s',
    one backward of a double-DQN loss: the stacked gradients are the singles'."""
    spec = _preset_spec("pqc1", "single", n_layers=4)
    for method in ("dense", "grouped"):
        online = _randomised(spec, method, 3, seed=2)
        target = _randomised(spec, method, 3, seed=9)
        st_online, st_target = (StackedReuploadingPQC.from_modules(m) for m in (online, target))
        s, _ = _inputs(3, 16, spec, seed=1)
        s2, _ = _inputs(3, 16, spec, seed=2)
        action = torch.randint(0, 3, (3, 16, 1), generator=torch.Generator().manual_seed(0))

        def loss(q, q2, q_target):
            a2 = q2.argmax(-1, keepdim=True)
            y = 0.9 * q_target.gather(-1, a2).squeeze(-1) + 1.0
            return (q.gather(-1, action_k).squeeze(-1) - y).square().mean()

        grads = []
        for k in range(3):
            action_k = action[k]
            with torch.no_grad():
                qt = target[k](s2[k])
            loss(online[k](s[k]), online[k](s2[k]), qt).backward()
            grads.append([getattr(online[k], n).grad for n in NAMES])
        q, q2 = st_online(s), st_online(s2)
        with torch.no_grad():
            qt = st_target(s2)
        total = 0
        for k in range(3):
            action_k = action[k]
            total = total + loss(q[k], q2[k], qt[k])
        total.backward()
        for k in range(3):
            for name, g in zip(NAMES, grads[k]):
                torch.testing.assert_close(getattr(st_online, name).grad[k], g, **TOL)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_single_modules():  # pragma: no cover - run where a GPU is present
    for method, case in (("dense", ("pqc3", "single")), ("grouped", ("pqc1", "pairs"))):
        spec = _preset_spec(*case)
        singles = [m.cuda() for m in _randomised(spec, method, 3, seed=3)]
        stacked = StackedReuploadingPQC.from_modules(singles)
        assert stacked.theta.is_cuda
        x, w = _inputs(3, 64, spec, seed=3)
        _assert_matches_singles(stacked, singles, x.cuda(), w.cuda())


# --- the acting cache ---------------------------------------------------------------------


@pytest.mark.parametrize("method", ["dense", "grouped"])
def test_acting_cache_follows_optimizer_steps(method):
    """Act, step the optimiser, act again: the stacked module sees the new parameters exactly
    as the singles do (same Adam steps on both)."""
    spec = _preset_spec("pqc3", "single", n_layers=4)
    singles = _randomised(spec, method, 3, seed=4)
    stacked = StackedReuploadingPQC.from_modules(singles)
    opt_single = [torch.optim.Adam(parameter_groups(m), lr=0.05) for m in singles]
    opt_stacked = torch.optim.Adam(parameter_groups(stacked), lr=0.05)
    x, w = _inputs(3, 8, spec, seed=7)
    for _ in range(3):
        with torch.no_grad():
            before = stacked(x[:, 0])
        stacked.zero_grad()
        sum(_loss(q, wk) for q, wk in zip(stacked(x), w)).backward()
        opt_stacked.step()
        for m, opt, xk, wk in zip(singles, opt_single, x, w):
            opt.zero_grad()
            _loss(m(xk), wk).backward()
            opt.step()
        with torch.no_grad():
            after = stacked(x[:, 0])
            assert not torch.allclose(before, after)
            for k, m in enumerate(singles):
                torch.testing.assert_close(after[k], m(x[k, 0]), atol=1e-4, rtol=1e-4)
            torch.testing.assert_close(after, stacked(x[:, :1])[:, 0].detach(), **TOL)
    # in-place edits outside the optimiser, and .data swaps, are seen too
    with torch.no_grad():
        stacked(x[:, 0])
        stacked.theta[2].add_(0.3)
        torch.testing.assert_close(stacked(x[:, 0]), stacked(x[:, :5])[:, 0], **TOL)
        stacked.theta.data = stacked.theta.data + 0.1
        torch.testing.assert_close(stacked(x[:, 0]), stacked(x[:, :5])[:, 0], **TOL)


def test_functional_parameter_swap_and_deepcopy():
    """A deep copy (a target network) and TensorDict parameter swaps (TorchRL's losses)."""
    from tensordict import TensorDict

    spec = _preset_spec("pqc1", "single", n_layers=4)
    src = StackedReuploadingPQC.from_modules(_randomised(spec, "dense", 3, seed=1))
    x, _ = _inputs(3, 5, spec, seed=1)
    with torch.no_grad():
        src(x[:, 0])  # fill the acting cache before copying
    dst = copy.deepcopy(src)
    with torch.no_grad():
        dst.theta.add_(1.0)
        assert not torch.allclose(dst(x[:, 0]), src(x[:, 0]))
    other = StackedReuploadingPQC.from_modules(_randomised(spec, "dense", 3, seed=2))
    with TensorDict.from_module(other).to_module(src):
        torch.testing.assert_close(src(x), other(x))
        with torch.no_grad():
            torch.testing.assert_close(src(x[:, 0]), other(x[:, 0]))
    with torch.no_grad():
        dst.theta.sub_(1.0)
        torch.testing.assert_close(src(x[:, 0]), dst(x[:, 0]))


def test_a_failed_vmap_leaves_the_acting_caches_clean():
    """torch.func.vmap is not supported by the simulator (out= products); a failed attempt must
    leave no wrapped tensor in a cache (which would break every later gradient-free call)."""
    from torch.func import functional_call, stack_module_state, vmap

    spec = _preset_spec("pqc1", "single")
    singles = _randomised(spec, "dense", 3, seed=1)
    stacks = [StackedReuploadingPQC.from_modules(singles[:2]), StackedReuploadingPQC.from_modules(singles[1:])]
    x = torch.randn(3, 2, 3)  # vmapped over dim 0: a single's [2, 3] batch, a stack's [K=2, 3]
    for net, group in ((singles[0], singles), (stacks[0], stacks * 2)):
        params, buffers = stack_module_state(group[:3])
        expected = net(x[0]).detach()
        with torch.no_grad(), pytest.raises(RuntimeError):
            vmap(lambda p, b, xx, net=net: functional_call(net, (p, b), (xx,)))(params, buffers, x)
        with torch.no_grad():
            torch.testing.assert_close(net(x[0]), expected, **TOL)


# --- construction, members, shapes ----------------------------------------------------------


def test_from_modules_member_and_unstack_round_trip():
    spec = _preset_spec("pqc3", "single")
    singles = _randomised(spec, "dense", 3, seed=2)
    stacked = StackedReuploadingPQC.from_modules(singles)
    shapes = spec.shapes()
    assert stacked.theta.shape == (3, *shapes["theta"])
    assert stacked.input_scale.shape == (3, *shapes["input_scale"])
    assert stacked.output_scale.shape == (3, *shapes["output_scale"])
    assert [g["name"] for g in parameter_groups(stacked)] == ["input_scale", "theta", "output_scale"]
    # copied, not shared
    saved = singles[0].theta.detach().clone()
    with torch.no_grad():
        singles[0].theta.add_(1.0)
    assert torch.equal(stacked.theta[0], saved)
    with torch.no_grad():
        singles[0].theta.copy_(saved)
    back = stacked.unstack()
    assert len(back) == 3
    x = torch.randn(4, 3)
    for m, b in zip(singles, back):
        assert isinstance(b, ReuploadingPQC) and b.spec == m.spec and b.method == m.method
        assert b.state_dict().keys() == m.state_dict().keys()
        for name, t in m.state_dict().items():
            assert torch.equal(b.state_dict()[name], t), name
        assert torch.equal(b(x), m(x))
    assert torch.equal(stacked.member(-1).theta, singles[2].theta)
    fresh = StackedReuploadingPQC(spec, 2)
    assert fresh.theta.shape[0] == 2 and 0 <= fresh.theta.min() and fresh.theta.max() <= math.pi
    assert not torch.equal(fresh.theta[0], fresh.theta[1])


def test_observation_shapes():
    spec = _preset_spec("pqc1", "single")
    stacked = StackedReuploadingPQC.from_modules(_randomised(spec, "dense", 2, seed=0))
    x = torch.randn(2, 4, 5, 3)
    q = stacked(x)
    assert q.shape == (2, 4, 5, 3)
    torch.testing.assert_close(q, stacked(x.reshape(2, 20, 3)).reshape(2, 4, 5, 3))
    assert stacked(torch.zeros(2, 0, 3)).shape == (2, 0, 3)
    assert stacked(torch.zeros(2, 3, dtype=torch.float64)).dtype == torch.float32


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda s: s(torch.zeros(3, 3)), r"observation: expected shape \[2, \.\.\., 3\]"),
        (lambda s: s(torch.zeros(2, 4)), r"observation: expected shape"),
        (lambda s: s(torch.zeros(3)), r"observation: expected shape"),
        (lambda s: s.member(2), r"k: expected an int in \[0, 2\)"),
    ],
)
def test_argument_checks(make, match):
    spec = _preset_spec("pqc1", "single")
    with pytest.raises(ValueError, match=match):
        make(StackedReuploadingPQC(spec, 2))


def test_constructor_checks():
    spec = _preset_spec("pqc1", "single")
    with pytest.raises(ValueError, match="n_members: expected an int >= 1; got 0"):
        StackedReuploadingPQC(spec, 0)
    with pytest.raises(ValueError, match="spec: expected a CircuitSpec"):
        StackedReuploadingPQC(3, 2)
    with pytest.raises(ValueError, match="modules: expected a non-empty sequence"):
        StackedReuploadingPQC.from_modules([])

    class Subclass(ReuploadingPQC):
        pass

    with pytest.raises(ValueError, match=r"modules\[1\]: expected a ReuploadingPQC .*; got Subclass"):
        StackedReuploadingPQC.from_modules([ReuploadingPQC(spec), Subclass(spec)])
    other = spec_from_arguments(3, 4, "pqc1", 3, 3)
    with pytest.raises(ValueError, match=r"modules\[1\]\.spec: expected that of modules\[0\]"):
        StackedReuploadingPQC.from_modules([ReuploadingPQC(spec), ReuploadingPQC(other)])
    with pytest.raises(ValueError, match=r"modules\[1\]\.method"):
        StackedReuploadingPQC.from_modules([ReuploadingPQC(spec), ReuploadingPQC(spec, method="grouped")])


def test_a_second_backward_is_refused():
    spec = _preset_spec("pqc1", "single")
    stacked = StackedReuploadingPQC(spec, 2)
    q = stacked(torch.randn(2, 3, 3)).sum()
    q.backward(retain_graph=True)
    with pytest.raises(RuntimeError, match="expected one backward per forward"):
        q.backward()


# --- PennyLane ------------------------------------------------------------------------------


def test_matches_pennylane_reference():
    """float64: the fast stacked module (both methods), the stacked PennyLane backend and each
    member's PennyLane default.qubit circuit agree, values and parameter gradients."""
    if qml is None:
        pytest.fail("PennyLane is required for the reference tests: pip install qdrl_torchrl[test]")
    from qdrl_torchrl.models.pennylane_backend import pennylane_expectations

    spec = _preset_spec("pqc3", "single", n_layers=2)
    singles = _randomised(spec, "dense", 2, seed=12, dtype=torch.float64)
    x, w = _inputs(2, 4, spec, seed=12, dtype=torch.float64)
    ref_q, ref_g = [], []
    for m, xk, wk in zip(singles, x, w):
        q = pennylane_expectations(m, xk) * m.output_scale
        ref_g.append(torch.autograd.grad(_loss(q, wk), [getattr(m, n) for n in NAMES]))
        ref_q.append(q.detach())
    dense = StackedReuploadingPQC.from_modules(singles)
    grouped = StackedReuploadingPQC(spec, 2, method="grouped").double()
    by_pennylane = StackedReuploadingPQC(spec, 2, backend="pennylane").double()
    for other in (grouped, by_pennylane):
        other.load_state_dict(dense.state_dict())
    for stacked in (dense, grouped, by_pennylane):
        q = stacked(x)
        grads = torch.autograd.grad(sum(_loss(q[k], w[k]) for k in range(2)), [getattr(stacked, n) for n in NAMES])
        for k in range(2):
            torch.testing.assert_close(q[k].detach(), ref_q[k], atol=1e-10, rtol=1e-9)
            for g, r in zip(grads, ref_g[k]):
                torch.testing.assert_close(g[k], r, atol=1e-10, rtol=1e-9)
