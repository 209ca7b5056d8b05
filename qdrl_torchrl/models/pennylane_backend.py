"""PennyLane backend and export of the re-uploading PQCs (optional extra).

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


def circuit_ops(qml, theta, input_scale, x, n_qubits: int, encoding: str, n_features: int):
    """Queue the gates of the circuit (SPEC.md section 2) on wires ``0..Q-1``.

    ``theta (L+1, Q, 3)``, ``input_scale (L, Q, n_enc)``; ``x`` is one observation ``(F,)`` or a
    batch ``(B, F)`` (PennyLane parameter broadcasting).  Works for numpy and torch inputs.
    """
    n_layers = input_scale.shape[0]
    pairs = [(q, q + 1) for q in range(n_qubits - 1)] + ([(n_qubits - 1, 0)] if n_qubits > 2 else [])

    def par(l):
        for q in range(n_qubits):
            qml.RX(theta[l, q, 0], wires=q)
            qml.RY(theta[l, q, 1], wires=q)
            qml.RZ(theta[l, q, 2], wires=q)

    def ent():
        for a, b in pairs:
            qml.CZ(wires=[a, b])

    def feat(i):
        return x[..., i]

    par(0)
    ent()
    for l in range(n_layers):
        for q in range(n_qubits):
            if encoding == "pqc1":
                qml.RX(qml.math.arctan(input_scale[l, q, 0] * feat(q)), wires=q)
            else:
                f = [(3 * q + k) % n_features for k in range(3)]
                qml.RX(qml.math.arctan(input_scale[l, q, 0] * feat(f[0])), wires=q)
                qml.RY(qml.math.arctan(input_scale[l, q, 1] * feat(f[1])), wires=q)
                qml.RX(qml.math.arctan(input_scale[l, q, 2] * feat(f[2])), wires=q)
        par(l + 1)
        ent()


def _measurements(qml, readout: str, n_actions: int):
    if readout == "single":
        return [qml.expval(qml.PauliZ(j)) for j in range(n_actions)]
    return [qml.expval(qml.PauliZ(2 * j) @ qml.PauliZ(2 * j + 1)) for j in range(n_actions)]


@functools.lru_cache(maxsize=32)
def _torch_qnode(n_qubits, encoding, n_features, readout, n_actions):
    qml = require_pennylane()
    dev = qml.device("default.qubit", wires=n_qubits)

    @qml.qnode(dev, interface="torch", diff_method="backprop")
    def circuit(theta, input_scale, x):
        circuit_ops(qml, theta, input_scale, x, n_qubits, encoding, n_features)
        return _measurements(qml, readout, n_actions)

    return circuit


def pennylane_expectations(module, x: torch.Tensor) -> torch.Tensor:
    """Readout expectations ``(B, n_actions)`` of ``module`` (a ``ReuploadingPQC``) on ``x (B, F)``
    computed by PennyLane ``default.qubit`` (torch interface, backprop), in ``x``'s dtype."""
    qnode = _torch_qnode(
        module.n_qubits, module.encoding, module.n_features, module.readout, module.n_actions
    )
    out = qnode(module.theta, module.input_scale, x)
    out = torch.stack([torch.as_tensor(o) for o in out], -1)
    return out.reshape(x.shape[0], module.n_actions).to(x.dtype)


def to_pennylane_qnode(
    module, device: Any = None, *, shots: Any = None, interface: str = "auto", **qnode_kwargs
):
    """Export a ``ReuploadingPQC`` with its current parameters as a PennyLane QNode.

    Args:
        module: a ``ReuploadingPQC`` (or a ``QuantumValueModule`` wrapping one).
        device: a PennyLane device (``qml.device(...)``, any simulator or hardware plugin);
            default ``default.qubit`` on ``Q`` wires.
        shots: finite shots (``qml.set_shots``); default analytic (or the device's own shots).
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
    theta = pqc.theta.detach().cpu().double().numpy().copy()
    lam = pqc.input_scale.detach().cpu().double().numpy().copy()
    w = pqc.output_scale.detach().cpu().double().numpy().copy()
    q, enc, nf, ro, na = pqc.n_qubits, pqc.encoding, pqc.n_features, pqc.readout, pqc.n_actions
    if device is None:
        device = qml.device("default.qubit", wires=q)

    def circuit(observation):
        circuit_ops(qml, theta, lam, observation, q, enc, nf)
        return _measurements(qml, ro, na)

    qnode = qml.QNode(circuit, device, interface=interface, **qnode_kwargs)
    if shots is not None:
        qnode = qml.set_shots(qnode, shots=shots)

    def q_values(observation):
        ev = qnode(observation)
        return np.stack([np.asarray(e, dtype=np.float64) for e in ev], -1) * w

    qnode.output_scale = w
    qnode.q_values = q_values
    return qnode
