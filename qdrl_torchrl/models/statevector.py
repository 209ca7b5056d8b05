"""A plain batched state-vector simulator with per-circuit angles for every gate, and the
generator states that give every rotation's parameter-shift pair from one batch.

This is the reference machinery of finite-shot parameter-shift gradients
(:mod:`qdrl_torchrl.models.shots`); the fast exact simulator (:mod:`~qdrl_torchrl.models.simulator`)
stays the one that trains exact circuits.

**Layers.**  A spec's circuit (``CircuitSpec.blocks()``) is a sequence of ``T = L +
initial_block`` layers; layer ``t`` applies on every qubit ``q`` one block of ``m_t`` rotations
(time order: the layer's encoding rotations, then its variational ones; the initial block has the
variational ones only), then the entangler.  Single-qubit gates on different qubits commute, so
each block is one SU(2) element (a quaternion, :mod:`~qdrl_torchrl.models.simulator.common`).
:func:`layer_angles` lays the angles of ``C`` circuits out per layer as ``(C, Q, m_t)``; every
circuit may have its own angles for every gate (:func:`simulate`).

**Parameter shift from generator states.**  For a rotation ``R_P(a) = exp(-i a P / 2)``,
``R_P(a +- pi/2) = R_P(a) (I -+ i P) / sqrt(2)``, so the two shifted circuits of gate ``g`` end in

.. math::

    |\\psi_\\pm\\rangle = (|\\psi\\rangle \\pm |\\chi_g\\rangle) / \\sqrt 2, \\qquad
    |\\chi_g\\rangle = U_{\\text{after } g}\\, (-iP_g)\\, |\\phi_g\\rangle,

(``phi_g``: the state just after gate ``g``; ``psi``: the unshifted final state), and their
probabilities are ``p_+-(i) = (|psi_i|^2 + |chi_i|^2) / 2 +- Re(conj(psi_i) chi_i)``, exactly.
So one generator state per rotation gives both shifted circuits (half the simulation of two
circuits per gate), and ``(f(a + pi/2) - f(a - pi/2)) / 2 = sum_i O_i Re(conj(psi_i) chi_i)`` is
the exact derivative.  Inside a layer, ``(-iP_g)`` after gate ``k`` of a block equals the rotated
generator ``A_k = S_k (-iP_k) S_k^dagger`` (``S_k``: the block's later gates) after the whole
block, so all generator states of a layer start from the layer's unshifted state.  After the
layer every circuit of a sample runs the same gates: up to 6 qubits they are one ``2^Q x 2^Q``
matrix per sample and layer (accumulated from the end, :func:`generator_states`), above it they
are applied gate by gate.

Example:
    >>> spec = get_circuit("pqc1", n_layers=4, n_features=3, n_actions=3)
    >>> angles = layer_angles(spec, theta.expand(5, *theta.shape), phi)  # 5 circuits
    >>> simulate(spec, angles).shape
    torch.Size([5, 8])
"""

from __future__ import annotations

from collections.abc import Iterator

import torch

from qdrl_torchrl.models.circuits import CircuitSpec
from qdrl_torchrl.models.simulator.common import (
    AXIS_INDEX,
    axes_quaternions,
    entangler_permutation,
    kron_batched,
    quat_mul,
    quat_to_su2,
)

__all__ = [
    "SUFFIX_MATRIX_MAX_QUBITS",
    "layer_axes",
    "layer_angles",
    "block_quaternions_per_qubit",
    "apply_1q",
    "apply_layer",
    "apply_layer_grouped",
    "simulate",
    "rotated_generators",
    "layer_groups",
    "generator_states",
    "complex_dtype",
]

SUFFIX_MATRIX_MAX_QUBITS = 6  # up to here the gates after a layer are one matrix per sample


def complex_dtype(dtype: torch.dtype) -> torch.dtype:
    """complex64 for float32, complex128 for float64."""
    return torch.complex128 if dtype == torch.float64 else torch.complex64


