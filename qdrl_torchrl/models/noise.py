r"""Gate noise: a PQC with a depolarizing channel after every gate, simulated exactly in the
Pauli basis (the density matrix's coordinates ``r_P = Tr(P rho)``).

**The noise model.**  After every gate, the single-qubit depolarizing channel of probability
``p`` acts on each qubit the gate touched (PennyLane's ``qml.DepolarizingChannel``):

.. math::

    \mathcal D_p(\rho) = (1 - p)\,\rho + \tfrac p3 (X\rho X + Y\rho Y + Z\rho Z)
                      = \lambda \rho + (1 - \lambda)\, \operatorname{Tr}_q(\rho) \otimes I/2,
    \qquad \lambda = 1 - 4p/3,

after every rotation (encoding and variational) on its qubit, and after every entangler gate
(CZ, CNOT, SWAP) on both of its qubits.

**Why exact, and why the Pauli basis.**  Exact: the readout expectations (and their autograd
gradients) are the noisy circuit's, with no sampling error of their own, so finite shots
(:mod:`~qdrl_torchrl.models.shots`) stay the only sampling noise and the two effects can be told
apart; averaged Pauli trajectories would add a second sampling noise (and need many trajectories
per input for small ``p``).  The state is the density matrix written in the Pauli basis, the
real vector ``r`` of its ``4^Q`` coordinates ``r_P = Tr(P rho)`` (``P`` a Pauli string; at 6
qubits 4,096 numbers, as many as one 12-qubit state).  In that basis every operation of these
circuits is small and real:

=========================== ==================================================================
operation                   on ``r``
=========================== ==================================================================
rotation block on qubit q   the ``SO(3)`` rotation of the block's ``SU(2)`` element on q's
                            ``X, Y, Z`` components (``I`` unchanged)
``D_p`` on qubit q          q's ``X, Y, Z`` components times ``lambda``
CZ, CNOT, SWAP              a signed permutation of the Pauli strings (they are Clifford gates)
readout ``prod_{q in R} Z`` the coordinate of that string: no sum at all
=========================== ==================================================================

``D`` commutes with every unitary on its qubit, so a block of ``m`` rotations with a channel
after each is the block's rotation followed by one factor ``lambda^m``; a layer's fixed part
(those factors, then the entangler's gates each followed by ``D`` on its two qubits) composes to
one scaled signed permutation (one real product up to :data:`MATRIX_MAX_QUBITS` qubits, a
gather above).  A layer is then ``Q`` small rotations and that map, all real, where the density
matrix itself needs complex ``2^Q x 2^Q`` products on both sides; and a batch of circuits with
parameters of their own (the members of a lockstep group, :class:`StackedNoisyPQC`) is one batch
of samples.

Example:
    >>> net = NoisyPQC(get_circuit("pqc3", n_layers=24, n_features=3, n_actions=3), noise=1e-3)
    >>> net(torch.rand(64, 3)).shape
    torch.Size([64, 3])
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
import torch

from qdrl_torchrl.models.circuits import CircuitSpec
from qdrl_torchrl.models.pqc import ReuploadingPQC
from qdrl_torchrl.models.shots import ReadoutSampler, check_shots, encoding_angles
from qdrl_torchrl.models.stacked import StackedReuploadingPQC
from qdrl_torchrl.models.statevector import block_quaternions_per_qubit, layer_angles, layer_axes, layer_groups

__all__ = ["NOISE_MAX_QUBITS", "NoisyPQC", "PauliPlan", "StackedNoisyPQC", "check_noise", "check_noise_qubits", "noisy_pauli_vector",
           "quat_to_so3"]

NOISE_MAX_QUBITS = 6
MATRIX_MAX_QUBITS = 4  # up to here a layer's fixed map is one (4^Q x 4^Q) product, above a gather


def check_noise(p) -> float:
    """A depolarizing probability in ``[0, 1]``."""
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0 <= p <= 1:
        raise ValueError(f"noise: expected null/None (noise-free) or a depolarizing probability in [0, 1]; got {p!r}")
    return float(p)


def check_noise_qubits(n_qubits: int) -> int:
    """The one rule of a noisy circuit's size: at most :data:`NOISE_MAX_QUBITS` qubits (``plan``
    applies it to a config, before any run dir; ``NoisyPQC`` and ``StackedNoisyPQC`` to a spec)."""
    if n_qubits > NOISE_MAX_QUBITS:
        raise ValueError(f"noise: expected a circuit of at most {NOISE_MAX_QUBITS} qubits (a noisy state has 4^Q "
                         f"coordinates); got {n_qubits} qubits")
    return n_qubits


# the Pauli matrices I, X, Y, Z (index 0-3 of a Pauli string's letter)
_PAULI = np.array([[[1, 0], [0, 1]], [[0, 1], [1, 0]], [[0, -1j], [1j, 0]], [[1, 0], [0, -1]]])
_GATES = {
    "cz": np.diag([1, 1, 1, -1]).astype(complex),
    "cnot": np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]], dtype=complex),  # control first
    "swap": np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=complex),
}


def _two_qubit_action(gate: str) -> dict[tuple[int, int], tuple[tuple[int, int], int]]:
    """``G^dagger (P_a (x) P_b) G = s (P'_a (x) P'_b)`` for the 16 pairs: ``(a, b) -> ((a', b'), s)``
    (a Clifford gate maps Pauli strings to signed Pauli strings), so that ``G rho G^dagger`` has
    ``r'_{P} = s r_{P'}``."""
    g = _GATES[gate]
    pairs = {(a, b): np.kron(_PAULI[a], _PAULI[b]) for a in range(4) for b in range(4)}
    out = {}
    for key, p in pairs.items():
        m = g.conj().T @ p @ g
        for image, q in pairs.items():
            s = np.trace(q @ m).real / 4
            if abs(abs(s) - 1) < 1e-12:
                out[key] = (image, int(round(s)))
                break
    return out


class PauliPlan:
    """A spec's fixed data in the Pauli basis, for depolarizing probability ``p``: per layer its
    fixed map ``r <- weight * r[index]`` (the blocks' ``lambda^m``, then the entangler's gates
    each with ``D`` on its qubits), the initial state and the readout strings.  Flat Pauli
    index ``sum_q P_q 4^(Q-1-q)`` (qubit 0 the most significant)."""

    def __init__(self, spec: CircuitSpec, p: float):
        n = spec.n_qubits
        lam = 1 - 4 * check_noise(p) / 3
        letters = np.array(list(itertools.product(range(4), repeat=n)), dtype=np.int64).reshape(4**n, n)
        flat = lambda lt: (lt * 4 ** np.arange(n - 1, -1, -1)).sum(-1)  # noqa: E731
        moves = [(g, a, b, _two_qubit_action(g)) for g, a, b in spec.entangler]

        def fixed_map(axes: tuple[str, ...]):
            index, weight = np.arange(4**n), np.ones(4**n)
            stages = [("depolarize", q, lam ** len(axes[q])) for q in range(n)]
            for g, a, b, action in moves:
                stages += [("gate", (a, b), action), ("depolarize", a, lam), ("depolarize", b, lam)]
            for kind, where, what in stages:
                if kind == "depolarize":  # r'[i] = f r[i] where string i has X, Y or Z on qubit q
                    weight = weight * np.where(letters[:, where] != 0, what, 1.0)
                    continue
                a, b = where  # r'[i] = s_i r[pi_i]; composed: index <- index[pi], weight <- s * weight[pi]
                image = letters.copy()
                sign = np.ones(4**n)
                for i, row in enumerate(letters):
                    (pa, pb), s = what[(row[a], row[b])]
                    image[i, a], image[i, b], sign[i] = pa, pb, s
                pi = flat(image)
                index, weight = index[pi], sign * weight[pi]
            return torch.from_numpy(index), torch.from_numpy(weight)

        self.spec, self.p, self.n_qubits = spec, float(p), n
        self.layers = [fixed_map(axes) for axes in layer_axes(spec)]
        start = np.zeros(4**n)
        start[flat(np.array([[0 if q == 0 else 3 for q in bits] for bits in itertools.product(range(2), repeat=n)]))] = 1
        self.start = torch.from_numpy(start)  # |0..0><0..0|: r_P = 1 for P in {I, Z}^Q
        self.readout = torch.tensor([int(flat(np.array([3 if q in r else 0 for q in range(n)]))) for r in spec.readout])
        self._cast = {}

    def z_string(self, qubits: Sequence[int]) -> int:
        """The flat index of ``prod_{q in qubits} Z_q``."""
        return sum(3 * 4 ** (self.n_qubits - 1 - q) for q in qubits)

    def cast(self, dtype, device) -> dict:
        """The plan in ``dtype`` and on ``device``: a layer's fixed map as the matrix ``M`` of
        ``r <- M r`` up to :data:`MATRIX_MAX_QUBITS` qubits (one product), else ``(index,
        weight)`` (a gather)."""
        key = (dtype, device)
        if key not in self._cast:
            layers = []
            for index, weight in self.layers:
                if self.n_qubits <= MATRIX_MAX_QUBITS:
                    m = torch.zeros(4**self.n_qubits, 4**self.n_qubits, dtype=torch.float64)
                    m[torch.arange(4**self.n_qubits), index] = weight
                    layers.append(m.to(device=device, dtype=dtype))
                else:
                    layers.append((index.to(device), weight.to(device=device, dtype=dtype)))
            self._cast[key] = {"layers": layers, "start": self.start.to(device=device, dtype=dtype),
                               "readout": self.readout.to(device)}
        return self._cast[key]


def quat_to_so3(q: torch.Tensor) -> torch.Tensor:
    """The rotation ``R (..., 3, 3)`` of unit quaternions ``q (..., 4)`` (the ``SU(2)`` element
    ``w I - i(x X + y Y + z Z)``) on Bloch vectors: ``U sigma_j U^dagger = sum_i R_ij sigma_i``."""
    w, x, y, z = q.unbind(-1)
    rows = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )
    return torch.stack([torch.stack(r, -1) for r in rows], -2)


def _on_pauli_letters(rot: torch.Tensor) -> torch.Tensor:
    """``R (..., 3, 3)`` as the ``(..., 4, 4)`` map of a qubit's letter ``(I, X, Y, Z)``."""
    out = torch.nn.functional.pad(rot, (1, 0, 1, 0))
    corner = torch.zeros(4, 4, dtype=rot.dtype, device=rot.device)
    corner[0, 0] = 1
    return out + corner


