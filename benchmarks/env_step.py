"""Time the Turtlebot worlds: ms per action and physics steps per second, with a breakdown.

Usage::

    python benchmarks/env_step.py                      # all four worlds, 2000 actions, 3 repeats
    python benchmarks/env_step.py worlds=3x3,dynamic actions=5000 repeats=5
    python benchmarks/env_step.py settings=pybullet   # pybullet's default solver settings

Each repeat runs ``actions`` random actions (seeded) through ``gymnasium.make(id)`` (the full
wrapper stack TorchRL sees), resetting on episode end; resets are included in ms/action. A
second, unwrapped pass with ``profile_phases(env)`` splits the step into physics stepping
(50 Bullet steps), moving obstacles, collision test and observation (pose, plus the lidar scan
in the dynamic world). Medians over repeats are printed; the machine is shared, so expect noise.
"""

from __future__ import annotations

import sys
import time

import gymnasium as gym
import numpy as np

import qdrl_torchrl  # noqa: F401  (registers the ids)
from qdrl_torchrl.envs import ENV_IDS, PhysicsSettings
from qdrl_torchrl.envs.profiling import profile_phases

#: ``settings=pybullet``: pybullet's defaults for what this package tunes (for comparison; the
#: contact breaking threshold is process-wide, so run it in its own process).
PYBULLET_DEFAULTS = PhysicsSettings(
    solver_iterations=50, cone_friction=True, contact_breaking_threshold=0.02, floor_friction=1.0
)


def _run(env, actions: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    # Forward-biased random policy (like an exploring agent) so episodes go somewhere.
    choice = rng.choice(3, size=actions, p=[0.6, 0.2, 0.2])
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in choice:
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    return time.perf_counter() - t0


def bench_world(world: str, actions: int, repeats: int, physics=None) -> dict[str, float]:
    env = gym.make(ENV_IDS[world], physics=physics)
    env.reset(seed=0)
    totals = [_run(env, actions, seed=r) / actions for r in range(repeats)]
    env.close()

    raw = gym.make(ENV_IDS[world], physics=physics).unwrapped
    parts: dict[str, list[float]] = {}
    for r in range(repeats):
        t = profile_phases(raw)
        _run(raw, actions, seed=r)
        n = t.pop("actions")
        for k, v in t.items():
            parts.setdefault(k, []).append(v / n)
    raw.close()
    out = {"total": float(np.median(totals)), "best": float(np.min(totals))}
    out.update({k: float(np.median(v)) for k, v in parts.items()})
    return out


def main(argv: list[str]) -> None:
    opts = dict(a.split("=", 1) for a in argv)
    worlds = opts.get("worlds", ",".join(ENV_IDS)).split(",")
    actions = int(opts.get("actions", 2000))
    repeats = int(opts.get("repeats", 3))
    settings = opts.get("settings", "package")
    if settings not in ("package", "pybullet"):
        raise SystemExit(f"unknown settings {settings!r}; expected package or pybullet")
    physics = PYBULLET_DEFAULTS if settings == "pybullet" else None
    unknown = set(opts) - {"worlds", "actions", "repeats", "settings"}
    if unknown:
        raise SystemExit(
            f"unknown option(s) {sorted(unknown)}; expected worlds=, actions=, repeats=, settings="
        )
    header = (
        f"{'world':8s} {'ms/action':>9s} {'best':>6s} {'physics':>8s} {'obstacl':>8s} "
        f"{'collis':>8s} "
        f"{'obs+lidar':>9s} {'phys steps/s':>12s}"
    )
    print(
        f"# {actions} actions x {repeats} repeats, settings={settings}; medians (best: fastest "
        "repeat); breakdown in ms per action"
    )
    print(header)
    for w in worlds:
        r = bench_world(w, actions, repeats, physics)
        steps_per_s = 50.0 / r["physics"]
        print(
            f"{w:8s} {r['total'] * 1e3:9.3f} {r['best'] * 1e3:6.3f} {r['physics'] * 1e3:8.3f} "
            f"{r['obstacles'] * 1e3:8.3f} {r['collision'] * 1e3:8.3f} "
            f"{r['observation'] * 1e3:9.3f} {steps_per_s:12.0f}"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
