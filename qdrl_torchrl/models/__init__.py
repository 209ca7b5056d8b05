"""Q-functions: data re-uploading PQCs described as data (fast exact simulator, PennyLane backend
and export), the classical baseline, and their TorchRL value-module wrapper.

Public API:

* :class:`CircuitSpec` - one re-uploading circuit as data; :func:`get_circuit` - a registered one
  (``pqc1``, ``pqc3``, ``pqc1_released``, ``pqc3_released``, ``hea``, ``alltoall``) sized for a
  world; :func:`register_circuit` - add one; :func:`circuit_from_config` - one from plain fields;
* :class:`ReuploadingPQC` - a spec as an ``nn.Module`` (observations -> Q-values);
  :class:`StackedReuploadingPQC` - K of them of one spec with a leading member axis;
* :class:`MLP` - the classical baseline;
* :class:`QuantumValueModule` - ``TensorDictModule`` ``"observation"`` -> ``"action_value"``;
* :func:`make_qnet` - config -> ``(module, n_params)``; :func:`model_label` - ``(arch, size)`` of
  a built network; :func:`parameter_groups` - Adam groups;
* :func:`draw_circuit` - text drawing; :func:`to_pennylane_qnode` - export to PennyLane.
"""

from qdrl_torchrl.models.circuits import (
    CircuitSpec,
    circuit_from_config,
    circuit_names,
    get_circuit,
    register_circuit,
)
from qdrl_torchrl.models.drawing import draw_circuit
from qdrl_torchrl.models.factory import (
    ARCHS,
    count_parameters,
    make_circuit,
    make_qnet,
    model_label,
    parameter_groups,
)
from qdrl_torchrl.models.mlp import MLP
from qdrl_torchrl.models.pennylane_backend import MissingExtraError, to_pennylane_qnode
from qdrl_torchrl.models.pqc import ReuploadingPQC
from qdrl_torchrl.models.stacked import StackedReuploadingPQC
from qdrl_torchrl.models.value_module import QuantumValueModule

__all__ = [
    "ARCHS",
    "CircuitSpec",
    "MLP",
    "MissingExtraError",
    "QuantumValueModule",
    "ReuploadingPQC",
    "StackedReuploadingPQC",
    "circuit_from_config",
    "circuit_names",
    "count_parameters",
    "draw_circuit",
    "get_circuit",
    "make_circuit",
    "make_qnet",
    "model_label",
    "parameter_groups",
    "register_circuit",
    "to_pennylane_qnode",
]
