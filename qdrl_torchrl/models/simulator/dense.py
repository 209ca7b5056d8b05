"""Dense method: a few qubits (up to 5), any :class:`~qdrl_torchrl.models.circuits.CircuitSpec`.

At a few qubits the cost is the number of tensor operations, not arithmetic (a state has 8-32
amplitudes), so the circuit is a short chain of whole-batch operations on states ``(B, 2^Q)``:

* every encoding rotation is a *diagonal* phase between fixed basis changes, ``R_a(x) = B_a
  RZ(x) B_a^dagger`` (``B_x = H``, ``B_y = S H``, ``B_z = I``), and the ``k``-th encoding
  rotations of all qubits act at once: ``D(x) = diag_i exp(-i/2 sum_q x_q z_q(i))``;
* so a layer is ``n_enc`` steps ``psi <- M (D psi)``, where ``D`` is the only per-sample part
  (one complex broadcast product) and ``M`` a fixed ``2^Q x 2^Q`` matrix: the basis change
  between two encoding rotations, or, after the last, the layer's ``B_0^dagger U_ent U_var(theta_l)
  B_last`` (one matmul whatever the batch);
* all phases come from one affine map and one cosine; all ``theta``-dependent matrices from a few
  small operations (every qubit's variational block as trig monomials times a fixed matrix).

A hand-written backward (:class:`DenseChain`) replays the chain with the conjugated adjoint and
reads every gradient off a few batched products: a phase angle's is ``1/2 sum_i z_q(i) Im(h_i
psi_i)`` at its step, a ``theta`` angle's a Pauli generator carried to the end of its block and
read off the batch-summed cross matrix of each layer.
"""

from __future__ import annotations

import math

import torch

from qdrl_torchrl.models.simulator.common import (
    PAULI_MINUS_I,
    BufferPool,
    block_angle_gradients,
    bit,
    embed,
    entangler_permutation,
    kron_batched,
    readout_matrix,
    rotation_monomials,
    unnormalised_basis_change,
)

__all__ = ["DensePlan", "DenseChain", "dense_fixed_matrices", "dense_angles", "dense_phases",
           "dense_run", "dense_tree", "DENSE_MAX_QUBITS", "StackedDenseChain",
           "stacked_dense_fixed_matrices", "stacked_dense_angles", "stacked_dense_phases",
           "stacked_dense_run", "stacked_dense_tree"]

DENSE_MAX_QUBITS = 5


