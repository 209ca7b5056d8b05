"""Where the time of ``TurtlebotNavEnv.step`` goes, measured from outside the env (benchmarks).

``profile_phases(env)`` wraps the parts that ``step`` calls on one env instance with timers and
returns the dict they add seconds to; the env's own code carries no instrumentation. Calling it
again starts a fresh dict (the timers wrap the original methods, never each other)::

    env = gym.make("qdrl_torchrl/TurtlebotDynamic-v0").unwrapped
    timings = profile_phases(env)
    ...  # reset and step as usual
    ms_physics = timings["physics"] / timings["actions"] * 1e3
"""

from __future__ import annotations

import functools
from time import perf_counter

#: phase -> the (attribute of the env, method) calls it is made of; "" is the env itself.
PHASES = {
    "physics": (("robot", "apply_action"), ("scene", "step_physics")),
    "obstacles": (("scene", "advance_moving"),),
    "collision": (("robot", "pose"), ("scene", "in_collision")),  # pose also runs at reset
    "observation": (("task", "evaluate"), ("", "_observation")),  # reward, pose, lidar scan
}


def _timed(method, timings: dict, phase: str, counts_action: bool):
    @functools.wraps(method)
    def timed(*args, **kwargs):
        t0 = perf_counter()
        out = method(*args, **kwargs)
        timings[phase] += perf_counter() - t0
        if counts_action:
            timings["actions"] += 1
        return out

    return timed


def profile_phases(env) -> dict[str, float]:
    """Time ``env``'s step phases from now on: seconds per phase of :data:`PHASES` and the
    number of ``"actions"`` (``pose`` and ``_observation`` also run once per reset)."""
    timings = {**dict.fromkeys(PHASES, 0.0), "actions": 0}
    for phase, calls in PHASES.items():
        for owner_name, name in calls:
            owner = getattr(env, owner_name) if owner_name else env
            method = getattr(owner, name)
            method = getattr(method, "__wrapped__", method)
            setattr(owner, name, _timed(method, timings, phase, counts_action=name == "apply_action"))
    return timings
