"""The cost of portable kernels: CPU seconds per 1,000 training iterations, native against portable.

    python benchmarks/kernels.py                         # 3x3 and 5x5: NN (256;128), PQC-1 L=36, PQC-3 L=24
    python benchmarks/kernels.py --iterations 500 --repeats 3

Each (world, arch, kernels) trains in a process of its own (``kernels=portable`` sets
``MKL_CBWR`` and ``ATEN_CPU_CAPABILITY`` before torch loads), one torch thread, an untrained
fixed-seed policy after 64 random frames, one evaluation at iteration 0 only. The CPU seconds are
the run's own ``time/cpu_s`` between log points (every ``--window`` iterations, the first window
left out as warm-up): the median window, per 1,000 iterations; with ``--repeats``, the median
over processes (the two settings interleaved). Prints a Markdown table with the ratio
portable / native.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ARCHES = {"nn": "+model=nn-256x128", "pqc1": "+model=pqc1-L36", "pqc3": "+model=pqc3-L24"}
LABELS = {"nn": "NN (256;128)", "pqc1": "PQC-1 L=36", "pqc3": "PQC-3 L=24"}


def cpu_per_1000(world: str, arch: str, kernels: str, iterations: int, window: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        words = [f"env={world}", ARCHES[arch], "seed=0", f"max_iterations={iterations}", "init_random_frames=64",
                 f"eval.every={iterations * 10}", f"log_every={window}", "env.solved_threshold=null",
                 "progress=false", "torch_threads=1", f"kernels={kernels}", f"out_dir={out}"]
        done = subprocess.run([sys.executable, "-m", "qdrl_torchrl.train", *words], capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"{world} {arch} {kernels}: {done.stderr.strip().splitlines()[-1]}")
        [csv] = Path(out).glob("*/scalars/time/cpu_s.csv")
        points = [(int(s), float(v)) for s, v in (ln.split(",") for ln in csv.read_text().split())]
    steps = [b - a for (_, a), (_, b) in zip(points[1:], points[2:])]  # the first window: warm-up
    return statistics.median(steps) / window * 1000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", nargs="+", default=["3x3", "5x5"])
    parser.add_argument("--arches", nargs="+", default=list(ARCHES))
    parser.add_argument("--iterations", type=int, default=250)
    parser.add_argument("--window", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    print("| world | Q-network | native CPU s / 1k | portable CPU s / 1k | portable / native |")
    print("|---|---|---:|---:|---:|")
    for world in args.worlds:
        for arch in args.arches:
            got = {"native": [], "portable": []}
            for _ in range(args.repeats):
                for kernels in got:
                    got[kernels].append(cpu_per_1000(world, arch, kernels, args.iterations, args.window))
            native, portable = (statistics.median(got[k]) for k in ("native", "portable"))
            print(f"| {world} | {LABELS[arch]} | {native:.2f} | {portable:.2f} | {portable / native:.2f} |",
                  flush=True)


if __name__ == "__main__":
    main()
