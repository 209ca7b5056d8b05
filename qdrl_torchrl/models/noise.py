"""Gate noise: a PQC with a depolarizing channel after every gate, simulated exactly by density
matrix.

**The noise model.**  After every gate, the single-qubit depolarizing channel of probability
``p`` acts on each qubit the gate touched (PennyLane's ``qml.DepolarizingChannel``):

.. math::

    \\mathcal D_p(\\rho) = (1 - p)\\,\\rho + \\tfrac p3 (X\\rho X + Y\\rho Y + Z\\rho Z)
                      = \\lambda \\rho + (1 - \\lambda)\\, \\operatorname{Tr}_q(\\rho) \\otimes I/2,
    \\qquad \\lambda = 1 - 4p/3,

after every rotation (encoding and variational) on its qubit, and after every entangler gate
(CZ, CNOT, SWAP) on both of its qubits.

**Why a density matrix.**  It is exact: the readout expectations (and their autograd gradients)
are the noisy circuit's, with no sampling error of their own, so finite shots
(:mod:`~qdrl_torchrl.models.shots`) stay the only sampling noise and the two effects can be told
apart; averaged Pauli trajectories would add a second sampling noise (and need many trajectories
per input for small ``p``).  It is also cheap at the sizes it is for: at 6 qubits a density
matrix is 4,096 numbers, as many as one 12-qubit state.  Two exact identities keep it short:
``D`` commutes with every single-qubit unitary on its qubit (and on other qubits), so a qubit's
block of ``m`` rotations with a channel after each is the block's SU(2) element followed by one
channel of ``lambda^m`` (``D_p`` composes as ``lambda`` multiplies); the entangler's gates do not
commute with it and are applied one by one, each a signed permutation of both indices of
``rho``.

Example:
    >>> net = NoisyPQC(get_circuit("pqc3", n_layers=24, n_features=3, n_actions=3), noise=1e-3)
    >>> net(torch.rand(64, 3)).shape
    torch.Size([64, 3])
"""

from __future__ import annotations

import torch

from qdrl_torchrl.models.circuits import CircuitSpec
from qdrl_torchrl.models.pqc import ReuploadingPQC
from qdrl_torchrl.models.shots import ReadoutSampler, check_shots, encoding_angles
from qdrl_torchrl.models.simulator.common import entangler_permutation, kron_batched, quat_to_su2, readout_matrix
from qdrl_torchrl.models.statevector import (
    block_quaternions_per_qubit,
    complex_dtype,
    layer_angles,
    layer_axes,
    layer_groups,
)

__all__ = ["NOISE_MAX_QUBITS", "SUPEROPERATOR_MAX_QUBITS", "NoisyPQC", "check_noise", "depolarize", "noisy_probabilities", "unitary_on_qubit"]

NOISE_MAX_QUBITS = 6


def check_noise(p) -> float:
    """A depolarizing probability in ``[0, 1]``."""
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0 <= p <= 1:
        raise ValueError(f"noise: expected a depolarizing probability in [0, 1]; got {p!r}")
    return float(p)


def _split(rho: torch.Tensor, qubit: int, n: int) -> torch.Tensor:
    """``rho (B, d, d)`` as ``(B, a, 2, r, a, 2, r)`` around ``qubit``."""
    a, r = 2**qubit, 2 ** (n - qubit - 1)
    return rho.reshape(rho.shape[0], a, 2, r, a, 2, r)


def unitary_on_qubit(rho: torch.Tensor, u: torch.Tensor, qubit: int, n: int) -> torch.Tensor:
    """``U rho U^dagger`` with ``u (B, 2, 2)`` on ``qubit`` of density matrices ``(B, d, d)``."""
    out = torch.einsum("zab,zibjkcl,zdc->ziajkdl", u, _split(rho, qubit, n), u.conj())
    return out.reshape(rho.shape)