class DensePlan:
    """The sample- and parameter-independent matrices of the dense method for one spec.

    With ``B_k`` the basis changes of the ``k``-th encoding rotations (Kronecker product over the
    qubits), a layer is, in time order,

        B_0^dag, D(x_0), B_1^dag B_0, D(x_1), ..., D(x_{n-1}), B_{n-1}, U_var(theta_l), U_ent

    and the leading ``B_0^dag`` of a layer is folded into the previous layer's fixed matrix
    (``left = B_0^dag U_ent``).  Tensors are float64 / complex128 (:meth:`cast` gives another
    dtype and device); nothing here depends on a batch.
    """

    TENSORS = ("between", "left", "ent", "post", "monomials", "theta_forms", "phase_map",
               "phase_odd", "phase_grad_map", "readout")

    def __init__(self, spec):
        q, n = spec.n_qubits, 2**spec.n_qubits
        self.n_qubits, self.n_layers, self.n_enc = q, spec.n_layers, spec.n_enc
        self.initial_block = spec.initial_block
        self.variational_axes = spec.variational_axes
        axes = spec.encoding_axes
        # unnormalised basis changes b_k = 2^(m_k/2) B_k (m_k: qubits whose k-th axis is not z), so
        # that for the paper's circuits every stored entry is a dyadic rational, exact in float32
        # (.double() then loses nothing); the chain starts from b_0^dag (states scaled by
        # 2^(m_0/2)) and the factor is taken out again after each layer's last diagonal (post),
        # so states and adjoints scale inversely and no gradient formula changes
        b = [embed([unnormalised_basis_change(axes[qq][k]) for qq in range(q)], q) for k in range(self.n_enc)]
        m = [sum(a[k] != "z" for a in axes) for k in range(self.n_enc)]
        self.between = (torch.stack([b[k + 1].mH @ b[k] * 2.0 ** (-(m[k] + m[k + 1]) / 2)
                                     for k in range(self.n_enc - 1)])
                        if self.n_enc > 1 else torch.zeros(0, n, n, dtype=torch.complex128))
        perm, sign = entangler_permutation(spec.entangler, q)
        ent = torch.zeros(n, n, dtype=torch.complex128)
        ent[torch.arange(n), perm] = sign.to(torch.complex128)
        self.ent = ent
        self.left = b[0].mH @ ent  # after U_var(theta_l), l < L: U_ent then B_0^dag (scaled)
        self.post = b[-1] * 2.0 ** (-(m[-1] + m[0]) / 2)  # after a layer's last diagonal
        left_scale = 2.0 ** -m[0]  # of left X left^H, to the normalised B_0^dag U_ent
        self.monomials = rotation_monomials(spec.variational_axes)
        idx = torch.arange(n)
        z = torch.stack([1 - 2 * bit(idx, qq, q) for qq in range(q)])
        z_half = 0.5 * z.to(torch.float64)  # D(x)_i = exp(-i (z_half^T x)_i)
        # phases as interleaved (Re, Im) = (cos y, cos(y + pi/2)) of y = z_half^T x: one affine
        # map and one cosine give view_as_real(D) directly; odd entries take the pi/2
        self.phase_map = z_half.repeat_interleave(2, 1)  # (Q, 2n)
        self.phase_odd = torch.arange(2 * n, dtype=torch.float64) % 2  # (2n,)
        # gradient: 1/2 sum_i z_q(i) Im(w_i) from view_as_real(w) flattened (Im at odd places)
        self.phase_grad_map = self.phase_map.t() * self.phase_odd[:, None]  # (2n, Q)
        # theta gradients: h = 1/2 Re tr((-i sigma_q) C) with C = V^H X V the batch-summed cross
        # matrix just after U_var, X = sum_b psi h^T after the layer's fixed matrix (V = left,
        # or ent for the last layer): h = 1/2 Re tr(A X) with A = V (-i sigma_q) V^H
        gens = torch.stack(
            [embed({qq: PAULI_MINUS_I[p]}, q) for p in (1, 2, 3) for qq in range(q)]
        )  # (3Q, n, n), sigma-major
        forms = [0.5 * scale * (v @ gens @ v.mH).transpose(-1, -2).reshape(3 * q, n * n).t()
                 for v, scale in ((self.left, left_scale), (ent, 1.0))]
        rows = spec.n_layers + int(spec.initial_block)
        self.theta_forms = torch.stack([forms[0]] * (rows - 1) + [forms[1]])  # (rows, n*n, 3Q)
        self.readout = readout_matrix(spec.readout, q)

    def cast(self, dtype: torch.dtype, device) -> dict[str, torch.Tensor]:
        """The tensors in ``dtype`` (complex ones in its complex counterpart) on ``device``."""
        out = {}
        for name in self.TENSORS:
            t = getattr(self, name)
            out[name] = t.to(device=device, dtype=dtype.to_complex() if t.is_complex() else dtype)
        return out


def dense_fixed_matrices(theta, monomials, left, ent, post, axes: str, initial_block: bool):
    """The ``theta``-dependent matrices: the start state ``(n,)`` (``left U_var(theta_0)|0>``, or
    ``B_0^dag |0>`` without an initial block) and the layer matrices ``K_l = left U_var(theta_l)
    post`` (``l < L``), ``K_L = ent U_var(theta_L) post`` ``(L, n, n)``, complex.  Every qubit's
    ``U_var`` is one product of trig monomials with a fixed matrix, then one Kronecker product."""
    half = 0.5 * theta
    f = torch.stack((torch.cos(half), torch.sin(half)), -1)  # (rows, Q, m, 2)
    mono = f[..., 0, :]
    for k in range(1, len(axes)):
        mono = (mono[..., :, None] * f[..., k, None, :]).flatten(-2)
    u1 = (mono.to(monomials.dtype) @ monomials).unflatten(-1, (2, 2))  # (rows, Q, 2, 2)
    u = kron_batched(list(u1.unbind(1)))  # U_var on all qubits
    layers = u[1:] if initial_block else u
    m = layers @ post
    k = left @ m
    k[-1] = ent @ m[-1]
    if initial_block:
        start = left @ u[0, :, 0]
    else:
        start = (left @ ent.mH)[:, 0]  # B_0^dag |0>
    return start, k


