"""Exact, batched, noise-free state-vector simulation of the re-uploading PQCs.

The circuits of SPEC.md section 2 (Hohenfeld et al. 2024, eq. (6)-(9)) have one structure:

.. math::

    |\\psi(s)\\rangle = \\prod_{l=1}^{L} \\big[W_l\\, E_l(s)\\big]\\, W_0 |0\\ldots0\\rangle,
    \\qquad W_l = U_\\text{ent}\\, U_\\text{par}(\\theta_l),

where every single-qubit gate is an element of SU(2).  We write an SU(2) element as a unit
quaternion ``(w, x, y, z)``,

.. math::  U = w\\,I + x\\,(-iX) + y\\,(-iY) + z\\,(-iZ),

so that ``RX(a) = (cos a/2, sin a/2, 0, 0)``, ``RY``/``RZ`` alike, and gate products are
quaternion products (Hamilton's rules hold for ``i=-iX, j=-iY, k=-iZ``).  Everything is real
arithmetic until the state vector.

Two simulation methods, chosen by the number of qubits (see ``docs/MODELS.md`` for the why):

``dense`` (up to 4 qubits; the static worlds, CartPole, FrozenLake).
    Every encoding rotation is turned into a *diagonal* phase between fixed basis changes,
    ``RX(a) = H RZ(a) H`` and ``RY(b) = (SH) RZ(b) (SH)^dagger``, and the rotations of one layer
    act on all qubits at once: ``D(a) = diag_k exp(-i/2 sum_q a_q z_q(k))``.  So a layer is
    ``n_enc`` steps ``psi <- M (D psi)`` (PQC-1: 1, PQC-3: 3), where ``D`` is the only per-sample
    part (one complex broadcast product on states ``(B, 2^Q)``) and ``M`` is a fixed ``2^Q x
    2^Q`` complex matrix: a Clifford basis change, or the layer's ``U_ent U_par(theta_l)`` with
    the Hadamards around it folded in (one matmul, whatever the batch).  All phases come from one
    affine map and one cosine, all ``theta``-dependent matrices from ~15 small operations.  A
    hand-written backward (:class:`DenseChain`) replays the chain with the conjugated adjoint
    (two operations per step, no conjugate copies) and gets every gradient from a few batched
    operations at the end: a phase angle's is ``1/2 sum_k z_q(k) Im(h_k psi_k)`` at its step, a
    ``theta`` angle's a Pauli generator moved to the end of its qubit's ``U_par`` and read off
    the batch-summed cross matrix of each layer.

``grouped`` (any number of qubits; the 12-qubit dynamic world).
    A complex state ``(B, 2^Q)``.  Per layer and sample, every qubit's gate ``U_par(theta) E(s)``
    is one SU(2) element; qubits are grouped (3 at a time) and a group's Kronecker product is one
    per-sample ``8 x 8`` complex matrix, applied with one batched matmul that also rotates the
    group to the front of the memory layout (so no permutation copies are ever made).  The CZ
    ring is one sign vector.  A hand-written backward (:class:`GroupedChain`) replays the chain
    with the conjugated adjoint state and reads every gate gradient off one cross matrix per
    group and layer.  On a CPU the batch runs in sub-batches that fit the L2 cache, and the state
    buffers are pooled across calls.

Both methods are exact (noise-free state vectors, exact expectation values); in float64 they
agree with PennyLane's ``default.qubit`` to ~1e-15.  Double backward is not supported.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch

__all__ = [
    "quat_mul",
    "quat_rx",
    "quat_ry",
    "quat_rz",
    "cz_ring_pairs",
    "cz_ring_signs",
    "DenseChain",
    "DensePlan",
    "GroupedChain",
    "clear_workspaces",
    "grouped_state",
]

# --------------------------------------------------------------------------------------------
# quaternion helpers (real arithmetic, autograd friendly)
# --------------------------------------------------------------------------------------------


def quat_mul(p: torch.Tensor, q: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """Hamilton product ``p q`` of quaternions stacked on ``dim`` (gate ``p`` applied after ``q``)."""
    pw, px, py, pz = p.unbind(dim)
    qw, qx, qy, qz = q.unbind(dim)
    return torch.stack(
        (
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ),
        dim,
    )


def _axis_quat(angle: torch.Tensor, axis: int, dim: int) -> torch.Tensor:
    half = 0.5 * angle
    c, s = torch.cos(half), torch.sin(half)
    z = torch.zeros_like(c)
    comps = [c, z, z, z]
    comps[axis] = s
    return torch.stack(comps, dim)


def quat_rx(angle: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """RX(angle) = exp(-i angle X / 2) as a quaternion stacked on ``dim``."""
    return _axis_quat(angle, 1, dim)


def quat_ry(angle: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """RY(angle) as a quaternion stacked on ``dim``."""
    return _axis_quat(angle, 2, dim)


def quat_rz(angle: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """RZ(angle) as a quaternion stacked on ``dim``."""
    return _axis_quat(angle, 3, dim)


def param_quaternions(theta: torch.Tensor) -> torch.Tensor:
    """``RZ(t2) RY(t1) RX(t0)`` as quaternions ``(..., 4)`` for angles ``theta (..., 3)``."""
    half = 0.5 * theta
    c0, c1, c2 = torch.cos(half).unbind(-1)
    s0, s1, s2 = torch.sin(half).unbind(-1)
    cc, ss, cs, sc = c2 * c1, s2 * s1, c2 * s1, s2 * c1
    return torch.stack((cc * c0 + ss * s0, cc * s0 - ss * c0, cs * c0 + sc * s0, sc * c0 - cs * s0), -1)


def quat_to_su2(q: torch.Tensor) -> torch.Tensor:
    """Quaternion ``(..., 4)`` to its complex 2x2 matrix ``(..., 2, 2)``:
    ``[[w - iz, -y - ix], [y - ix, w + iz]]``."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        (
            torch.stack((torch.complex(w, -z), torch.complex(-y, -x)), -1),
            torch.stack((torch.complex(y, -x), torch.complex(w, z)), -1),
        ),
        -2,
    )


