"""Speed of the PQC Q-functions: this package's fast simulator against PennyLane default.qubit,
and against another revision of this package.

One double-DQN update evaluates 3 batches of 64 states and backpropagates, so the figure of merit
is forward + backward of 192 states (float32, one thread by default); acting is one state under
``torch.no_grad``.  Every case runs in its own subprocess so that its peak memory is its own.

    python benchmarks/circuit.py                  # all cases, PennyLane too when installed
    python benchmarks/circuit.py --no-pennylane   # fast backend only
    python benchmarks/circuit.py --baseline main  # also git revision main's code, interleaved
    python benchmarks/circuit.py --device cuda    # on a GPU (peak = torch.cuda.max_memory_allocated)

Prints a markdown table (medians over ``--repeats`` runs after warm-up).  PennyLane's 12-qubit
figures are measured on ``--pl-states-12`` states (default 16) and scaled linearly to 192.  With
``--baseline REV`` the paper's circuits are also timed with that revision's package (extracted
with ``git archive``), in ``--rounds`` alternating subprocess pairs; the table gives the median
and range of the per-round medians of both.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

CASES = {
    # name: (n_qubits, n_layers, circuit)
    "3q-pqc1-L36": (3, 36, "pqc1"),
    "3q-pqc3-L24": (3, 24, "pqc3"),
    "3q-hea-L20": (3, 20, "hea"),
    "3q-alltoall-L20": (3, 20, "alltoall"),
    "12q-pqc1-L24": (12, 24, "pqc1"),
    "12q-pqc3-L16": (12, 16, "pqc3"),
    "12q-hea-L16": (12, 16, "hea"),
    "12q-alltoall-L16": (12, 16, "alltoall"),
}
TARGET_MS = {"3q-pqc1-L36": 3.0, "3q-pqc3-L24": 3.0, "3q-hea-L20": 5.0, "3q-alltoall-L20": 5.0,
             "12q-pqc1-L24": 500.0, "12q-pqc3-L16": 500.0, "12q-hea-L16": 600.0,
             "12q-alltoall-L16": 600.0}
BASELINE_CIRCUITS = ("pqc1", "pqc3")  # what older revisions can build
BATCH = 192
ROOT = Path(__file__).resolve().parent.parent


def _median_ms(fn, repeats: int, warmup: int, sync=lambda: None) -> tuple[float, float]:
    """(median, min) wall time in ms."""
    for _ in range(warmup):
        fn()
    sync()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        sync()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), min(times)


def run_case(name: str, backend: str, device: str, repeats: int, threads: int, n_states: int) -> dict:
    import torch

    torch.set_num_threads(threads)
    from qdrl_torchrl.models import ReuploadingPQC

    n_q, n_l, circuit = CASES[name]
    torch.manual_seed(0)
    net = ReuploadingPQC(n_q, n_l, circuit, n_q, 3, backend=backend).to(device)
    x = (torch.rand(n_states, n_q) * 4 - 2).to(device)
    cuda = device.startswith("cuda")
    sync = torch.cuda.synchronize if cuda else (lambda: None)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    def step():
        net.zero_grad(set_to_none=True)
        net(x).sum().backward()

    big = n_q > 6 or backend == "pennylane"
    if cuda:
        torch.cuda.reset_peak_memory_stats()
    out = {"case": name, "backend": backend, "device": device, "states": n_states}
    out["fwd_bwd_ms"], out["fwd_bwd_min_ms"] = _median_ms(step, repeats, 1 if big else 5, sync)
    if n_q <= 6:
        x1 = x[0]
        with torch.no_grad():
            out["act_ms"], out["act_min_ms"] = _median_ms(
                lambda: net(x1), repeats * (1 if backend == "pennylane" else 10), 5, sync
            )
    out["peak_mb"] = (
        torch.cuda.max_memory_allocated() / 2**20
        if cuda
        else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    )
    out["baseline_mb"] = 0.0 if cuda else rss0
    return out


def _spawn(args: list[str], pythonpath: str | None = None) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (pythonpath or str(ROOT), env.get("PYTHONPATH")) if p)
    res = subprocess.run(
        [sys.executable, __file__, *args], capture_output=True, text=True, check=False, env=env,
    )
    if res.returncode != 0:
        raise RuntimeError(f"case {args} failed:\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=0, help="default: 30 (3 qubits), 5 (12 qubits)")
    p.add_argument("--cases", nargs="*", default=list(CASES))
    p.add_argument("--no-pennylane", action="store_true")
    p.add_argument("--pl-states-12", type=int, default=16)
    p.add_argument("--baseline", help="a git revision to time side by side (e.g. main)")
    p.add_argument("--rounds", type=int, default=5, help="alternating rounds with --baseline")
    p.add_argument("--case", help=argparse.SUPPRESS)
    p.add_argument("--backend", default="fast", help=argparse.SUPPRESS)
    p.add_argument("--states", type=int, default=BATCH, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.case:  # child process: one measurement, JSON on stdout
        reps = a.repeats or (200 if CASES[a.case][0] <= 6 else 5)
        if a.backend == "pennylane":
            reps = 10 if CASES[a.case][0] <= 6 else 2
        print(json.dumps(run_case(a.case, a.backend, a.device, reps, a.threads, a.states)))
        return

    try:
        import pennylane  # noqa: F401

        have_pl = not a.no_pennylane
    except ImportError:
        have_pl = False
    import platform

    import torch

    print(f"# torch {torch.__version__}, {platform.processor() or platform.machine()}, "
          f"device {a.device}, threads {a.threads}, float32, batch {BATCH}\n")
    baseline_dir = _extract(a.baseline) if a.baseline else None
    rows, side_by_side = [], []
    for name in a.cases:
        common = ["--case", name, "--device", a.device, "--threads", str(a.threads)]
        if a.repeats:
            common += ["--repeats", str(a.repeats)]
        if baseline_dir and CASES[name][2] in BASELINE_CIRCUITS:
            runs = {"baseline": [], "this": []}
            for _ in range(a.rounds):
                runs["baseline"].append(_spawn(common, baseline_dir.name))
                runs["this"].append(_spawn(common))
            side_by_side.append((name, runs))
        fast = _spawn(common)
        pl = None
        if have_pl and a.device == "cpu":
            n_pl = BATCH if CASES[name][0] <= 6 else a.pl_states_12
            pl = _spawn(common + ["--backend", "pennylane", "--states", str(n_pl)])
            pl["fwd_bwd_ms_192"] = pl["fwd_bwd_ms"] * BATCH / n_pl
        rows.append((name, fast, pl))
        print(f"  measured {name}", file=sys.stderr)

    print("| case | fast fwd+bwd 192, ms: median (min) | target | fast act 1, ms: median (min) "
          "| PennyLane fwd+bwd 192, ms | speed-up (medians) | PennyLane act 1, ms | fast peak RSS, MB |")
    print("|---|---|---|---|---|---|---|---|")
    for name, fast, pl in rows:
        pl_ms = f"{pl['fwd_bwd_ms_192']:,.1f}" + ("" if pl["states"] == BATCH else f" (from {pl['states']})") if pl else "-"
        ratio = f"{pl['fwd_bwd_ms_192'] / fast['fwd_bwd_ms']:,.0f}x" if pl else "-"
        act = f"{fast['act_ms']:.3f} ({fast['act_min_ms']:.3f})" if "act_ms" in fast else "-"
        pl_act = f"{pl['act_ms']:.2f}" if pl and "act_ms" in pl else "-"
        mem = f"{fast['peak_mb']:,.0f} (baseline {fast['baseline_mb']:,.0f})"
        fb = f"{fast['fwd_bwd_ms']:,.2f} ({fast['fwd_bwd_min_ms']:,.2f})"
        print(f"| {name} | {fb} | {TARGET_MS[name]:,.0f} | {act} | {pl_ms} | {ratio} | {pl_act} | {mem} |")
    if side_by_side:
        print(f"\n| case | {a.baseline} fwd+bwd 192, ms: median of rounds (range); best | this tree: "
              "median (range); best | ratio of medians | ratio of bests |")
        print("|---|---|---|---|---|")
        for name, runs in side_by_side:
            meds = {k: [r["fwd_bwd_ms"] for r in v] for k, v in runs.items()}
            best = {k: min(r["fwd_bwd_min_ms"] for r in v) for k, v in runs.items()}
            med = {k: statistics.median(v) for k, v in meds.items()}
            cells = [f"{med[k]:,.2f} ({min(v):,.2f}-{max(v):,.2f}); {best[k]:,.2f}" for k, v in meds.items()]
            print(f"| {name} | {cells[0]} | {cells[1]} | {med['this'] / med['baseline']:.2f} "
                  f"| {best['this'] / best['baseline']:.2f} |")


def _extract(revision: str) -> tempfile.TemporaryDirectory:
    """The package as it is at ``revision``, in a temporary directory (removed at exit)."""
    tmp = tempfile.TemporaryDirectory(prefix="qdrl-baseline-")
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision, "qdrl_torchrl"],
                             capture_output=True, check=False)
    if archive.returncode != 0:
        sys.exit(f"error: --baseline {revision!r}: expected a git revision; got {archive.stderr.decode().strip()}")
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(tmp.name, filter="data")
    return tmp


if __name__ == "__main__":
    main()
