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
    The complex state of ``Q`` qubits is a real vector of ``D = 2^(Q+1)`` entries (real parts,
    then imaginary parts); a complex matrix ``A`` acts as ``R(A) = [[Re A, -Im A], [Im A, Re A]]``.
    The state is kept in *column layout* ``(D, B)`` (batch last, contiguous) so that per-sample
    weights are broadcasts over a contiguous axis.  The encoding of a layer is expanded in Pauli
    strings on "chunks" of qubits, ``E_chunk(s) = sum_t c_t(s) P_t`` with sample-dependent real
    coefficients ``c_t`` (products of quaternion components) and fixed real matrices ``P_t``.
    A chunk is then two dense operations: one broadcast product ``(c_t psi)_t`` and one matmul
    with the side-by-side, sample-independent matrices ``[P_t]`` (the last chunk of a layer
    carries ``W_l``: ``[W_l P_t]``).  A hand-written backward (:class:`DenseChain`) replays the
    chain in reverse with two operations per chunk and gets the ``theta`` and encoding-angle
    gradients in a few batched operations at the end (an angle's derivative is a Pauli generator
    moved to the end of its qubit's gates, and all generator bilinear forms are read off one
    basis change per Pauli; ``W_l`` is orthogonal, so pre-``W`` states are ``W_l^T psi``).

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


def real_rep(a: torch.Tensor) -> torch.Tensor:
    """Real representation ``[[Re A, -Im A], [Im A, Re A]]`` of complex matrices ``(..., n, n)``."""
    re, im = a.real, a.imag
    return torch.cat((torch.cat((re, -im), -1), torch.cat((im, re), -1)), -2)


def pauli_chunk_basis(
    qubits: Sequence[int], n_qubits: int, paulis: Sequence[int]
) -> torch.Tensor:
    """Real representations of all strings ``prod_{q in qubits} (-i P_q)``, ``P_q`` in ``paulis``
    (indices into I, X, Y, Z), first qubit most significant: ``(len(paulis)^k, D, D)`` float64."""
    mats = []
    for combo in itertools.product(paulis, repeat=len(qubits)):
        ops = {q: _PAULI_MINUS_I[p] for q, p in zip(qubits, combo) if p != 0}
        mats.append(real_rep(_embed(ops, n_qubits)))
    return torch.stack(mats)


_HADAMARD = torch.tensor([[1, 1], [1, -1]], dtype=torch.complex128)
_BASIS_CHANGE = {
    # sqrt(2) B with B sigma B^dagger = Z (unnormalised, so that every entry is exact)
    "x": _HADAMARD,
    "y": _HADAMARD @ torch.tensor([[1, 0], [0, -1j]], dtype=torch.complex128),
    "z": torch.eye(2, dtype=torch.complex128),  # (normalised)
}


def _basis_change(sigma: str, n_qubits: int) -> torch.Tensor:
    return _embed({q: _BASIS_CHANGE[sigma] for q in range(n_qubits)}, n_qubits)


def layer_basis(n_qubits: int) -> torch.Tensor:
    """``R(U_ent * prod_q (-i P_q))`` for all 4^Q Pauli strings, flattened: ``(4^Q, D*D)``."""
    basis = pauli_chunk_basis(range(n_qubits), n_qubits, (0, 1, 2, 3))
    cz = torch.diag(cz_ring_signs(n_qubits)).to(torch.complex128)
    return (real_rep(cz) @ basis).reshape(basis.shape[0], -1)


def outer_terms(per_qubit: torch.Tensor) -> torch.Tensor:
    """Products of per-qubit term coefficients, ``(..., k, n, B) -> (..., n^k, B)``, first
    qubit most significant (matching :func:`pauli_chunk_basis`)."""
    out = per_qubit[..., 0, :, :]
    for q in range(1, per_qubit.shape[-3]):
        nxt = per_qubit[..., q, :, :]
        out = (out.unsqueeze(-2) * nxt.unsqueeze(-3)).flatten(-3, -2)
    return out


# --------------------------------------------------------------------------------------------
# dense method
# --------------------------------------------------------------------------------------------


