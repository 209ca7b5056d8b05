"""The data re-uploading PQC Q-functions PQC-1 and PQC-3 (Hohenfeld et al. 2024, Sec. III-IV)."""

from __future__ import annotations

import math

import torch
from torch import nn

from qdrl_torchrl.models import simulator as sim

__all__ = ["ReuploadingPQC", "ENCODINGS", "READOUTS", "BACKENDS"]

ENCODINGS = ("pqc1", "pqc3")
READOUTS = ("single", "pairs")
BACKENDS = ("fast", "pennylane")
METHODS = ("auto", "dense", "grouped")
DENSE_MAX_QUBITS = 4


def _check_int(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name}: expected an int >= {minimum}; got {value!r}")
    return value


class ReuploadingPQC(nn.Module):
    r"""Data re-uploading parameterized quantum circuit as a Q-function ``s -> Q(s, .)``.

    The circuit (SPEC.md section 2; paper eq. (6)-(9)) on ``Q`` qubits with ``L`` layers is

    .. math::

        U(s) = \prod_{l=1}^{L} \big[U_\text{ent}\, U_\text{par}(\theta_l)\, U_\text{in}(s; \lambda_l)\big]
               \, U_\text{ent}\, U_\text{par}(\theta_0), \qquad |\psi(s)\rangle = U(s)|0\ldots0\rangle,

    applied right to left (``U_par(theta_0)`` first):

    * ``U_par(theta_l)``: on every qubit ``q``, ``RX(theta[l,q,0])`` then ``RY(theta[l,q,1])`` then
      ``RZ(theta[l,q,2])`` (time order);
    * ``U_ent``: CZ on (0,1), (1,2), ..., (Q-2,Q-1) and, for Q > 2, (Q-1,0);
    * ``U_in`` of **PQC-1** (``encoding="pqc1"``, needs ``n_qubits == n_features``): on qubit ``q``
      ``RX(atan(lambda[l-1,q,0] * s[q]))``;
    * ``U_in`` of **PQC-3** (``encoding="pqc3"``): on qubit ``q``
      ``RX(atan(lambda[l-1,q,0] s[f0])) RY(atan(lambda[l-1,q,1] s[f1])) RX(atan(lambda[l-1,q,2] s[f2]))``
      (time order) with ``f_k = (3q + k) mod n_features``;
    * output, ``readout="single"``: ``Q(s, a_j) = <Z_j> w_j`` for ``j < n_actions``;
      ``readout="pairs"`` (the CartPole baseline): ``Q(s, a_j) = <Z_{2j} Z_{2j+1}> w_j``.

    Observations are raw (not normalised); ``atan`` maps them into ``(-pi/2, pi/2)``.  Qubit 0 is
    the most significant bit of a basis index (PennyLane's convention).

    Trainable parameters (exactly three; names matter for the optimiser's groups):

    ============== ======================== ==================
    name           shape                    initialisation
    ============== ======================== ==================
    ``theta``      ``(L+1, Q, 3)``          ``U(0, pi)``
    ``input_scale`` ``(L, Q, n_enc)``       ``1`` (``n_enc`` = 1 for PQC-1, 3 for PQC-3)
    ``output_scale`` ``(n_actions,)``       ``1``
    ============== ======================== ==================

    so ``|params| = 3Q(L+1) + Q n_enc L + n_actions``.

    Args:
        n_qubits: ``Q``.
        n_layers: ``L >= 1`` re-uploading layers.
        encoding: ``"pqc1"`` or ``"pqc3"``.
        n_features: length of an observation.
        n_actions: number of Q-values (``<= n_qubits``; ``<= n_qubits // 2`` for ``"pairs"``).
        readout: ``"single"`` or ``"pairs"``.
        backend: ``"fast"`` (this package's simulator) or ``"pennylane"`` (``default.qubit``,
            slow; needs ``pip install qdrl_torchrl[pennylane]``).
        method: fast backend's simulation method, ``"auto"`` (dense for ``Q <= 4``, else
            grouped), ``"dense"`` or ``"grouped"`` (see :mod:`qdrl_torchrl.models.simulator`).

    Shapes and dtypes: ``forward(obs)`` takes ``[..., n_features]`` (any number of leading batch
    dimensions, none included) and returns ``[..., n_actions]``.  The computation runs in the
    parameters' dtype (float32 by default): other input dtypes (float64, integers) are cast to it,
    so float32 parameters give float32 Q-values.  The device is the input's, which must be the
    parameters' device (move the module with ``.to(device)``).

    Example:
        >>> import torch
        >>> net = ReuploadingPQC(3, 36, "pqc1", n_features=3, n_actions=3)
        >>> sum(p.numel() for p in net.parameters())
        444
        >>> net(torch.tensor([0.5, 0.5, 0.0])).shape
        torch.Size([3])
    """

    def __init__(
        self,
        n_qubits: int,
        n_layers: int,
        encoding: str = "pqc1",
        n_features: int | None = None,
        n_actions: int = 3,
        *,
        readout: str = "single",
        backend: str = "fast",
        method: str = "auto",
    ):
        super().__init__()
        if encoding not in ENCODINGS:
            raise ValueError(f"encoding: expected one of {ENCODINGS}; got {encoding!r}")
        n_qubits = _check_int("n_qubits", n_qubits, 1)
        n_layers = _check_int("n_layers", n_layers, 1)
        if n_features is None:
            n_features = n_qubits
        n_features = _check_int("n_features", n_features, 1)
        n_actions = _check_int("n_actions", n_actions, 1)
        if encoding == "pqc1" and n_qubits != n_features:
            raise ValueError(
                f"n_qubits: expected n_qubits == n_features ({n_features}) for PQC-1; got {n_qubits}"
            )
        if readout not in READOUTS:
            raise ValueError(f"readout: expected one of {READOUTS}; got {readout!r}")
        max_actions = n_qubits if readout == "single" else n_qubits // 2
        if n_actions > max_actions:
            raise ValueError(
                f"n_actions: expected <= {max_actions} for {n_qubits} qubits and readout "
                f"{readout!r}; got {n_actions}"
            )
        if backend not in BACKENDS:
            raise ValueError(f"backend: expected one of {BACKENDS}; got {backend!r}")
        if method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}; got {method!r}")
        if method == "auto":
            method = "dense" if n_qubits <= DENSE_MAX_QUBITS else "grouped"
        if method == "dense" and n_qubits > 5:
            raise ValueError("method: expected 'grouped' for more than 5 qubits; got 'dense'")
        if backend == "pennylane":
            from qdrl_torchrl.models.pennylane_backend import require_pennylane

            require_pennylane()

        self.n_qubits, self.n_layers, self.encoding = n_qubits, n_layers, encoding
        self.n_features, self.n_actions, self.readout = n_features, n_actions, readout
        self.backend, self.method = backend, method
        self.n_enc = 1 if encoding == "pqc1" else 3

        shapes = self.shape(n_qubits, n_layers, encoding, n_actions)
        self.theta = nn.Parameter(torch.empty(shapes["theta"]).uniform_(0.0, math.pi))
        self.input_scale = nn.Parameter(torch.ones(shapes["input_scale"]))
        self.output_scale = nn.Parameter(torch.ones(shapes["output_scale"]))

        f = torch.tensor(
            [[(3 * q + k) % n_features for k in range(3)] for q in range(n_qubits)]
        )
        self.register_buffer("feature_index", f, persistent=False)
        zmat = sim.z_readout_matrix(n_qubits, readout, n_actions)
        self.register_buffer("readout_matrix", zmat.float(), persistent=False)
        if method == "dense":
            plan = sim.DensePlan(n_qubits, n_layers, "rx" if encoding == "pqc1" else "su2")
            for name, t in plan.named_tensors().items():
                self.register_buffer("_dense_" + name, t.float(), persistent=False)
        else:
            self._groups = sim.qubit_groups(n_qubits)
            self.register_buffer("cz_signs", sim.cz_ring_signs(n_qubits).float(), persistent=False)
        self._cache = None

    # ----------------------------------------------------------------------------------------
    @staticmethod
    def shape(n_qubits: int, n_layers: int, encoding: str = "pqc1", n_actions: int = 3) -> dict:
        """Shapes of the trainable parameters: ``{"theta": (L+1, Q, 3), "input_scale": (L, Q,
        n_enc), "output_scale": (n_actions,)}``."""
        if encoding not in ENCODINGS:
            raise ValueError(f"encoding: expected one of {ENCODINGS}; got {encoding!r}")
        n_enc = 1 if encoding == "pqc1" else 3
        return {
            "theta": (n_layers + 1, n_qubits, 3),
            "input_scale": (n_layers, n_qubits, n_enc),
            "output_scale": (n_actions,),
        }

    @staticmethod
    def n_parameters(n_qubits: int, n_layers: int, encoding: str = "pqc1", n_actions: int = 3) -> int:
        """``3Q(L+1) + Q n_enc L + n_actions``."""
        shapes = ReuploadingPQC.shape(n_qubits, n_layers, encoding, n_actions)
        return sum(math.prod(s) for s in shapes.values())

    def extra_repr(self) -> str:
        return (
            f"n_qubits={self.n_qubits}, n_layers={self.n_layers}, encoding={self.encoding!r}, "
            f"n_features={self.n_features}, n_actions={self.n_actions}, readout={self.readout!r}, "
            f"backend={self.backend!r}, method={self.method!r}"
        )

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_cache"] = None  # never copy/pickle derived matrices
        return state

    # ----------------------------------------------------------------------------------------
    def _dense(self, name: str) -> torch.Tensor:
        t = getattr(self, "_dense_" + name)
        return torch.view_as_complex(t) if name in sim.DensePlan.COMPLEX else t

    def _dense_fixed(self) -> tuple[torch.Tensor, ...]:
        """The plan's matrices in the order :func:`~simulator.dense_fixed_matrices` takes them."""
        return tuple(self._dense(n) for n in ("upar_monomials", "hadamard", "hadamard_cz", "cz"))

    def encoding_angles(self, x: torch.Tensor) -> torch.Tensor:
        """Encoding angles ``atan(lambda s)``: ``(L, Q, n_enc, B)`` for observations ``x (B, F)``."""
        xt = x.t()  # (F, B)
        if self.encoding == "pqc1":
            feats = xt.unsqueeze(1)  # (Q, 1, B)
        else:
            feats = xt[self.feature_index]  # (Q, 3, B)
        return torch.atan(self.input_scale.unsqueeze(-1) * feats.unsqueeze(0))

    def param_quaternions(self) -> torch.Tensor:
        """``U_par(theta_l)`` of every qubit as quaternions, ``(L+1, Q, 4)``."""
        return sim.param_quaternions(self.theta)

    def encoding_quaternions(self, phi: torch.Tensor, dim: int) -> torch.Tensor:
        """Per-qubit encoding unitaries from angles ``(L, Q, n_enc, B)`` as quaternions stacked
        on ``dim``."""
        if self.encoding == "pqc1":
            return sim.quat_rx(phi[:, :, 0], dim)
        a, b, c = phi.unbind(2)
        return sim.quat_mul(sim.quat_rx(c, dim), sim.quat_mul(sim.quat_ry(b, dim), sim.quat_rx(a, dim), dim), dim)

    def expectations(self, x: torch.Tensor) -> torch.Tensor:
        """Readout expectation values ``(B, n_actions)`` for observations ``x (B, n_features)``
        (already in the parameters' dtype and device)."""
        if self.method == "dense":
            return self._dense_probabilities(x) @ self.readout_matrix
        return self._grouped_expectations(self.encoding_angles(x))

    def _dense_features(self, x: torch.Tensor) -> torch.Tensor:
        """The feature each encoding rotation reads, ``(n_enc, B, Q)`` (dense method's layout)."""
        if self.encoding == "pqc1":
            return x.unsqueeze(0)
        return x[:, self.feature_index].permute(2, 0, 1).contiguous()

    def _dense_probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Basis-state probabilities ``(B, 2^Q)`` of the final states (dense method)."""
        t = self._dense
        feats = self._dense_features(x)
        needs_grad = (self.theta.requires_grad, self.input_scale.requires_grad, feats.requires_grad)
        if torch.is_grad_enabled() and any(needs_grad):
            fixed = self._dense_fixed()[:3]
            maps = (t("cz"), t("phase_map"), t("phase_odd"), t("phase_grad_map"))
            return sim.DenseChain.apply(
                self.theta, self.input_scale, feats, t("between"), *fixed, t("theta_forms"), *maps
            )
        start, k = self._acting_matrices()
        phi = sim.dense_angles(self.input_scale, feats)[0]
        phases = sim.dense_phases(phi, t("phase_map"), t("phase_odd"))
        run = sim.dense_tree if x.shape[0] <= 4 else sim.dense_run
        psi = run(start, t("between"), k, phases)
        return psi.real.square() + psi.imag.square()

    def _acting_matrices(self):
        """theta-dependent matrices of the dense method for gradient-free calls, cached.

        The cache is keyed on the *values* of ``theta`` (a stored copy is compared, a few
        microseconds), its dtype and device: optimiser steps, in-place edits (even through
        ``.data``, which bypasses version counters), hard target updates and functional parameter
        swaps (``TensorDict.to_module``, ``torch.func.functional_call``) can never leave it stale.
        """
        theta = self.theta
        key = (theta.dtype, theta.device, torch.is_inference_mode_enabled())
        cache = self._cache
        if cache is not None and cache[0] == key and torch.equal(cache[1], theta):
            return cache[2]
        mats = sim.dense_fixed_matrices(theta, *self._dense_fixed())
        self._cache = (key, theta.detach().clone(), mats)
        return mats

    def _grouped_expectations(self, phi: torch.Tensor) -> torch.Tensor:
        enc = self.encoding_quaternions(phi, -1)  # (L, Q, B, 4)
        enc = enc.permute(0, 2, 1, 3)  # (L, B, Q, 4)
        upar = self.param_quaternions()  # (L+1, Q, 4)
        gates = sim.quat_mul(upar[1:].unsqueeze(1), enc)  # (L, B, Q, 4)
        psi = sim.grouped_state(upar[0], gates, self.cz_signs, self._groups)
        probs = psi.real.square() + psi.imag.square()
        return probs @ self.readout_matrix

    # ----------------------------------------------------------------------------------------
    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        """Q-values ``[..., n_actions]`` of observations ``[..., n_features]``."""
        obs = torch.as_tensor(observation)
        if obs.ndim == 0 or obs.shape[-1] != self.n_features:
            raise ValueError(
                f"observation: expected shape [..., {self.n_features}]; got {tuple(obs.shape)}"
            )
        dtype, device = self.theta.dtype, self.theta.device
        if obs.device != device:
            raise ValueError(
                f"observation: expected device {device} (the module's; use .to(device)); got {obs.device}"
            )
        lead = obs.shape[:-1]
        x = obs.reshape(-1, self.n_features).to(dtype)
        if x.shape[0] == 0:
            return x.new_zeros(*lead, self.n_actions) * self.output_scale
        if self.backend == "pennylane":
            from qdrl_torchrl.models.pennylane_backend import pennylane_expectations

            ev = pennylane_expectations(self, x)
        else:
            ev = self.expectations(x)
        return (ev * self.output_scale).reshape(*lead, self.n_actions)