def depolarize(rho: torch.Tensor, lam: float, qubit: int, n: int) -> torch.Tensor:
    """``lambda rho + (1 - lambda) Tr_q(rho) (x) I / 2`` (``D_p`` with ``lambda = 1 - 4p/3``)."""
    if lam == 1:
        return rho
    s = _split(rho, qubit, n)
    tr = s[:, :, 0, :, :, 0, :] + s[:, :, 1, :, :, 1, :]  # (B, a, r, a, r)
    eye = torch.eye(2, dtype=rho.dtype, device=rho.device).view(1, 1, 2, 1, 1, 2, 1)
    out = lam * s + (0.5 * (1 - lam)) * tr.unsqueeze(2).unsqueeze(5) * eye
    return out.reshape(rho.shape)


class _NoisyEntangler:
    """The entangler's gates one by one, each a signed permutation ``rho -> S P rho P^T S``."""

    def __init__(self, spec: CircuitSpec):
        self.gates = [(g, entangler_permutation([g], spec.n_qubits)) for g in spec.entangler]
        self._cast = {}

    def __call__(self, rho: torch.Tensor, lam: float, n: int) -> torch.Tensor:
        for gate, (perm, sign) in self.gates:
            key = (gate, rho.dtype, rho.device)
            if key not in self._cast:
                self._cast[key] = (perm.to(rho.device), sign.to(device=rho.device, dtype=rho.dtype))
            perm, sign = self._cast[key]
            rho = rho[:, perm][:, :, perm] * (sign[:, None] * sign[None, :])
            for q in gate[1:]:
                rho = depolarize(rho, lam, q, n)
        return rho


def _layer_channels(spec: CircuitSpec, lam: float) -> list[torch.Tensor]:
    """Per layer, the fixed (sample-independent) part of its channel as a real ``(d^2, d^2)``
    superoperator on row-major ``vec(rho)``: every qubit's block channel ``D^{lambda^m}``, then the
    entangler gates each followed by ``D`` on its qubits.  Built once by applying the channel to
    the ``d^2`` basis matrices."""
    n, d = spec.n_qubits, 2**spec.n_qubits
    ent = _NoisyEntangler(spec)
    out = {}
    for axes in layer_axes(spec):
        if axes in out:
            continue
        basis = torch.eye(d * d, dtype=torch.complex128).reshape(d * d, d, d)
        rho = basis
        for q in range(n):
            rho = depolarize(rho, lam ** len(axes[q]), q, n)
        rho = ent(rho, lam, n)
        out[axes] = rho.reshape(d * d, d * d).t().real.contiguous()  # column j: the image of basis j
    return [out[axes] for axes in layer_axes(spec)]


SUPEROPERATOR_MAX_QUBITS = 4  # up to here a layer's fixed channel is one (d^2 x d^2) matrix


