"""Cost of one DQN-shaped update with finite shots and parameter-shift gradients, next to the
exact update (``docs/BENCHMARKS.md``, "Finite shots and parameter shift").

One update on a batch of 64 transitions: the online network on ``s`` (with autograd) and on
``s'`` (the double-DQN action), the target network on ``s'``, a Huber loss and its backward.

* ``exact``: ``ReuploadingPQC`` (exact expectation values, the hand-written exact backward);
* ``shots, exact gradient``: ``ShotPQC(shots=N, gradient="exact")`` (N-shot values, autograd);
* ``parameter shift``: ``ShotPQC(shots=N, gradient="parameter_shift")``: every value and every
  shifted circuit of every trainable rotation estimated from N shots;
* ``noise``: ``NoisyPQC(noise=--noise)`` (depolarizing after every gate, exact values, the density
  matrix in the Pauli basis; up to 6 qubits, so not at 12);
* ``parameter shift, per member of K``: the parameter-shift update on ``--members`` (K) batches of
  64 in one call, divided by K: what a lockstep group of K agents would pay per member if their
  shifted circuits were simulated as one batch (emulated with one parameter set: the simulation
  is per input state, so the cost does not depend on whose parameters a state has).  3 qubits
  only.

    python benchmarks/shots.py                       # the three cases of the table, 1 thread
    python benchmarks/shots.py --cases 3q-pqc3-L24 --repeats 11
    python benchmarks/shots.py --repeats-12q 1 --batch-12q 8   # a quick 12-qubit figure (x 64/8)

Prints a markdown table of medians (ms) over ``--repeats`` updates after one warm-up, the circuit
executions and shots of one update (``execution_counts``) and the ratio to the exact update.
12-qubit parameter-shift updates take minutes: ``--repeats-12q`` (default 1) and ``--batch-12q``
(default 64; a smaller batch is scaled linearly to 64, said in the table: the shifted circuits of
different inputs are independent, so the cost is linear in the batch).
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
from qdrl_torchrl.models.noise import NoisyPQC  # noqa: E402
from qdrl_torchrl.models.shots import ShotPQC, attach_counter, execution_counts  # noqa: E402

CASES = {  # name: (circuit, n_qubits = n_features, n_layers)
    "3q-pqc1-L36": ("pqc1", 3, 36),
    "3q-pqc3-L24": ("pqc3", 3, 24),
    "12q-pqc1-L24": ("pqc1", 12, 24),
}
BATCH = 64


def dqn_update(net, target, batch: int, gamma: float = 0.99) -> None:
    """One double-DQN loss and backward on random transitions of ``batch`` states."""
    f = net.spec.n_features
    s, s2 = torch.rand(batch, f) * 2 - 1, torch.rand(batch, f) * 2 - 1
    a = torch.randint(net.spec.n_actions, (batch, 1))
    q = net(s).gather(1, a).squeeze(1)
    with torch.no_grad():
        a2 = net(s2).argmax(1, keepdim=True)
        y = torch.rand(batch) + gamma * target(s2).gather(1, a2).squeeze(1)
    torch.nn.functional.smooth_l1_loss(q, y).backward()
    net.zero_grad(set_to_none=True)


def build(kind: str, spec, shots: int, noise: float = 1e-3):
    torch.manual_seed(0)
    if kind == "exact":
        net = ReuploadingPQC(spec)
    elif kind == "noise":
        net = NoisyPQC(spec, noise=noise)
    else:
        net = ShotPQC(spec, shots=shots, gradient="exact" if kind == "shots" else "parameter_shift")
    attach_counter(net)
    return net, copy.deepcopy(net)


def time_case(kind: str, spec, shots: int, batch: int, repeats: int, noise: float = 1e-3) -> tuple[float, dict]:
    net, target = build(kind, spec, shots, noise)
    dqn_update(net, target, batch)  # warm-up (caches, buffers)
    net.execution_counter.reset()
    target.execution_counter.reset()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        dqn_update(net, target, batch)
        times.append((time.perf_counter() - t0) * 1e3)
    counts = execution_counts(torch.nn.ModuleList([net, target]))
    per_update = {k: v // repeats for k, v in counts.items()}
    return statistics.median(times), per_update


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    p.add_argument("--shots", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=7, help="updates per 3-qubit case (median)")
    p.add_argument("--repeats-12q", type=int, default=1, help="parameter-shift updates at 12 qubits")
    p.add_argument("--batch-12q", type=int, default=BATCH, help="batch of the 12-qubit parameter-shift update")
    p.add_argument("--noise", type=float, default=1e-3, help="depolarizing p of the noise column")
    p.add_argument("--members", type=int, default=10, help="K of the per-member column")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s), batch {BATCH}, shots {args.shots}")
    print("| case | exact, ms | shots + exact gradient, ms | parameter shift, ms | parameter shift / exact "
          f"| executions per update (parameter shift) | shots per update | noise p={args.noise:g}, ms "
          f"| parameter shift, per member of {args.members} in one batch, ms | single / per member |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.cases:
        circuit, q, layers = CASES[name]
        spec = get_circuit(circuit, n_qubits=q, n_layers=layers, n_features=q, n_actions=3)
        big = q > 6
        exact, _ = time_case("exact", spec, args.shots, BATCH, args.repeats)
        shots, _ = time_case("shots", spec, args.shots, BATCH, args.repeats)
        batch = args.batch_12q if big else BATCH
        ps, counts = time_case("ps", spec, args.shots, batch, args.repeats_12q if big else args.repeats)
        noisy = "-" if big else f"{time_case('noise', spec, args.shots, BATCH, args.repeats, args.noise)[0]:,.1f}"
        if big:
            member, gain = "-", "-"
        else:
            k = args.members
            t_k = time_case("ps", spec, args.shots, k * BATCH, max(1, args.repeats // 2))[0] / k
            member, gain = f"{t_k:,.0f}", f"{ps / t_k:,.2f}x"
        scale = BATCH / batch
        note = f" (B={batch}, x {scale:g})" if scale != 1 else ""
        ps *= scale
        runs, n_shots = (int(counts["executions_total"] * scale), int(counts["shots_total"] * scale))
        print(f"| {q} qubits, {circuit.upper().replace('PQC', 'PQC-')} L={layers} | {exact:,.1f} | {shots:,.1f} | "
              f"{ps:,.0f}{note} | {ps / exact:,.0f}x | {runs:,} | {n_shots:,} | {noisy} | {member} | {gain} |",
              flush=True)


if __name__ == "__main__":
    main()
