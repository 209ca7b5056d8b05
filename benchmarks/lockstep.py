"""Cost per member of a lockstep group against single runs, and against the bare physics.

    python benchmarks/lockstep.py                               # 3x3 and 5x5; NN, PQC-1 L=36, PQC-3 L=24
    python benchmarks/lockstep.py --worlds 3x3 --arches nn --members 10 --iterations 1000

For each (world, arch) it trains, in this one process and one torch thread, a single run and a
lockstep group of ``--members`` seeds of the same config for ``--iterations`` iterations after a
1,000-step random warm-up (no solve threshold, so every run goes the whole way), with the
paper's evaluation protocol (every 100 iterations). Cost is **CPU seconds** of the process (the
honest figure on a shared machine), read from the runs' ``time/cpu_s`` scalars between the first
and the last log line, so the warm-up and start-up are left out; a group's cost is divided by its
members. ``bare`` is one gymnasium step of the world with random actions, measured beside them
(CPU ms). Printed per row: seconds per 1,000 iterations single and per member, their ratio, and
each against 1,000 bare steps.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir

from qdrl_torchrl.config import CONF_DIR, to_config
from qdrl_torchrl.plan import make_plan
from qdrl_torchrl.rundir import read_scalars
from qdrl_torchrl.training.loop import train, train_group
from train_step import bare_env_ms  # benchmarks/ is the script's directory

ARCHES = {"nn": "+model=nn-256x128", "pqc1": "+model=pqc1-L36", "pqc3": "+model=pqc3-L24"}


def plans_for(world: str, arch: str, iterations: int, seeds: list[int], root: Path, random_frames: int = 1000) -> list:
    overrides = [f"env={world}", ARCHES[arch], f"seed={seeds[0]}", f"max_iterations={iterations}",
                 f"init_random_frames={random_frames}", "progress=false", "env.solved_threshold=null"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        plan = make_plan(to_config(compose("config", overrides=overrides)))
    plans = []
    for seed in seeds:
        run_dir = root / f"seed{seed}"
        run_dir.mkdir(parents=True)
        (run_dir / "config.yaml").write_text(f"seed: {seed}\n")
        (run_dir / "meta.json").write_text("{}")
        plans.append(plan.with_run(run_dir, seed))
    return plans


def cpu_per_1000(run_dir: Path) -> float:
    """CPU seconds per 1,000 iterations between the run's first and last log line."""
    cpu = read_scalars(run_dir / "scalars" / "time" / "cpu_s.csv")
    steps, values = cpu["step"].to_numpy(), cpu["value"].to_numpy()
    return (values[-1] - values[0]) / (steps[-1] - steps[0]) * 1e3


def measure(world: str, arch: str, iterations: int, members: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        [single] = plans_for(world, arch, iterations, [0], root / "single")
        train(single)
        single_s = cpu_per_1000(single.run_dir)
        group = plans_for(world, arch, iterations, list(range(members)), root / "group")
        train_group(group)
        # the members share the process: each one's cpu_s is the group's
        member_s = cpu_per_1000(group[0].run_dir) / members
    kind, gym_id = single.config.env.kind, single.config.env.gym_id
    bare_s = statistics.median(bare_env_ms(kind, gym_id, clock=time.process_time) for _ in range(3))
    return {"world": world, "arch": arch, "single_s": single_s, "member_s": member_s, "bare_s": bare_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", nargs="+", default=["3x3", "5x5"])
    parser.add_argument("--arches", nargs="+", default=list(ARCHES), choices=list(ARCHES))
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--members", type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"CPU s per 1,000 iterations (one thread), K={args.members}, {args.iterations} iterations; "
          "bare = 1,000 gymnasium steps")
    print("| world | arch | single | per member | member / single | single / bare | member / bare |")
    print("|---|---|---|---|---|---|---|")
    for world in args.worlds:
        for arch in args.arches:
            r = measure(world, arch, args.iterations, args.members)
            print(f"| {r['world']} | {r['arch']} | {r['single_s']:.2f} | {r['member_s']:.2f} | "
                  f"{r['member_s'] / r['single_s']:.2f} | {r['single_s'] / r['bare_s']:.1f}x | "
                  f"{r['member_s'] / r['bare_s']:.1f}x |", flush=True)


if __name__ == "__main__":
    main()
