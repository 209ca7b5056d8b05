"""Q-functions: the re-uploading PQCs (fast exact simulator, PennyLane backend and export), the
classical baseline, and their TorchRL value-module wrapper (SPEC.md section 2).

Public API:

* :class:`ReuploadingPQC` - PQC-1 / PQC-3 as an ``nn.Module`` (observations -> Q-values);
* :class:`MLP` - the classical baseline;
* :class:`QuantumValueModule` - ``TensorDictModule`` ``"observation"`` -> ``"action_value"``;
* :func:`make_qnet` - config -> ``(module, n_params)``; :func:`parameter_groups` - Adam groups;
* :func:`draw_circuit` - text drawing; :func:`to_pennylane_qnode` - export to PennyLane.
"""

from qdrl_torchrl.models.drawing import draw_circuit
from qdrl_torchrl.models.factory import (
    ARCHS,
    count_parameters,
    default_n_qubits,
    make_qnet,
    parameter_groups,
)
from qdrl_torchrl.models.mlp import MLP
from qdrl_torchrl.models.pennylane_backend import MissingExtraError, to_pennylane_qnode
from qdrl_torchrl.models.pqc import ReuploadingPQC
from qdrl_torchrl.models.value_module import QuantumValueModule

__all__ = [
    "ARCHS",
    "MLP",
    "MissingExtraError",
    "QuantumValueModule",
    "ReuploadingPQC",
    "count_parameters",
    "default_n_qubits",
    "draw_circuit",
    "make_qnet",
    "parameter_groups",
    "to_pennylane_qnode",
]