def dense_angles(input_scale: torch.Tensor, feats: torch.Tensor, activation: str, derivative: bool = False):
    """Encoding angles ``act(lambda s)`` in the dense layout ``(L, n_enc, B, Q)`` from
    ``input_scale (L, Q, n_enc)`` and the features each rotation reads, ``feats (L or 1, n_enc, B,
    Q)``; with ``derivative``, also ``act'(lambda s)`` (None for the identity, or if not asked)."""
    n_layers, n_qubits, n_enc = input_scale.shape
    shape = (n_layers, n_enc, feats.shape[2], n_qubits)
    x = torch.empty(shape, dtype=feats.dtype, device=feats.device)  # (this layout, always)
    torch.mul(input_scale.transpose(1, 2).unsqueeze(2), feats, out=x)
    if activation == "identity":
        return x, None
    slope = x.square().add_(1).reciprocal_() if derivative else None
    return x.atan_(), slope


def dense_phases(phi: torch.Tensor, phase_map: torch.Tensor, phase_odd: torch.Tensor, out=None):
    """Diagonals of the encoding phases from angles ``phi (L, n_enc, B, Q)``, in time order:
    ``(L * n_enc, B, 2^Q)`` complex, ``D_i = exp(-i/2 sum_q phi_q z_q(i))``: one affine map and
    one cosine, whose output already is the interleaved ``(Re, Im)`` of ``D``.  ``out`` (complex,
    contiguous), if given, receives it."""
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
    """Basis-state probabilities ``|psi_i|^2`` ``(B, n)`` of the dense method's final states,
    with a hand-written backward.

    Inputs: ``theta (rows, Q, m)``, ``input_scale (L, Q, n_enc)``, the features each encoding
    rotation reads ``feats (L or 1, n_enc, B, Q)`` (see :func:`dense_angles`), a dict of the
    plan's tensors (:meth:`DensePlan.cast`), the :class:`DensePlan` and the module's
    :class:`~qdrl_torchrl.models.simulator.common.BufferPool`.  Differentiable in ``theta``,
    ``input_scale`` and ``feats``.

    Forward: ``L * n_enc`` steps ``psi <- M_i (D_i psi)``, one complex broadcast product and one
    ``n x n`` matmul each, on states stored as rows ``(B, n)``, keeping the state after every
    matmul.

    Backward: with PyTorch's convention for complex gradients (``g = dL/dRe + i dL/dIm``) the
    adjoint runs back as ``g <- conj(D_i) M_i^H g``; we run its conjugate ``h = conj(g)``, which
    needs no conjugated copies: ``h <- D_i (M_i^T h)``.  A phase angle's gradient is ``1/2 sum_i
    z_q(i) Im(h_i psi_i)`` at its diagonal, for all steps in one product.  A ``theta`` angle's
    derivative is a Pauli generator carried to the end of its qubit's block: ``1/2 Re tr((-i
    n.sigma_q) C_l)`` with ``C_l`` the batch-summed cross matrix just after ``U_var(theta_l)``,
    read off the stored states and adjoints by a fixed linear map (``theta_forms``).  The step
    buffers come from the pool (taken by the forward, given back by its backward).
    """

    @staticmethod
    def forward(ctx, theta, input_scale, feats, t, plan, activation, pool: BufferPool):  # noqa: D102
        start, k = dense_fixed_matrices(theta, t["monomials"], t["left"], t["ent"], t["post"],
                                        plan.variational_axes, plan.initial_block)
        phi, slope = dense_angles(input_scale, feats, activation, any(ctx.needs_input_grad[1:3]))
        n_layers, n_enc, batch, n_qubits = phi.shape
        n_steps, n = n_layers * n_enc, 2**n_qubits
        dtype, device = start.dtype, start.device
        # the phases, and the states at the start and after each fixed matrix (the states after
        # the diagonals are not kept: the phase gradients need only h_m psi_m, see backward)
        shapes = ((n_steps, batch, n), (n_steps + 1, batch, n))
        pooled = [pool.take_steps(shape, dtype, device) for shape in shapes]
        (phases, phases_l), (states, states_l) = pooled
        dense_phases(phi, t["phase_map"], t["phase_odd"], out=phases)
        psi = states_l[0]
        psi.copy_(start.expand(batch, n))
        scratch = phases.new_empty(batch, n)  # reused by every step: stays in the L1 cache
        mats_t = _step_matrices(t["between"].mT.contiguous(), k.mT.contiguous())
        for d, m_t, out in zip(phases_l, mats_t, states_l[1:]):
            torch.mul(d, psi, out=scratch)
            psi = torch.mm(scratch, m_t, out=out)  # (a transposed view would cost 50% more)
        ctx.save_for_backward(theta, input_scale, feats, k)
        ctx.t, ctx.plan, ctx.pool = t, plan, pool
        ctx.slope = slope  # (an intermediate)
        ctx.pooled = pooled
        return psi.real.square() + psi.imag.square()

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):  # noqa: D102
        theta, input_scale, feats, k = ctx.saved_tensors
        t, plan, pool, pooled = ctx.t, ctx.plan, ctx.pool, ctx.pooled
        if pooled is None:
            raise RuntimeError(
                "DenseChain: expected one backward per forward (its stored states are released "
                "after the first); got a second (retain_graph=True is not supported)"
            )
        ctx.pooled = None
        between = t["between"]
        (phases, phases_l), (states, states_l) = pooled
        n_steps, batch, n = phases.shape
        n_layers, n_enc = k.shape[0], between.shape[0] + 1
        # h: the conjugated adjoint at the start and after each fixed matrix
        pooled.append(pool.take_steps(states.shape, states.dtype, states.device))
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
            # X_l = sum_b psi g^H = sum_b psi h^T after every K_l (and at the start)
            first = 0 if plan.initial_block else n_enc
            rows = theta.shape[0]
            cross = torch.bmm(states[first::n_enc].transpose(1, 2), h_all[first::n_enc])
            hs = torch.bmm(cross.view(rows, 1, n * n), t["theta_forms"]).real  # (rows, 1, 3Q)
            hs = hs.view(rows, 3, -1).transpose(1, 2)  # (rows, Q, 3)
            g_theta = block_angle_gradients(theta, plan.variational_axes, hs)
        if ctx.needs_input_grad[1] or ctx.needs_input_grad[2]:
            # h psi just after diagonal i equals (h psi) just before it: h_l[i] * states_l[i]
            w = torch.mul(h_all[:-1], states[:-1], out=phases)
            g_phi = torch.view_as_real(w).view(-1, 2 * n) @ t["phase_grad_map"]  # (n_steps B, Q)
            g_x = g_phi.view(n_layers, n_enc, batch, -1)  # d L / d (lambda s)
            if ctx.slope is not None:
                g_x.mul_(ctx.slope)
            if ctx.needs_input_grad[1]:
                g_scale = (g_x * feats).sum(2).transpose(1, 2)  # (L, Q, n_enc)
            if ctx.needs_input_grad[2]:
                g_feats = g_x * input_scale.transpose(1, 2).unsqueeze(2)  # (L, n_enc, B, Q)
                if feats.shape[0] == 1:
                    g_feats = g_feats.sum(0, keepdim=True)
        for entry in pooled:
            pool.give_steps(entry)
        return g_theta, g_scale, g_feats, None, None, None, None


