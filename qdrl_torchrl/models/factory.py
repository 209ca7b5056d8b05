"""Config -> Q-network: the one builder the training code calls, its label, and Adam parameter groups."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

from torch import nn

from qdrl_torchrl.models.circuits import (
    CircuitSpec,
    check_readout_fits,
    circuit_from_config,
    circuit_names,
    get_circuit,
    readout_qubits,
)
from qdrl_torchrl.models.mlp import MLP, check_init
from qdrl_torchrl.models.noise import NoisyPQC, check_noise
from qdrl_torchrl.models.pqc import BACKENDS, ReuploadingPQC
from qdrl_torchrl.models.shots import ShotPQC, attach_counter, check_gradient, check_shots
from qdrl_torchrl.models.value_module import QuantumValueModule

__all__ = ["ARCHS", "arch_names", "check_execution", "make_qnet", "make_circuit", "model_label",
           "parameter_groups", "count_parameters"]

ARCHS = ("nn", "pqc")  # and every registered circuit name, as "pqc" with that circuit
PQC_PARAMETER_NAMES = ("theta", "input_scale", "output_scale")


def arch_names() -> tuple[str, ...]:
    """Every ``arch`` :func:`make_qnet` accepts: ``nn``, ``pqc`` and the registered circuits."""
    return ARCHS + circuit_names()


def count_parameters(module: nn.Module) -> int:
    """Number of trainable scalars."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def make_circuit(
    circuit: str | Mapping | CircuitSpec, n_features: int, n_actions: int, *,
    layers: int | None = None, n_qubits: int | None = None, readout=None,
) -> CircuitSpec:
    """The circuit of a PQC Q-network: a registered name (its ``conf/circuit`` file), plain fields
    (a ``conf/circuit`` file, see :func:`~qdrl_torchrl.models.circuits.circuit_from_config`) or a
    spec (checked against the world's ``n_features`` and ``n_actions``).  ``readout``
    (``single``, ``pairs`` or a list of qubit lists, one per action), if given, replaces the
    circuit's readout.  A name and its fields give the same spec: one route."""
    if isinstance(circuit, CircuitSpec):
        for name, want in (("n_features", n_features), ("n_actions", n_actions)):
            if getattr(circuit, name) != want:
                raise ValueError(f"circuit: expected {name} == {want} (the world's); got {getattr(circuit, name)}")
        spec = circuit
    elif isinstance(circuit, str):
        if circuit not in circuit_names():
            raise ValueError(f"circuit: expected one of {circuit_names()} or a circuit's fields; got {circuit!r}")
        spec = get_circuit(circuit, n_qubits=n_qubits, n_layers=layers, n_features=n_features, n_actions=n_actions)
    elif isinstance(circuit, Mapping):
        spec = circuit_from_config(circuit, n_qubits=n_qubits, n_layers=layers,
                                   n_features=n_features, n_actions=n_actions)
    else:
        raise ValueError(f"circuit: expected a name, a mapping of fields or a CircuitSpec; got {circuit!r}")
    if readout is not None:
        qubits = readout_qubits(readout, n_actions)
        check_readout_fits(qubits, spec.n_qubits, readout if isinstance(readout, str) else None)
        if qubits != spec.readout:
            spec = dataclasses.replace(spec, readout=qubits)
    return spec


def model_label(
    arch: str, *, circuit: str | Mapping | CircuitSpec | None = None, layers: int | None = None,
    units: Sequence[int] | None = None,
) -> tuple[str, str]:
    """``(arch, size)`` naming a Q-network in run names and summaries, from the arguments of
    :func:`make_qnet`: ``("nn", "256x128")``, or the circuit's name and ``"L<layers>"``
    (``arch="pqc", circuit="hea", layers=20`` -> ``("hea", "L20")``; ``arch="pqc1"`` -> ``pqc1``).

    Example:
        >>> model_label("pqc", circuit={"name": "ring_yz", "encoding": "y"}, layers=8)
        ('ring_yz', 'L8')
    """
    if arch == "nn":
        return "nn", "x".join(str(int(u)) for u in units)
    if arch != "pqc":
        return arch, f"L{int(layers)}"
    if isinstance(circuit, CircuitSpec):
        return circuit.name, circuit.size
    name = circuit if isinstance(circuit, str) else circuit["name"]
    return name, f"L{int(layers)}"