# --------------------------------------------------------------------------------------------
# fixed matrices (built once, in float64, then cast)
# --------------------------------------------------------------------------------------------

_PAULI_MINUS_I = {
    # -iP for P in I, X, Y, Z (the quaternion basis 1, i, j, k)
    0: torch.tensor([[1, 0], [0, 1]], dtype=torch.complex128),
    1: torch.tensor([[0, -1j], [-1j, 0]], dtype=torch.complex128),
    2: torch.tensor([[0, -1], [1, 0]], dtype=torch.complex128),
    3: torch.tensor([[-1j, 0], [0, 1j]], dtype=torch.complex128),
}


def cz_ring_pairs(n_qubits: int) -> list[tuple[int, int]]:
    """CZ pairs of U_ent: (0,1), ..., (Q-2, Q-1) and, for Q > 2, (Q-1, 0)."""
    pairs = [(q, q + 1) for q in range(n_qubits - 1)]
    if n_qubits > 2:
        pairs.append((n_qubits - 1, 0))
    return pairs


def bit(index: torch.Tensor, qubit: int, n_qubits: int) -> torch.Tensor:
    """Bit of ``qubit`` in a basis index (wire 0 is the most significant bit, as in PennyLane)."""
    return (index >> (n_qubits - 1 - qubit)) & 1


def cz_ring_signs(n_qubits: int) -> torch.Tensor:
    """Diagonal of U_ent (+-1, float64, shape ``(2^Q,)``)."""
    idx = torch.arange(2**n_qubits)
    par = torch.zeros_like(idx)
    for a, b in cz_ring_pairs(n_qubits):
        par = par + bit(idx, a, n_qubits) * bit(idx, b, n_qubits)
    return (1 - 2 * (par % 2)).to(torch.float64)


def z_readout_matrix(n_qubits: int, readout: str, n_actions: int) -> torch.Tensor:
    """``(2^Q, n_actions)`` float64 matrix of Z-observable eigenvalues: column j is <Z_j>
    (``readout="single"``) or <Z_{2j} Z_{2j+1}> (``readout="pairs"``)."""
    idx = torch.arange(2**n_qubits)
    z = [1 - 2 * bit(idx, q, n_qubits) for q in range(n_qubits)]
    if readout == "single":
        cols = [z[j] for j in range(n_actions)]
    else:
        cols = [z[2 * j] * z[2 * j + 1] for j in range(n_actions)]
    return torch.stack(cols, 1).to(torch.float64)


def _embed(ops: dict[int, torch.Tensor], n_qubits: int) -> torch.Tensor:
    out = torch.ones(1, 1, dtype=torch.complex128)
    eye = _PAULI_MINUS_I[0]
    for q in range(n_qubits):
        out = torch.kron(out, ops.get(q, eye))
    return out


# --------------------------------------------------------------------------------------------
# pooled buffers (both methods)
# --------------------------------------------------------------------------------------------

_WORKSPACES: dict[tuple, list[torch.Tensor]] = {}
_WORKSPACES_PER_KEY = 2


def _take_workspace(shape, dtype, device) -> torch.Tensor:
    """A buffer from the pool (reused so that large state buffers are not page-faulted in anew
    on every call; a fresh 6 MB state costs about 1 ms of page faults on a CPU)."""
    free = _WORKSPACES.get((tuple(shape), dtype, str(device)))
    return free.pop() if free else torch.empty(shape, dtype=dtype, device=device)


def _give_workspace(t: torch.Tensor) -> None:
    free = _WORKSPACES.setdefault((tuple(t.shape), t.dtype, str(t.device)), [])
    if len(free) < _WORKSPACES_PER_KEY:
        free.append(t)


