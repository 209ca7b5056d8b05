"""Hand-made run directories, written exactly per the run-directory contract (docs/ANALYSIS.md).

:func:`make_fixture_sweep` writes a small sweep whose statistics the tests compute by hand.
Static worlds use ``max_iterations=4000`` and ``eval_every=1000`` (evaluations at 0, 1000, ...,
4000) so the numbers stay small; the dynamic world ``max_iterations=1000``, ``eval_every=250``.

Static runs (threshold 10.5 for 3x3, 11.0 for 4x4); "never" = unsolved, counted as 4000:

=====  ===========  =======  ===================================
world  config       params   steps to solve, seeds 0..3
=====  ===========  =======  ===================================
3x3    nn (16;8)    227      1000, 2000, 3000, never
3x3    pqc1 L=36    444      1000, 1000, 2000, never
3x3    pqc1 L=39    480      1000, 1000, 1000, 2000
3x3    pqc3 L=24    444      2000, never, never, 3000   (2/4: <75%)
4x4    nn (256;128) 34307    2000, 3000                 (seeds 0, 1)
=====  ===========  =======  ===================================

Plus: ``3x3-nn-16x8-seed4`` incomplete (scalars, no summary), ``3x3-nn-16x8-seed5`` broken
(summary.json does not parse), Hydra ``.hydra/`` folders inside runs and a ``.submitit/`` folder
with a ``config.yaml`` (both must be ignored), a ``multirun.yaml`` in the root, and the dynamic world
(nn (256;128) seeds 0-2 and pqc1 L=24 seeds 0-1, rewards/goals in :data:`DYNAMIC`).
"""
from __future__ import annotations

import json
from pathlib import Path

import yaml

NN_PARAMS = {(8, 8): 131, (16, 8): 227, (16, 16): 387, (64, 32): 2435, (256, 128): 34307}
PQC_PARAMS = {("pqc1", 36): 444, ("pqc1", 39): 480, ("pqc3", 24): 444, ("pqc3", 26): 480}

#: seconds per iteration by arch (time/wall_s = rate * step): nn 20 s / 1k, PQC 500 s / 1k.
RATE = {"nn": 0.02, "pqc1": 0.5, "pqc3": 0.5}

THRESHOLD = {"3x3": 10.5, "4x4": 11.0, "5x5": 10.0, "dynamic": None}

# (env, arch, size token, layers, units, params) -> list of reward curves (one per seed)
# evaluated at 0, 1000, ...; a curve ends at its solving evaluation (value 11 > 10.5).
STATIC = {
    ("3x3", "nn", "16x8", None, (16, 8), 227): [
        [-2, 11], [-2, -1, 11], [-2, -1, 0, 11], [-2, -1, 0, 1, 2]],
    ("3x3", "pqc1", "L36", 36, None, 444): [
        [-3, 11], [-3, 11], [-3, -2, 11], [-3, -2, -1, 0, 1]],
    ("3x3", "pqc1", "L39", 39, None, 480): [
        [-3, 11], [-3, 11], [-3, 11], [-3, -2, 11]],
    ("3x3", "pqc3", "L24", 24, None, 444): [
        [-4, -3, 11], [-4, -3, -2, -1, 0], [-4, -3, -2, -1, 0], [-4, -3, -2, 11]],
    ("4x4", "nn", "256x128", None, (256, 128), 34307): [
        [-5, -4, 11.5], [-5, -4, -3, 11.5]],
}

#: Dynamic world: (arch, size, layers, units, params) -> per seed (rewards, goals) at 0..1000 / 250.
DYNAMIC = {
    ("nn", "256x128", None, (256, 128), 36611): [
        ([-20, -5, 5, 9, 8], [0, 2, 5, 8, 7]),
        ([-18, -4, 7, 11, 9], [0, 3, 6, 9, 8]),
        ([-22, -6, 3, 10, 10], [0, 1, 4, 7, 9]),
    ],
    ("pqc1", "L24", 24, None, 1191): [
        ([-30, -25, -10, -5, 0], [0, 0, 1, 3, 4]),
        ([-28, -20, -12, -3, 2], [0, 1, 2, 4, 6]),
    ],
}


def _csv(path: Path, points) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{s},{v}\n" for s, v in points))


