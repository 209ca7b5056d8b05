"""The data re-uploading PQC Q-function of any :class:`~qdrl_torchrl.models.circuits.CircuitSpec`
(the paper's PQC-1 and PQC-3 among them: Hohenfeld et al. 2024, Sec. III-IV)."""

from __future__ import annotations

import dataclasses
import math

import torch
from torch import nn

from qdrl_torchrl.models import simulator as sim
from qdrl_torchrl.models.circuits import (
    CircuitSpec,
    check_readout_fits,
    circuit_names,
    get_circuit,
    readout_qubits,
)
from qdrl_torchrl.models.pennylane_backend import pennylane_expectations, require_pennylane  # PennyLane itself: on use
from qdrl_torchrl.models.simulator.common import entangler_permutation, readout_matrix

__all__ = ["ReuploadingPQC", "BACKENDS", "METHODS", "is_transformed", "spec_from_arguments"]

BACKENDS = ("fast", "pennylane")
METHODS = ("auto", "dense", "grouped")
AUTO_DENSE_MAX_QUBITS = 4  # "auto": dense up to here (fewer operations), grouped above (less memory)


def is_transformed(t: torch.Tensor) -> bool:
    """Whether ``t`` is wrapped by a ``torch.func`` transform (``vmap``, ``grad``): such values
    must not enter a cache that outlives the transform."""
    return torch._C._functorch.is_functorch_wrapped_tensor(t)


