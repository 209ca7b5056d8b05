"""qdrl_torchrl: quantum deep reinforcement learning for robot navigation on TorchRL.

Importing the package registers the four Turtlebot navigation worlds with gymnasium
(``qdrl_torchrl/Turtlebot3x3-v0``, ``...4x4-v0``, ``...5x5-v0``, ``...Dynamic-v0``).

``qdrl_torchrl.load_run(run_dir)`` loads a trained run (``qdrl_torchrl.trained``: its typed config,
the trained Q-network as a ``TensorDictModule``, its circuit spec, the raw expectation values).
"""

from qdrl_torchrl.quiet import import_pybullet

import_pybullet()  # here, once: later imports of pybullet find it loaded and print nothing

from qdrl_torchrl.envs import register_envs  # noqa: E402

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__", "load_run", "TrainedRun"]


def __getattr__(name: str):  # torch and TorchRL load on first use, not on ``import qdrl_torchrl``
    if name in ("load_run", "TrainedRun"):
        from qdrl_torchrl import trained

        return getattr(trained, name)
    raise AttributeError(f"module 'qdrl_torchrl' has no attribute {name!r}")
