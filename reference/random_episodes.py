"""Episodes a uniformly random policy ends in 6,000 actions of the released env: the calibration
of ``env.robot=released`` (tests/data/released_random_episodes.csv, tests/test_envs_fidelity.py).

Run with the reference venv's python and the env clone on the path (README.md)::

    PYTHONPATH=$QDRL_REFERENCE_HOME/qdrl-turtlebot-env $PY reference/random_episodes.py > tests/data/released_random_episodes.csv

The actions are ``numpy.random.default_rng(seed).integers(3, size=6000)``, an episode ends on
the env's own ``done`` or after 200 actions; the test plays the same actions in our world.
"""

import sys

import numpy as np
import qturtle

ACTIONS, MAX_STEPS = 6000, 200

print("world,seed,actions,episodes")
for world in ("3x3", "4x4", "5x5"):
    for seed in (0, 1):
        env = qturtle.make(f"DEFAULT_{world}_V0")
        env.reset()
        episodes, length = 0, 0
        for action in np.random.default_rng(seed).integers(3, size=ACTIONS):
            _, _, done, _ = env.step(int(action))
            length += 1
            if done or length == MAX_STEPS:
                episodes, length = episodes + 1, 0
                env.reset()
        env.close()
        print(f"{world},{seed},{ACTIONS},{episodes}", flush=True)
        print(f"{world} seed {seed}: {episodes} episodes", file=sys.stderr)