def noisy_pauli_vector(plan: PauliPlan, theta: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    """The final states' Pauli coordinates ``r (B, 4^Q)`` of the circuit with ``D_p`` after every
    gate.

    Args:
        plan: the spec's :class:`PauliPlan` (its ``p``).
        theta: ``(L + initial_block, Q, n_var)``, or ``(B, L + initial_block, Q, n_var)`` (a
            circuit of its own per sample: the members of a lockstep group).
        phi: ``(B, L, Q, n_enc)`` encoding angles (after the activation).

    Differentiable (plain real torch operations) in ``theta`` and ``phi``.
    """
    spec, n, b = plan.spec, plan.n_qubits, phi.shape[0]
    fixed = plan.cast(theta.dtype, theta.device)
    angles = layer_angles(spec, theta if theta.ndim == 4 else theta.expand(b, *theta.shape), phi)
    axes_list = layer_axes(spec)
    rotations = []
    for g in layer_groups(spec):  # every layer of a group (same axes) at once
        quats = block_quaternions_per_qubit(torch.stack([angles[t] for t in g]), axes_list[g[0]])
        rot = _on_pauli_letters(quat_to_so3(quats))  # (G, B, Q, 4, 4)
        rotations += list(rot.permute(0, 2, 3, 4, 1).unbind(0))  # G x (Q, 4, 4, B): the batch last
    # strings first, the batch last and contiguous: a letter's rotation is then a broadcast
    # product and a sum (one vectorised pass over the batch), not B tiny matrix products
    r = fixed["start"].unsqueeze(1).expand(4**n, b)
    for rot, fixed_map in zip(rotations, fixed["layers"]):
        for q in range(n):
            a, c = 4**q, 4 ** (n - q - 1)
            r = (rot[q].reshape(1, 4, 4, 1, b) * r.reshape(a, 1, 4, c, b)).sum(2).reshape(4**n, b)
        r = fixed_map @ r if isinstance(fixed_map, torch.Tensor) else r[fixed_map[0]] * fixed_map[1].unsqueeze(1)
    return r.t()


class NoisyPQC(ReuploadingPQC):
    """A :class:`ReuploadingPQC` with depolarizing noise ``p`` after every gate (see the module
    docstring), up to :data:`NOISE_MAX_QUBITS` qubits; exact expectation values, or ``N``-shot
    estimates with ``shots``.  Gradients: autograd through the Pauli-basis simulation
    (``"exact"``).

    Same parameters, state dict, shapes and optimiser groups as ``ReuploadingPQC(spec)``;
    ``noise=0`` gives the noise-free circuit (to float precision).

    Example:
        >>> net = NoisyPQC(get_circuit("pqc1", n_layers=36, n_features=3, n_actions=3), noise=1e-4)
    """

    def __init__(self, spec: CircuitSpec, *, noise: float, shots: int | None = None,
                 generator: torch.Generator | None = None):
        check_noise_qubits(spec.n_qubits)
        super().__init__(spec)
        self.noise, self.shots, self.generator = check_noise(noise), check_shots(shots), generator
        self.gradient = "exact"
        self.sampler = ReadoutSampler(spec)
        self.pauli = PauliPlan(spec, self.noise)
        self._subsets = torch.tensor([self.pauli.z_string(s) for s in self.sampler.subsets])

    def extra_repr(self) -> str:
        return f"{super().extra_repr()}, noise={self.noise}, shots={self.shots}"

    def pauli_vector(self, x: torch.Tensor) -> torch.Tensor:
        """The final states' Pauli coordinates ``(B, 4^Q)`` for observations ``x (B, F)``."""
        return noisy_pauli_vector(self.pauli, self.theta, encoding_angles(self.spec, self.input_scale, x))

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Noisy basis-state probabilities ``(B, 2^Q)`` of observations ``x (B, F)``: ``p(b) =
        2^-Q sum_{S} (-1)^{|b & S|} <Z_S>`` over the ``2^Q`` strings of ``Z`` and ``I``."""
        r = self.pauli_vector(x)
        n = self.spec.n_qubits
        bits = torch.arange(2**n)
        strings = [[q for q in range(n) if s >> (n - 1 - q) & 1] for s in range(2**n)]
        z = r[:, [self.pauli.z_string(S) for S in strings]]
        signs = torch.stack([(-1.0) ** sum((bits >> (n - 1 - q)) & 1 for q in S) if S else torch.ones(2**n)
                             for S in strings]).to(dtype=r.dtype, device=r.device)
        return z @ signs / 2**n

    def expectations(self, x: torch.Tensor) -> torch.Tensor:
        return _readout_values(self, self.pauli_vector(x))


def _readout_values(net, r: torch.Tensor) -> torch.Tensor:
    """The readouts ``(B, n_actions)`` of Pauli vectors ``r (B, 4^Q)``: exact, or ``net.shots``
    draws per row from the readout qubits' outcome distribution (with the exact gradient)."""
    exact = r[:, net.pauli.cast(r.dtype, r.device)["readout"]]
    if net.shots is None:
        return exact
    marginal = net.sampler.marginal_from_subsets(r.detach()[:, net._subsets.to(r.device)])
    values = net.sampler.estimate(marginal, net.shots, net.generator)
    return values + (exact - exact.detach())  # the estimates, with the exact gradient


class StackedNoisyPQC(StackedReuploadingPQC):
    """``K`` :class:`NoisyPQC` of one spec and one noise ``p``, exact values, with a leading
    member axis (the members of a lockstep group): one call evaluates every member on its own
    batch, all ``K B`` circuits as one batch of the Pauli-basis simulation.

    Parameters, shapes, :meth:`from_modules`, :meth:`member` and :meth:`unstack` as
    :class:`~qdrl_torchrl.models.stacked.StackedReuploadingPQC`'s, the singles being
    :class:`NoisyPQC`.  Finite shots are not stacked (each member's draws would have to come from
    its own generator in its single run's order).

    Example:
        >>> spec = get_circuit("pqc3", n_layers=24, n_features=3, n_actions=3)
        >>> singles = [NoisyPQC(spec, noise=1e-3) for _ in range(3)]
        >>> net = StackedNoisyPQC.from_modules(singles)
        >>> torch.allclose(net(torch.ones(3, 3))[2], singles[2](torch.ones(3)), atol=1e-6)
        True
    """

    def __init__(self, spec: CircuitSpec, n_members: int, *, noise: float):
        check_noise_qubits(spec.n_qubits)
        super().__init__(spec, n_members)
        self.noise, self.shots, self.generator, self.gradient = check_noise(noise), None, None, "exact"
        self.sampler = ReadoutSampler(spec)
        self.pauli = PauliPlan(spec, self.noise)
        self._subsets = torch.tensor([self.pauli.z_string(s) for s in self.sampler.subsets])
        self._table = torch.tensor(spec.feature_table, dtype=torch.int64)

    @classmethod
    def from_modules(cls, modules: Sequence[NoisyPQC]) -> StackedNoisyPQC:
        """The stack of ``modules`` (``K >= 1`` :class:`NoisyPQC` of one spec and noise, exact
        values), their parameters copied in their dtype and device."""
        modules = list(modules)
        if not modules:
            raise ValueError("modules: expected a non-empty sequence of NoisyPQC; got none")
        first = modules[0]
        for i, m in enumerate(modules):
            if type(m) is not NoisyPQC:
                raise ValueError(f"modules[{i}]: expected a NoisyPQC; got {type(m).__name__}")
            if m.shots is not None:
                raise ValueError(f"modules[{i}].shots: expected None (exact values; shots are not "
                                 f"stacked); got {m.shots!r}")
            for attr in ("spec", "noise"):
                if getattr(m, attr) != getattr(first, attr):
                    raise ValueError(f"modules[{i}].{attr}: expected that of modules[0] "
                                     f"({getattr(first, attr)!r}); got {getattr(m, attr)!r}")
        return cls(first.spec, len(modules), noise=first.noise)._copy_from(modules)

    def _single(self) -> NoisyPQC:
        """A fresh single :class:`NoisyPQC` of the members' spec and noise (:meth:`member`)."""
        return NoisyPQC(self.spec, noise=self.noise)

    def extra_repr(self) -> str:
        s = self.spec
        return (f"n_members={self.n_members}, circuit={s.name!r}, n_qubits={s.n_qubits}, "
                f"n_layers={s.n_layers}, noise={self.noise}")

    def expectations(self, x: torch.Tensor) -> torch.Tensor:
        """Readout expectations ``(K, B, n_actions)`` of observations ``x (K, B, n_features)``."""
        k, b = x.shape[:2]
        v = self.input_scale.unsqueeze(1) * x[:, :, self._table.to(x.device)]  # (K, B, L, Q, n_enc)
        phi = torch.atan(v) if self.spec.activation == "atan" else v
        theta = self.theta.unsqueeze(1).expand(k, b, *self.theta.shape[1:])
        r = noisy_pauli_vector(self.pauli, theta.reshape(k * b, *theta.shape[2:]), phi.reshape(k * b, *phi.shape[2:]))
        return _readout_values(self, r).reshape(k, b, -1)