def clear_workspaces() -> None:
    """Release the pooled state buffers of both methods."""
    _WORKSPACES.clear()


def _take_steps(shape, dtype, device) -> tuple[torch.Tensor, tuple[torch.Tensor, ...]]:
    """A pooled buffer and its views along dim 0, made once per buffer (making 72 views costs
    ~50 us, as much as the 72 products that write into them).  Give back with
    ``_give_steps(buffer_and_views)``."""
    free = _WORKSPACES.get((tuple(shape), dtype, str(device), "steps"))
    if free:
        return free.pop()
    t = torch.empty(shape, dtype=dtype, device=device)
    return t, t.unbind(0)


def _give_steps(entry: tuple[torch.Tensor, tuple[torch.Tensor, ...]]) -> None:
    t = entry[0]
    key = (tuple(t.shape), t.dtype, str(t.device), "steps")
    if key not in _WORKSPACES:
        shapes = [k for k in _WORKSPACES if k[-1] == "steps"]
        if len(shapes) >= _DENSE_POOL_SHAPES:  # many batch sizes: forget the oldest shape
            del _WORKSPACES[shapes[0]]
    free = _WORKSPACES.setdefault(key, [])
    if len(free) < _DENSE_POOL:
        free.append(entry)


_DENSE_POOL = 4  # buffers of one shape kept: a forward holds 2, its backward 1 more
_DENSE_POOL_SHAPES = 8  # shapes kept (a training run uses one or two batch sizes)


# --------------------------------------------------------------------------------------------
# dense method
# --------------------------------------------------------------------------------------------

_S_GATE = torch.tensor([[1, 0], [0, 1j]], dtype=torch.complex128)
_H_UNNORMALISED = torch.tensor([[1, 1], [1, -1]], dtype=torch.complex128)  # sqrt(2) H


def _all_qubits(gate: torch.Tensor, n_qubits: int) -> torch.Tensor:
    """``gate`` on every qubit: ``gate^{(x) Q}``."""
    return _embed(dict.fromkeys(range(n_qubits), gate), n_qubits)


def _upar_monomial_matrix() -> torch.Tensor:
    """``(8, 4)`` complex: the entries of ``RZ(t2) RY(t1) RX(t0)`` (row-major ``2 x 2``) as linear
    forms in the monomials ``m[i0, i1, i2] = f_i0(t0/2) f_i1(t1/2) f_i2(t2/2)``, ``f = (cos, sin)``
    (``R_P(t) = cos(t/2) I + sin(t/2) (-iP)``, so every coefficient is 0, +-1 or +-i)."""
    eye, (x, y, z) = _PAULI_MINUS_I[0], (_PAULI_MINUS_I[p] for p in (1, 2, 3))
    rows = [
        (p2 @ p1 @ p0).reshape(4)
        for p0, p1, p2 in itertools.product((eye, x), (eye, y), (eye, z))
    ]
    return torch.stack(rows)