def encoding_terms(phi: torch.Tensor, encoding: str) -> torch.Tensor:
    """Per-qubit Pauli coefficients of the encoding gates from angles ``(L, Q, n_enc, B)``:
    ``(L, Q, 2, B)`` (``"rx"``: cos, sin of phi/2) or ``(L, Q, 4, B)`` (``"su2"``: the quaternion
    of ``RX(c) RY(b) RX(a)``)."""
    half = 0.5 * phi
    cos, sin = torch.cos(half), torch.sin(half)
    if encoding == "rx":
        return torch.cat((cos, sin), 2)
    ca, cb, cc = cos.unbind(2)
    sa, sb, sc = sin.unbind(2)
    w, x, y, z = cb * ca, cb * sa, sb * ca, -sb * sa  # RY(b) RX(a)
    return torch.stack((cc * w - sc * x, cc * x + sc * w, cc * y - sc * z, cc * z + sc * y), 2)


def param_quaternions(theta: torch.Tensor) -> torch.Tensor:
    """``RZ(t2) RY(t1) RX(t0)`` as quaternions ``(..., 4)`` for angles ``theta (..., 3)``."""
    half = 0.5 * theta
    c0, c1, c2 = torch.cos(half).unbind(-1)
    s0, s1, s2 = torch.sin(half).unbind(-1)
    cc, ss, cs, sc = c2 * c1, s2 * s1, c2 * s1, s2 * c1
    return torch.stack((cc * c0 + ss * s0, cc * s0 - ss * c0, cs * c0 + sc * s0, sc * c0 - cs * s0), -1)


def _hstack(mats: torch.Tensor) -> torch.Tensor:
    """``(..., T, D, D) -> (..., D, T*D)``: ``[M_0, M_1, ...]`` side by side."""
    *lead, t, d, _ = mats.shape
    return mats.transpose(-3, -2).reshape(*lead, d, t * d)


RX_CHUNK_QUBITS = 4  # PQC-1: up to 16 terms per chunk
SU2_CHUNK_QUBITS = 2  # PQC-3: up to 16 terms per chunk


class DensePlan:
    """Fixed matrices and the chunk plan of the dense method for one circuit shape.

    ``encoding`` is ``"rx"`` (one RX per qubit and layer: terms I, -iX) or ``"su2"`` (a general
    SU(2) per qubit: terms I, -iX, -iY, -iZ).  Chunks hold at most 16 terms.  All tensors are
    float64; :meth:`tensors` casts them.
    """

    def __init__(self, n_qubits: int, encoding: str):
        self.n_qubits = n_qubits
        self.encoding = encoding
        paulis = (0, 1) if encoding == "rx" else (0, 1, 2, 3)
        per_chunk = RX_CHUNK_QUBITS if encoding == "rx" else SU2_CHUNK_QUBITS
        qs = list(range(n_qubits))
        self.chunks = tuple(tuple(qs[i : i + per_chunk]) for i in range(0, n_qubits, per_chunk))
        bases = [pauli_chunk_basis(c, n_qubits, paulis) for c in self.chunks]
        self.dim = 2 ** (n_qubits + 1)
        # fixed chunks: [P_t] and [P_t^T] side by side; last chunk: its P_t (W_l P_t built per call)
        self.fixed_h = [_hstack(b) for b in bases[:-1]]
        self.fixed_flat = [b.reshape(b.shape[0], -1) for b in bases[:-1]]
        self.fixed_ht = [_hstack(b.transpose(-1, -2)) for b in bases[:-1]]
        last = bases[-1]  # (T, D, D)
        n_t, d = last.shape[0], self.dim
        # W_l [P_t]_t = W_l @ last_h;  [(W_l P_t)^T]_t = (last_a @ W_l^T) viewed (D, T*D)
        self.last_h = _hstack(last)
        self.last_a = last.permute(2, 0, 1).reshape(d * n_t, d)
        # gradients: <u, R(-i sigma_q) v> = sum_a z_q(a) Im(conj(V u)_a (V v)_a) with
        # V = (B_sigma)^{(x)Q} the basis change taking every sigma_q to Z_q
        sigmas = ("x", "y", "z")
        cz = torch.cat((cz_ring_signs(n_qubits),) * 2)
        idx = torch.arange(2**n_qubits)
        z = torch.stack([1 - 2 * bit(idx, q, n_qubits) for q in qs]).to(torch.float64)
        norm = torch.tensor([0.5 if sg == "z" else 0.5**(n_qubits + 1) for sg in sigmas], dtype=torch.float64)
        self.z_half = norm[:, None, None] * z  # (S, Q, N): 1/2 and the bases' normalisation
        # encoding gradients just before W_l (axes x for PQC-1; x, y, z for PQC-3), and theta
        # gradients from the batch-summed cross matrices sum_b g psi^T: 1/2 <R(-i sigma_q), CZ C CZ>
        enc_sigmas = ("x",) if encoding == "rx" else ("x", "y", "z")
        self.x_basis = torch.stack([real_rep(_basis_change(sg, n_qubits)) for sg in enc_sigmas])
        gens = torch.stack(
            [real_rep(_embed({q: _PAULI_MINUS_I[p]}, n_qubits)) for p in (1, 2, 3) for q in qs]
        )  # (3Q, D, D), sigma-major
        self.gen_cz = (0.5 * gens * cz[:, None] * cz[None, :]).reshape(3 * n_qubits, -1)
        self.layer_basis = layer_basis(n_qubits)

    def named_tensors(self) -> dict[str, torch.Tensor]:
        out = {f"fixed_h_{i}": t for i, t in enumerate(self.fixed_h)}
        out.update({f"fixed_flat_{i}": t for i, t in enumerate(self.fixed_flat)})
        out.update({f"fixed_ht_{i}": t for i, t in enumerate(self.fixed_ht)})
        out.update(last_h=self.last_h, last_a=self.last_a, layer_basis=self.layer_basis)
        out.update(z_half=self.z_half, x_basis=self.x_basis, gen_cz=self.gen_cz)
        return out


