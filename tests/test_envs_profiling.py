"""The step-phase profiler used by benchmarks/env_step.py times from outside and changes nothing."""

from __future__ import annotations

import numpy as np

from qdrl_torchrl.envs import TurtlebotNavEnv
from qdrl_torchrl.envs.profiling import PHASES, profile_phases


def rollout(env, actions):
    out = [env.reset(seed=5)[0]]
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(int(a))
        out += [obs, reward, terminated]
        if terminated:
            out.append(env.reset()[0])
    return out


def test_profiled_steps_are_timed_counted_and_unchanged():
    actions = np.random.default_rng(0).choice(3, size=60, p=[0.6, 0.2, 0.2])
    plain, profiled = TurtlebotNavEnv("dynamic"), TurtlebotNavEnv("dynamic")
    timings = profile_phases(profiled)
    expected, got = rollout(plain, actions), rollout(profiled, actions)
    assert len(expected) == len(got) and all(np.array_equal(a, b) for a, b in zip(expected, got))
    assert timings["actions"] == 60
    assert all(timings[phase] > 0 for phase in PHASES)
    # a second call starts from zero and does not stack timers on timers
    again = profile_phases(profiled)
    profiled.reset(seed=0)
    profiled.step(1)
    assert again["actions"] == 1 and timings["actions"] == 60
    plain.close()
    profiled.close()
