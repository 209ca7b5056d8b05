"""Helpers shared by both simulation methods: SU(2) as quaternions, fixed gates and matrices of a
:class:`~qdrl_torchrl.models.circuits.CircuitSpec`, and the buffer pool a module owns."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import torch

__all__ = [
    "AXIS_INDEX",
    "BufferPool",
    "axes_quaternions",
    "block_quaternions",
    "axis_quaternion",
    "unnormalised_basis_change",
    "bit",
    "embed",
    "entangler_permutation",
    "kron_batched",
    "quat_mul",
    "quat_to_su2",
    "readout_matrix",
    "rotation_monomials",
    "block_angle_gradients",
]

AXIS_INDEX = {"x": 1, "y": 2, "z": 3}

# -iP for P in I, X, Y, Z (the quaternion basis 1, i, j, k)
PAULI_MINUS_I = {
    0: torch.tensor([[1, 0], [0, 1]], dtype=torch.complex128),
    1: torch.tensor([[0, -1j], [-1j, 0]], dtype=torch.complex128),
    2: torch.tensor([[0, -1], [1, 0]], dtype=torch.complex128),
    3: torch.tensor([[-1j, 0], [0, 1j]], dtype=torch.complex128),
}


# --------------------------------------------------------------------------------------------
# quaternions (real arithmetic, autograd friendly)
# --------------------------------------------------------------------------------------------


def quat_mul(p: torch.Tensor, q: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """Hamilton product ``p q`` of quaternions stacked on ``dim`` (gate ``p`` applied after ``q``).

    An SU(2) element is the unit quaternion ``(w, x, y, z)`` of ``w I + x (-iX) + y (-iY) +
    z (-iZ)``, so ``RX(a) = (cos a/2, sin a/2, 0, 0)`` and gate products are quaternion products.
    """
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


def axis_quaternion(angle: torch.Tensor, axis: str, dim: int = -1) -> torch.Tensor:
    """``R_axis(angle) = exp(-i angle P / 2)`` as a quaternion stacked on ``dim``."""
    half = 0.5 * angle
    c, s = torch.cos(half), torch.sin(half)
    z = torch.zeros_like(c)
    comps = [c, z, z, z]
    comps[AXIS_INDEX[axis]] = s
    return torch.stack(comps, dim)


def axes_quaternions(angles: torch.Tensor, axes: str, dim: int = -1) -> torch.Tensor:
    """``R_{axes[m-1]}(a_{m-1}) ... R_{axes[0]}(a_0)`` (time order: the first axis acts first) for
    the angles ``a_k = angles.select(dim, k)``, as quaternions stacked on the last dimension,
    multiplied from the first gate on."""
    q = axis_quaternion(angles.select(dim, 0), axes[0])
    for k in range(1, len(axes)):
        q = quat_mul(axis_quaternion(angles.select(dim, k), axes[k]), q)
    return q


def block_quaternions(angles: torch.Tensor, axes: str) -> torch.Tensor:
    """The same product as :func:`axes_quaternions`, multiplied from the last gate on and with the
    rotations' zero components left out of every product (a variational block of the paper,
    ``RZ RY RX``, takes 14 operations instead of 50)."""
    half = 0.5 * angles
    c, s = torch.cos(half), torch.sin(half)
    q = _sparse_axis(c[..., -1], s[..., -1], axes[-1])
    for k in range(len(axes) - 2, -1, -1):
        q = _sparse_mul(q, _sparse_axis(c[..., k], s[..., k], axes[k]))
    zero = torch.zeros_like(c[..., 0])
    return torch.stack([zero if isinstance(v, int) else v for v in q], -1)


def _sparse_axis(c, s, axis):
    q = [c, 0, 0, 0]
    q[AXIS_INDEX[axis]] = s
    return q


def _sparse_mul(p, q):
    """Hamilton product of quaternions whose components may be the exact integer 0."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q

    def term(sign, a, b):
        return None if isinstance(a, int) or isinstance(b, int) else (sign, a * b)

    def total(*terms):
        out = 0
        for t in terms:
            if t is None:
                continue
            sign, v = t
            out = (v if sign > 0 else -v) if isinstance(out, int) else (out + v if sign > 0 else out - v)
        return out

    return [
        total(term(1, pw, qw), term(-1, px, qx), term(-1, py, qy), term(-1, pz, qz)),
        total(term(1, pw, qx), term(1, px, qw), term(1, py, qz), term(-1, pz, qy)),
        total(term(1, pw, qy), term(-1, px, qz), term(1, py, qw), term(1, pz, qx)),
        total(term(1, pw, qz), term(1, px, qy), term(-1, py, qx), term(1, pz, qw)),
    ]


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