def dense_layer_matrices(quats: torch.Tensor, basis: torch.Tensor) -> torch.Tensor:
    """``W_l = R(U_ent prod_q U_q)`` from per-qubit quaternions ``(L+1, Q, 4)``: ``(L+1, D, D)``."""
    n_layers = quats.shape[0]
    terms = outer_terms(quats.unsqueeze(-1)).squeeze(-1)  # (L+1, 4^Q)
    d = int(round(math.sqrt(basis.shape[1])))
    return (terms @ basis).view(n_layers, d, d)


def last_chunk_matrices(W: torch.Tensor, last_h: torch.Tensor) -> torch.Tensor:
    """``[W_l P_t]_t`` side by side, ``(L, D, T*D)``."""
    n_layers, d = W.shape[0], W.shape[1]
    return (W.reshape(n_layers * d, d) @ last_h).view(n_layers, d, -1)


def last_chunk_matrices_t(W: torch.Tensor, last_a: torch.Tensor) -> torch.Tensor:
    """``[(W_l P_t)^T]_t`` side by side, ``(L, D, T*D)``."""
    n_layers, d = W.shape[0], W.shape[1]
    m = last_a @ W.reshape(n_layers * d, d).t()  # ((r, t), (l, j))
    return m.view(-1, n_layers, d).transpose(0, 1).reshape(n_layers, d, -1)


def _chunk_coefs(phi, encoding, chunks):
    terms = encoding_terms(phi, encoding)
    return [outer_terms(terms[:, c[0] : c[-1] + 1]).unsqueeze(2) for c in chunks]


def dense_run(psi0, m_last, fixed_h, coefs, outs=None):
    """Forward chain of the dense method, states ``(D, B)``: per layer and chunk ``k``,
    ``psi <- [M_t]_t (c_t psi)_t`` (one broadcast product, one matmul, both into reused
    buffers).  ``coefs[k]`` is ``(L, T_k, 1, B)``; ``outs (L, D, B)``, if given, receives every
    layer's output."""
    batch = coefs[0].shape[-1]
    d = m_last.shape[1]
    psi = psi0.unsqueeze(1)
    last = m_last.unbind(0)
    per_layer = list(zip(*(c.unbind(0) for c in coefs)))
    mats = list(fixed_h)
    bufs = [psi0.new_empty(c.shape[1], d, batch) for c in coefs]
    flat = [b.view(-1, batch) for b in bufs]
    if outs is None:
        outs = psi0.new_empty(2, d, batch)
        outs_l = [outs[i % 2] for i in range(len(last))]
    else:
        outs_l = outs.unbind(0)
    n_fixed = len(mats)
    for l, cs in enumerate(per_layer):
        for k in range(n_fixed):
            torch.mul(cs[k], psi, out=bufs[k])
            psi = torch.mm(mats[k], flat[k])
        torch.mul(cs[-1], psi, out=bufs[-1])
        psi = torch.mm(last[l], flat[-1], out=outs_l[l])
    return psi