def write_run(root: Path, env: str, arch: str, size: str, seed: int, rewards, *, goals=None,
              layers=None, units=None, params: int, eval_every: int, max_iterations: int,
              threshold: float | None, summary: bool | str = True, subdir: str = "",
              duplicate: tuple[int, float] | None = None) -> Path:
    """Write one run directory; ``summary`` False = incomplete, "broken" = unparseable JSON.

    ``rewards[k]`` is the mean eval reward at iteration ``k * eval_every``. A static run stops
    at its first evaluation above ``threshold``; its ``iterations`` is the last eval step.
    ``duplicate=(step, value)`` writes a stale line for ``step`` before the real one (what a restart
    that appended to the CSVs used to leave: the loader refuses it).
    """
    name = f"{env}-{arch}-{size}-seed{seed}"
    d = root / subdir / name if subdir else root / name
    (d / ".hydra").mkdir(parents=True, exist_ok=True)
    steps = [k * eval_every for k in range(len(rewards))]
    goals = goals if goals is not None else [10 if (threshold is not None and r > threshold) else 0
                                             for r in rewards]
    cfg = {
        "seed": seed, "layers": layers, "units": list(units) if units else None, "max_iterations": max_iterations,
        "arch": {"name": arch},
        "env": {"name": env, "solved_threshold": threshold, "max_iterations": max_iterations,
                "eval_every": eval_every, "eval_episodes": 10},
    }
    (d / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    (d / ".hydra" / "config.yaml").write_text("seed: 999\n")  # Hydra's copy: must be ignored
    meta = {"seed": seed, "run_name": name, "started": "2026-12-01T10:00:00",
            "command": f"python -m qdrl_torchrl.train env={env} arch={arch} seed={seed}",
            "versions": {"python": "3.12.0", "torch": "2.13.0", "torchrl": "0.14.1"},
            "eval_mode": "greedy"}
    (d / "meta.json").write_text(json.dumps(meta))
    sc = d / "scalars"
    rw = list(zip(steps, rewards))
    if duplicate is not None:  # stale value first, then the real one: the loader keeps the last
        rw.insert(steps.index(duplicate[0]), duplicate)
    _csv(sc / "eval" / "reward_mean.csv", rw)
    _csv(sc / "eval" / "reward_std.csv", [(s, 1.5) for s in steps])
    _csv(sc / "eval" / "goals.csv", list(zip(steps, goals)))
    _csv(sc / "eval" / "episode_length_mean.csv", [(s, 50.0) for s in steps])
    rate = RATE[arch]
    _csv(sc / "time" / "wall_s.csv", [(s, rate * s) for s in steps])
    _csv(sc / "time" / "env_s.csv", [(s, 0.3 * rate * s) for s in steps])
    _csv(sc / "time" / "learn_s.csv", [(s, 0.5 * rate * s) for s in steps])
    _csv(sc / "time" / "eval_s.csv", [(s, 0.2 * rate * s) for s in steps])
    _csv(sc / "train" / "loss.csv", [(s, 1e-05) for s in steps if s > 0])
    _csv(sc / "train" / "epsilon.csv", [(s, 0.5) for s in steps])
    if summary is False:
        return d
    if summary == "broken":
        (d / "summary.json").write_text('{"arch": "nn", "solved": tru')
        return d
    solved_at = next((s for s, r in zip(steps, rewards) if threshold is not None and r > threshold), None)
    best = max(range(len(rewards)), key=lambda k: rewards[k])
    summ = {
        "arch": arch, "env": env, "size": size, "layers": layers,
        "units": list(units) if units else None, "params": params,
        "seed": seed, "solved": solved_at is not None,
        "steps_to_solve": (solved_at if solved_at is not None else max_iterations) if threshold is not None else None,
        "best_eval_reward": float(rewards[best]), "best_eval_iteration": steps[best],
        "best_eval_goals": float(goals[best]), "final_eval_reward": float(rewards[-1]),
        "iterations": steps[-1], "max_iterations": max_iterations, "wall_time_s": rate * steps[-1],
        "complete": True,
    }
    (d / "summary.json").write_text(json.dumps(summ))
    return d


def make_fixture_sweep(root: str | Path, dynamic: bool = True, static: bool = True) -> Path:
    """Write the fixture sweep described in the module docstring under ``root``; returns it."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    (root / "multirun.yaml").write_text("hydra:\n  mode: MULTIRUN\n")
    (root / ".submitit" / "123").mkdir(parents=True, exist_ok=True)
    (root / ".submitit" / "123" / "config.yaml").write_text("seed: 1\n")
    if static:
        for (env, arch, size, layers, units, params), curves in STATIC.items():
            for seed, rewards in enumerate(curves):
                write_run(root, env, arch, size, seed, rewards, layers=layers, units=units,
                          params=params, eval_every=1000, max_iterations=4000,
                          threshold=THRESHOLD[env], subdir=f"static/{env}")
        common = dict(units=[16, 8], params=227, eval_every=1000, max_iterations=4000, threshold=10.5,
                      subdir="static/3x3")
        write_run(root, "3x3", "nn", "16x8", 4, [-2, -1], summary=False, **common)
        write_run(root, "3x3", "nn", "16x8", 5, [-2, 11], summary="broken", **common)
    if dynamic:
        for (arch, size, layers, units, params), seeds in DYNAMIC.items():
            for seed, (rewards, goals) in enumerate(seeds):
                write_run(root, "dynamic", arch, size, seed, rewards, goals=goals, layers=layers,
                          units=units, params=params, eval_every=250, max_iterations=1000,
                          threshold=None, subdir="dynamic/2026-12-01")
    return root


def write_way_run(root: Path, arch: str, layers: int, size: str, seed: int, rewards: list[float],
                  way: dict) -> Path:
    """A 3x3 circuit run (444 parameters, evaluated every 1000 of 3000 iterations) whose ``arch``
    config is updated with ``way`` (``{"noise": 0.001}``, ``{"shots": 1000, ...}``; ``{}``: exact)."""
    d = write_run(root, "3x3", arch, size, seed, rewards, layers=layers, params=444, eval_every=1000,
                  max_iterations=3000, threshold=10.5)
    cfg = yaml.safe_load((d / "config.yaml").read_text())
    cfg["arch"].update(way)
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    return d


def write_variant_runs(root: Path) -> None:
    """3x3 PQC-3 L=24 run three ways, two seeds each: exact values (solves at 1000), depolarizing
    noise p = 0.001 (at 2000) and 1000 shots with parameter shift (never, in 3000)."""
    ways = {"L24": ({}, [-2, 11]), "L24-p0.001": ({"noise": 0.001}, [-2, 5, 11]),
            "L24-N1000-shift": ({"shots": 1000, "gradient": "parameter_shift"}, [-2, 0, 1, 2])}
    for size, (way, rewards) in ways.items():
        for seed in (0, 1):
            write_way_run(root, "pqc3", 24, size, seed, rewards, way)