def rotation_monomials(axes: str) -> torch.Tensor:
    """``(2^m, 4)`` complex: the entries of ``R_{axes[m-1]}(t_{m-1}) ... R_{axes[0]}(t_0)``
    (row-major ``2 x 2``) as linear forms in the monomials ``prod_k f_{i_k}(t_k / 2)``, ``f = (cos,
    sin)``, ``i_0`` most significant (``R_P(t) = cos(t/2) I + sin(t/2) (-iP)``, so every
    coefficient is 0, +-1 or +-i)."""
    eye = PAULI_MINUS_I[0]
    rows = []
    for choice in itertools.product(*[(eye, PAULI_MINUS_I[AXIS_INDEX[a]]) for a in axes]):
        m = eye
        for p in choice:
            m = p @ m
        rows.append(m.reshape(4))
    return torch.stack(rows)


def block_angle_gradients(theta: torch.Tensor, axes: str, hs: torch.Tensor) -> torch.Tensor:
    """Gradients ``(..., m)`` of the angles ``theta (..., m)`` of a rotation block
    ``R_{axes[m-1]} ... R_{axes[0]}`` from ``hs (..., 3)``, the gradients of the Pauli generators
    ``(-i/2) sigma`` inserted at the block's end.

    ``d/dt_k`` of the block is ``(-i/2) (n_k . sigma)`` times it, with ``n_k = R_{m-1} ... R_{k+1}
    e_{axes[k]}`` (the rotation matrices of the later gates), so the gradient is ``n_k . hs =
    (R_{k+1}^T ... R_{m-1}^T hs)_{axes[k]}``: ``hs`` is rotated back one gate at a time, from the
    end, and each angle reads its own axis' component (only the components still needed are
    computed)."""
    c, s = torch.cos(theta), torch.sin(theta)
    w = list(hs.unbind(-1))
    out = [None] * len(axes)
    for k in range(len(axes) - 1, -1, -1):
        out[k] = w[AXIS_INDEX[axes[k]] - 1]
        if k == 0:
            break
        needed = {AXIS_INDEX[a] - 1 for a in axes[:k]} | {i for a in axes[1:k] for i in _MIXED[a]}
        ck, sk = c[..., k], s[..., k]
        i, j = _MIXED[axes[k]]  # R_a^T mixes components i, j: (c v_i + s v_j, c v_j - s v_i)
        vi, vj = w[i], w[j]
        if i in needed:
            w[i] = ck * vi + sk * vj
        if j in needed:
            w[j] = ck * vj - sk * vi
    return torch.stack(out, -1)


# R_a(t)^T v: the two components a rotation about a mixes, in the order (i, j) for which
# v_i' = cos t v_i + sin t v_j and v_j' = cos t v_j - sin t v_i
_MIXED = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}


# --------------------------------------------------------------------------------------------
# fixed matrices of a circuit (float64 / complex128, built once)
# --------------------------------------------------------------------------------------------

_H_UNNORMALISED = torch.tensor([[1, 1], [1, -1]], dtype=torch.complex128)  # sqrt(2) H
_S = torch.tensor([[1, 0], [0, 1j]], dtype=torch.complex128)
_UNNORMALISED_BASIS_CHANGES = {"x": _H_UNNORMALISED, "y": _S @ _H_UNNORMALISED,
                               "z": torch.eye(2, dtype=torch.complex128)}


def unnormalised_basis_change(axis: str) -> torch.Tensor:
    """``b`` with ``R_axis(a) = B RZ(a) B^dagger`` for ``B = b / sqrt(2)`` (x: ``B = H``; y: ``B =
    S H``) or ``B = b = I`` (z); every entry of ``b`` is 0, +-1 or +-i."""
    return _UNNORMALISED_BASIS_CHANGES[axis]


def bit(index: torch.Tensor, qubit: int, n_qubits: int) -> torch.Tensor:
    """Bit of ``qubit`` in a basis index (wire 0 is the most significant bit, as in PennyLane)."""
    return (index >> (n_qubits - 1 - qubit)) & 1


def embed(ops: dict[int, torch.Tensor] | Sequence[torch.Tensor], n_qubits: int) -> torch.Tensor:
    """Kronecker product of single-qubit matrices (identity where none is given)."""
    if not isinstance(ops, dict):
        ops = dict(enumerate(ops))
    out = torch.ones(1, 1, dtype=torch.complex128)
    eye = PAULI_MINUS_I[0]
    for q in range(n_qubits):
        out = torch.kron(out, ops.get(q, eye))
    return out