def noisy_probabilities(spec: CircuitSpec, theta: torch.Tensor, phi: torch.Tensor, p: float,
                        channels: list[torch.Tensor] | None = None) -> torch.Tensor:
    """Basis-state probabilities ``(B, 2^Q)`` of the circuit with ``D_p`` after every gate.

    Args:
        theta: ``(L + initial_block, Q, n_var)``; phi: ``(B, L, Q, n_enc)`` encoding angles.
        p: the depolarizing probability.
        channels: the layers' fixed channels (:func:`_layer_channels`, cast to ``theta``'s
            dtype); given, a layer is ``rho <- N_t vec(U rho U^dagger)`` with ``U`` the
            Kronecker product of the layer's blocks (a few operations per layer, up to
            :data:`SUPEROPERATOR_MAX_QUBITS` qubits); else gate by gate.

    Differentiable (plain torch operations) in ``theta`` and ``phi``.
    """
    n, d, b = spec.n_qubits, 2**spec.n_qubits, phi.shape[0]
    lam = 1 - 4 * p / 3
    rho = torch.zeros(b, d, d, dtype=complex_dtype(theta.dtype), device=theta.device)
    rho[:, 0, 0] = 1
    angles = layer_angles(spec, theta.expand(b, *theta.shape), phi)
    axes_list = layer_axes(spec)
    if channels is not None:
        # every layer's Kronecker product of its blocks at once (a group of layers shares axes)
        layer_u = []
        for g in layer_groups(spec):
            su2 = quat_to_su2(block_quaternions_per_qubit(torch.stack([angles[t] for t in g]), axes_list[g[0]]))
            layer_u += list(kron_batched(list(su2.unbind(2))).unbind(0))  # G x (B, d, d)
        for u, channel in zip(layer_u, channels):
            rho = u @ rho @ u.mH
            rho = (rho.reshape(b, d * d) @ channel.t().to(rho.dtype)).reshape(b, d, d)
        return torch.diagonal(rho, dim1=-2, dim2=-1).real
    ent = _NoisyEntangler(spec)
    for a, axes in zip(angles, axes_list):
        su2 = quat_to_su2(block_quaternions_per_qubit(a, axes))  # (B, Q, 2, 2)
        for q in range(n):  # the block, then its m channels as one (they commute with it)
            rho = depolarize(unitary_on_qubit(rho, su2[:, q], q, n), lam ** len(axes[q]), q, n)
        rho = ent(rho, lam, n)
    return torch.diagonal(rho, dim1=-2, dim2=-1).real


class NoisyPQC(ReuploadingPQC):
    """A :class:`ReuploadingPQC` with depolarizing noise ``p`` after every gate (see the module
    docstring), up to :data:`NOISE_MAX_QUBITS` qubits; exact expectation values, or ``N``-shot
    estimates with ``shots``.  Gradients: autograd through the density matrix (``"exact"``).

    Same parameters, state dict, shapes and optimiser groups as ``ReuploadingPQC(spec)``;
    ``noise=0`` gives the noise-free circuit (to float precision, by density matrix).

    Example:
        >>> net = NoisyPQC(get_circuit("pqc1", n_layers=36, n_features=3, n_actions=3), noise=1e-4)
    """

    def __init__(self, spec: CircuitSpec, *, noise: float, shots: int | None = None,
                 generator: torch.Generator | None = None):
        if spec.n_qubits > NOISE_MAX_QUBITS:
            raise ValueError(f"noise: expected a circuit of at most {NOISE_MAX_QUBITS} qubits (density "
                             f"matrix); got {spec.n_qubits}")
        super().__init__(spec)
        self.noise, self.shots, self.generator = check_noise(noise), check_shots(shots), generator
        self.gradient = "exact"
        self.sampler = ReadoutSampler(spec)
        self._readout = readout_matrix(spec.readout, spec.n_qubits)
        small = spec.n_qubits <= SUPEROPERATOR_MAX_QUBITS
        self._channels = _layer_channels(spec, 1 - 4 * self.noise / 3) if small else None
        self._channels_cast = {}

    def extra_repr(self) -> str:
        return f"{super().extra_repr()}, noise={self.noise}, shots={self.shots}"

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Noisy basis-state probabilities ``(B, 2^Q)`` of observations ``x (B, F)``."""
        phi = encoding_angles(self.spec, self.input_scale, x)
        channels = None
        if self._channels is not None:
            key = (self.theta.dtype, self.theta.device)
            if key not in self._channels_cast:
                self._channels_cast[key] = [c.to(device=key[1], dtype=key[0]) for c in self._channels]
            channels = self._channels_cast[key]
        return noisy_probabilities(self.spec, self.theta, phi, self.noise, channels)

    def expectations(self, x: torch.Tensor) -> torch.Tensor:
        probs = self.probabilities(x)
        exact = probs @ self._readout.to(device=probs.device, dtype=probs.dtype)
        if self.shots is None:
            return exact
        marginal = probs.detach() @ self.sampler.cast(probs.dtype, probs.device)["marginal"]
        values = self.sampler.estimate(marginal, self.shots, self.generator)
        return values + (exact - exact.detach())  # the estimates, with the exact gradient