def layer_axes(spec: CircuitSpec) -> list[tuple[str, ...]]:
    """Per layer (the initial block first, if any), per qubit, the axes of its block in time order."""
    out = [(spec.variational_axes,) * spec.n_qubits] if spec.initial_block else []
    out += [tuple(a + spec.variational_axes for a in spec.encoding_axes)] * spec.n_layers
    return out


def layer_angles(spec: CircuitSpec, theta: torch.Tensor, phi: torch.Tensor) -> list[torch.Tensor]:
    """Per layer the angles ``(C, Q, m_t)`` of ``C`` circuits in time order.

    Args:
        theta: ``(C, L + initial_block, Q, n_var)`` variational angles (a broadcast view is fine).
        phi: ``(C, L, Q, n_enc)`` encoding angles (after the activation).
    """
    t0 = int(spec.initial_block)
    out = [theta[:, 0]] if spec.initial_block else []
    out += [torch.cat((phi[:, l], theta[:, l + t0]), -1) for l in range(spec.n_layers)]
    return out


def block_quaternions_per_qubit(angles: torch.Tensor, axes: tuple[str, ...]) -> torch.Tensor:
    """Quaternions ``(..., Q, 4)`` of the blocks ``R_{a[m-1]} ... R_{a[0]}`` of angles ``(..., Q, m)``,
    qubit ``q`` with axes ``axes[q]`` (qubits of equal axes in one call)."""
    if len(set(axes)) == 1:
        return axes_quaternions(angles, axes[0], dim=-1)
    return torch.stack([axes_quaternions(angles[..., q, :], a, dim=-1) for q, a in enumerate(axes)], -2)


def apply_1q(state: torch.Tensor, u: torch.Tensor, qubit: int, n_qubits: int) -> torch.Tensor:
    """``u`` on ``qubit`` of states ``(..., 2^Q)``; ``u (..., 2, 2)`` broadcasts against the states'
    leading dimensions (qubit 0 is the most significant bit)."""
    lead = state.shape[:-1]
    s = state.reshape(*lead, 2**qubit, 2, 2 ** (n_qubits - qubit - 1))
    s0, s1 = s[..., 0, :], s[..., 1, :]
    u = u[..., None, :, :, None]  # (..., 1, 2, 2, 1): broadcast over the other qubits
    out = torch.stack((u[..., 0, 0, :] * s0 + u[..., 0, 1, :] * s1,
                       u[..., 1, 0, :] * s0 + u[..., 1, 1, :] * s1), -2)
    return out.reshape(*out.shape[:-3], 2**n_qubits)


class _Entangler:
    """``(U_ent psi)_j = sign_j psi_{perm_j}`` (the entangler is a signed permutation)."""

    def __init__(self, spec: CircuitSpec):
        perm, sign = entangler_permutation(spec.entangler, spec.n_qubits)
        self.empty = not spec.entangler
        self.identity = bool(torch.equal(perm, torch.arange(perm.numel())))  # diagonal: CZ gates only
        self.perm, self.sign, self._cast = perm, sign, {}

    def __call__(self, state: torch.Tensor) -> torch.Tensor:
        if self.empty:
            return state
        key = (state.dtype, state.device)
        if key not in self._cast:
            self._cast[key] = (self.perm.to(state.device), self.sign.to(device=state.device, dtype=state.dtype))
        perm, sign = self._cast[key]
        return state * sign if self.identity else state[..., perm] * sign


def apply_layer(state: torch.Tensor, su2: torch.Tensor, n_qubits: int) -> torch.Tensor:
    """Every qubit's block ``su2 (..., Q, 2, 2)`` on states ``(..., 2^Q)`` (no entangler)."""
    for q in range(n_qubits):
        state = apply_1q(state, su2[..., q, :, :], q, n_qubits)
    return state


def _group_bounds(n_qubits: int) -> list[tuple[int, int]]:
    """Qubit groups ``[start, stop)`` of at most 3 (the short one first)."""
    first = n_qubits % 3 or 3
    return [(0, first)] + [(a, a + 3) for a in range(first, n_qubits, 3)]


