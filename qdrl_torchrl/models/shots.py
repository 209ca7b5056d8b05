"""Finite-shot readout, parameter-shift gradients and circuit-execution accounting of a PQC.

**Shots.**  One execution of a circuit on one input measures all qubits once per shot; with
``N`` shots it yields ``N`` bitstrings drawn from the final state's probabilities, and every
``Z``-type readout (``Z_q`` and products ``prod_{q in R_j} Z_q``) is estimated from the *same*
bitstrings, as on hardware:

.. math::

    \\hat E_j = \\frac1N \\sum_{s=1}^{N} \\prod_{q \\in R_j} (1 - 2 b^{(s)}_q),
    \\qquad \\mathbb E[\\hat E_j] = \\langle \\textstyle\\prod_{q\\in R_j} Z_q \\rangle,
    \\quad \\operatorname{Var}[\\hat E_j] = (1 - \\langle\\cdot\\rangle^2) / N.

Only the bits of the readout qubits ``R = U_j R_j`` enter, so the bitstrings are drawn from the
``2^|R|`` marginal probabilities (the same distribution of every estimate as drawing all ``Q``
bits), as multinomial counts (a chain of binomials, :func:`sample_counts`).  The marginal comes
from the exact expectations of all ``2^|R| - 1`` products of ``Z`` on ``R`` (one run of the fast
exact simulator with that readout), ``p(r) = 2^{-|R|} sum_S (-1)^{|r & S|} <Z_S>``.

**Gradients** (``gradient``):

* ``"exact"``: autograd through the exact state; the shots are in the values only
  (``E_hat + (E - E.detach())``): cheap, but not what hardware can do;
* ``"parameter_shift"``: every trainable rotation ``g`` (variational and encoding) gets
  ``dE_j/da_g = (E_hat_j(a_g + pi/2) - E_hat_j(a_g - pi/2)) / 2``, each shifted circuit
  estimated with fresh ``N`` shots, all shifted circuits of a batch simulated together
  (:func:`~qdrl_torchrl.models.statevector.generator_states`).  The encoding angles are
  ``act(lambda s)``; their estimated derivatives are chained to ``lambda`` (and the observations)
  by autograd through ``act`` (``atan``: ``s / (1 + (lambda s)^2)``).  With ``shots=None`` the
  shifted circuits are exact and the rule gives autograd's gradient to float precision.

**Accounting.**  :func:`attach_counter` puts an :class:`ExecutionCounter` on a module (the
factory does it for every PQC); :func:`execution_counts` reads it.  One forward of ``B`` inputs
is ``B`` executions, counted as learning when autograd is recording (the loss), as evaluation under
``ExplorationType.DETERMINISTIC`` without autograd, as acting otherwise; a forward that trains
rotations (autograd on, ``theta`` or ``input_scale`` requiring grad) needs ``2 R B`` more with
parameter shift, ``R`` its trainable rotations.  Shots are executions times ``N`` (0 for exact
expectation values).

Example:
    >>> net = ShotPQC(get_circuit("pqc3", n_layers=24, n_features=3, n_actions=3), shots=1000,
    ...               gradient="parameter_shift")
    >>> q = net(torch.rand(64, 3))          # 64 executions of 1,000 shots
    >>> q.sum().backward()                  # 64 * 2 * 441 shifted circuits of 1,000 shots
"""

from __future__ import annotations

import dataclasses
import math

import torch
from tensordict.nn import InteractionType
from tensordict.nn.probabilistic import interaction_type
from torch import nn

from qdrl_torchrl.models.circuits import CircuitSpec
from qdrl_torchrl.models.pqc import ReuploadingPQC
from qdrl_torchrl.models.simulator.common import bit, readout_matrix
from qdrl_torchrl.models.statevector import generator_states, layer_angles

__all__ = [
    "GRADIENTS",
    "COUNT_KEYS",
    "ShotPQC",
    "ExecutionCounter",
    "ReadoutSampler",
    "attach_counter",
    "check_shots",
    "execution_counts",
    "encoding_angles",
    "parameter_shift_gradients",
    "sample_counts",
    "set_execution_counts",
    "spec_rotations",
    "trainable_rotations",
    "update_executions",
]

GRADIENTS = ("exact", "parameter_shift")
PHASES = ("act", "eval", "learn")
COUNT_KEYS = tuple(
    [f"executions_{p}" for p in PHASES] + ["executions_learn_parameter_shift", "executions_total",
                                           "executions_total_parameter_shift"]
    + [f"shots_{p}" for p in PHASES] + ["shots_learn_parameter_shift", "shots_total",
                                        "shots_total_parameter_shift"]
)


