"""Time the single run's random warm-up: one ``buffer.extend`` per step (before) against the
chunks of ``training.loop.random_warm_up`` (now), side by side in one process.

Usage::

    python benchmarks/warm_up.py                 # 3x3, 5,000 random steps, 3 repeats of each
    python benchmarks/warm_up.py world=5x5 steps=2000 repeats=5

Each repeat builds the training env, collector and replay buffer of a run (``make_env``,
``make_collector``, ``make_replay_buffer``: the paper's 20,000-transition uniform buffer) and
fills the buffer with ``steps`` random steps, the two ways alternated (before, now, before, ...)
from the same seed; the two storages are checked equal. Prints ms per warm-up step (median over
repeats; environment steps and collector included, as a run pays them) and the ratio before / now.
"""

from __future__ import annotations

import statistics
import sys
import time

import torch

from qdrl_torchrl.envs import ENV_IDS
from qdrl_torchrl.training.components import make_collector, make_replay_buffer
from qdrl_torchrl.training.environments import make_env
from qdrl_torchrl.training.single import StopRequest, random_warm_up, seed_everything


class _NoBar:
    def update(self, n: int) -> None:
        pass


def _per_step(frames, buffer, n: int) -> None:
    """The warm-up before: one extend per step."""
    for _ in range(n):
        buffer.extend(next(frames))


def _fill(world: str, steps: int, chunked: bool) -> tuple[float, torch.Tensor]:
    seed_everything(0)
    env = make_env("turtlebot", ENV_IDS[world], max_episode_steps=200)
    env.set_seed(0)
    collector = make_collector(env, None, total_frames=steps + 1, init_random_frames=steps)
    buffer = make_replay_buffer(20_000, 64)
    frames = iter(collector)
    t0 = time.perf_counter()
    if chunked:
        random_warm_up(frames, buffer, steps, _NoBar(), StopRequest())
    else:
        _per_step(frames, buffer, steps)
    seconds = time.perf_counter() - t0
    stored = buffer[:steps]
    collector.shutdown()
    env.close()
    return seconds, stored


def main(argv: list[str]) -> None:
    opts = dict(a.split("=", 1) for a in argv)
    world, steps, repeats = opts.get("world", "3x3"), int(opts.get("steps", 5000)), int(opts.get("repeats", 3))
    torch.set_num_threads(1)
    times = {"before": [], "now": []}
    for _ in range(repeats):
        for name in times:
            seconds, stored = _fill(world, steps, chunked=name == "now")
            times[name].append(seconds)
            if name == "before":
                reference = stored
            elif not (stored == reference).all():
                sys.exit("error: the chunked warm-up stored other transitions than one extend per step")
    before, now = (statistics.median(times[k]) * 1000 / steps for k in ("before", "now"))
    print(f"{world}, {steps} random steps, median of {repeats}: before {before:.2f} ms/step, "
          f"now {now:.2f} ms/step, ratio {before / now:.2f}; storages equal")


if __name__ == "__main__":
    main(sys.argv[1:])