class DensePlan:
    """The sample- and parameter-independent matrices of the dense method for one circuit shape.

    ``encoding`` is ``"rx"`` (one RX per qubit and layer) or ``"su2"`` (``RX(a)``, ``RY(b)``,
    ``RX(c)`` per qubit, in time order).  With ``RX(a) = H RZ(a) H`` and ``RY(b) = (SH) RZ(b)
    (SH)^dagger`` a layer's encoding on all qubits is, in time order,

        H^Q, D(a), [H S^dagger H]^Q, D(b), [H S H]^Q, D(c), H^Q      (PQC-3)
        H^Q, D(a), H^Q                                               (PQC-1)

    where ``D(a) = diag_k exp(-i/2 sum_q a_q z_q(k))`` is *diagonal*: the only per-sample work.
    The trailing ``H^Q`` is folded into the layer's ``U_ent U_par(theta_l)`` and the next layer's
    leading ``H^Q`` (see :func:`dense_fixed_matrices`).

    Every stored entry is exact in float32 (dyadic rationals: see the Hadamards below), so
    ``module.double()`` loses nothing.  Complex matrices are stored as ``view_as_real`` pairs, so
    that ``.double()``/``.float()`` cast them like any other buffer; :meth:`named_tensors` gives
    float64.
    """

    COMPLEX = ("between", "hadamard", "hadamard_cz", "theta_forms", "upar_monomials")

    def __init__(self, n_qubits: int, n_layers: int, encoding: str):
        self.n_qubits, self.n_layers, self.encoding = n_qubits, n_layers, encoding
        self.n_enc = 1 if encoding == "rx" else 3
        n = 2**n_qubits
        s, h = _S_GATE, _H_UNNORMALISED
        between = [h @ s.conj().t() @ h / 2, h @ s @ h / 2][: self.n_enc - 1]  # H S^dagger H, H S H
        self.between = torch.stack([_all_qubits(g, n_qubits) for g in between]) if between else (
            torch.zeros(0, n, n, dtype=torch.complex128)
        )
        # H^Q = 2^(-Q/2) h_u with h_u = [[1, 1], [1, -1]]^Q: the chain starts from h_u (not
        # H^Q) and ends with 2^(-Q) h_u (not H^Q), so every stored entry is exact (dyadic) in
        # float32 and the two 2^(Q/2) cancel; intermediate states are scaled by 2^(Q/2), which
        # leaves every gradient formula below unchanged (states and adjoints scale inversely)
        h_u = _all_qubits(_H_UNNORMALISED, n_qubits)
        self.cz = cz_ring_signs(n_qubits)
        self.hadamard = h_u * 2.0**-n_qubits  # 2^(-Q/2) H^Q: after U_par(theta_l), l >= 1
        self.hadamard_cz = h_u * self.cz  # 2^(Q/2) H^Q U_ent: before the next layer
        idx = torch.arange(n)
        z = torch.stack([1 - 2 * bit(idx, q, n_qubits) for q in range(n_qubits)])
        z_half = 0.5 * z.to(torch.float64)  # D(a)_k = exp(-i (z_half^T a)_k)
        # phases as interleaved (Re, Im) = (cos x, cos(x + pi/2)) of x = z_half^T a: one affine
        # map and one cosine give view_as_real(D) directly; odd entries take the pi/2
        self.phase_map = z_half.repeat_interleave(2, 1)  # (Q, 2n)
        self.phase_odd = torch.arange(2 * n, dtype=torch.float64) % 2  # (2n,)
        # gradient: 1/2 sum_k z_q(k) Im(w_k) from view_as_real(w) flattened (Im at odd places)
        self.phase_grad_map = self.phase_map.t() * self.phase_odd[:, None]  # (2n, Q)
        self.upar_monomials = _upar_monomial_matrix()
        # theta gradients: hs = 1/2 Re tr((-i sigma_q) C) with C = V X V^H the batch-summed cross
        # matrix just after U_par, read off X = sum_b psi_out g_out^H after the layer's fixed
        # matrix (V = U_ent H^Q, or U_ent for the last layer):
        # 1/2 Re tr(A X) with A = V^H (-i sigma_q) V
        gens = torch.stack(
            [_embed({q: _PAULI_MINUS_I[p]}, n_qubits) for p in (1, 2, 3) for q in range(n_qubits)]
        )  # (3Q, n, n), sigma-major
        cz = torch.diag(self.cz).to(torch.complex128)
        forms = []
        for v, norm in ((cz @ h_u, 2.0**-n_qubits), (cz, 1.0)):  # norm: of H^Q, twice
            a = v.conj().t() @ gens @ v
            forms.append(0.5 * norm * a.transpose(-1, -2).reshape(3 * n_qubits, n * n).t())
        self.theta_forms = torch.stack([forms[0]] * n_layers + [forms[1]])  # (L+1, n*n, 3Q)

    def named_tensors(self) -> dict[str, torch.Tensor]:
        """Buffers for a module: real float64 tensors (complex ones as ``view_as_real``)."""
        out = {}
        for name in self.COMPLEX + ("cz", "phase_map", "phase_odd", "phase_grad_map"):
            t = getattr(self, name)
            out[name] = torch.view_as_real(t.to(torch.complex128)).contiguous() if name in self.COMPLEX else t
        return out


def dense_fixed_matrices(theta, upar_monomials, hadamard, hadamard_cz, cz):
    """The ``theta``-dependent matrices of the dense method: the start state ``H^Q U_ent
    U_par(theta_0)|0>`` ``(n,)`` and the per-layer matrices ``K_l = H^Q U_ent U_par(theta_l) H^Q``
    (``l < L``) and ``K_L = U_ent U_par(theta_L) H^Q`` ``(L, n, n)``, complex, with the start
    scaled by ``2^(Q/2)`` and ``K_L`` by ``2^(-Q/2)`` (see :class:`DensePlan`).  About 15 small
    operations: every qubit's ``U_par`` by one product of trig monomials with a fixed matrix, one
    Kronecker product per qubit, three matmuls."""
    half = 0.5 * theta
    f = torch.stack((torch.cos(half), torch.sin(half)), -1)  # (L+1, Q, 3, 2)
    f0, f1, f2 = f.unbind(-2)
    mono = (f0[..., :, None, None] * f1[..., None, :, None] * f2[..., None, None, :]).flatten(-3)
    upar = (mono.to(upar_monomials.dtype) @ upar_monomials).unflatten(-1, (2, 2))  # (L+1, Q, 2, 2)
    u = _kron_batched(list(upar.unbind(1)))  # U_par(theta_l) on all qubits
    m = u[1:] @ hadamard
    k = hadamard_cz @ m
    k[-1] = cz[:, None] * m[-1]
    return hadamard_cz @ u[0, :, 0], k