#: The most shots a readout takes: its counts are drawn and summed in float64, which counts
#: every integer exactly up to 2^53.
SHOTS_MAX = 2**53


def check_shots(shots) -> int | None:
    """``None`` (exact expectation values) or an int in ``1..SHOTS_MAX``."""
    if shots is not None and (isinstance(shots, bool) or not isinstance(shots, int) or not 1 <= shots <= SHOTS_MAX):
        raise ValueError(f"shots: expected null/None (exact) or an integer in 1..2^53 (a readout's counts are "
                         f"float64, exact up to 2^53 = {SHOTS_MAX}); got {shots!r}")
    return shots


def check_gradient(gradient) -> str:
    if gradient not in GRADIENTS:
        raise ValueError(f"gradient: expected one of {', '.join(GRADIENTS)}; got {gradient!r}")
    return gradient


# --------------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------------


def sample_counts(probs: torch.Tensor, shots: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """Multinomial counts ``(..., K)`` of ``shots`` draws from the probabilities ``(..., K)``.

    Drawn as the chain ``n_k ~ Binomial(N - n_0 - ... - n_{k-1}, p_k / (1 - p_0 - ... - p_{k-1}))``
    (exactly multinomial; ``K - 1`` vectorised binomial draws instead of ``N`` categorical ones
    per row).  Tiny negative probabilities (rounding) count as 0; rows are renormalised.  Counts
    are float64.
    """
    p = probs.detach().to(torch.float64).clamp_min(0)
    p = p / p.sum(-1, keepdim=True)
    remaining = torch.full(p.shape[:-1], float(shots), dtype=torch.float64, device=p.device)
    rest = torch.ones_like(remaining)
    out = []
    for k in range(p.shape[-1] - 1):
        q = (p[..., k] / rest.clamp_min(1e-300)).clamp(0, 1)
        c = torch.binomial(remaining, q, generator=generator)
        out.append(c)
        remaining = remaining - c
        rest = rest - p[..., k]
    out.append(remaining)
    return torch.stack(out, -1)


class ReadoutSampler:
    """The readout of a spec as outcomes of its readout qubits ``R`` (sorted).

    Attributes (float64): ``marginal (2^Q, K)`` one-hot, basis state -> outcome ``r`` (``R[0]``
    the most significant bit); ``eigenvalues (K, n_actions)``, readout ``j``'s value on outcome
    ``r``; ``characters (K, K)``, ``(-1)^{|r & S|}`` for the subset ``S`` of ``R`` (row ``S = 0``
    the empty product); ``subsets``, the nonempty subsets as readouts (the products whose
    expectations give the marginal).
    """

    def __init__(self, spec: CircuitSpec):
        self.qubits = tuple(sorted({q for r in spec.readout for q in r}))
        n_r = len(self.qubits)
        self.k = 2**n_r
        r = torch.arange(self.k)
        self.characters = torch.stack([(-1.0) ** _popcount(r & s) for s in range(self.k)]).to(torch.float64)
        masks = [sum(1 << (n_r - 1 - self.qubits.index(q)) for q in ro) for ro in spec.readout]
        self.eigenvalues = self.characters[masks].t().contiguous()  # (K, n_actions)
        self.subsets = tuple(tuple(q for i, q in enumerate(self.qubits) if s >> (n_r - 1 - i) & 1)
                             for s in range(1, self.k))
        idx = torch.arange(2**spec.n_qubits)
        outcome = sum(bit(idx, q, spec.n_qubits) << (n_r - 1 - i) for i, q in enumerate(self.qubits))
        self.marginal = torch.nn.functional.one_hot(outcome, self.k).to(torch.float64)
        self._cast = {}

    def cast(self, dtype, device) -> dict:
        key = (dtype, device)
        if key not in self._cast:
            self._cast[key] = {n: getattr(self, n).to(device=device, dtype=dtype)
                               for n in ("characters", "eigenvalues", "marginal")}
        return self._cast[key]

    def marginal_from_subsets(self, z: torch.Tensor) -> torch.Tensor:
        """Outcome probabilities ``(B, K)`` from the subsets' expectations ``(B, K - 1)``."""
        t = self.cast(z.dtype, z.device)
        full = torch.cat((torch.ones_like(z[:, :1]), z), 1)
        return (full @ t["characters"]) / self.k

    def estimate(self, probs: torch.Tensor, shots: int, generator=None) -> torch.Tensor:
        """``N``-shot estimates ``(..., n_actions)`` of the readouts from outcome probabilities
        ``(..., K)``, all readouts of a row from the same draws; in ``probs``' dtype."""
        counts = sample_counts(probs, shots, generator)
        return (counts @ self.eigenvalues.to(counts.device) / shots).to(probs.dtype)


def _popcount(x: torch.Tensor) -> torch.Tensor:
    c = torch.zeros_like(x)
    while bool(x.any()):
        c, x = c + (x & 1), x >> 1
    return c


# --------------------------------------------------------------------------------------------
# parameter shift
# --------------------------------------------------------------------------------------------


def encoding_angles(spec: CircuitSpec, input_scale: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``act(lambda[l, q, k] * s[feature_table[l][q][k]])``: ``(B, L, Q, n_enc)`` for ``x (B, F)``."""
    table = torch.tensor(spec.feature_table, dtype=torch.int64, device=x.device)
    v = input_scale * x[:, table]
    return torch.atan(v) if spec.activation == "atan" else v


def parameter_shift_gradients(
    spec: CircuitSpec, theta: torch.Tensor, phi: torch.Tensor, grad_values: torch.Tensor, *,
    shots: int | None, sampler: ReadoutSampler | None = None, generator=None,
    suffix_matrices: bool | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Parameter-shift gradients of ``sum_{b,j} grad_values[b, j] E_j(b)``.

    Args:
        theta: ``(L + initial_block, Q, n_var)``; phi: ``(B, L, Q, n_enc)`` encoding angles.
        grad_values: ``(B, n_actions)``, the gradient of the loss w.r.t. the readouts.
        shots: ``N`` fresh shots per shifted circuit, or None (exact shifted expectations).

    Returns:
        ``(grad_theta (L + initial_block, Q, n_var), grad_phi (B, L, Q, n_enc))``: with shots,
        ``sum_b sum_j grad[b, j] (E_hat_j(a + pi/2) - E_hat_j(a - pi/2)) / 2`` per rotation.
    """
    sampler = sampler or ReadoutSampler(spec)
    b = phi.shape[0]
    theta, phi, g = theta.detach(), phi.detach(), grad_values.detach().to(theta.dtype)
    angles = layer_angles(spec, theta.expand(b, *theta.shape), phi)
    psi, parts = generator_states(spec, angles, suffix_matrices=suffix_matrices)
    fixed = sampler.cast(theta.dtype, theta.device)
    obs = readout_matrix(spec.readout, spec.n_qubits).to(device=theta.device, dtype=theta.dtype)
    p0 = psi.real.square() + psi.imag.square()
    grad_theta, grad_phi = torch.zeros_like(theta), torch.zeros_like(phi)
    t0, n_enc = int(spec.initial_block), spec.n_enc
    for layers, chi in parts:  # chi (G, B, M, d): the generator states of G layers' rotations
        cross = (psi.conj().unsqueeze(1) * chi).real  # (G, B, M, d): half of p_+ - p_-
        if shots is None:
            deriv = cross @ obs  # (G, B, M, A), exact
        else:
            base = 0.5 * (p0.unsqueeze(1) + chi.real.square() + chi.imag.square())
            plus = sampler.estimate((base + cross) @ fixed["marginal"], shots, generator)
            minus = sampler.estimate((base - cross) @ fixed["marginal"], shots, generator)
            deriv = 0.5 * (plus - minus)
        per_gate = torch.einsum("gbma,ba->gbm", deriv, g).reshape(len(layers), b, spec.n_qubits, -1)
        rows = torch.tensor(layers, device=theta.device)
        if layers[0] < t0:  # the initial block: variational rotations only
            grad_theta[rows] = per_gate.sum(1)
        else:
            grad_phi[:, rows - t0] = per_gate[..., :n_enc].transpose(0, 1)
            grad_theta[rows] = per_gate[..., n_enc:].sum(1)
    return grad_theta, grad_phi


class _ParameterShift(torch.autograd.Function):
    """Values in, values out; the backward is the parameter-shift rule (never autograd's)."""

    @staticmethod
    def forward(ctx, theta, phi, values, net):
        ctx.save_for_backward(theta, phi)
        ctx.net = net
        return values.clone()

    @staticmethod
    def backward(ctx, grad):
        theta, phi = ctx.saved_tensors
        net = ctx.net
        gt, gp = parameter_shift_gradients(net.spec, theta, phi, grad, shots=net.shots,
                                           sampler=net.sampler, generator=net.generator)
        return (gt if ctx.needs_input_grad[0] else None, gp if ctx.needs_input_grad[1] else None,
                None, None)


# --------------------------------------------------------------------------------------------
# the module
# --------------------------------------------------------------------------------------------


class ShotPQC(ReuploadingPQC):
    """A :class:`ReuploadingPQC` whose readouts are ``N``-shot estimates (see the module docstring).

    Same parameters, state dict, shapes and optimiser groups as ``ReuploadingPQC(spec)``;
    ``forward`` returns ``E_hat * output_scale``, a fresh draw on every call (acting, evaluation,
    the loss's online and target values), from torch's global RNG unless ``generator`` is given.

    Args:
        spec: the circuit.
        shots: ``N >= 1``, or None for exact expectation values (with ``parameter_shift``: the
            exact shift rule).
        gradient: ``"exact"`` or ``"parameter_shift"``.
        method: the exact simulator's method for the values (``ReuploadingPQC``'s).
        generator: a ``torch.Generator`` for the draws (default: the global RNG).

    Example:
        >>> net = ShotPQC(get_circuit("pqc1", n_layers=36, n_features=3, n_actions=3), shots=100)
        >>> net(torch.tensor([0.5, 0.5, 0.0]))   # multiples of 1/100 times output_scale
    """

    def __init__(self, spec: CircuitSpec, *, shots: int | None = None, gradient: str = "exact",
                 method: str = "auto", generator: torch.Generator | None = None):
        super().__init__(spec, method=method)
        self.shots, self.gradient = check_shots(shots), check_gradient(gradient)
        self.generator = generator
        self.sampler = ReadoutSampler(spec)
        with torch.random.fork_rng(devices=[]):  # the helper's own init must not move the RNG
            sub = ReuploadingPQC(dataclasses.replace(spec, readout=self.sampler.subsets), method=self.method)
        sub.requires_grad_(False)
        self._subsets = [sub]  # a list: not a submodule (its parameters are this module's, lent per call)
        self._readout_index = [self.sampler.subsets.index(tuple(sorted(r))) for r in spec.readout]

    def extra_repr(self) -> str:
        return f"{super().extra_repr()}, shots={self.shots}, gradient={self.gradient!r}"

    def exact_subset_expectations(self, x: torch.Tensor) -> torch.Tensor:
        """Exact ``<Z_S>`` ``(B, K - 1)`` of every nonempty subset ``S`` of the readout qubits,
        differentiable (the fast simulator, with this module's current parameters)."""
        params = {"theta": self.theta, "input_scale": self.input_scale}
        return torch.func.functional_call(self._subsets[0], params, (x,))

    def expectations(self, x: torch.Tensor) -> torch.Tensor:
        """Readout estimates ``(B, n_actions)`` (exact if ``shots`` is None)."""
        z = self.exact_subset_expectations(x)
        exact = z[:, self._readout_index]
        if self.shots is None:
            values = exact.detach()
        else:
            probs = self.sampler.marginal_from_subsets(z.detach())
            values = self.sampler.estimate(probs, self.shots, self.generator)
        if self.gradient == "exact":
            # values + 0, exactly: the estimates themselves, with the exact values' gradient
            return values + (exact - exact.detach()) if self.shots is not None else exact
        phi = encoding_angles(self.spec, self.input_scale, x)
        return _ParameterShift.apply(self.theta, phi, values, self)


# --------------------------------------------------------------------------------------------
# accounting
# --------------------------------------------------------------------------------------------


def spec_rotations(spec: CircuitSpec) -> int:
    """Trainable rotations of a circuit trained as the paper trains it: every variational one,
    and every encoding one when its input scales train (``spec.trainable_input_scale``)."""
    shapes = spec.shapes()
    return math.prod(shapes["theta"]) + (math.prod(shapes["input_scale"]) if spec.trainable_input_scale else 0)


def update_executions(spec: CircuitSpec, batch_size: int) -> dict[str, int]:
    """Circuit executions of one double-DQN update of ``batch_size`` (``B``) transitions.

    The loss evaluates the circuit ``3B`` times (online ``Q(s)``, online ``Q(s')`` choosing the
    next action, target ``Q(s')``); with parameter shift the online ``Q(s)``, the only forward
    with a gradient, adds two shifted circuits per input and trainable rotation ``R``
    (:func:`spec_rotations`): ``3B + 2BR``.  The keys are those of :data:`COUNT_KEYS`.

    Example:
        >>> update_executions(get_circuit("pqc3", n_layers=24, n_features=3, n_actions=3), 64)
        {'executions_learn': 192, 'executions_learn_parameter_shift': 56640}
    """
    b = int(batch_size)
    return {"executions_learn": 3 * b, "executions_learn_parameter_shift": 3 * b + 2 * b * spec_rotations(spec)}


def trainable_rotations(net: ReuploadingPQC, obs_requires_grad: bool = False) -> int:
    """Rotations whose derivative a gradient of this forward needs: every variational one if
    ``theta`` requires grad, every encoding one if ``input_scale`` (or the input) does."""
    spec = net.spec
    n = net.theta.numel() if net.theta.requires_grad else 0
    if net.input_scale.requires_grad or obs_requires_grad:
        n += spec.n_layers * spec.n_qubits * spec.n_enc
    return n


class ExecutionCounter:
    """Circuit executions and shots of a module, by phase (a forward pre-hook; see the module
    docstring for the rules).  ``counts`` maps :data:`COUNT_KEYS` to ints."""

    def __init__(self):
        self.counts = dict.fromkeys(COUNT_KEYS, 0)

    def __call__(self, net: nn.Module, args, kwargs) -> None:
        obs = torch.as_tensor(args[0] if args else kwargs["observation"])
        n = obs.numel() // max(net.spec.n_features, 1)
        learn = torch.is_grad_enabled()
        if learn:
            phase = "learn"
        elif interaction_type() == InteractionType.DETERMINISTIC:
            phase = "eval"
        else:
            phase = "act"
        shots = getattr(net, "shots", None) or 0
        shifted = 2 * n * trainable_rotations(net, obs.requires_grad) if learn else 0
        ps = getattr(net, "gradient", "exact") == "parameter_shift"
        runs = n + (shifted if ps else 0)
        c = self.counts
        c[f"executions_{phase}"] += runs
        c[f"shots_{phase}"] += runs * shots
        c["executions_total"] += runs
        c["shots_total"] += runs * shots
        with_ps = n + shifted
        if learn:
            c["executions_learn_parameter_shift"] += with_ps
            c["shots_learn_parameter_shift"] += with_ps * shots
        c["executions_total_parameter_shift"] += with_ps
        c["shots_total_parameter_shift"] += with_ps * shots

    def reset(self) -> None:
        self.counts = dict.fromkeys(COUNT_KEYS, 0)

    def restore(self, counts: dict[str, int]) -> None:
        """Go on from ``counts`` (a checkpoint's), which must hold exactly :data:`COUNT_KEYS`."""
        if set(counts) != set(COUNT_KEYS):
            raise ValueError(f"circuit counts: expected the keys {list(COUNT_KEYS)}; got {sorted(counts)}")
        self.counts = {k: int(counts[k]) for k in COUNT_KEYS}


def attach_counter(net: ReuploadingPQC) -> ExecutionCounter:
    """Count ``net``'s executions from now on (idempotent); returns its counter."""
    counter = getattr(net, "execution_counter", None)
    if counter is None:
        counter = ExecutionCounter()
        net.execution_counter = counter
        net.register_forward_pre_hook(counter, with_kwargs=True)
    return counter


def set_execution_counts(module: nn.Module, counts: dict[str, int]) -> None:
    """Set the counter of ``module``'s one counted circuit to ``counts`` (a resumed run going on
    from its checkpoint's counts); ``{}`` sets nothing.  Raises ``ValueError`` for a module
    without exactly one counter, or counts with other keys than :data:`COUNT_KEYS`."""
    if not counts:
        return
    counters = {id(c): c for m in module.modules()
                if isinstance(c := getattr(m, "execution_counter", None), ExecutionCounter)}
    if len(counters) != 1:
        raise ValueError(f"expected one counted circuit to restore the counts of; got {len(counters)}")
    next(iter(counters.values())).restore(counts)


def execution_counts(module: nn.Module) -> dict[str, int]:
    """The summed counters of every counted circuit in ``module`` (a value module, actor, loss
    module or the circuit itself): :data:`COUNT_KEYS` -> int, or ``{}`` if it has none (an NN).

    Example:
        >>> execution_counts(agent.actor)["executions_learn"]
    """
    out: dict[str, int] = {}
    seen = set()
    for m in module.modules():
        counter = getattr(m, "execution_counter", None)
        if isinstance(counter, ExecutionCounter) and id(counter) not in seen:
            seen.add(id(counter))
            for k, v in counter.counts.items():
                out[k] = out.get(k, 0) + v
    return out