def dense_tree(psi0, mc_last, fixed_flat, coefs):
    """Final states ``(D, B)`` for a few samples (no autograd): per-sample layer matrices
    ``T_l = sum_t c_t M_t`` multiplied pairwise (``log2 L`` batched products instead of ``L``).
    ``mc_last (L, T, D*D)``: ``W_l P_t`` flattened; ``fixed_flat[k] (T_k, D*D)``."""
    n_layers, d = mc_last.shape[0], psi0.shape[0]
    batch = coefs[0].shape[-1]
    cs = [c.squeeze(2).transpose(1, 2) for c in coefs]  # (L, B, T)
    mats = torch.bmm(cs[-1], mc_last).view(n_layers, batch, d, d)
    for c, flat in zip(reversed(cs[:-1]), reversed(fixed_flat)):
        mats = torch.matmul(mats, (c @ flat).view(n_layers, batch, d, d))
    if batch == 1:  # 3-d batched products on strided views, no copies
        mats = mats.view(n_layers, d, d)
        left = []  # odd leftovers: later layers, applied last
        while mats.shape[0] > 1:
            n = mats.shape[0]
            if n % 2:
                left.append(mats[n - 1])
            mats = torch.bmm(mats[1 : n - n % 2 : 2], mats[0 : n - n % 2 : 2])
        psi = mats[0] @ psi0
        for m in reversed(left):
            psi = m @ psi
        return psi.unsqueeze(1)
    while mats.shape[0] > 1:
        n = mats.shape[0]
        pairs = torch.matmul(mats[1 : n - n % 2 : 2], mats[0 : n - n % 2 : 2])
        mats = torch.cat((pairs, mats[n - 1 :]), 0) if n % 2 else pairs
    return (mats[0] @ psi0).t()