def resolve_method(spec: CircuitSpec, backend: str, method: str) -> str:
    """The simulation method of ``spec`` (``"auto"`` resolved by its size), after checking
    ``backend`` and ``method`` (and that PennyLane is installed for ``backend="pennylane"``)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}; got {backend!r}")
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}; got {method!r}")
    if method == "auto":
        method = "dense" if spec.n_qubits <= AUTO_DENSE_MAX_QUBITS else "grouped"
    if method == "dense" and spec.n_qubits > sim.DENSE_MAX_QUBITS:
        raise ValueError(f"method: expected 'grouped' for more than {sim.DENSE_MAX_QUBITS} qubits; got 'dense'")
    if backend == "pennylane":
        require_pennylane()
    return method


def spec_from_arguments(
    n_qubits: int, n_layers: int, circuit: str = "pqc1", n_features: int | None = None,
    n_actions: int = 3, readout: str = "single",
) -> CircuitSpec:
    """The spec of the keyword constructor: registered circuit ``circuit`` sized ``(n_qubits,
    n_layers, n_features)``, with the readout preset ``readout`` (``single`` or ``pairs``)."""
    if circuit not in circuit_names():
        raise ValueError(f"encoding: expected a registered circuit name from {circuit_names()}; got {circuit!r}")
    ro = readout_qubits(readout, n_actions)
    check_readout_fits(ro, n_qubits, readout)
    spec = get_circuit(circuit, n_qubits=n_qubits, n_layers=n_layers,
                       n_features=n_qubits if n_features is None else n_features, n_actions=n_actions)
    return spec if ro == spec.readout else dataclasses.replace(spec, readout=ro)


class SpecCircuit(nn.Module):
    """What a circuit module of one spec has whatever its parameters' shape (a single circuit,
    a stack of members): the spec's sizes, its fixed tensors cast once per dtype and device, and
    copies and pickles without derived matrices or buffers."""

    n_qubits = property(lambda self: self.spec.n_qubits, doc="``Q``.")
    n_layers = property(lambda self: self.spec.n_layers, doc="``L``.")
    n_features = property(lambda self: self.spec.n_features, doc="Observation length.")
    n_actions = property(lambda self: self.spec.n_actions, doc="Number of Q-values.")

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_cache"] = None  # never copy/pickle derived matrices or buffers
        state["_cast"] = {}
        state["workspaces"] = sim.BufferPool()
        return state

    # ----------------------------------------------------------------------------------------
    def _fixed(self) -> dict:
        """The spec's fixed tensors in the parameters' dtype and device (cast once, from float64)."""
        key = (self.theta.dtype, self.theta.device)
        t = self._cast.get(key)
        if t is None:
            dtype, device = key
            if self._plan is not None:
                t = self._plan.cast(dtype, device)
            else:
                t = {"readout": self._readout.to(device=device, dtype=dtype),
                     "entangler": self._entangler.cast(dtype, device)}
            t["features"] = self._features.to(device)
            self._cast[key] = t
        return t


class ReuploadingPQC(SpecCircuit):
    r"""Data re-uploading parameterized quantum circuit as a Q-function ``s -> Q(s, .)``.

    The circuit is the spec's (see :mod:`qdrl_torchrl.models.circuits` for the maths):

    .. math::

        U(s) = \prod_{l=1}^{L} \big[U_\text{ent}\, U_\text{var}(\theta_l)\, U_\text{enc}(s; \lambda_{l-1})\big]
               \, U_\text{ent}\, U_\text{var}(\theta_0), \qquad
        Q(s, a_j) = \langle \psi(s) | \textstyle\prod_{q \in R_j} Z_q | \psi(s) \rangle\, w_j.

    The paper's circuits (``get_circuit("pqc1" | "pqc3", ...)``): ``U_var`` is ``RX RY RZ`` on
    every qubit, ``U_ent`` a CZ ring, PQC-1 encodes ``RX(atan(lambda s[q]))`` on qubit ``q``,
    PQC-3 ``RX RY RX`` of features ``(3q + k) mod F``.  Observations are raw (not normalised).
    Qubit 0 is the most significant bit of a basis index (PennyLane's convention).

    Trainable parameters (names matter for the optimiser's groups):

    ================ ============================ ==================
    name             shape                        initialisation
    ================ ============================ ==================
    ``theta``        ``(L + initial, Q, n_var)``  ``U(0, pi)``
    ``input_scale``  ``(L, Q, n_enc)``            ``1`` (a buffer if not trainable)
    ``output_scale`` ``(n_actions,)``             ``1``
    ================ ============================ ==================

    Args:
        spec: a :class:`CircuitSpec`; or, the keyword convenience, ``n_qubits`` followed by
            (or keyword ``n_qubits``) ``n_layers``, ``encoding`` (a registered circuit name,
            ``"pqc1"`` by default),
            ``n_features`` (default ``n_qubits``), ``n_actions`` and ``readout`` (``"single"``
            or ``"pairs"``: see :func:`spec_from_arguments`).
        backend: ``"fast"`` (this package's simulator) or ``"pennylane"`` (``default.qubit``,
            slow; needs ``pip install qdrl_torchrl[pennylane]``).
        method: fast backend's simulation method, ``"auto"`` (dense for ``Q <= 4``, else
            grouped), ``"dense"`` (``Q <= 5``) or ``"grouped"`` (see
            :mod:`qdrl_torchrl.models.simulator`).

    Shapes and dtypes: ``forward(obs)`` takes ``[..., n_features]`` (any number of leading batch
    dimensions, none included) and returns ``[..., n_actions]``.  The computation runs in the
    parameters' dtype (float32 by default): other input dtypes are cast to it.  The device is the
    input's, which must be the parameters' device (move the module with ``.to(device)``).

    Memory: the module keeps the state buffers of its last calls (``workspaces``, a
    :class:`~qdrl_torchrl.models.simulator.BufferPool`: at most about one forward and backward's
    worth at the largest batch used); they are freed with the module or by ``workspaces.clear()``.

    Example:
        >>> import torch
        >>> net = ReuploadingPQC(get_circuit("pqc1", n_layers=36, n_features=3, n_actions=3))
        >>> sum(p.numel() for p in net.parameters())
        444
        >>> net(torch.tensor([0.5, 0.5, 0.0])).shape
        torch.Size([3])
        >>> ReuploadingPQC(3, 36, "pqc1", n_features=3, n_actions=3).spec == net.spec
        True
    """

    def __init__(
        self,
        spec: CircuitSpec | int | None = None,
        n_layers: int | None = None,
        encoding: str = "pqc1",
        n_features: int | None = None,
        n_actions: int = 3,
        *,
        n_qubits: int | None = None,
        readout: str = "single",
        backend: str = "fast",
        method: str = "auto",
    ):
        super().__init__()
        if spec is None:
            spec = n_qubits
        elif n_qubits is not None:
            raise ValueError(f"n_qubits: expected None when the first argument is given; got {n_qubits!r}")
        if not isinstance(spec, CircuitSpec):
            if n_layers is None:
                raise ValueError("n_layers: expected an int >= 1 (or pass a CircuitSpec); got None")
            spec = spec_from_arguments(spec, n_layers, encoding, n_features, n_actions, readout)
        method = resolve_method(spec, backend, method)
        self.spec, self.backend, self.method = spec, backend, method

        shapes = self.shape(spec)
        self.theta = nn.Parameter(torch.empty(shapes["theta"]).uniform_(0.0, math.pi))
        if spec.trainable_input_scale:
            self.input_scale = nn.Parameter(torch.ones(shapes["input_scale"]))
        else:
            self.register_buffer("input_scale", torch.ones(shapes["input_scale"]), persistent=False)
        self.output_scale = nn.Parameter(torch.ones(shapes["output_scale"]))
        table = torch.tensor(spec.feature_table, dtype=torch.int64)  # (L, Q, n_enc)
        constant = spec.layer_constant_features()
        self._features = table[:1] if constant is not None else table  # (1 or L, Q, n_enc)
        # PQC-1's structure: one rotation per qubit reading feature q of Q == F: no gather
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
        self.workspaces = sim.BufferPool()
        self._cast = {}  # (dtype, device) -> fixed tensors in that dtype
        self._cache = None

    # ----------------------------------------------------------------------------------------
    @staticmethod
    def shape(spec: CircuitSpec | int, n_layers: int | None = None, encoding: str = "pqc1",
              n_actions: int = 3) -> dict:
        """Shapes of ``theta``, ``input_scale`` and ``output_scale`` of a spec (or of the keyword
        convenience's ``(n_qubits, n_layers, encoding, n_actions)``)."""
        if not isinstance(spec, CircuitSpec):
            spec = spec_from_arguments(spec, n_layers, encoding, None, n_actions)
        return spec.shapes()

    @staticmethod
    def n_parameters(spec: CircuitSpec | int, n_layers: int | None = None, encoding: str = "pqc1",
                     n_actions: int = 3) -> int:
        """Number of trainable scalars of a spec (or of the keyword convenience's arguments)."""
        if not isinstance(spec, CircuitSpec):
            spec = spec_from_arguments(spec, n_layers, encoding, None, n_actions)
        return spec.n_parameters()


    def extra_repr(self) -> str:
        s = self.spec
        return (f"circuit={s.name!r}, n_qubits={s.n_qubits}, n_layers={s.n_layers}, "
                f"n_features={s.n_features}, n_actions={s.n_actions}, backend={self.backend!r}, "
                f"method={self.method!r}")


    def _layer_theta(self) -> tuple[torch.Tensor | None, torch.Tensor]:
        """``(theta_0 or None, theta of layers 1..L)``."""
        if self.spec.initial_block:
            return self.theta[0], self.theta[1:]
        return None, self.theta

    def encoding_angles(self, x: torch.Tensor) -> torch.Tensor:
        """Encoding angles ``act(lambda s)``: ``(L, Q, n_enc, B)`` for observations ``x (B, F)``."""
        feats = x.t()[self._fixed()["features"]]  # (1 or L, Q, n_enc, B)
        x = self.input_scale.unsqueeze(-1) * feats
        return torch.atan(x) if self.spec.activation == "atan" else x

    def expectations(self, x: torch.Tensor) -> torch.Tensor:
        """Readout expectation values ``(B, n_actions)`` for observations ``x (B, n_features)``
        (already in the parameters' dtype and device)."""
        if self.method == "dense":
            return self._dense_probabilities(x) @ self._fixed()["readout"]
        return self._grouped_expectations(x)

    def _dense_features(self, x: torch.Tensor) -> torch.Tensor:
        """The feature each encoding rotation reads, ``(1 or L, n_enc, B, Q)`` (dense layout)."""
        if self._features_are_identity:
            return x.view(1, 1, *x.shape)
        return x[:, self._fixed()["features"]].permute(1, 3, 0, 2).contiguous()

    def _dense_probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Basis-state probabilities ``(B, 2^Q)`` of the final states (dense method)."""
        t = self._fixed()
        feats = self._dense_features(x)
        needs_grad = (self.theta.requires_grad, self.input_scale.requires_grad, feats.requires_grad)
        if torch.is_grad_enabled() and any(needs_grad):
            return sim.DenseChain.apply(self.theta, self.input_scale, feats, t, self._plan,
                                        self.spec.activation, self.workspaces)
        start, k = self._acting_matrices(t)
        phi = sim.dense.dense_angles(self.input_scale, feats, self.spec.activation)[0]
        phases = sim.dense.dense_phases(phi, t["phase_map"], t["phase_odd"])
        run = sim.dense.dense_tree if x.shape[0] <= 4 else sim.dense.dense_run
        psi = run(start, t["between"], k, phases)
        return psi.real.square() + psi.imag.square()

    def _acting_matrices(self, t: dict):
        """theta-dependent matrices of the dense method for gradient-free calls, cached.

        The cache is keyed on the *values* of ``theta`` (a stored copy is compared, a few
        microseconds), its dtype and device: optimiser steps, in-place edits (even through
        ``.data``, which bypasses version counters), hard target updates and functional parameter
        swaps (``TensorDict.to_module``, ``torch.func.functional_call``) can never leave it stale.
        Values inside a ``torch.func`` transform (``vmap``, which the simulator does not support)
        bypass it: a wrapped tensor left in the cache would break every later call.
        """
        theta = self.theta
        plan = self._plan
        if is_transformed(theta):
            return sim.dense.dense_fixed_matrices(theta, t["monomials"], t["left"], t["ent"], t["post"],
                                                  plan.variational_axes, plan.initial_block)
        key = (theta.dtype, theta.device, torch.is_inference_mode_enabled())
        cache = self._cache
        if cache is not None and cache[0] == key and torch.equal(cache[1], theta):
            return cache[2]
        mats = sim.dense.dense_fixed_matrices(theta, t["monomials"], t["left"], t["ent"], t["post"],
                                              plan.variational_axes, plan.initial_block)
        self._cache = (key, theta.detach().clone(), mats)
        return mats

    def _grouped_expectations(self, x: torch.Tensor) -> torch.Tensor:
        t = self._fixed()
        phi = self.encoding_angles(x)  # (L, Q, n_enc, B)
        axes = self.spec.encoding_axes
        if len(set(axes)) == 1:
            enc = sim.axes_quaternions(phi, axes[0], dim=2)  # (L, Q, B, 4)
        else:
            enc = torch.stack([sim.axes_quaternions(phi[:, q], a, dim=1) for q, a in enumerate(axes)], 1)
        enc = enc.permute(0, 2, 1, 3)  # (L, B, Q, 4)
        theta0, theta = self._layer_theta()
        var = self.spec.variational_axes
        gates = sim.quat_mul(sim.block_quaternions(theta, var).unsqueeze(1), enc)  # (L, B, Q, 4)
        init = None if theta0 is None else sim.block_quaternions(theta0, var)
        psi = sim.grouped_state(init, gates, t["entangler"], self._groups, self.workspaces)
        probs = psi.real.square() + psi.imag.square()
        return probs @ t["readout"]

    # ----------------------------------------------------------------------------------------
    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """Q-values ``[..., n_actions]`` of observations ``[..., n_features]``."""
        obs = torch.as_tensor(observation)
        n_features, n_actions = self.spec.n_features, self.spec.n_actions
        if obs.ndim == 0 or obs.shape[-1] != n_features:
            raise ValueError(f"observation: expected shape [..., {n_features}]; got {tuple(obs.shape)}")
        dtype, device = self.theta.dtype, self.theta.device
        if obs.device != device:
            raise ValueError(
                f"observation: expected device {device} (the module's; use .to(device)); got {obs.device}"
            )
        lead = obs.shape[:-1]
        x = obs.reshape(-1, n_features).to(dtype)
        if x.shape[0] == 0:
            return x.new_zeros(*lead, n_actions) * self.output_scale
        if self.backend == "pennylane":
            ev = pennylane_expectations(self, x)
        else:
            ev = self.expectations(x)
        return (ev * self.output_scale).reshape(*lead, n_actions)
