"""Speed of K circuits of one spec in one call (:class:`StackedReuploadingPQC`, lockstep training
of K seeds) against the same K single :class:`ReuploadingPQC` modules called one after the other.

Two figures per case, float32, one thread, medians over ``--repeats`` rounds (the two ways are
timed alternately within a round, so a load change hits both alike):

* update: a double-DQN-shaped learner step of every member (online forwards of ``s`` and ``s'``,
  a gradient-free target forward of ``s'``, one backward; no optimiser step), ``--batch`` states
  per member;
* acting: one observation per member, gradient-free (the acting caches warm, as between
  optimiser steps).

The ratio is the per-member cost stacked / single (below 1: the stack amortises).

    python benchmarks/stacked_circuit.py                     # all cases, K = 10, batch 64
    python benchmarks/stacked_circuit.py --cases 3q-pqc1-L36 --members 3
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from qdrl_torchrl.models import ReuploadingPQC, StackedReuploadingPQC
from qdrl_torchrl.models.pqc import spec_from_arguments

CASES = {
    # name: (n_qubits, n_layers, circuit, n_features); 3 actions
    "3q-pqc1-L36": (3, 36, "pqc1", 3),  # the 3x3 world's PQC-1
    "3q-pqc3-L24": (3, 24, "pqc3", 3),  # the 3x3 world's PQC-3
    "12q-pqc1-L24": (12, 24, "pqc1", 12),  # the dynamic world's PQC-1
}
GAMMA = 0.99


def _loss(q, q_next, q_target, action, reward):
    """Double-DQN TD loss of one member's batch: ``q (B, A)``, ``q_next``, ``q_target``."""
    a_next = q_next.argmax(-1, keepdim=True)
    y = reward + GAMMA * q_target.gather(-1, a_next).squeeze(-1)
    return (q.gather(-1, action).squeeze(-1) - y).square().mean()


def _update_singles(online, target, s, s2, action, reward):
    for k, (net, tgt) in enumerate(zip(online, target)):
        net.zero_grad(set_to_none=True)
        q, q_next = net(s[k]), net(s2[k])
        with torch.no_grad():
            q_target = tgt(s2[k])
        _loss(q, q_next, q_target, action[k], reward[k]).backward()


def _update_stacked(online, target, s, s2, action, reward):
    online.zero_grad(set_to_none=True)
    q, q_next = online(s), online(s2)
    with torch.no_grad():
        q_target = target(s2)
    sum(_loss(q[k], q_next[k], q_target[k], action[k], reward[k]) for k in range(q.shape[0])).backward()


def _act_singles(online, obs):
    with torch.no_grad():
        for k, net in enumerate(online):
            net(obs[k])


def _act_stacked(online, obs):
    with torch.no_grad():
        online(obs)


def _timed(fn) -> tuple[float, float]:
    """(wall, CPU) ms of one call; the CPU time (this process, user + system) is what a loaded
    machine leaves nearly unchanged, the wall time what an idle one shows."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return (time.perf_counter() - w0) * 1e3, (time.process_time() - c0) * 1e3


def _alternate(a, b, repeats: int, warmup: int) -> dict:
    """Median wall and CPU ms of ``a`` and of ``b``, timed alternately."""
    for _ in range(warmup):
        a(), b()
    ta, tb = [], []
    for _ in range(repeats):
        ta.append(_timed(a))
        tb.append(_timed(b))
    med = lambda ts, i: statistics.median(t[i] for t in ts)  # noqa: E731
    return {"singles_wall": med(ta, 0), "singles_cpu": med(ta, 1),
            "stacked_wall": med(tb, 0), "stacked_cpu": med(tb, 1)}


def run_case(name: str, n_members: int, batch: int, repeats: int) -> dict:
    """Medians (ms) of one case: K singles one after the other vs one stacked call."""
    n_qubits, n_layers, circuit, n_features = CASES[name]
    spec = spec_from_arguments(n_qubits, n_layers, circuit, n_features, 3)
    torch.manual_seed(0)
    online = [ReuploadingPQC(spec) for _ in range(n_members)]
    target = [ReuploadingPQC(spec) for _ in range(n_members)]
    st_online, st_target = StackedReuploadingPQC.from_modules(online), StackedReuploadingPQC.from_modules(target)
    s = torch.rand(n_members, batch, n_features) * 4 - 2
    s2 = torch.rand(n_members, batch, n_features) * 4 - 2
    action = torch.randint(0, 3, (n_members, batch, 1))
    reward = torch.rand(n_members, batch)
    obs = s[:, 0]
    big = n_qubits > 6
    upd = _alternate(lambda: _update_singles(online, target, s, s2, action, reward),
                     lambda: _update_stacked(st_online, st_target, s, s2, action, reward),
                     repeats if big else 10 * repeats, 1 if big else 5)
    act = _alternate(lambda: _act_singles(online, obs), lambda: _act_stacked(st_online, obs),
                     repeats if big else 50 * repeats, 2 if big else 20)
    return {"update": upd, "act": act}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    p.add_argument("--members", type=int, default=10)
    p.add_argument("--batch", type=int, default=64)
    p.add_argument("--repeats", type=int, default=5, help="rounds (x10 updates, x50 acts at 3 qubits)")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    torch.set_num_threads(a.threads)
    print(f"K = {a.members} members, batch {a.batch} per member, float32, {a.threads} thread(s); "
          "medians in ms of CPU time (wall time in brackets); ratio = per-member cost stacked / "
          "single, by CPU time (by wall time)")
    print()
    print("| case | what | K singles | stacked | ratio |")
    print("|---|---|---:|---:|---:|")
    for name in a.cases:
        r = run_case(name, a.members, a.batch, a.repeats)
        for what, m in r.items():
            print(f"| {name} | {what} | {m['singles_cpu']:.2f} ({m['singles_wall']:.2f}) | "
                  f"{m['stacked_cpu']:.2f} ({m['stacked_wall']:.2f}) | "
                  f"{m['stacked_cpu'] / m['singles_cpu']:.3f} ({m['stacked_wall'] / m['singles_wall']:.3f}) |",
                  flush=True)


if __name__ == "__main__":
    main()