def execution_variant(shots: int | None = None, gradient: str = "exact", noise: float | None = None) -> tuple[str, ...]:
    """How a PQC's circuits are executed, as tokens of its run name and analysis label: none for
    exact, noise-free values (the paper's), else ``N<shots>``, ``shift`` (parameter-shift
    gradients) and ``p<noise>`` in that order, so that runs of one circuit executed differently
    never share a run directory or a row of a table.

    Example:
        >>> execution_variant(1000, "parameter_shift"), execution_variant(noise=1e-3), execution_variant()
        (('N1000', 'shift'), ('p0.001',), ())
    """
    out = []
    if shots is not None:
        out.append(f"N{int(shots)}")
    if gradient == "parameter_shift":
        out.append("shift")
    if noise:
        out.append(f"p{float(noise):g}")
    return tuple(out)


def make_qnet(
    arch: str,
    n_features: int,
    n_actions: int,
    *,
    layers: int | None = None,
    units: Sequence[int] | None = None,
    circuit: str | Mapping | CircuitSpec | None = None,
    n_qubits: int | None = None,
    readout=None,
    backend: str = "fast",
    shots: int | None = None,
    gradient: str = "exact",
    noise: float | None = None,
    init: str = "torch",
) -> tuple[QuantumValueModule, int]:
    """Build the Q-network as a ``QuantumValueModule``.

    Args:
        arch: ``"nn"`` (classical baseline), ``"pqc"`` (the circuit ``circuit``), or a
            registered circuit name (``"pqc1"``, ``"pqc3"``, ...), short for ``arch="pqc",
            circuit=<name>``.
        n_features: observation length (3 in the static worlds, 12 in the dynamic one).
        n_actions: number of actions (3 for the Turtlebot worlds).
        layers: PQC layers ``L >= 1`` (required for a PQC unless ``circuit`` is a spec; must be
            None for ``"nn"``).
        units: ``(u1, u2)`` hidden sizes (required for ``"nn"``, must be None for a PQC).
        circuit: for ``arch="pqc"``: a registered name, a circuit's plain fields (a
            ``conf/circuit/*.yaml``) or a :class:`CircuitSpec`.
        n_qubits: PQC qubits; default one per feature (or the circuit file's ``n_qubits``).
        readout: PQC readout replacing the circuit's, ``"single"`` (``<Z_j> w_j``),
            ``"pairs"`` (``<Z_2j Z_2j+1> w_j``) or a list of qubit lists, one per action
            (``[[0, 1], [2], [1, 2]]``); default the circuit's own.
        backend: PQC simulator, ``"fast"`` or ``"pennylane"`` (needs the ``pennylane`` extra).
        shots: PQC readouts as ``N``-shot estimates (:class:`~qdrl_torchrl.models.shots.ShotPQC`);
            None: exact expectation values.
        gradient: ``"exact"`` (autograd) or ``"parameter_shift"`` (shifted circuits, with
            ``shots`` each; :mod:`~qdrl_torchrl.models.shots`).
        noise: depolarizing probability after every gate (exact: the density matrix in the
            Pauli basis, up to 6 qubits; :class:`~qdrl_torchrl.models.noise.NoisyPQC`); None or
            0: noise-free.
        init: the NN's initialisation, ``"torch"`` or ``"keras"`` (``models.mlp.INITS``). A PQC
            starts as the paper says (theta ~ U(0, pi), lambda = 1, w = 1) whichever is given: the
            released code and this package agree there.

    Returns:
        ``(module, n_params)``: the value module (``"observation"`` -> ``"action_value"``) and its
        number of trainable parameters.

    Example:
        >>> module, n = make_qnet("pqc", 3, 3, circuit="pqc3", layers=24)
        >>> n
        444
    """
    if arch not in arch_names():
        raise ValueError(f"arch: expected one of {arch_names()}; got {arch!r}")
    check_init(init)
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}; got {backend!r}")
    if arch == "nn":
        if layers is not None:
            raise ValueError(f"layers: expected None for arch 'nn' (it takes units); got {layers!r}")
        if n_qubits is not None:
            raise ValueError(f"n_qubits: expected None for arch 'nn'; got {n_qubits!r}")
        if circuit is not None:
            raise ValueError(f"circuit: expected None for arch 'nn'; got {circuit!r}")
        net = MLP(n_features, n_actions, units, init=init)  # MLP owns the units rule
    else:
        if units is not None:
            raise ValueError(f"units: expected None for arch {arch!r} (it takes layers); got {units!r}")
        if arch != "pqc":
            if circuit is not None and circuit != arch:
                raise ValueError(f"circuit: expected None with arch {arch!r} (a circuit name); got {circuit!r}")
            circuit = arch
        elif circuit is None:
            raise ValueError(f"circuit: expected a circuit name from {circuit_names()}, fields or a spec for arch 'pqc'; got None")
        spec = make_circuit(circuit, n_features, n_actions, layers=layers, n_qubits=n_qubits, readout=readout)
        net = _make_pqc(spec, backend=backend, shots=shots, gradient=gradient, noise=noise)
    module = QuantumValueModule(net)
    return module, count_parameters(module)


