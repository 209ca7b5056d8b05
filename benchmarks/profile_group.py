"""A cProfile of one lockstep group: where a member-iteration's time goes.

    python benchmarks/profile_group.py                          # 3x3, NN (256;128), K=10, 1,500 it after 500 random
    python benchmarks/profile_group.py --arch pqc1 --world 5x5 --members 10 --top 30

Trains the group in this process on one torch thread (no solve threshold, the paper's evaluation
protocol) under ``cProfile`` and prints: the total, the calls that dominate by their own time,
and a split into pybullet (``stepSimulation`` and the other client calls), the learner (the loss's
forward, backward, Adam) and the rest (Python, tensordict, bookkeeping), each with its share.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import tempfile
import time
from pathlib import Path

import torch

from lockstep import ARCHES, cpu_model, plans_for  # benchmarks/ is the script's directory
from qdrl_torchrl.training.loop import train_group


def own_time_by(stats: pstats.Stats, match) -> tuple[float, int]:
    """Own (``tottime``) seconds and calls of the profiled functions ``match(file, name)`` picks."""
    total, calls = 0.0, 0
    for (file, _, name), (_, ncalls, tottime, _, _) in stats.stats.items():
        if match(file, name):
            total += tottime
            calls += ncalls
    return total, calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="3x3")
    parser.add_argument("--arch", default="nn", choices=list(ARCHES))
    parser.add_argument("--members", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=1500)
    parser.add_argument("--random-frames", type=int, default=500)
    parser.add_argument("--top", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        plans = plans_for(args.world, args.arch, args.iterations, list(range(args.members)), Path(tmp),
                          random_frames=args.random_frames)
        profile = cProfile.Profile(time.process_time)  # CPU seconds: the machine may be shared
        cpu0, wall0 = time.process_time(), time.perf_counter()
        profile.enable()
        train_group(plans)
        profile.disable()
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    stats = pstats.Stats(profile)
    total = stats.total_tt
    member_iterations = args.members * args.iterations
    print(f"{args.world}, {args.arch}, K={args.members}: {args.random_frames} random + {args.iterations} iterations; "
          f"CPU {cpu:.1f} s, wall {wall:.1f} s, profiled {total:.1f} s; {cpu / member_iterations * 1e3:.2f} CPU ms "
          f"per member-iteration; load average {os.getloadavg()[0]:.2f}; CPU {cpu_model()}")
    physics, n_physics = own_time_by(stats, lambda f, n: "pybullet" in n or n.startswith(("stepSimulation",
                                                                                          "rayTestBatch")))
    backward, _ = own_time_by(stats, lambda f, n: "run_backward" in n or "_engine_run_backward" in n)
    adam, _ = own_time_by(stats, lambda f, n: "adam" in f.lower() and "torch" in f)
    mm, _ = own_time_by(stats, lambda f, n: any(f"torch.{op}" in n for op in ("baddbmm", "bmm", "addmm", "matmul")))
    print("| part | s | share |\n|---|---|---|")
    for name, seconds in (("pybullet (its C calls)", physics), ("learner: matmuls (baddbmm, bmm, addmm)", mm),
                          ("learner: backward", backward), ("learner: Adam (Python and kernels)", adam),
                          ("rest: Python, tensordict, bookkeeping", total - physics - mm - backward - adam)):
        print(f"| {name} | {seconds:.1f} | {seconds / total:.0%} |")
    print(f"(pybullet: {n_physics} calls)")
    out = io.StringIO()
    pstats.Stats(profile, stream=out).sort_stats("tottime").print_stats(args.top)
    print(out.getvalue())
    out = io.StringIO()
    pstats.Stats(profile, stream=out).sort_stats("cumulative").print_stats(args.top)
    print(out.getvalue())


if __name__ == "__main__":
    main()
