"""Exact, batched, noise-free state-vector simulation of data re-uploading circuits.

Any :class:`~qdrl_torchrl.models.circuits.CircuitSpec` runs by one of two methods, each with a
hand-written backward that is exact (in float64 it agrees with PennyLane's ``default.qubit`` to
~1e-12); double backward is not supported.

* :mod:`~qdrl_torchrl.models.simulator.dense` (up to 5 qubits; chosen up to 4): encoding
  rotations as diagonal phases between fixed basis changes, a short chain of whole-batch
  operations;
* :mod:`~qdrl_torchrl.models.simulator.grouped` (any number of qubits): per-sample SU(2) gates
  fused per qubit and group, the entangler as one signed gather;
* :mod:`~qdrl_torchrl.models.simulator.common`: SU(2) as quaternions, the fixed matrices of a
  spec, and the :class:`~qdrl_torchrl.models.simulator.common.BufferPool` a module owns.

See ``docs/MODELS.md`` for why each method is fast where it is used.
"""

from qdrl_torchrl.models.simulator import common, dense, grouped
from qdrl_torchrl.models.simulator.common import BufferPool, axes_quaternions, block_quaternions, quat_mul
from qdrl_torchrl.models.simulator.dense import DENSE_MAX_QUBITS, DenseChain, DensePlan, StackedDenseChain
from qdrl_torchrl.models.simulator.grouped import (
    Entangler,
    GroupedChain,
    grouped_state,
    qubit_groups,
    stacked_grouped_state,
)

__all__ = [
    "BufferPool",
    "DENSE_MAX_QUBITS",
    "DenseChain",
    "DensePlan",
    "Entangler",
    "GroupedChain",
    "StackedDenseChain",
    "axes_quaternions",
    "block_quaternions",
    "common",
    "dense",
    "grouped",
    "grouped_state",
    "qubit_groups",
    "quat_mul",
    "stacked_grouped_state",
]