def check_execution(backend: str = "fast", shots: int | None = None, gradient: str = "exact",
                    noise: float | None = None) -> bool:
    """The one check of how a PQC's circuits are executed: :func:`make_qnet`'s ``backend``,
    ``shots``, ``gradient`` and ``noise`` (``config.to_config`` applies it to ``arch.*``, naming
    the key). Each value's own rule (``models.shots.check_shots``, ``check_gradient``,
    ``models.noise.check_noise``), then the rules between them; returns whether the circuit is
    noisy. ``ValueError``: ``"<argument>: expected ...; got ..."``.
    """
    check_shots(shots)
    check_gradient(gradient)
    noisy = noise is not None and check_noise(noise) > 0
    if (shots is not None or gradient != "exact" or noisy) and backend != "fast":
        raise ValueError(f"backend: expected 'fast' with shots, parameter_shift or noise; got {backend!r}")
    if noisy and gradient != "exact":
        raise ValueError(f"gradient: expected 'exact' with noise; got {gradient!r}")
    return noisy


def _make_pqc(spec: CircuitSpec, *, backend: str, shots, gradient: str, noise) -> ReuploadingPQC:
    """``ReuploadingPQC`` (exact, noise-free: today's module), else the shot or noise module; every
    one counts its circuit executions (:func:`~qdrl_torchrl.models.shots.execution_counts`)."""
    if check_execution(backend, shots, gradient, noise):
        net = NoisyPQC(spec, noise=noise, shots=shots)
    elif shots is not None or gradient != "exact":
        net = ShotPQC(spec, shots=shots, gradient=gradient)
    else:
        net = ReuploadingPQC(spec, backend=backend)
    attach_counter(net)
    return net


def parameter_groups(
    module: nn.Module,
    *,
    lr_nn: float = 1e-3,
    lr_input_scale: float = 1e-2,
    lr_theta: float = 1e-3,
    lr_output_scale: float = 1e-2,
) -> list[dict]:
    """Adam parameter groups by parameter name (the paper's learning rates, Table hyper, as defaults).

    PQC parameters named ``theta``, ``input_scale``, ``output_scale`` (the last component of the
    name, so ``module.theta`` of a ``QuantumValueModule``, or of a deep copy of it, counts) get
    ``lr_theta``, ``lr_input_scale``, ``lr_output_scale``; every other trainable parameter gets
    ``lr_nn``.  Empty groups are left out.  Each group: ``{"name", "params", "lr"}``.

    Example:
        >>> opt = torch.optim.Adam(parameter_groups(module, lr_nn=1e-3, lr_input_scale=1e-2,
        ...                                         lr_theta=1e-3, lr_output_scale=1e-2))
    """
    lrs = {"input_scale": lr_input_scale, "theta": lr_theta, "output_scale": lr_output_scale, "nn": lr_nn}
    params: dict[str, list] = {k: [] for k in lrs}
    for name, p in module.named_parameters():
        if not p.requires_grad:
            continue
        leaf = name.rsplit(".", 1)[-1]
        params[leaf if leaf in PQC_PARAMETER_NAMES else "nn"].append(p)
    return [{"name": k, "params": v, "lr": lrs[k]} for k, v in params.items() if v]