def entangler_permutation(gates: Sequence[tuple[str, int, int]], n_qubits: int):
    """The entangler as a signed permutation: ``(U_ent psi)_j = sign_j psi_{perm_j}``.

    CZ, CNOT and SWAP map basis states to basis states with a sign, so their product does too;
    the basis state is followed through the gates in order.  Returns ``(perm, sign)``: an int64
    index and a float64 sign vector of length ``2^Q``."""
    n = 2**n_qubits
    label = torch.arange(n)
    sign = torch.ones(n, dtype=torch.int64)
    for gate, a, b in gates:
        ba, bb = bit(label, a, n_qubits), bit(label, b, n_qubits)
        if gate == "cz":
            sign = sign * (1 - 2 * (ba & bb))
        elif gate == "cnot":
            label = label ^ (ba << (n_qubits - 1 - b))
        else:  # swap
            diff = ba ^ bb
            label = label ^ (diff << (n_qubits - 1 - a)) ^ (diff << (n_qubits - 1 - b))
    perm = torch.empty(n, dtype=torch.int64)
    perm[label] = torch.arange(n)
    out_sign = torch.empty(n, dtype=torch.float64)
    out_sign[label] = sign.to(torch.float64)
    return perm, out_sign


def readout_matrix(readout: Sequence[Sequence[int]], n_qubits: int) -> torch.Tensor:
    """``(2^Q, n_actions)`` float64: column ``j`` the eigenvalues of ``prod_{q in readout[j]} Z_q``."""
    idx = torch.arange(2**n_qubits)
    cols = []
    for qubits in readout:
        col = torch.ones_like(idx)
        for q in qubits:
            col = col * (1 - 2 * bit(idx, q, n_qubits))
        cols.append(col)
    return torch.stack(cols, 1).to(torch.float64)


def kron_batched(mats: Sequence[torch.Tensor]) -> torch.Tensor:
    """Kronecker product over a list of ``(..., 2, 2)`` complex matrices -> ``(..., 2^k, 2^k)``."""
    out = mats[0]
    for m in mats[1:]:
        n = out.shape[-1] * m.shape[-1]
        out = (out[..., :, None, :, None] * m[..., None, :, None, :]).reshape(*out.shape[:-2], n, n)
    return out


# --------------------------------------------------------------------------------------------
# buffers
# --------------------------------------------------------------------------------------------


class BufferPool:
    """State buffers kept between calls by one module (freed with it).

    Large state buffers are reused rather than page-faulted in anew on every call.  The pool
    holds at most ``per_shape`` buffers of one shape and dtype and at most ``max_shapes`` shapes
    (the oldest shape is dropped first), so it never holds more than ``per_shape * max_shapes``
    buffers: after a training update that is about the memory of one forward and backward at the
    largest batch (the grouped method: ``(L * n_groups + 1) * B * 2^Q`` complex numbers).
    :meth:`clear` frees it.

    Buffers taken with :meth:`take_steps` come with their views along dim 0, made once (making
    many views costs as much as the small products that write into them).
    """

    def __init__(self, per_shape: int = 4, max_shapes: int = 8):
        self.per_shape, self.max_shapes = per_shape, max_shapes
        self._free: dict[tuple, list] = {}

    def __len__(self) -> int:
        return sum(len(v) for v in self._free.values())

    def shapes(self) -> list[tuple]:
        """Keys ``(shape, dtype, device)`` of the kept buffers."""
        return list(self._free)

    def clear(self) -> None:
        """Free every kept buffer."""
        self._free.clear()

    def _pop(self, key):
        free = self._free.get(key)
        return free.pop() if free else None

    def _push(self, key, entry) -> None:
        if key not in self._free and len(self._free) >= self.max_shapes:
            del self._free[next(iter(self._free))]
        free = self._free.setdefault(key, [])
        if len(free) < self.per_shape:
            free.append(entry)

    def take(self, shape, dtype, device) -> torch.Tensor:
        """A buffer of this shape (uninitialised); give it back with :meth:`give`."""
        t = self._pop((tuple(shape), dtype, str(device)))
        return t if t is not None else torch.empty(shape, dtype=dtype, device=device)

    def give(self, t: torch.Tensor) -> None:
        """Keep ``t`` for a later :meth:`take`."""
        self._push((tuple(t.shape), t.dtype, str(t.device)), t)

    def take_steps(self, shape, dtype, device) -> tuple[torch.Tensor, tuple[torch.Tensor, ...]]:
        """A buffer and its views along dim 0; give it back with :meth:`give_steps`."""
        entry = self._pop((tuple(shape), dtype, str(device), "steps"))
        if entry is None:
            t = torch.empty(shape, dtype=dtype, device=device)
            entry = (t, t.unbind(0))
        return entry

    def give_steps(self, entry: tuple[torch.Tensor, tuple[torch.Tensor, ...]]) -> None:
        """Keep a :meth:`take_steps` entry."""
        t = entry[0]
        self._push((tuple(t.shape), t.dtype, str(t.device), "steps"), entry)