def dense_angles(input_scale: torch.Tensor, feats: torch.Tensor, derivative: bool = False):
    """Encoding angles ``phi = atan(lambda s)`` in the dense method's layout ``(L, n_enc, B, Q)``
    from ``input_scale (L, Q, n_enc)`` and the features each rotation reads, ``feats (n_enc, B,
    Q)``; with ``derivative``, also ``atan'(lambda s) = 1 / (1 + (lambda s)^2)`` (else ``None``)."""
    n_layers, n_qubits, n_enc = input_scale.shape
    shape = (n_layers, n_enc, feats.shape[1], n_qubits)
    x = torch.empty(shape, dtype=feats.dtype, device=feats.device)  # (this layout, always)
    torch.mul(input_scale.transpose(1, 2).unsqueeze(2), feats, out=x)
    slope = x.square().add_(1).reciprocal_() if derivative else None
    return x.atan_(), slope


def dense_phases(phi: torch.Tensor, phase_map: torch.Tensor, phase_odd: torch.Tensor, out=None):
    """Diagonals of the encoding phases from angles ``phi (L, n_enc, B, Q)``, in time order:
    ``(L * n_enc, B, 2^Q)`` complex, ``D_k = exp(-i/2 sum_q phi_q z_q(k))``: one affine map
    (``phase_map``, ``phase_odd``: see :class:`DensePlan`) and one cosine, whose output already is
    the interleaved ``(Re, Im)`` of ``D``.  ``out`` (complex, contiguous), if given, receives it."""
    n_layers, n_enc, batch, n_qubits = phi.shape
    if out is None:
        shape = (n_layers * n_enc, batch, 2**n_qubits)
        out = torch.empty(shape, dtype=phase_map.dtype.to_complex(), device=phi.device)
    x = torch.view_as_real(out).view(-1, 2 ** (n_qubits + 1))
    torch.addmm(phase_odd * (0.5 * math.pi), phi.reshape(-1, n_qubits), phase_map, out=x)
    x.cos_()
    return out


def _step_matrices(between: torch.Tensor, k: torch.Tensor) -> list[torch.Tensor]:
    """The fixed matrix after each diagonal, in time order: per layer ``between..., K_l``."""
    fixed = list(between.unbind(0))
    return [m for k_l in k.unbind(0) for m in (*fixed, k_l)]


def dense_run(start: torch.Tensor, between: torch.Tensor, k: torch.Tensor, phases: torch.Tensor):
    """Final states ``(B, n)`` (complex, no autograd): ``psi <- M_i (D_i psi)`` for every step
    (states are rows: ``psi <- (D_i psi) M_i^T``)."""
    buf = phases.new_empty(3, *phases.shape[1:])  # after the diagonal; two alternating outputs
    views = buf.unbind(0)
    psi = start.unsqueeze(0)
    mats_t = _step_matrices(between.mT.contiguous(), k.mT.contiguous())
    for i, (d, m_t) in enumerate(zip(phases.unbind(0), mats_t)):
        torch.mul(d, psi, out=views[0])
        psi = torch.mm(views[0], m_t, out=views[1 + i % 2])
    return psi


def dense_tree(start: torch.Tensor, between: torch.Tensor, k: torch.Tensor, phases: torch.Tensor):
    """Final states ``(B, n)`` for a few samples (no autograd): per-sample layer matrices
    ``T_l = K_l D_c F D_b F' D_a`` multiplied pairwise (``log2 L`` batched products, not ``L``)."""
    n_layers = k.shape[0]
    n_enc = between.shape[0] + 1
    batch, n = phases.shape[1:]
    d = phases.view(n_layers, n_enc, batch, n).transpose(1, 2)  # (L, B, n_enc, n)
    mats = None
    for j in range(n_enc):
        nxt = between[j] if j < n_enc - 1 else k.unsqueeze(1)
        dj = d[:, :, j]
        mats = nxt * dj.unsqueeze(-2) if mats is None else nxt @ (dj.unsqueeze(-1) * mats)
    while mats.shape[0] > 1:  # later layers on the left
        m = mats.shape[0]
        pairs = torch.matmul(mats[1 : m - m % 2 : 2], mats[0 : m - m % 2 : 2])
        mats = torch.cat((pairs, mats[m - 1 :]), 0) if m % 2 else pairs
    return mats[0] @ start


