"""CPU cost per member-iteration of a group of K seeds, against one bare physics action.

    python benchmarks/lockstep.py                                  # the whole table (hours on a quiet machine)
    python benchmarks/lockstep.py --worlds 3x3 --arches nn --members 1 10 --old /tmp/old34

For each (world, arch, K) it trains K seeds of one config (``loop.train`` for K = 1, else
``loop.train_group``) twice, for ``--long`` and ``--short`` iterations (after a 1,000-step random
warm-up, no solve threshold, so every run goes the whole way, with the paper's evaluation
protocol), each in a fresh process on one torch thread. The cost is the difference of the two
runs' process CPU seconds divided by ``K * (long - short)``: start-up, the warm-up and the first
evaluation cancel. ``bare`` is one gymnasium step of the world with random actions (CPU ms),
measured beside them; the ratio is cost / bare.

``--old PATH``: a checkout of an earlier commit (``git archive d745340 | tar -x -C /tmp/old34``);
its single run (K = 1) is measured beside this one's, in the same way, for a side-by-side row
(``--old-all``: its group of every K too).
``--repeats N``: each cost is the median of N pairs of runs. Load average and CPU model are printed
with the table (a shared machine inflates every figure; compare ratios within one table).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ARCHES = {"nn": "+model=nn-256x128", "pqc1": "+model=pqc1-L36", "pqc3": "+model=pqc3-L24"}
LABELS = {"nn": "NN (256;128)", "pqc1": "PQC-1 L=36", "pqc3": "PQC-3 L=24"}


def plans_for(world: str, arch: str, iterations: int, seeds: list[int], root: Path, random_frames: int = 1000) -> list:
    """The plans of seeds ``seeds`` of one config, each with a run dir under ``root``."""
    from hydra import compose, initialize_config_dir

    from qdrl_torchrl.config import CONF_DIR, to_config
    from qdrl_torchrl.plan import make_plan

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


def child(world: str, arch: str, members: int, iterations: int) -> None:
    """One measured run in this process: prints its training's CPU seconds as JSON."""
    import torch

    torch.set_num_threads(1)
    import qdrl_torchrl
    from qdrl_torchrl.training import loop

    with tempfile.TemporaryDirectory() as tmp:
        plans = plans_for(world, arch, iterations, list(range(members)), Path(tmp))
        cpu0 = time.process_time()
        if members == 1:
            loop.train(plans[0])
        else:
            group = getattr(loop, "train_group", None)
            if group is None:  # the code before one loop: the group's loop was lockstep's
                from qdrl_torchrl.training.lockstep import train_group as group
            group(plans)
        cpu = time.process_time() - cpu0
    print(json.dumps({"cpu_s": cpu, "package": str(Path(qdrl_torchrl.__file__).parent)}))


def run_child(world: str, arch: str, members: int, iterations: int, code: Path | None) -> float:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    if code is not None:  # the old checkout's package first on the path
        env["PYTHONPATH"] = f"{code}{os.pathsep}{env.get('PYTHONPATH', '')}"
    done = subprocess.run([sys.executable, str(HERE / "lockstep.py"), "--child", world, arch, str(members),
                           str(iterations)], env=env, cwd=HERE, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"the measured run failed ({world} {arch} K={members} {iterations}):\n{done.stderr[-3000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if code is not None and not result["package"].startswith(str(code)):
        raise SystemExit(f"--old {code}: the measured run imported {result['package']}; expected the old checkout's")
    return result["cpu_s"]


def cost(world: str, arch: str, members: int, long: int, short: int, code: Path | None, repeats: int) -> float:
    """Median CPU s per member-iteration: (long run - short run) / (K * (long - short))."""
    diffs = []
    for _ in range(repeats):
        diffs.append((run_child(world, arch, members, long, code) - run_child(world, arch, members, short, code))
                     / (members * (long - short)))
    return statistics.median(diffs)


def bare_s(world: str) -> float:
    """One bare physics action of the world (CPU s), the median of three measurements."""
    from hydra import compose, initialize_config_dir

    from qdrl_torchrl.config import CONF_DIR, to_config
    from train_step import bare_env_ms

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = to_config(compose("config", overrides=[f"env={world}"]))
    return statistics.median(bare_env_ms(cfg.env.kind, cfg.env.gym_id, clock=time.process_time)
                             for _ in range(3)) / 1e3


def cpu_model() -> str:
    """The CPU model, as meta.json records it (``qdrl_torchrl.kernels.cpu``)."""
    from qdrl_torchrl.kernels import cpu

    return cpu()["model"] or platform.processor() or "unknown"


def main() -> None:
    if sys.argv[1:2] == ["--child"]:
        world, arch, members, iterations = sys.argv[2:6]
        return child(world, arch, int(members), int(iterations))
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", nargs="+", default=["3x3", "5x5"])
    parser.add_argument("--arches", nargs="+", default=list(ARCHES), choices=list(ARCHES))
    parser.add_argument("--members", nargs="+", type=int, default=[1, 2, 5, 10, 20])
    parser.add_argument("--long", type=int, default=2000)
    parser.add_argument("--short", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--old", type=Path, default=None, help="a checkout of the code to compare K = 1 with")
    parser.add_argument("--old-all", action="store_true", help="with --old: an old row beside every K, not K = 1 only")
    args = parser.parse_args()
    if args.long <= args.short:
        raise SystemExit(f"--long {args.long}: expected more iterations than --short {args.short}")
    if args.old is not None and not (args.old / "qdrl_torchrl" / "__init__.py").is_file():
        raise SystemExit(f"--old {args.old}: expected a checkout with qdrl_torchrl/ at its top")
    print(f"CPU: {cpu_model()}; load average at start {os.getloadavg()[0]:.2f}; one torch thread; "
          f"cost = (CPU of {args.long} - CPU of {args.short} iterations) / (K * {args.long - args.short}), "
          f"median of {args.repeats}")
    print("| world | arch | K | code | CPU ms / member-iteration | bare action, ms | ratio | load |")
    print("|---|---|---|---|---|---|---|---|")
    for world in args.worlds:
        bare = bare_s(world)
        for arch in args.arches:
            rows = []
            for k in args.members:
                rows.append((k, "this", None))
                if args.old is not None and (k == 1 or args.old_all):
                    rows.append((k, "old", args.old))
            if args.old is not None and 1 not in args.members:
                rows.insert(0, (1, "old", args.old))
            for k, label, code in rows:
                c = cost(world, arch, k, args.long, args.short, code, args.repeats)
                print(f"| {world} | {LABELS[arch]} | {k} | {label} | {c * 1e3:.2f} | {bare * 1e3:.2f} | "
                      f"{c / bare:.2f}x | {os.getloadavg()[0]:.1f} |", flush=True)


if __name__ == "__main__":
    main()
