"""Grouped method: any number of qubits, any :class:`~qdrl_torchrl.models.circuits.CircuitSpec`.

A complex state ``(B, 2^Q)``.  Per layer and sample, every qubit's gates ``U_var(theta_l)
U_enc(s)`` are one SU(2) element; qubits are grouped (3 at a time) and a group's Kronecker
product is one per-sample ``8 x 8`` complex matrix, applied with one batched matmul that also
rotates the group to the front of the memory layout (so no permutation copies are made).  The
entangler is a signed permutation of the basis (a sign vector alone when it is diagonal, as a
CZ layer is).  A hand-written backward (:class:`GroupedChain`) replays the chain with the
conjugated adjoint state and reads every gate gradient off one cross matrix per group and layer.
On a CPU the batch runs in sub-batches that fit the L2 cache.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from qdrl_torchrl.models.simulator.common import BufferPool, kron_batched, quat_to_su2

__all__ = ["GroupedChain", "Entangler", "grouped_state", "stacked_grouped_state", "qubit_groups",
           "CACHE_CHUNK_BYTES"]

CACHE_CHUNK_BYTES = 1 << 19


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


def _chunks(batch: int, dim: int, device) -> list[tuple[int, int]]:
    """Sub-batches whose states fit a CPU core's L2 cache (about 0.5 MB each); one on GPUs."""
    if torch.device(device).type != "cpu":
        size = batch
    else:
        size = max(1, CACHE_CHUNK_BYTES // (dim * 8))
    return [(c, min(c + size, batch)) for c in range(0, batch, size)]


class Entangler:
    """``U_ent psi = sign * psi[perm]`` and its adjoint, on states ``(b, 2^Q)`` in place.

    ``perm`` is None for a diagonal entangler (a sign vector: CZ gates), ``sign`` None when all
    signs are +1."""

    def __init__(self, perm: torch.Tensor, sign: torch.Tensor):
        ident = bool((perm == torch.arange(perm.numel())).all())
        self.perm = None if ident else perm
        inv = torch.argsort(perm)
        self.inv = None if ident else inv
        self.sign = None if bool((sign == 1).all()) else sign
        self.sign_inv = None if self.sign is None else sign[inv]

    def cast(self, dtype, device) -> Entangler:
        """A copy with its tensors on ``device``, signs in ``dtype`` (real)."""
        out = Entangler.__new__(Entangler)
        for name in ("perm", "inv", "sign", "sign_inv"):
            t = getattr(self, name)
            setattr(out, name, None if t is None else t.to(device=device, dtype=t.dtype if name in ("perm", "inv") else dtype))
        return out

    def _apply(self, psi, perm, sign, scratch):
        if perm is not None:
            torch.index_select(psi, 1, perm, out=scratch)
            if sign is None:
                psi.copy_(scratch)
            else:
                torch.mul(scratch, sign, out=psi)
        elif sign is not None:
            psi.mul_(sign)

    def apply_(self, psi, scratch):
        """``psi <- U_ent psi``; ``scratch`` a buffer of ``psi``'s shape (used if permuting)."""
        self._apply(psi, self.perm, self.sign, scratch)

    def adjoint_(self, psi, scratch):
        """``psi <- U_ent^T psi`` (the entangler is real, so also the conjugated adjoint's step)."""
        self._apply(psi, self.inv, self.sign_inv, scratch)


class GroupedChain(torch.autograd.Function):
    """Final states ``(B, 2^Q)`` (complex) of the grouped method, with a hand-written backward.

    Inputs: ``psi0 (2^Q,)`` the state after the initial block (shared by the batch) or ``psi0
    (K, 2^Q)``, one per member of a batch ``B = K * b`` laid out member-major (member ``k``'s
    samples are ``k b .. (k + 1) b - 1``: K circuits of one spec stacked, see
    :func:`stacked_grouped_state`), the
    :class:`Entangler`, ``groups`` (a tuple of qubit groups), ``gates (L, B, Q, 2, 2)`` (every
    qubit's per-sample gate ``U_var(theta_l) U_enc(s)`` of every layer) and the module's
    :class:`~qdrl_torchrl.models.simulator.common.BufferPool`.

    Forward: a group's gate is the Kronecker product of its qubits' gates; per layer the groups
    are applied last-to-first, each batched product taking the group at the end of the memory
    layout and leaving it at the front (so the layout is the original one after every layer),
    then the entangler.  Backward: the input of every product is stored; the chain is replayed
    with the conjugated adjoint ``h = conj(dL/dpsi)`` (``h_X = h_Y^T G``, no conjugate copies of
    states) and the group cross matrices ``P = h_Y X``; a qubit's gate gradient is the partial
    trace of ``conj(P) G^H`` times its gate.
    """

    @staticmethod
    def forward(ctx, psi0, ent, groups, gates, pool: BufferPool):  # noqa: D102
        n_layers, batch = gates.shape[:2]
        dim = psi0.shape[-1]
        gmats = [kron_batched([gates[:, :, q] for q in g]) for g in groups]
        save = any(ctx.needs_input_grad)
        n_steps = n_layers * len(groups)
        ws = pool.take((n_steps + 1 if save else 2, batch, dim), psi0.dtype, psi0.device)
        if psi0.ndim == 1:
            ws[0].copy_(psi0.unsqueeze(0).expand(batch, dim))
        else:  # one start state per member
            n_members = psi0.shape[0]
            ws[0].view(n_members, batch // n_members, dim).copy_(psi0.unsqueeze(1).expand(-1, batch // n_members, -1))
        out = torch.empty(batch, dim, dtype=psi0.dtype, device=psi0.device)
        chunks = _chunks(batch, dim, psi0.device)
        scratch = pool.take((chunks[0][1] - chunks[0][0], dim), psi0.dtype, psi0.device)
        for c0, c1 in chunks:
            b = c1 - c0
            step = 0
            for l in range(n_layers):
                for gi in range(len(groups) - 1, -1, -1):
                    k = gmats[gi].shape[-1]
                    src = ws[step if save else step % 2, c0:c1]
                    dst = ws[step + 1 if save else (step + 1) % 2, c0:c1]
                    torch.bmm(gmats[gi][l, c0:c1], src.view(b, -1, k).transpose(1, 2), out=dst.view(b, k, -1))
                    step += 1
                ent.apply_(dst, scratch[:b])
            out[c0:c1] = dst
        pool.give(scratch)
        if save:
            ctx.save_for_backward(gates, *gmats)
            ctx.workspace = ws
            ctx.groups, ctx.ent, ctx.pool = groups, ent, pool
            ctx.n_members = None if psi0.ndim == 1 else psi0.shape[0]
        else:
            pool.give(ws)
        return out

    @staticmethod
    def backward(ctx, grad):  # noqa: D102
        saved = ctx.saved_tensors
        groups, ent, pool = ctx.groups, ctx.ent, ctx.pool
        n_groups = len(groups)
        gates = saved[0]
        gmats = saved[1 : 1 + n_groups]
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
        hh = pool.take((3, chunks[0][1], dim), grad.dtype, grad.device)
        n_members = ctx.n_members
        if n_members is None:
            g_psi0 = torch.zeros(dim, dtype=grad.dtype, device=grad.device)
        else:  # the member of every sample, to sum each member's adjoints into its own row
            g_psi0 = torch.zeros(n_members, dim, dtype=grad.dtype, device=grad.device)
            member = torch.arange(n_members, device=grad.device).repeat_interleave(batch // n_members)
        for c0, c1 in chunks:
            b = c1 - c0
            h = hh[:, :b]
            h[0].copy_(grad[c0:c1].conj())
            cur = 0
            step = n_layers * n_groups
            for l in range(n_layers - 1, -1, -1):
                ent.adjoint_(h[cur], h[2])
                for gi in range(n_groups):  # reverse of the forward order
                    step -= 1
                    k = gmats[gi].shape[-1]
                    hy = h[cur].view(b, k, -1)
                    torch.bmm(hy, states[step, c0:c1].view(b, -1, k), out=cross[gi][l, c0:c1])
                    torch.bmm(hy.transpose(1, 2), gmats[gi][l, c0:c1], out=h[1 - cur].view(b, -1, k))
                    cur = 1 - cur
            if n_members is None:
                g_psi0 += h[cur].sum(0)
            else:
                g_psi0.index_add_(0, member[c0:c1], h[cur])
        g_psi0 = g_psi0.conj() if ctx.needs_input_grad[0] else None
        pool.give(hh)
        pool.give(states)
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
        return g_psi0, None, None, g_gates, None


def grouped_state(
    init_quats: torch.Tensor | None,
    layer_quats: torch.Tensor,
    ent: Entangler,
    groups: Sequence[Sequence[int]],
    pool: BufferPool,
) -> torch.Tensor:
    """Final states ``(B, 2^Q)`` (complex) of the circuit, by the grouped method.

    ``init_quats (Q, 4)``: the initial block's ``U_var(theta_0)`` (None: no initial block);
    ``layer_quats (L, B, Q, 4)``: per-sample products ``U_var(theta_l) U_enc(s)`` of every qubit.
    """
    n_qubits = layer_quats.shape[2]
    dim = 2**n_qubits
    dtype = layer_quats.dtype.to_complex()
    if init_quats is None:
        psi0 = torch.zeros(dim, dtype=dtype, device=layer_quats.device)
        psi0[0] = 1
    else:
        # initial product state: prod_q U_q|0> (first columns), then U_ent
        cols = quat_to_su2(init_quats)[..., :, 0]  # (Q, 2)
        psi0 = cols[0]
        for q in range(1, n_qubits):
            psi0 = (psi0[:, None] * cols[q][None, :]).reshape(-1)
        if ent.perm is not None:
            psi0 = psi0[ent.perm]
        if ent.sign is not None:
            psi0 = psi0 * ent.sign
    gates = quat_to_su2(layer_quats)  # (L, B, Q, 2, 2)
    return GroupedChain.apply(psi0, ent, tuple(map(tuple, groups)), gates, pool)


def _initial_states(init_quats: torch.Tensor, ent: Entangler) -> torch.Tensor:
    """``U_ent prod_q U_q |0>`` ``(K, 2^Q)`` for every member's initial block ``(K, Q, 4)``."""
    cols = quat_to_su2(init_quats)[..., :, 0]  # (K, Q, 2)
    psi0 = cols[:, 0]
    for q in range(1, cols.shape[1]):
        psi0 = (psi0[:, :, None] * cols[:, q, None, :]).flatten(1)
    if ent.perm is not None:
        psi0 = psi0[:, ent.perm]
    if ent.sign is not None:
        psi0 = psi0 * ent.sign
    return psi0


def stacked_grouped_state(
    init_quats: torch.Tensor | None,
    layer_quats: torch.Tensor,
    ent: Entangler,
    groups: Sequence[Sequence[int]],
    pool: BufferPool,
) -> torch.Tensor:
    """Final states ``(K, B, 2^Q)`` of K circuits of one spec, by the grouped method.

    ``init_quats (K, Q, 4)``: every member's initial block (None: no initial block);
    ``layer_quats (L, K, B, Q, 4)``: member ``k``'s per-sample products ``U_var(theta_l)
    U_enc(s)``.  Every gate of the grouped method is already per sample, so the members are one
    batch of ``K * B`` samples with one start state per member; member ``k``'s result equals
    :func:`grouped_state` of its own inputs.
    """
    n_layers, n_members, batch, n_qubits = layer_quats.shape[:4]
    dim = 2**n_qubits
    if init_quats is None:
        psi0 = torch.zeros(n_members, dim, dtype=layer_quats.dtype.to_complex(), device=layer_quats.device)
        psi0[:, 0] = 1
    else:
        psi0 = _initial_states(init_quats, ent)
    gates = quat_to_su2(layer_quats.reshape(n_layers, n_members * batch, n_qubits, 4))
    out = GroupedChain.apply(psi0, ent, tuple(map(tuple, groups)), gates, pool)
    return out.view(n_members, batch, dim)
