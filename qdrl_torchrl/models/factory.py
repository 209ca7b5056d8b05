"""Config -> Q-network: the one builder the training code calls, and Adam parameter groups."""

from __future__ import annotations

from collections.abc import Sequence

from torch import nn

from qdrl_torchrl.models.mlp import MLP, check_units
from qdrl_torchrl.models.pqc import BACKENDS, READOUTS, ReuploadingPQC
from qdrl_torchrl.models.value_module import QuantumValueModule

__all__ = ["ARCHS", "make_qnet", "parameter_groups", "count_parameters", "default_n_qubits"]

ARCHS = ("nn", "pqc1", "pqc3")
PQC_PARAMETER_NAMES = ("theta", "input_scale", "output_scale")


def count_parameters(module: nn.Module) -> int:
    """Number of trainable scalars."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def default_n_qubits(arch: str, n_features: int) -> int:
    """PQC-1: one qubit per feature; PQC-3: 3 qubits for 3 features (the static worlds), else
    one qubit per feature (12 for the dynamic world)."""
    if arch == "pqc3" and n_features == 3:
        return 3
    return n_features


def make_qnet(
    arch: str,
    n_features: int,
    n_actions: int,
    *,
    layers: int | None = None,
    units: Sequence[int] | None = None,
    n_qubits: int | None = None,
    readout: str = "single",
    backend: str = "fast",
) -> tuple[QuantumValueModule, int]:
    """Build the Q-network of SPEC.md section 2 as a ``QuantumValueModule``.

    Args:
        arch: ``"nn"`` (classical baseline), ``"pqc1"`` or ``"pqc3"``.
        n_features: observation length (3 in the static worlds, 12 in the dynamic one).
        n_actions: number of actions (3 for the Turtlebot worlds).
        layers: PQC layers ``L >= 1`` (required for a PQC, must be None for ``"nn"``).
        units: ``(u1, u2)`` hidden sizes (required for ``"nn"``, must be None for a PQC).
        n_qubits: PQC qubits; default :func:`default_n_qubits`.  PQC-1 needs ``n_features``.
        readout: PQC readout, ``"single"`` (``<Z_j> w_j``) or ``"pairs"`` (``<Z_2j Z_2j+1> w_j``).
        backend: PQC simulator, ``"fast"`` or ``"pennylane"`` (needs the ``pennylane`` extra).

    Returns:
        ``(module, n_params)``: the value module (``"observation"`` -> ``"action_value"``) and its
        number of trainable parameters.

    Example:
        >>> module, n = make_qnet("pqc3", 3, 3, layers=24)
        >>> n
        444
    """
    if arch not in ARCHS:
        raise ValueError(f"arch: expected one of {ARCHS}; got {arch!r}")
    for name, v in (("n_features", n_features), ("n_actions", n_actions)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name}: expected an int >= 1; got {v!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}; got {backend!r}")
    if readout not in READOUTS:
        raise ValueError(f"readout: expected one of {READOUTS}; got {readout!r}")
    if arch == "nn":
        if layers is not None:
            raise ValueError(f"layers: expected None for arch 'nn' (it takes units); got {layers!r}")
        if n_qubits is not None:
            raise ValueError(f"n_qubits: expected None for arch 'nn'; got {n_qubits!r}")
        if units is None:
            raise ValueError("units: expected a list of 2 positive ints (u1, u2) for arch 'nn'; got None")
        net = MLP(n_features, n_actions, check_units(units))
    else:
        if units is not None:
            raise ValueError(f"units: expected None for arch {arch!r} (it takes layers); got {units!r}")
        if layers is None or isinstance(layers, bool) or not isinstance(layers, int) or layers < 1:
            raise ValueError(f"layers: expected an int >= 1 for arch {arch!r}; got {layers!r}")
        if n_qubits is None:
            n_qubits = default_n_qubits(arch, n_features)
        if arch == "pqc1" and n_qubits != n_features:
            raise ValueError(
                f"n_qubits: expected n_qubits == n_features ({n_features}) for PQC-1; got {n_qubits!r}"
            )
        net = ReuploadingPQC(
            n_qubits, layers, arch, n_features, n_actions, readout=readout, backend=backend
        )
    module = QuantumValueModule(net)
    return module, count_parameters(module)


def parameter_groups(
    module: nn.Module,
    *,
    lr_nn: float = 1e-3,
    lr_input_scale: float = 1e-2,
    lr_theta: float = 1e-3,
    lr_output_scale: float = 1e-2,
) -> list[dict]:
    """Adam parameter groups by parameter name (SPEC.md section 3's learning rates as defaults).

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
