"""PennyLane backend and export of any re-uploading circuit spec (optional extra).

``pip install qdrl_torchrl[pennylane]`` installs PennyLane.  Two uses:

* ``ReuploadingPQC(..., backend="pennylane")``: the same module, its circuit run by PennyLane's
  ``default.qubit`` with the torch interface and backprop (slow; a reference and a cross-check);
* :func:`to_pennylane_qnode`: a built (e.g. trained) circuit, its current parameters baked in,
  as a PennyLane QNode for any PennyLane device (shots, other simulators, hardware plugins).
"""

from __future__ import annotations

import functools
from typing import Any

import torch

__all__ = ["MissingExtraError", "require_pennylane", "pennylane_expectations", "circuit_ops", "to_pennylane_qnode"]

_INSTALL_HINT = "pip install qdrl_torchrl[pennylane]"


class MissingExtraError(ImportError, ValueError):
    """An optional dependency is missing (both an ImportError and a ValueError)."""


def require_pennylane():
    """Import PennyLane or raise :class:`MissingExtraError` naming the extra to install."""
    try:
        import pennylane as qml
    except ImportError as err:
        raise MissingExtraError(
            f"backend 'pennylane': expected the optional dependency PennyLane; got none "
            f"installed (install it with `{_INSTALL_HINT}`)"
        ) from err
    return qml


_GATES = {"x": "RX", "y": "RY", "z": "RZ", "cz": "CZ", "cnot": "CNOT", "swap": "SWAP"}


def circuit_ops(qml, spec, theta, input_scale, x, noise=None):
    """Queue the gates of ``spec`` (a :class:`~qdrl_torchrl.models.circuits.CircuitSpec`) on wires
    ``0..Q-1``.

    ``theta`` and ``input_scale`` have the spec's shapes; ``x`` is one observation ``(F,)`` or a
    batch ``(B, F)`` (PennyLane parameter broadcasting).  Works for numpy and torch inputs.
    ``noise``: ``None`` (noise-free) or the probability ``p`` of the gate-noise model of
    :mod:`~qdrl_torchrl.models.noise`: a ``qml.DepolarizingChannel(p)`` after every gate on each
    qubit it touched (needs a mixed-state device such as ``default.mixed``).
    """
    act = qml.math.arctan if spec.activation == "atan" else (lambda v: v)

    def gate(name, *params, wires):
        getattr(qml, _GATES[name])(*params, wires=wires)
        if noise is not None:
            for q in wires:
                qml.DepolarizingChannel(noise, wires=q)

    for kind, i in spec.blocks():
        if kind == "var":
            for q in range(spec.n_qubits):
                for k, a in enumerate(spec.variational_axes):
                    gate(a, theta[i, q, k], wires=[q])
        elif kind == "enc":
            for q, axes in enumerate(spec.encoding_axes):
                for k, a in enumerate(axes):
                    f = spec.feature_table[i][q][k]
                    gate(a, act(input_scale[i, q, k] * x[..., f]), wires=[q])
        else:
            for name, a, b in spec.entangler:
                gate(name, wires=[a, b])


def _measurements(qml, spec):
    out = []
    for qubits in spec.readout:
        obs = qml.PauliZ(qubits[0])
        for q in qubits[1:]:
            obs = obs @ qml.PauliZ(q)
        out.append(qml.expval(obs))
    return out


@functools.lru_cache(maxsize=32)
def _torch_qnode(spec):
    qml = require_pennylane()
    dev = qml.device("default.qubit", wires=spec.n_qubits)

    @qml.qnode(dev, interface="torch", diff_method="backprop")
    def circuit(theta, input_scale, x):
        circuit_ops(qml, spec, theta, input_scale, x)
        return _measurements(qml, spec)

    return circuit


def pennylane_expectations(module, x: torch.Tensor) -> torch.Tensor:
    """Readout expectations ``(B, n_actions)`` of ``module`` (a ``ReuploadingPQC``) on ``x (B, F)``
    computed by PennyLane ``default.qubit`` (torch interface, backprop), in ``x``'s dtype."""
    qnode = _torch_qnode(module.spec)
    out = qnode(module.theta, module.input_scale, x)
    out = torch.stack([torch.as_tensor(o) for o in out], -1)
    return out.reshape(x.shape[0], module.n_actions).to(x.dtype)


def to_pennylane_qnode(
    module, device: Any = None, *, shots: Any = "module", interface: str = "auto", **qnode_kwargs
):
    """Export a ``ReuploadingPQC`` with its current parameters as a PennyLane QNode.

    Args:
        module: a ``ReuploadingPQC`` (or a ``QuantumValueModule`` wrapping one); a ``NoisyPQC``
            exports with its gate noise (a ``qml.DepolarizingChannel`` after every gate); one
            member of a lockstep stack exports as ``stack.member(k)``.
        device: a PennyLane device (``qml.device(...)``, any simulator or hardware plugin);
            default ``default.qubit`` on ``Q`` wires (``default.mixed`` for a noisy circuit).
        shots: finite shots (``qml.set_shots``), or None for analytic expectation values;
            default ``"module"``: the module's own (``N`` for a ``ShotPQC`` or ``NoisyPQC`` with
            ``shots=N``, so the QNode estimates what the module estimates), else analytic (or the
            device's own shots).
        interface, qnode_kwargs: passed to ``qml.QNode``.

    Returns:
        ``qnode(observation)`` returning the readout expectation values (one per action) of one
        observation ``(F,)`` or a batch ``(B, F)`` (raw values, as the module takes them).  The
        Q-values are ``qnode.output_scale * expectations``; ``qnode.q_values(observation)`` does
        that product for you.  The parameters are baked in as float64 numpy constants.

    Example:
        >>> qnode = to_pennylane_qnode(net, qml.device("lightning.qubit", wires=3), shots=1000)
        >>> qnode.q_values(np.array([0.5, 0.5, 0.0]))
    """
    qml = require_pennylane()
    import numpy as np

    pqc = getattr(module, "module", module)
    pqc = getattr(pqc, "net", pqc)
    if not hasattr(pqc, "spec"):
        raise ValueError(f"module: expected a ReuploadingPQC or a module wrapping one; got {type(module).__name__}")
    if getattr(pqc, "n_members", None) is not None:
        raise ValueError(
            f"module: expected one circuit; got a stack of {pqc.n_members} lockstep members "
            f"(export one with module.member(k))"
        )
    noise = getattr(pqc, "noise", None)
    if isinstance(shots, str) and shots == "module":
        shots = getattr(pqc, "shots", None)
    theta = pqc.theta.detach().cpu().double().numpy().copy()
    lam = pqc.input_scale.detach().cpu().double().numpy().copy()
    w = pqc.output_scale.detach().cpu().double().numpy().copy()
    spec = pqc.spec
    if device is None:
        device = qml.device("default.qubit" if noise is None else "default.mixed", wires=spec.n_qubits)

    def circuit(observation):
        circuit_ops(qml, spec, theta, lam, observation, noise=noise)
        return _measurements(qml, spec)

    qnode = qml.QNode(circuit, device, interface=interface, **qnode_kwargs)
    if shots is not None:
        qnode = qml.set_shots(qnode, shots=shots)

    def q_values(observation):
        ev = qnode(observation)
        return np.stack([np.asarray(e, dtype=np.float64) for e in ev], -1) * w

    qnode.output_scale = w
    qnode.q_values = q_values
    return qnode
