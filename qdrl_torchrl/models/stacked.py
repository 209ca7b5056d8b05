"""K re-uploading PQCs of one spec with a leading member axis: one call evaluates K independent
Q-functions (the members of a lockstep run: same config, different seeds)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import SimpleNamespace

import torch
from torch import nn

from qdrl_torchrl.models import simulator as sim
from qdrl_torchrl.models.circuits import CircuitSpec
from qdrl_torchrl.models.pqc import ReuploadingPQC, SpecCircuit, is_transformed, resolve_method
from qdrl_torchrl.models.simulator.common import entangler_permutation, readout_matrix

__all__ = ["StackedReuploadingPQC"]

PARAMETER_NAMES = ("theta", "input_scale", "output_scale")


class StackedReuploadingPQC(SpecCircuit):
    r"""K :class:`~qdrl_torchrl.models.pqc.ReuploadingPQC` of one spec as one module: member
    ``k`` is the circuit ``U_k(s)`` of its own parameters, and one call evaluates every member
    on its own batch.

    .. math::

        Q_k(s, a_j) = \langle \psi_k(s) | \textstyle\prod_{q \in R_j} Z_q | \psi_k(s) \rangle\,
        w_{k,j}, \qquad k = 0 .. K-1,

    with ``psi_k`` the spec's circuit (see :class:`ReuploadingPQC`) with ``theta[k]``,
    ``input_scale[k]``.  Member ``k``'s outputs, and the gradients of ``sum_k f_k(out[k])`` with
    respect to its parameters, are those of the single module with its parameters (to float
    rounding: the products are batched over the members, not evaluated one by one).

    Parameters (the single module's names with a leading member dim, so that
    :func:`~qdrl_torchrl.models.factory.parameter_groups` groups them alike):

    ================ ================================
    name             shape
    ================ ================================
    ``theta``        ``(K, L + initial, Q, n_var)``
    ``input_scale``  ``(K, L, Q, n_enc)`` (a buffer if the spec does not train it)
    ``output_scale`` ``(K, n_actions)``
    ================ ================================

    Args:
        spec: the members' :class:`CircuitSpec`.
        n_members: ``K >= 1``; parameters initialised as ``K`` fresh single modules would be.
        backend, method: as :class:`ReuploadingPQC`'s.  Both fast methods carry the member axis
            inside the simulation (the dense method: one batched matmul over members per step;
            the grouped method: the members are one batch of ``K B`` samples with a start state
            each); ``backend="pennylane"`` evaluates the members one after the other.

    Shapes: ``forward(obs)`` takes ``[K, *batch, n_features]`` (member ``k``'s observations at
    ``obs[k]``; ``[K, n_features]`` for acting, one observation per member) and returns ``[K,
    *batch, n_actions]``.  Dtype and device as the single module's.

    Gradient-free calls (acting, target values) reuse every member's ``theta``-dependent matrices
    from a cache keyed on the values of the stacked ``theta``, as the single module does: any
    change of a member's parameters (an optimiser step, an in-place edit, a functional swap) is
    seen by the next call.

    Example:
        >>> from qdrl_torchrl.models import get_circuit
        >>> spec = get_circuit("pqc1", n_layers=36, n_features=3, n_actions=3)
        >>> singles = [ReuploadingPQC(spec) for _ in range(3)]
        >>> net = StackedReuploadingPQC.from_modules(singles)
        >>> net.theta.shape, net(torch.zeros(3, 64, 3)).shape, net(torch.zeros(3, 3)).shape
        (torch.Size([3, 37, 3, 3]), torch.Size([3, 64, 3]), torch.Size([3, 3]))
        >>> torch.allclose(net(torch.ones(3, 3))[1], singles[1](torch.ones(3)), atol=1e-6)
        True
        >>> net.member(1).state_dict().keys()  # a single module's state dict
        odict_keys(['theta', 'input_scale', 'output_scale'])
    """

    def __init__(self, spec: CircuitSpec, n_members: int, *, backend: str = "fast", method: str = "auto"):
        super().__init__()
        if not isinstance(spec, CircuitSpec):
            raise ValueError(f"spec: expected a CircuitSpec; got {type(spec).__name__}")
        if isinstance(n_members, bool) or not isinstance(n_members, int) or n_members < 1:
            raise ValueError(f"n_members: expected an int >= 1; got {n_members!r}")
        method = resolve_method(spec, backend, method)
        self.spec, self.backend, self.method, self.n_members = spec, backend, method, n_members
        shapes = spec.shapes()
        self.theta = nn.Parameter(torch.empty(n_members, *shapes["theta"]).uniform_(0.0, math.pi))
        scale = torch.ones(n_members, *shapes["input_scale"])
        if spec.trainable_input_scale:
            self.input_scale = nn.Parameter(scale)
        else:
            self.register_buffer("input_scale", scale, persistent=False)
        self.output_scale = nn.Parameter(torch.ones(n_members, *shapes["output_scale"]))
        self._set_structure(spec, method)
        self.workspaces = sim.BufferPool()
        self._cast = {}  # (dtype, device) -> fixed tensors in that dtype
        self._cache = None

    def _set_structure(self, spec: CircuitSpec, method: str) -> None:
        """The spec's fixed, member-independent data (as :class:`ReuploadingPQC` builds it)."""
        table = torch.tensor(spec.feature_table, dtype=torch.int64)  # (L, Q, n_enc)
        constant = spec.layer_constant_features()
        self._features = table[:1] if constant is not None else table
        self._features_are_identity = bool(
            constant is not None and spec.n_enc == 1 and spec.n_features == spec.n_qubits
            and all(row[0] == q for q, row in enumerate(constant))
        )
        if method == "dense":
            self._plan = sim.DensePlan(spec)
        else:
            self._plan = None
            self._groups = sim.qubit_groups(spec.n_qubits)
            self._entangler = sim.Entangler(*entangler_permutation(spec.entangler, spec.n_qubits))
            self._readout = readout_matrix(spec.readout, spec.n_qubits)

    # ----------------------------------------------------------------------------------------
    @classmethod
    def from_modules(cls, modules: Sequence[ReuploadingPQC]) -> StackedReuploadingPQC:
        """The stack of ``modules`` (K >= 1 :class:`ReuploadingPQC` of one spec, backend and
        method; not a subclass such as a finite-shot or noisy circuit), their parameters copied
        (not shared) in their dtype and device; member ``k`` is ``modules[k]``.  Hooks and
        attributes other than the parameters are not carried over."""
        modules = list(modules)
        if not modules:
            raise ValueError("modules: expected a non-empty sequence of ReuploadingPQC; got none")
        for i, m in enumerate(modules):
            # exactly the class: a subclass (finite shots, noise) computes something else
            if type(m) is not ReuploadingPQC:
                raise ValueError(f"modules[{i}]: expected a ReuploadingPQC (exact values; subclasses "
                                 f"are not stacked); got {type(m).__name__}")
        first = modules[0]
        for i, m in enumerate(modules[1:], 1):
            for attr in ("spec", "backend", "method"):
                if getattr(m, attr) != getattr(first, attr):
                    raise ValueError(
                        f"modules[{i}].{attr}: expected that of modules[0] ({getattr(first, attr)!r}); "
                        f"got {getattr(m, attr)!r}"
                    )
        return cls(first.spec, len(modules), backend=first.backend, method=first.method)._copy_from(modules)

    def _copy_from(self, modules: Sequence[ReuploadingPQC]) -> StackedReuploadingPQC:
        """``self`` holding copies of the (checked) ``modules``' parameters, in their dtype and
        device."""
        self.to(dtype=modules[0].theta.dtype, device=modules[0].theta.device)
        with torch.no_grad():
            for name in PARAMETER_NAMES:
                getattr(self, name).copy_(torch.stack([getattr(m, name).detach() for m in modules]))
        return self

    def _single(self) -> ReuploadingPQC:
        """A fresh single module of the members' kind (same spec, backend and method)."""
        return ReuploadingPQC(self.spec, backend=self.backend, method=self.method)

    def member(self, k: int) -> ReuploadingPQC:
        """Member ``k`` as a single module of the members' kind (:class:`ReuploadingPQC`, same
        spec, backend and method) holding a copy of its parameters, in their dtype and device:
        its ``state_dict()`` is a single run's."""
        if isinstance(k, bool) or not isinstance(k, int) or not -self.n_members <= k < self.n_members:
            raise ValueError(f"k: expected an int in [0, {self.n_members}); got {k!r}")
        single = self._single()
        single.to(dtype=self.theta.dtype, device=self.theta.device)
        with torch.no_grad():
            for name in PARAMETER_NAMES:
                getattr(single, name).copy_(getattr(self, name)[k])
        return single

    def unstack(self) -> list[ReuploadingPQC]:
        """Every member as a single module (:meth:`member`), in order."""
        return [self.member(k) for k in range(self.n_members)]


    def extra_repr(self) -> str:
        s = self.spec
        return (f"n_members={self.n_members}, circuit={s.name!r}, n_qubits={s.n_qubits}, "
                f"n_layers={s.n_layers}, n_features={s.n_features}, n_actions={s.n_actions}, "
                f"backend={self.backend!r}, method={self.method!r}")


    def expectations(self, x: torch.Tensor) -> torch.Tensor:
        """Readout expectations ``(K, B, n_actions)`` of observations ``x (K, B, n_features)``
        (already in the parameters' dtype and device)."""
        if self.backend == "pennylane":
            return self._pennylane_expectations(x)
        if self.method == "dense":
            return self._dense_probabilities(x) @ self._fixed()["readout"]
        return self._grouped_expectations(x)

    # dense ------------------------------------------------------------------------------------
    def _dense_features(self, x: torch.Tensor) -> torch.Tensor:
        """The feature each encoding rotation reads, ``(1 or L, n_enc, K, B, Q)``."""
        if self._features_are_identity:
            return x.unsqueeze(0).unsqueeze(0)
        return x[:, :, self._fixed()["features"]].permute(2, 4, 0, 1, 3).contiguous()

    def _dense_probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Basis-state probabilities ``(K, B, 2^Q)`` of every member's final states."""
        t = self._fixed()
        feats = self._dense_features(x)
        needs_grad = (self.theta.requires_grad, self.input_scale.requires_grad, feats.requires_grad)
        if torch.is_grad_enabled() and any(needs_grad):
            # the theta-dependent matrices are plain values (the backward never differentiates
            # them), so the value-keyed cache serves both online forwards of an update
            with torch.no_grad():
                mats = self._acting_matrices(t)
            return sim.StackedDenseChain.apply(self.theta, self.input_scale, feats, t, self._plan,
                                               self.spec.activation, self.workspaces, mats)
        start, k = self._acting_matrices(t)
        phi = sim.dense.stacked_dense_angles(self.input_scale, feats, self.spec.activation)[0]
        phases = sim.dense.stacked_dense_phases(phi, t["phase_map"], t["phase_odd"])
        run = sim.dense.stacked_dense_tree if x.shape[1] <= 4 else sim.dense.stacked_dense_run
        psi = run(start, t["between"], k, phases)
        return psi.real.square() + psi.imag.square()

    def _acting_matrices(self, t: dict):
        """Every member's ``theta``-dependent dense matrices ``(start, k)``, cached and keyed on
        the values of the stacked ``theta`` (see :meth:`ReuploadingPQC._acting_matrices`: a
        stored copy is compared, so no parameter change can leave it stale).  Unlike the single
        module's, the training path uses it too (online forwards of ``s`` and ``s'`` between two
        optimiser steps build them once)."""
        theta = self.theta
        plan = self._plan
        build = lambda: sim.dense.stacked_dense_fixed_matrices(  # noqa: E731
            theta, t["monomials"], t["left"], t["ent"], t["post"], plan.variational_axes, plan.initial_block)
        if is_transformed(theta):  # inside torch.func: never cache (see ReuploadingPQC)
            return build()
        key = (theta.dtype, theta.device, torch.is_inference_mode_enabled())
        cache = self._cache
        if cache is not None and cache[0] == key and torch.equal(cache[1], theta):
            return cache[2]
        mats = build()
        self._cache = (key, theta.detach().clone(), mats)
        return mats

    # grouped ----------------------------------------------------------------------------------
    def _encoding_angles(self, x: torch.Tensor) -> torch.Tensor:
        """``act(lambda s)``: ``(K, L, Q, n_enc, B)`` for observations ``x (K, B, F)``."""
        feats = x.transpose(1, 2)[:, self._fixed()["features"]]  # (K, 1 or L, Q, n_enc, B)
        x = self.input_scale.unsqueeze(-1) * feats
        return torch.atan(x) if self.spec.activation == "atan" else x

    def _grouped_expectations(self, x: torch.Tensor) -> torch.Tensor:
        t = self._fixed()
        phi = self._encoding_angles(x)  # (K, L, Q, n_enc, B)
        axes = self.spec.encoding_axes
        if len(set(axes)) == 1:
            enc = sim.axes_quaternions(phi, axes[0], dim=3)  # (K, L, Q, B, 4)
        else:
            enc = torch.stack([sim.axes_quaternions(phi[:, :, q], a, dim=2) for q, a in enumerate(axes)], 2)
        enc = enc.permute(1, 0, 3, 2, 4)  # (L, K, B, Q, 4)
        theta = self.theta
        theta0, theta = (theta[:, 0], theta[:, 1:]) if self.spec.initial_block else (None, theta)
        var = self.spec.variational_axes
        var_q = sim.block_quaternions(theta, var).transpose(0, 1).unsqueeze(2)  # (L, K, 1, Q, 4)
        gates = sim.quat_mul(var_q, enc)  # (L, K, B, Q, 4)
        init = None if theta0 is None else sim.block_quaternions(theta0, var)  # (K, Q, 4)
        psi = sim.stacked_grouped_state(init, gates, t["entangler"], self._groups, self.workspaces)
        probs = psi.real.square() + psi.imag.square()
        return probs @ t["readout"]

    # pennylane (a correctness fallback: one member after the other) ---------------------------
    def _pennylane_expectations(self, x: torch.Tensor) -> torch.Tensor:
        from qdrl_torchrl.models.pennylane_backend import pennylane_expectations

        outs = []
        for k in range(self.n_members):
            view = SimpleNamespace(spec=self.spec, theta=self.theta[k], input_scale=self.input_scale[k],
                                   n_actions=self.n_actions)
            outs.append(pennylane_expectations(view, x[k]))
        return torch.stack(outs)

    # ----------------------------------------------------------------------------------------
    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """Q-values ``[K, *batch, n_actions]`` of observations ``[K, *batch, n_features]``."""
        obs = torch.as_tensor(observation)
        n_members, n_features, n_actions = self.n_members, self.spec.n_features, self.spec.n_actions
        if obs.ndim < 2 or obs.shape[0] != n_members or obs.shape[-1] != n_features:
            raise ValueError(
                f"observation: expected shape [{n_members}, ..., {n_features}] (members first); "
                f"got {tuple(obs.shape)}"
            )
        dtype, device = self.theta.dtype, self.theta.device
        if obs.device != device:
            raise ValueError(
                f"observation: expected device {device} (the module's; use .to(device)); got {obs.device}"
            )
        lead = obs.shape[1:-1]
        x = obs.reshape(n_members, math.prod(lead), n_features).to(dtype)
        w = self.output_scale.unsqueeze(1)  # (K, 1, n_actions)
        if x.shape[1] == 0:
            return (x.new_zeros(n_members, 0, n_actions) * w).reshape(n_members, *lead, n_actions)
        return (self.expectations(x) * w).reshape(n_members, *lead, n_actions)