class DenseChain(torch.autograd.Function):
    """Basis-state probabilities ``|psi_k|^2`` ``(B, n)`` of the dense method's final states,
    with a hand-written backward.

    Inputs: ``theta (L+1, Q, 3)``, ``input_scale (L, Q, n_enc)`` and the features each encoding
    rotation reads, ``feats (n_enc, B, Q)`` (see :func:`dense_angles`), then the plan's complex
    ``between, upar_monomials, hadamard, hadamard_cz, theta_forms`` and real ``cz,
    phase_map, phase_odd, phase_grad_map`` (see :class:`DensePlan`).  Differentiable in ``theta``,
    ``input_scale`` and ``feats``.

    Forward: ``L * n_enc`` steps ``psi <- M_i (D_i psi)``, one complex broadcast product and one
    ``n x n`` matmul each, on states stored as rows ``(B, n)`` (so the phases come out of one
    matmul in place), keeping the state after every matmul.

    Backward: with PyTorch's convention for complex gradients (``g = dL/dRe + i dL/dIm``) the
    adjoint runs back as ``g <- conj(D_i) M_i^H g``; we run its conjugate ``h = conj(g)``, which
    needs no conjugated copies: ``h <- D_i (M_i^T h)``.  A phase angle's gradient is
    ``1/2 sum_k z_q(k) Im(h_k psi_k)`` at its diagonal, for all steps in one product.  A
    ``theta`` angle's derivative is a Pauli generator moved to the end of its qubit's ``U_par``:
    ``1/2 Re tr((-i n.sigma_q) C_l)``, with ``C_l`` the batch-summed cross matrix just after
    ``U_par(theta_l)``, read off the stored states and adjoints after ``K_l`` (one batched product)
    by a fixed linear map (``theta_forms``).  No matrix gradient is formed.  The step buffers are
    pooled (taken by the forward, given back by its backward).
    """

    @staticmethod
    def forward(  # noqa: D102
        ctx, theta, input_scale, feats, between, upar_monomials, hadamard, hadamard_cz,
        theta_forms, cz, phase_map, phase_odd, phase_grad_map,
    ):
        start, k = dense_fixed_matrices(theta, upar_monomials, hadamard, hadamard_cz, cz)
        phi, slope = dense_angles(input_scale, feats, any(ctx.needs_input_grad[1:3]))
        n_layers, n_enc, batch, n_qubits = phi.shape
        n_steps, n = n_layers * n_enc, 2**n_qubits
        dtype, device = start.dtype, start.device
        # the phases, and the states at the start and after each fixed matrix (the states after
        # the diagonals are not kept: the phase gradients need only h_m psi_m, see backward)
        shapes = ((n_steps, batch, n), (n_steps + 1, batch, n))
        pooled = [_take_steps(shape, dtype, device) for shape in shapes]
        (phases, phases_l), (states, states_l) = pooled
        dense_phases(phi, phase_map, phase_odd, out=phases)
        psi = states_l[0]
        psi.copy_(start.expand(batch, n))
        scratch = phases.new_empty(batch, n)  # reused by every step: stays in the L1 cache
        mats_t = _step_matrices(between.mT.contiguous(), k.mT.contiguous())
        for d, m_t, out in zip(phases_l, mats_t, states_l[1:]):
            torch.mul(d, psi, out=scratch)
            psi = torch.mm(scratch, m_t, out=out)  # (a transposed view would cost 50% more)
        ctx.save_for_backward(theta, input_scale, feats, k, between, theta_forms, phase_grad_map)
        ctx.slope = slope  # (an intermediate)
        ctx.pooled = pooled
        return psi.real.square() + psi.imag.square()

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):  # noqa: D102
        theta, input_scale, feats, k, between, theta_forms, phase_grad_map = ctx.saved_tensors
        pooled = ctx.pooled
        if pooled is None:
            raise RuntimeError(
                "DenseChain: expected one backward per forward (its stored states are released "
                "after the first); got a second (retain_graph=True is not supported)"
            )
        ctx.pooled = None
        (phases, phases_l), (states, states_l) = pooled
        n_steps, batch, n = phases.shape
        n_layers, n_enc = k.shape[0], between.shape[0] + 1
        # h: the conjugated adjoint at the start and after each fixed matrix
        pooled.append(_take_steps(states.shape, states.dtype, states.device))
        h_all, h_l = pooled[2]
        # d|psi|^2 = 2 Re(conj(psi) dpsi): g = 2 psi grad, h = conj(g)
        h = torch.conj_physical(states_l[-1], out=h_l[n_steps]).mul_(grad).mul_(2)
        scratch = phases.new_empty(batch, n)
        mats = _step_matrices(between, k)
        for m, d, out in zip(reversed(mats), reversed(phases_l), reversed(h_l[:-1])):
            torch.mm(h, m, out=scratch)
            h = torch.mul(d, scratch, out=out)
        g_theta = g_scale = g_feats = None
        if ctx.needs_input_grad[0]:
            # X_l = sum_b psi g^H = sum_b psi h^T at the start and after every K_l
            cross = torch.bmm(states[::n_enc].transpose(1, 2), h_all[::n_enc])  # (L+1, n, n)
            hs = torch.bmm(cross.view(n_layers + 1, 1, n * n), theta_forms).real  # (L+1, 1, 3Q)
            g_theta = _theta_gradient(theta, hs.view(n_layers + 1, 3, -1).transpose(1, 2))
        if ctx.needs_input_grad[1] or ctx.needs_input_grad[2]:
            # h psi just after diagonal i equals (h psi) just before it: h_l[i] * states_l[i]
            w = torch.mul(h_all[:-1], states[:-1], out=phases)
            g_phi = torch.view_as_real(w).view(-1, 2 * n) @ phase_grad_map  # (n_steps * B, Q)
            g_x = g_phi.view(n_layers, n_enc, batch, -1).mul_(ctx.slope)  # d L / d (lambda s)
            if ctx.needs_input_grad[1]:
                g_scale = (g_x * feats).sum(2).transpose(1, 2)  # (L, Q, n_enc)
            if ctx.needs_input_grad[2]:
                g_feats = (g_x * input_scale.transpose(1, 2).unsqueeze(2)).sum(0)  # (n_enc, B, Q)
        for entry in pooled:
            _give_steps(entry)
        return (g_theta, g_scale, g_feats) + (None,) * 9