# --------------------------------------------------------------------------------------------
# a member axis: K circuits of one spec, each with its own parameters, in one chain
# --------------------------------------------------------------------------------------------
#
# The single-circuit functions above are left as they are (their results must not change by a
# bit); these take a leading member dim K on every parameter-dependent tensor and replace each
# step's matmul by one batched matmul over the members, so K circuits cost about as many tensor
# operations as one.  Layouts: states and phases are step-major ``(steps, K, B, n)``, angles
# ``(L, n_enc, K, B, Q)``.


def stacked_dense_fixed_matrices(theta, monomials, left, ent, post, axes: str, initial_block: bool):
    """:func:`dense_fixed_matrices` of every member: ``theta (K, rows, Q, m)`` -> start states
    ``(K, n)`` and layer matrices ``(K, L, n, n)`` (member ``k``'s are those of ``theta[k]``)."""
    half = 0.5 * theta
    f = torch.stack((torch.cos(half), torch.sin(half)), -1)  # (K, rows, Q, m, 2)
    mono = f[..., 0, :]
    for k in range(1, len(axes)):
        mono = (mono[..., :, None] * f[..., k, None, :]).flatten(-2)
    u1 = (mono.to(monomials.dtype) @ monomials).unflatten(-1, (2, 2))  # (K, rows, Q, 2, 2)
    u = kron_batched(list(u1.unbind(-3)))  # (K, rows, n, n): U_var on all qubits
    layers = u[:, 1:] if initial_block else u
    m = layers @ post
    k = left @ m
    k[:, -1] = ent @ m[:, -1]
    if initial_block:
        start = (left @ u[:, 0, :, :1]).squeeze(-1)
    else:
        start = (left @ ent.mH)[:, 0].expand(theta.shape[0], -1)  # B_0^dag |0>
    return start, k