def apply_layer_grouped(state: torch.Tensor, su2: torch.Tensor, n_qubits: int) -> torch.Tensor:
    """The same as :func:`apply_layer`, for many qubits: the blocks of a group of 3 qubits are one
    ``8 x 8`` Kronecker product, applied by one batched matmul that reads the group from the end
    of the layout and writes it at the front (the groups are taken from the last one, so the
    layout is back in order after the layer; no permutation copy)."""
    lead, d = state.shape[:-1], 2**n_qubits
    s = state
    for a, b in reversed(_group_bounds(n_qubits)):
        u = kron_batched([su2[..., q, :, :] for q in range(a, b)])  # (..., k, k)
        k = 2 ** (b - a)
        s = torch.matmul(u, s.reshape(*lead, d // k, k).mT).reshape(*lead, d)
    return s


def _zero_state(n: int, d: int, dtype, device) -> torch.Tensor:
    psi = torch.zeros(n, d, dtype=complex_dtype(dtype), device=device)
    psi[:, 0] = 1
    return psi


def simulate(spec: CircuitSpec, angles: list[torch.Tensor]) -> torch.Tensor:
    """Final states ``(C, 2^Q)`` of ``C`` circuits with per-circuit angles (:func:`layer_angles`),
    from ``|0...0>``.  Plain torch operations: autograd works through it."""
    ent = _Entangler(spec)
    n = spec.n_qubits
    psi = _zero_state(angles[0].shape[0], 2**n, angles[0].dtype, angles[0].device)
    for a, axes in zip(angles, layer_axes(spec)):
        psi = ent(apply_layer(psi, quat_to_su2(block_quaternions_per_qubit(a, axes)), n))
    return psi


def rotated_generators(angles: torch.Tensor, axes: str) -> torch.Tensor:
    """``A_k = S_k (-iP_k) S_k^dagger`` as quaternions ``(..., m, 4)`` for a block of angles
    ``(..., m)``: the generator of gate ``k`` moved to the end of the block (``S_k`` = its later
    gates), so that ``d/da_k block = (1/2) A_k block``."""
    m = len(axes)
    out = [None] * m
    suffix = None  # S_k as a quaternion, built from the last gate backwards
    for k in range(m - 1, -1, -1):
        e = torch.zeros(*angles.shape[:-1], 4, dtype=angles.dtype, device=angles.device)
        e[..., AXIS_INDEX[axes[k]]] = 1  # (-iP_k)
        if suffix is None:
            out[k] = e
        else:
            conj = suffix * suffix.new_tensor([1, -1, -1, -1])
            out[k] = quat_mul(quat_mul(suffix, e), conj)
        g = axes_quaternions(angles[..., k:k + 1], axes[k], dim=-1)
        suffix = g if suffix is None else quat_mul(suffix, g)
    return torch.stack(out, -2)


def _rotated_generators_per_qubit(angles: torch.Tensor, axes: tuple[str, ...]) -> torch.Tensor:
    """``(..., Q, m, 4)`` rotated generators of every qubit's block, angles ``(..., Q, m)``."""
    if len(set(axes)) == 1:
        return rotated_generators(angles, axes[0])
    return torch.stack([rotated_generators(angles[..., q, :], a) for q, a in enumerate(axes)], -3)


def layer_groups(spec: CircuitSpec) -> list[list[int]]:
    """Layers with the same block axes, whose generator states are computed together: the initial
    block (if any), then the ``L`` re-uploading layers."""
    t0 = int(spec.initial_block)
    return ([[0]] if t0 else []) + [list(range(t0, t0 + spec.n_layers))]


def generator_states(
    spec: CircuitSpec, angles: list[torch.Tensor], *, suffix_matrices: bool | None = None
) -> tuple[torch.Tensor, Iterator[tuple[list[int], torch.Tensor]]]:
    """The unshifted final states and the final generator states of every rotation.

    Args:
        angles: :func:`layer_angles` of ``B`` circuits (one per input).
        suffix_matrices: carry the generator states to the end with one matrix per sample and
            layer (default: up to :data:`SUFFIX_MATRIX_MAX_QUBITS` qubits: every layer of a
            :func:`layer_groups` group in the same few operations) or gate by gate, layer by
            layer (less memory; above 6 qubits the state dominates the cost anyway).

    Returns:
        ``(psi, parts)``: ``psi (B, 2^Q)`` and an iterator of ``(layers, chi)``: ``chi (G, B, Q *
        m, 2^Q)`` the final generator states of the rotations of the ``G`` listed layers (of one
        group), index ``q * m + k`` for rotation ``k`` of qubit ``q``.
    """
    n, d = spec.n_qubits, 2**spec.n_qubits
    ent = _Entangler(spec)
    axes_list = layer_axes(spec)
    b, dtype, device = angles[0].shape[0], angles[0].dtype, angles[0].device
    groups = layer_groups(spec)
    su2 = [quat_to_su2(block_quaternions_per_qubit(torch.stack([angles[t] for t in g]), axes_list[g[0]]))
           for g in groups]  # per group (G, B, Q, 2, 2)
    layer_su2 = [u[i] for u in su2 for i in range(u.shape[0])]
    mids, psi = [], _zero_state(b, d, dtype, device)
    for u in layer_su2:  # the unshifted states after each layer's blocks (before its entangler)
        mid = apply_layer(psi, u, n)
        mids.append(mid)
        psi = ent(mid)

    def after_layers(i: int) -> torch.Tensor:
        """Generator states of group ``i`` just after their layers' entangler: ``(G, B, Q m, d)``."""
        g = groups[i]
        a = torch.stack([angles[t] for t in g])  # (G, B, Q, m)
        gens = quat_to_su2(_rotated_generators_per_qubit(a, axes_list[g[0]]))  # (G, B, Q, m, 2, 2)
        start = torch.stack([mids[t] for t in g]).unsqueeze(2)  # (G, B, 1, d)
        chi = torch.stack([apply_1q(start, gens[:, :, q], q, n) for q in range(n)], 2)
        return ent(chi.reshape(len(g), b, -1, d))

    if suffix_matrices is None:
        suffix_matrices = n <= SUFFIX_MATRIX_MAX_QUBITS

    def by_matrices():
        # row form: a final state is chi @ W_t, W_t = M_{t+1} ... M_{T-1}, M_s = U_s^T (row c of
        # M_s is U_s e_c), accumulated from the end
        eye = torch.eye(d, dtype=psi.dtype, device=device)
        rows = torch.cat([ent(apply_layer(eye, u.unsqueeze(2), n)) for u in su2])  # (T, B, d, d)
        w = [None] * len(layer_su2)
        w[-1] = eye.expand(b, d, d)
        for t in range(len(layer_su2) - 1, 0, -1):
            w[t - 1] = rows[t] @ w[t]
        for i, g in enumerate(groups):
            yield g, after_layers(i) @ torch.stack([w[t] for t in g])

    def gate_by_gate():
        for i, g in enumerate(groups):
            for t in g:
                chi = after_layers_one(i, t)
                for s in range(t + 1, len(layer_su2)):
                    chi = ent(apply_layer_grouped(chi, layer_su2[s].unsqueeze(1), n))
                yield [t], chi.unsqueeze(0)

    def after_layers_one(i: int, t: int) -> torch.Tensor:
        gens = quat_to_su2(_rotated_generators_per_qubit(angles[t], axes_list[t]))  # (B, Q, m, 2, 2)
        chi = torch.stack([apply_1q(mids[t].unsqueeze(1), gens[:, q], q, n) for q in range(n)], 1)
        return ent(chi.reshape(b, -1, d))

    return psi, (by_matrices() if suffix_matrices else gate_by_gate())
