"""The simulated Turtlebot 2: loads the lean URDF, applies wheel velocities, reads its pose.

Facts in ``docs/PAPER.md`` section 2 (paper Sec. IV-A). The model (``turtlebot.urdf``) has five links:
base (cylinder r 0.176 m, 2.4 kg), two driven wheels (r 0.0352 m, the Kobuki value; 0.1 kg,
track 0.23 m, lateral friction 1.0) and two frictionless casters. The wheels run in pybullet
VELOCITY_CONTROL:

====== ======================== ============ =============
action meaning                  left (rad/s) right (rad/s)
====== ======================== ============ =============
0      forward                  10           10
1      turn right (clockwise)   5            -5
2      turn left (anticlockw.)  -5           5
====== ======================== ============ =============
"""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pybullet as p

#: Wheel target velocities (left, right) in rad/s per action.
WHEEL_VELOCITIES: dict[int, tuple[float, float]] = {0: (10.0, 10.0), 1: (5.0, -5.0), 2: (-5.0, 5.0)}
#: Maximum motor torque (N m) of the velocity motors; wheel-floor friction, not the motor, limits
#: the acceleration (any value from 1 to 50 N m gives the same motion).
MOTOR_FORCE = 10.0
#: Base footprint radius (m): every collision shape of the robot lies inside this circle.
BASE_RADIUS = 0.176
#: Spawn height of the base origin (m).
SPAWN_HEIGHT = 0.05


def urdf_path() -> str:
    """Path of the packaged ``turtlebot.urdf``."""
    return str(resources.files("qdrl_torchrl.envs").joinpath("turtlebot.urdf"))


def yaw_from_quaternion(q) -> float:
    """Heading (rad, in (-pi, pi]) of a pybullet quaternion ``(x, y, z, w)``."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class Turtlebot:
    """A Turtlebot 2 in one pybullet client.

    Args:
        client: pybullet physics client id (every call goes to it).
        start: start pose ``(x, y, yaw)``; the base origin is spawned ``SPAWN_HEIGHT`` above it.
    """

    LEFT, RIGHT = 0, 1  # joint indices of the wheels in turtlebot.urdf

    def __init__(self, client: int, start: tuple[float, float, float]):
        self.client = client
        x, y, yaw = start
        self.body = p.loadURDF(
            urdf_path(),
            [x, y, SPAWN_HEIGHT],
            p.getQuaternionFromEuler([0.0, 0.0, yaw]),
            flags=p.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=client,
        )
        # pybullet reports the base's inertial frame; keep its offset to recover the link origin.
        self._com_offset = np.asarray(
            p.getDynamicsInfo(self.body, -1, physicsClientId=client)[3], dtype=np.float64
        )
        # Casters (fixed joints) get no motor; the default velocity motors of the wheels are
        # replaced by ours.
        self.stop()

    def apply_action(self, action: int) -> None:
        """Set the wheels' target velocities for ``action`` (0 forward, 1 right, 2 left)."""
        left, right = WHEEL_VELOCITIES[action]
        p.setJointMotorControlArray(
            self.body,
            [self.LEFT, self.RIGHT],
            p.VELOCITY_CONTROL,
            targetVelocities=[left, right],
            forces=[MOTOR_FORCE, MOTOR_FORCE],
            physicsClientId=self.client,
        )

    def stop(self) -> None:
        """Target velocity zero on both wheels."""
        p.setJointMotorControlArray(
            self.body,
            [self.LEFT, self.RIGHT],
            p.VELOCITY_CONTROL,
            targetVelocities=[0.0, 0.0],
            forces=[MOTOR_FORCE, MOTOR_FORCE],
            physicsClientId=self.client,
        )

    def pose(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Return ``(origin, rotation, yaw)``: base link origin (3,), rotation (3, 3), yaw."""
        pos, q = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        rot = np.asarray(p.getMatrixFromQuaternion(q), dtype=np.float64).reshape(3, 3)
        origin = np.asarray(pos, dtype=np.float64) - rot @ self._com_offset
        return origin, rot, yaw_from_quaternion(q)