def stacked_dense_angles(input_scale: torch.Tensor, feats: torch.Tensor, activation: str,
                         derivative: bool = False):
    """:func:`dense_angles` of every member: ``input_scale (K, L, Q, n_enc)`` and ``feats (L or 1,
    n_enc, K, B, Q)`` -> ``act(lambda s)`` ``(L, n_enc, K, B, Q)`` (and ``act'`` if asked)."""
    n_members, n_layers, n_qubits, n_enc = input_scale.shape
    shape = (n_layers, n_enc, n_members, feats.shape[3], n_qubits)
    x = torch.empty(shape, dtype=feats.dtype, device=feats.device)
    torch.mul(_scale_layout(input_scale), feats, out=x)
    if activation == "identity":
        return x, None
    slope = x.square().add_(1).reciprocal_() if derivative else None
    return x.atan_(), slope


def _scale_layout(input_scale: torch.Tensor) -> torch.Tensor:
    """``(K, L, Q, n_enc)`` -> the angles' layout ``(L, n_enc, K, 1, Q)`` (a view)."""
    return input_scale.permute(1, 3, 0, 2).unsqueeze(3)


def stacked_dense_phases(phi: torch.Tensor, phase_map: torch.Tensor, phase_odd: torch.Tensor, out=None):
    """:func:`dense_phases` of angles ``phi (L, n_enc, K, B, Q)``: ``(L * n_enc, K, B, 2^Q)``
    complex (the same affine map and cosine; the member dim rides along with the batch)."""
    n_layers, n_enc, n_members, batch, n_qubits = phi.shape
    if out is None:
        shape = (n_layers * n_enc, n_members, batch, 2**n_qubits)
        out = torch.empty(shape, dtype=phase_map.dtype.to_complex(), device=phi.device)
    x = torch.view_as_real(out).view(-1, 2 ** (n_qubits + 1))
    torch.addmm(phase_odd * (0.5 * math.pi), phi.reshape(-1, n_qubits), phase_map, out=x)
    x.cos_()
    return out


