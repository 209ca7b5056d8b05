"""qdrl_torchrl: quantum deep reinforcement learning for robot navigation on TorchRL.

Importing the package registers the four Turtlebot navigation worlds with gymnasium
(``qdrl_torchrl/Turtlebot3x3-v0``, ``...4x4-v0``, ``...5x5-v0``, ``...Dynamic-v0``).
"""

from qdrl_torchrl.quiet import import_pybullet

import_pybullet()  # here, once: later imports of pybullet find it loaded and print nothing

from qdrl_torchrl.envs import register_envs  # noqa: E402

__version__ = "0.1.0"

register_envs()