class DenseChain(torch.autograd.Function):
    """Final states ``(D, B)`` of the dense method, with a hand-written backward.

    Inputs: ``theta (L+1, Q, 3)``, the encoding angles ``phi (L, Q, n_enc, B)``, then the fixed
    plan (encoding, chunks, fixed chunk matrices, the last chunk's bases, the layer basis, the
    basis changes and readout signs of the gradient).  Differentiable in ``theta`` and ``phi``.

    Backward: the adjoint chain costs two operations per chunk.  Every parameter is a rotation
    angle, and the derivative of a rotation gate can be moved to the end of its qubit's gates in
    that layer: ``d psi_c / d alpha = 1/2 R(-i n.sigma_q) psi_c`` with ``psi_c`` the state just
    before the layer's CZ ring (``CZ psi_l``) and ``n`` the gate's axis rotated by the later gates
    on that qubit.  So one set of bilinear forms ``1/2 <g_c, R(-i sigma_q) psi_c>`` (sigma = X, Y,
    Z; all read off one basis change per Pauli) gives the gradients of ``theta`` (summed over the
    batch) and of ``phi`` (per sample); no matrix gradient is ever formed.
    """

    @staticmethod
    def forward(ctx, theta, phi, encoding, chunks, fixed_h, fixed_ht, last_h, last_a, layer_b, z_half, x_basis, gen_cz):  # noqa: D102
        quats = param_quaternions(theta)
        w_all = dense_layer_matrices(quats, layer_b)
        psi0, W = w_all[0][:, 0].contiguous(), w_all[1:]
        coefs = _chunk_coefs(phi, encoding, chunks)
        m_last = last_chunk_matrices(W, last_h)
        n_layers, d = W.shape[0], W.shape[1]
        batch = phi.shape[-1]
        if not any(ctx.needs_input_grad[:2]):
            return dense_run(psi0, m_last, fixed_h, coefs)
        both = psi0.new_empty(n_layers, 2, d, batch)  # layer outputs and, later, their adjoints
        dense_run(psi0, m_last, fixed_h, coefs, both[:, 0])
        ctx.save_for_backward(theta, W, psi0, phi, both, last_a, z_half, x_basis, gen_cz, *fixed_ht, *coefs)
        ctx.encoding = encoding
        ctx.n_fixed = len(fixed_ht)
        return both[-1, 0].clone()

    @staticmethod
    def backward(ctx, grad):  # noqa: D102
        saved = ctx.saved_tensors
        theta, W, psi0, phi, both, last_a, z_half, x_basis, gen_cz = saved[:9]
        fixed_ht = saved[9 : 9 + ctx.n_fixed]
        coefs = saved[9 + ctx.n_fixed :]
        gouts = both[:, 1]
        n_layers, _, d, batch = both.shape
        n_chunks = len(coefs)
        mt_last = last_chunk_matrices_t(W, last_a)
        gouts_l = gouts.unbind(0)
        g = gouts_l[n_layers - 1]
        g.copy_(grad)
        last = mt_last.unbind(0)
        per_layer = list(zip(*(c.unbind(0) for c in coefs)))
        mats = list(fixed_ht)
        bufs = [grad.new_empty(c.shape[1], d, batch) for c in coefs]
        flat = [b.view(-1, batch) for b in bufs]
        for l in range(n_layers - 1, -1, -1):
            cs = per_layer[l]
            torch.mul(cs[-1], g, out=bufs[-1])
            if n_chunks == 1:
                g = torch.mm(last[l], flat[-1], out=gouts_l[l - 1]) if l > 0 else torch.mm(last[l], flat[-1])
                continue
            g = torch.mm(last[l], flat[-1])
            for k in range(n_chunks - 2, -1, -1):
                torch.mul(cs[k], g, out=bufs[k])
                g = torch.mm(mats[k], flat[k], out=gouts_l[l - 1]) if (k == 0 and l > 0) else torch.mm(mats[k], flat[k])
        return DenseChain._frame_gradients(ctx, theta, W, psi0, phi, g.sum(1), both, z_half, x_basis, gen_cz)

    @staticmethod
    def _frame_gradients(ctx, theta, W, psi0, phi, g0, both, z_half, enc_bases, gen_cz):
        """Encoding-angle gradients just before ``W_l`` (where the encoding's own axes apply:
        one basis change per Pauli, folded into ``W_l^T``), ``theta``'s from the batch-summed
        cross matrices ``sum_b g psi^T`` (one small matmul per layer)."""
        n_layers, _, d, batch = both.shape
        n_q, n = theta.shape[1], d // 2
        n_s = enc_bases.shape[0]
        outs, gouts = both[:, 0], both[:, 1]
        g_theta = g_phi = None
        if ctx.needs_input_grad[0]:
            cross = torch.bmm(gouts, outs.transpose(1, 2)).view(n_layers, -1)  # sum_b g psi^T
            cross0 = torch.outer(g0, psi0).view(1, -1)
            hs = (torch.cat((cross0, cross), 0) @ gen_cz.t()).view(n_layers + 1, 3, n_q)
            g_theta = _theta_gradient(theta, hs.transpose(1, 2))
        if ctx.needs_input_grad[1]:
            # V_sigma W_l^T for all sigma and l with one matmul: (S*D, D) @ (D, L*D)
            k = enc_bases.reshape(n_s * d, d) @ W.permute(2, 0, 1).reshape(d, n_layers * d)
            k = k.view(n_s * d, n_layers, d).transpose(0, 1)  # (L, S*D, D)
            vu = torch.matmul(k.unsqueeze(1), both).view(n_layers, 2, n_s, 2, n, batch)
            v, u = vu[:, 0], vu[:, 1]
            h = torch.matmul(z_half[:n_s], u[:, :, 0] * v[:, :, 1] - u[:, :, 1] * v[:, :, 0])
            if ctx.encoding == "rx":
                g_phi = h[:, 0].unsqueeze(2)  # (L, Q, 1, B)
            else:
                hx, hy, hz = h.unbind(1)  # (L, Q, B) each
                cos, sin = torch.cos(phi), torch.sin(phi)
                _, cb, cc = cos.unbind(2)
                _, sb, sc = sin.unbind(2)
                g_c = hx
                g_b = cc * hy + sc * hz
                g_a = cb * hx + sb * (sc * hy - cc * hz)
                g_phi = torch.stack((g_a, g_b, g_c), 2)
        return (g_theta, g_phi) + (None,) * 10


def _theta_gradient(theta: torch.Tensor, hs: torch.Tensor) -> torch.Tensor:
    """``d L / d theta`` from ``hs (L+1, Q, 3) = 1/2 <g_c, R(-i sigma_q) psi_c>`` (summed over
    the batch): the axes of RX(t0), RY(t1), RZ(t2) at the end of U_par are R_z R_y x, R_z y, z."""
    c1, s1 = torch.cos(theta[..., 1]), torch.sin(theta[..., 1])
    c2, s2 = torch.cos(theta[..., 2]), torch.sin(theta[..., 2])
    hx, hy, hz = hs.unbind(-1)
    return torch.stack((c2 * c1 * hx + s2 * c1 * hy - s1 * hz, c2 * hy - s2 * hx, hz), -1)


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
    """Release the pooled state buffers of the grouped method."""
    _WORKSPACES.clear()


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