def _stacked_step_matrices(between: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """The fixed matrix after each diagonal, per member, in time order: ``(steps, K, n, n)``
    contiguous (per layer ``between..., K_l``; ``between (n_enc - 1, n, n)`` is shared)."""
    n_members, n_layers, n = k.shape[:3]
    n_enc = between.shape[0] + 1
    out = torch.empty(n_layers, n_enc, n_members, n, n, dtype=k.dtype, device=k.device)
    if n_enc > 1:
        out[:, :-1] = between[None, :, None]
    out[:, -1] = k.transpose(0, 1)
    return out.view(n_layers * n_enc, n_members, n, n)


def stacked_dense_run(start: torch.Tensor, between: torch.Tensor, k: torch.Tensor, phases: torch.Tensor):
    """:func:`dense_run` of every member: final states ``(K, B, n)`` from ``start (K, n)``,
    ``k (K, L, n, n)`` and ``phases (steps, K, B, n)``; one batched matmul per step."""
    buf = phases.new_empty(3, *phases.shape[1:])
    views = buf.unbind(0)
    psi = start.unsqueeze(1)
    mats_t = _stacked_step_matrices(between.mT, k.mT).unbind(0)
    for i, (d, m_t) in enumerate(zip(phases.unbind(0), mats_t)):
        torch.mul(d, psi, out=views[0])
        psi = torch.bmm(views[0], m_t, out=views[1 + i % 2])
    return psi


def stacked_dense_tree(start: torch.Tensor, between: torch.Tensor, k: torch.Tensor, phases: torch.Tensor):
    """:func:`dense_tree` of every member (a few samples each): final states ``(K, B, n)``."""
    n_members, n_layers = k.shape[:2]
    n_enc = between.shape[0] + 1
    batch, n = phases.shape[2:]
    d = phases.view(n_layers, n_enc, n_members, batch, n)
    k_layers = k.transpose(0, 1).unsqueeze(2)  # (L, K, 1, n, n)
    mats = None
    for j in range(n_enc):
        nxt = between[j] if j < n_enc - 1 else k_layers
        dj = d[:, j]  # (L, K, B, n)
        mats = nxt * dj.unsqueeze(-2) if mats is None else nxt @ (dj.unsqueeze(-1) * mats)
    while mats.shape[0] > 1:  # later layers on the left
        m = mats.shape[0]
        pairs = torch.matmul(mats[1 : m - m % 2 : 2], mats[0 : m - m % 2 : 2])
        mats = torch.cat((pairs, mats[m - 1 :]), 0) if m % 2 else pairs
    return (mats[0] @ start[:, None, :, None]).squeeze(-1)


class StackedDenseChain(torch.autograd.Function):
    """:class:`DenseChain` of K circuits of one spec at once: basis-state probabilities ``(K, B,
    n)``, member ``k``'s those of ``DenseChain`` with member ``k``'s inputs.

    Inputs: ``theta (K, rows, Q, m)``, ``input_scale (K, L, Q, n_enc)``, ``feats (L or 1, n_enc,
    K, B, Q)`` (the feature each encoding rotation of each member reads), the plan's tensors
    (:meth:`DensePlan.cast`), the :class:`DensePlan`, the activation, a :class:`BufferPool` and
    optionally ``mats``, the ``(start, k)`` of :func:`stacked_dense_fixed_matrices` for this
    ``theta`` (a caller's cache: two forwards of one update share them; None: computed here).

    The chain and its backward are :class:`DenseChain`'s, step for step, with every ``n x n``
    matmul a batched matmul over the members (states ``(K, B, n)``); the gradient reductions
    (cross matrices, phase gradients) keep the member dim, so member ``k``'s gradients depend on
    member ``k``'s inputs and output gradient only.
    """

    @staticmethod
    def forward(ctx, theta, input_scale, feats, t, plan, activation, pool: BufferPool, mats=None):  # noqa: D102
        if mats is None:
            mats = stacked_dense_fixed_matrices(theta, t["monomials"], t["left"], t["ent"], t["post"],
                                                plan.variational_axes, plan.initial_block)
        start, k = mats
        phi, slope = stacked_dense_angles(input_scale, feats, activation, any(ctx.needs_input_grad[1:3]))
        n_layers, n_enc, n_members, batch, n_qubits = phi.shape
        n_steps, n = n_layers * n_enc, 2**n_qubits
        dtype, device = start.dtype, start.device
        shapes = ((n_steps, n_members, batch, n), (n_steps + 1, n_members, batch, n))
        pooled = [pool.take_steps(shape, dtype, device) for shape in shapes]
        (phases, phases_l), (states, states_l) = pooled
        stacked_dense_phases(phi, t["phase_map"], t["phase_odd"], out=phases)
        psi = states_l[0]
        psi.copy_(start.unsqueeze(1).expand(n_members, batch, n))
        scratch = phases.new_empty(n_members, batch, n)
        mats_t = _stacked_step_matrices(t["between"].mT, k.mT).unbind(0)
        for d, m_t, out in zip(phases_l, mats_t, states_l[1:]):
            torch.mul(d, psi, out=scratch)
            psi = torch.bmm(scratch, m_t, out=out)
        ctx.save_for_backward(theta, input_scale, feats, k)
        ctx.t, ctx.plan, ctx.pool = t, plan, pool
        ctx.slope = slope
        ctx.pooled = pooled
        return psi.real.square() + psi.imag.square()

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):  # noqa: D102
        theta, input_scale, feats, k = ctx.saved_tensors
        t, plan, pool, pooled = ctx.t, ctx.plan, ctx.pool, ctx.pooled
        if pooled is None:
            raise RuntimeError(
                "StackedDenseChain: expected one backward per forward (its stored states are "
                "released after the first); got a second (retain_graph=True is not supported)"
            )
        ctx.pooled = None
        between = t["between"]
        (phases, phases_l), (states, states_l) = pooled
        n_steps, n_members, batch, n = phases.shape
        n_layers, n_enc = k.shape[1], between.shape[0] + 1
        pooled.append(pool.take_steps(states.shape, states.dtype, states.device))
        h_all, h_l = pooled[2]
        h = torch.conj_physical(states_l[-1], out=h_l[n_steps]).mul_(grad).mul_(2)
        scratch = phases.new_empty(n_members, batch, n)
        mats = _stacked_step_matrices(between, k).unbind(0)
        for m, d, out in zip(reversed(mats), reversed(phases_l), reversed(h_l[:-1])):
            torch.bmm(h, m, out=scratch)
            h = torch.mul(d, scratch, out=out)
        g_theta = g_scale = g_feats = None
        if ctx.needs_input_grad[0]:
            first = 0 if plan.initial_block else n_enc
            rows = theta.shape[1]
            # X_l = sum_b psi h^T per layer and member: (rows * K, n, n)
            s_sel = states[first::n_enc].reshape(rows * n_members, batch, n)
            h_sel = h_all[first::n_enc].reshape(rows * n_members, batch, n)
            cross = torch.bmm(s_sel.transpose(1, 2), h_sel)
            hs = torch.bmm(cross.view(rows, n_members, n * n), t["theta_forms"]).real  # (rows, K, 3Q)
            hs = hs.view(rows, n_members, 3, -1).permute(1, 0, 3, 2)  # (K, rows, Q, 3)
            g_theta = block_angle_gradients(theta, plan.variational_axes, hs)
        if ctx.needs_input_grad[1] or ctx.needs_input_grad[2]:
            w = torch.mul(h_all[:-1], states[:-1], out=phases)
            # as map^T w^T, (Q, steps K B): with Q (3-5) output columns the plain product is
            # 3x slower; the angles' layout is a permuted view of it
            g_phi = t["phase_grad_map"].t() @ torch.view_as_real(w).view(-1, 2 * n).t()
            g_x = g_phi.view(-1, n_layers, n_enc, n_members, batch).permute(1, 2, 3, 4, 0)
            if ctx.slope is not None:
                g_x.mul_(ctx.slope)
            if ctx.needs_input_grad[1]:
                g_scale = (g_x * feats).sum(3).permute(2, 0, 3, 1)  # (K, L, Q, n_enc)
            if ctx.needs_input_grad[2]:
                g_feats = g_x * _scale_layout(input_scale)  # (L, n_enc, K, B, Q)
                if feats.shape[0] == 1:
                    g_feats = g_feats.sum(0, keepdim=True)
        for entry in pooled:
            pool.give_steps(entry)
        return g_theta, g_scale, g_feats, None, None, None, None, None
