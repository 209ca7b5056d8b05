"""Cost of one DQN-shaped update of a circuit with depolarizing noise after every gate, next to
PennyLane's ``default.mixed`` and to the noise-free update (``docs/BENCHMARKS.md``, "Gate noise").

One update on a batch of 64 transitions, as ``benchmarks/shots.py``'s (the online network on
``s`` with autograd and on ``s'``, the target network on ``s'``, a Huber loss and its backward),
per agent:

* ``exact``: ``ReuploadingPQC`` (noise-free);
* ``noise``: ``NoisyPQC(noise=p)`` (the Pauli-basis simulation, exact values, autograd);
* ``noise, K stacked``: ``StackedNoisyPQC`` of ``--members`` agents (a lockstep group), one update
  for all of them, divided by ``K``;
* ``default.mixed``: the same noisy circuit typed gate by gate into PennyLane's mixed-state device
  (``qml.DepolarizingChannel`` after every gate, parameter broadcasting over the batch,
  ``diff_method="backprop"`` with torch), the library that does it slowly.

    python benchmarks/noise.py                  # the paper's two 3x3 circuits, 1 thread
    python benchmarks/noise.py --repeats 11 --skip-pennylane

Prints a markdown table of medians (ms) over ``--repeats`` updates after one warm-up
(``--repeats-pennylane`` for PennyLane, default 3) and the ratios.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from qdrl_torchrl.models import ReuploadingPQC, get_circuit  # noqa: E402
from qdrl_torchrl.models.noise import NoisyPQC, StackedNoisyPQC  # noqa: E402

CASES = {"pqc1-L36": ("pqc1", 36), "pqc3-L24": ("pqc3", 24)}  # 3 qubits, 3 features, 3 actions
BATCH = 64


def dqn_update(net, target, obs_shape: tuple[int, ...], gamma: float = 0.99) -> None:
    """One double-DQN loss and backward on random transitions (``obs_shape[:-1]`` states)."""
    s, s2 = torch.rand(obs_shape) * 2 - 1, torch.rand(obs_shape) * 2 - 1
    n_actions = net.spec.n_actions if hasattr(net, "spec") else 3
    a = torch.randint(n_actions, (*obs_shape[:-1], 1))
    q = net(s).gather(-1, a).squeeze(-1)
    with torch.no_grad():
        a2 = net(s2).argmax(-1, keepdim=True)
        y = torch.rand(obs_shape[:-1]) + gamma * target(s2).gather(-1, a2).squeeze(-1)
    torch.nn.functional.smooth_l1_loss(q, y, reduction="sum").backward()
    net.zero_grad(set_to_none=True)


class PennyLaneNoisy(torch.nn.Module):
    """``NoisyPQC``'s circuit on ``default.mixed``, gate by gate, a channel after every gate."""

    def __init__(self, net: NoisyPQC):
        super().__init__()
        import pennylane as qml

        from qdrl_torchrl.models.pennylane_backend import _measurements, circuit_ops

        self.spec, self.p = net.spec, net.noise
        self.theta = torch.nn.Parameter(net.theta.detach().clone())
        self.input_scale = torch.nn.Parameter(net.input_scale.detach().clone())
        self.output_scale = torch.nn.Parameter(net.output_scale.detach().clone())
        spec, p = self.spec, self.p

        @qml.qnode(qml.device("default.mixed", wires=spec.n_qubits), interface="torch", diff_method="backprop")
        def circuit(theta, input_scale, x):
            circuit_ops(qml, spec, theta, input_scale, x, noise=p)
            return _measurements(qml, spec)

        self.circuit = circuit

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        values = self.circuit(self.theta, self.input_scale, x)
        return torch.stack(list(values), -1).to(x.dtype) * self.output_scale


def timed(net, target, obs_shape, repeats: int) -> float:
    dqn_update(net, target, obs_shape)  # warm-up (caches, buffers)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        dqn_update(net, target, obs_shape)
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    p.add_argument("--noise", type=float, default=1e-3)
    p.add_argument("--members", type=int, default=10, help="K of the stacked column")
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--repeats-pennylane", type=int, default=3)
    p.add_argument("--skip-pennylane", action="store_true")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    k = args.members
    print(f"torch {torch.__version__}, {args.threads} thread(s), batch {BATCH}, p = {args.noise:g}, K = {k}")
    print(f"| circuit | exact, ms | noise, ms | noise, per member of {k} stacked, ms | default.mixed, ms "
          "| noise / exact | default.mixed / noise | single / stacked member |")
    print("|---|---|---|---|---|---|---|---|")
    for name in args.cases:
        circuit, layers = CASES[name]
        spec = get_circuit(circuit, n_layers=layers, n_features=3, n_actions=3)
        torch.manual_seed(0)
        exact = ReuploadingPQC(spec)
        noisy = NoisyPQC(spec, noise=args.noise)
        stacked = StackedNoisyPQC.from_modules([NoisyPQC(spec, noise=args.noise) for _ in range(k)])
        t_exact = timed(exact, copy.deepcopy(exact), (BATCH, 3), args.repeats)
        t_noise = timed(noisy, copy.deepcopy(noisy), (BATCH, 3), args.repeats)
        t_stacked = timed(stacked, copy.deepcopy(stacked), (k, BATCH, 3), args.repeats) / k
        if args.skip_pennylane:
            t_pl, pl, ratio = None, "-", "-"
        else:
            ref = PennyLaneNoisy(noisy)
            t_pl = timed(ref, copy.deepcopy(ref), (BATCH, 3), args.repeats_pennylane)
            pl, ratio = f"{t_pl:,.0f}", f"{t_pl / t_noise:,.0f}x"
        label = circuit.upper().replace("PQC", "PQC-")
        print(f"| {label} L={layers} | {t_exact:,.1f} | {t_noise:,.1f} | {t_stacked:,.1f} | {pl} | "
              f"{t_noise / t_exact:,.1f}x | {ratio} | {t_noise / t_stacked:,.1f}x |", flush=True)


if __name__ == "__main__":
    main()