def _theta_gradient(theta: torch.Tensor, hs: torch.Tensor) -> torch.Tensor:
    """``d L / d theta`` from ``hs (L+1, Q, 3) = 1/2 Re <g_c, (-i sigma_q) psi_c>`` (summed over
    the batch, just after U_par): the axes of RX(t0), RY(t1), RZ(t2) moved to the end of U_par
    are R_z(t2) R_y(t1) x = (c1 c2, c1 s2, -s1), R_z(t2) y = (-s2, c2, 0) and z."""
    c1, s1 = torch.cos(theta[..., 1]), torch.sin(theta[..., 1])
    c2, s2 = torch.cos(theta[..., 2]), torch.sin(theta[..., 2])
    hx, hy, hz = hs.unbind(-1)
    return torch.stack((c1 * (c2 * hx + s2 * hy) - s1 * hz, c2 * hy - s2 * hx, hz), -1)


# --------------------------------------------------------------------------------------------
# grouped method
# --------------------------------------------------------------------------------------------


def _kron_batched(mats: Sequence[torch.Tensor]) -> torch.Tensor:
    """Kronecker product over a list of ``(..., 2, 2)`` complex matrices -> ``(..., 2^k, 2^k)``."""
    out = mats[0]
    for m in mats[1:]:
        n = out.shape[-1] * m.shape[-1]
        out = (out[..., :, None, :, None] * m[..., None, :, None, :]).reshape(
            *out.shape[:-2], n, n
        )
    return out


def qubit_groups(n_qubits: int, size: int = 3) -> list[list[int]]:
    """Consecutive groups of at most ``size`` qubits."""
    qs = list(range(n_qubits))
    return [qs[i : i + size] for i in range(0, n_qubits, size)]


def _partial_trace_strings(m: int) -> list[str]:
    """einsum strings tracing a ``2^m x 2^m`` matrix down to each of its m qubits."""
    letters = "cdefghijkmnopqrstuvw"
    row, col = letters[:m], letters[m : 2 * m]
    out = []
    for j in range(m):
        c = "".join(col[i] if i == j else row[i] for i in range(m))
        out.append(f"...{row}{c}->...{row[j]}{col[j]}")
    return out


CACHE_CHUNK_BYTES = 1 << 19


def _chunks(batch: int, dim: int, device) -> list[tuple[int, int]]:
    """Sub-batches whose states fit a CPU core's L2 cache (about 0.5 MB each); one on GPUs."""
    if torch.device(device).type != "cpu":
        size = batch
    else:
        size = max(1, CACHE_CHUNK_BYTES // (dim * 8))
    return [(c, min(c + size, batch)) for c in range(0, batch, size)]


class GroupedChain(torch.autograd.Function):
    """Final states ``(B, 2^Q)`` (complex) of the grouped method, with a hand-written backward.

    Inputs: ``psi0 (2^Q,)`` the state after ``U_ent U_par(theta_0)`` (shared by the batch),
    ``cz (2^Q,)`` the diagonal of ``U_ent``, ``groups`` (a tuple of qubit groups), and ``gates
    (L, B, Q, 2, 2)``, every qubit's per-sample gate ``U_par(theta_l) E_l(s)`` of every layer.

    Forward: a group's gate is the Kronecker product of its qubits' gates; per layer the groups
    are applied last-to-first, each batched product taking the group at the end of the memory
    layout and leaving it at the front (so the layout is the original one after every layer).
    Backward: the input of every product is stored; the chain is replayed with the conjugated
    adjoint ``h = conj(dL/dpsi)`` (``h_X = h_Y^T G``, no conjugate copies of states) and the
    group cross matrices ``P = h_Y X``; a qubit's gate gradient is the partial trace of
    ``conj(P) G^H`` times its gate.  States live in pooled buffers (see ``_take_workspace``).
    """

    @staticmethod
    def forward(ctx, psi0, cz, groups, gates):  # noqa: D102
        n_layers, batch = gates.shape[:2]
        dim = psi0.shape[0]
        gmats = [_kron_batched([gates[:, :, q] for q in g]) for g in groups]
        save = any(ctx.needs_input_grad)
        n_steps = n_layers * len(groups)
        ws = _take_workspace((n_steps + 1 if save else 2, batch, dim), psi0.dtype, psi0.device)
        ws[0].copy_(psi0.unsqueeze(0).expand(batch, dim))
        out = torch.empty(batch, dim, dtype=psi0.dtype, device=psi0.device)
        for c0, c1 in _chunks(batch, dim, psi0.device):
            b = c1 - c0
            step = 0
            for l in range(n_layers):
                for gi in range(len(groups) - 1, -1, -1):
                    k = gmats[gi].shape[-1]
                    src = ws[step if save else step % 2, c0:c1]
                    dst = ws[step + 1 if save else (step + 1) % 2, c0:c1]
                    torch.bmm(gmats[gi][l, c0:c1], src.view(b, -1, k).transpose(1, 2), out=dst.view(b, k, -1))
                    step += 1
                dst.mul_(cz)
            out[c0:c1] = dst
        if save:
            ctx.save_for_backward(cz, gates, *gmats)
            ctx.workspace = ws
            ctx.groups = groups
        else:
            _give_workspace(ws)
        return out

    @staticmethod
    def backward(ctx, grad):  # noqa: D102
        saved = ctx.saved_tensors
        groups = ctx.groups
        n_groups = len(groups)
        cz, gates = saved[:2]
        gmats = saved[2 : 2 + n_groups]
        states = ctx.workspace
        if states is None:
            raise RuntimeError(
                "GroupedChain: expected one backward per forward (its stored states are released "
                "after the first); got a second (retain_graph=True is not supported)"
            )
        n_layers, batch = gates.shape[:2]
        cross = [torch.empty_like(gm) for gm in gmats]  # P = h_Y X per group and layer
        dim = grad.shape[-1]
        chunks = _chunks(batch, dim, grad.device)
        hh = _take_workspace((2, chunks[0][1], dim), grad.dtype, grad.device)
        g_psi0 = torch.zeros(dim, dtype=grad.dtype, device=grad.device)
        for c0, c1 in chunks:
            b = c1 - c0
            h = hh[:, :b]
            h[0].copy_(grad[c0:c1].conj())
            cur = 0
            step = n_layers * n_groups
            for l in range(n_layers - 1, -1, -1):
                h[cur].mul_(cz)
                for gi in range(n_groups):  # reverse of the forward order
                    step -= 1
                    k = gmats[gi].shape[-1]
                    hy = h[cur].view(b, k, -1)
                    torch.bmm(hy, states[step, c0:c1].view(b, -1, k), out=cross[gi][l, c0:c1])
                    torch.bmm(hy.transpose(1, 2), gmats[gi][l, c0:c1], out=h[1 - cur].view(b, -1, k))
                    cur = 1 - cur
            g_psi0 += h[cur].sum(0)
        g_psi0 = g_psi0.conj() if ctx.needs_input_grad[0] else None
        _give_workspace(hh)
        _give_workspace(states)
        ctx.workspace = None
        g_gates = None
        if ctx.needs_input_grad[3]:
            g_gates = torch.empty_like(gates)
            for gi, g in enumerate(groups):
                # conj(R) with R = gY Y^H = conj(P) G^H, then per-qubit partial traces
                r = torch.matmul(cross[gi], gmats[gi].transpose(-1, -2)).conj()
                m = len(g)
                rv = r.reshape(*r.shape[:2], *([2] * (2 * m)))
                for j, eq in enumerate(_partial_trace_strings(m)):
                    q = g[j]
                    g_gates[:, :, q] = torch.einsum(eq, rv) @ gates[:, :, q]
        return (g_psi0, None, None, g_gates)


def grouped_state(
    init_quats: torch.Tensor,
    layer_quats: torch.Tensor,
    cz_signs: torch.Tensor,
    groups: Sequence[Sequence[int]],
) -> torch.Tensor:
    """Final states ``(B, 2^Q)`` (complex) of the circuit, by the grouped method.

    ``init_quats (Q, 4)``: ``U_par(theta_0)``; ``layer_quats (L, B, Q, 4)``: per-sample product
    ``U_par(theta_l) E_l(s)`` for every qubit; ``cz_signs (2^Q,)`` the diagonal of U_ent.
    """
    n_qubits = layer_quats.shape[2]
    # initial product state: prod_q U_q|0> (first columns), then U_ent
    cols = quat_to_su2(init_quats)[..., :, 0]  # (Q, 2)
    psi0 = cols[0]
    for q in range(1, n_qubits):
        psi0 = (psi0[:, None] * cols[q][None, :]).reshape(-1)
    psi0 = psi0 * cz_signs
    gates = quat_to_su2(layer_quats)  # (L, B, Q, 2, 2)
    return GroupedChain.apply(psi0, cz_signs, tuple(map(tuple, groups)), gates)
