"""The simulated Turtlebot 2: loads its URDF, applies wheel velocities, reads its pose.

Facts in ``docs/PAPER.md`` section 2 (paper Sec. IV-A). The model (``turtlebot.urdf``) has five links:
base (cylinder r 0.176 m, 2.4 kg), two driven wheels (r 0.0352 m, the Kobuki value; 0.1 kg,
track 0.23 m, lateral friction 1.0) and two frictionless casters. The wheels run in pybullet
VELOCITY_CONTROL. ``model="released"`` (``env.robot=released``) loads ``turtlebot_released.urdf``
instead: the released code's collision body (plates reaching 0.2316 m from the centre) and wheel
radii (right 0.0350 m: the robot drifts right, about -0.24 degrees per forward action).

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

from qdrl_torchrl.fidelity import ROBOT_PHYSICS

#: Wheel target velocities (left, right) in rad/s per action.
WHEEL_VELOCITIES: dict[int, tuple[float, float]] = {0: (10.0, 10.0), 1: (5.0, -5.0), 2: (-5.0, 5.0)}
#: Maximum motor torque (N m) of the velocity motors; wheel-floor friction, not the motor, limits
#: the acceleration (any value from 1 to 50 N m gives the same motion).
MOTOR_FORCE = 10.0
#: ``env.robot`` -> (URDF file, footprint radius in m: every collision shape of the robot lies
#: inside this circle around the base origin, the physics it is simulated with by default:
#: ``qdrl_torchrl.fidelity.ROBOT_PHYSICS``). The released robot's drift shows only with the
#: released solver settings: with 15 solver iterations the solver's own yaw error is larger.
ROBOTS: dict[str, tuple[str, float, str]] = {
    name: (urdf, radius, ROBOT_PHYSICS[name])
    for name, urdf, radius in (("lean", "turtlebot.urdf", 0.176), ("released", "turtlebot_released.urdf", 0.2316))
}
#: The lean robot's footprint radius (m): its base cylinder.
BASE_RADIUS = ROBOTS["lean"][1]
#: Spawn height of the base origin (m).
SPAWN_HEIGHT = 0.05


def urdf_path(model: str = "lean") -> str:
    """Path of the packaged URDF of ``model`` (a key of :data:`ROBOTS`)."""
    return str(resources.files("qdrl_torchrl.envs").joinpath(ROBOTS[check_model(model)][0]))


def check_model(model) -> str:
    if model not in ROBOTS:
        raise ValueError(f"robot: expected one of {', '.join(ROBOTS)}; got {model!r}")
    return model


def yaw_from_quaternion(q) -> float:
    """Heading (rad, in (-pi, pi]) of a pybullet quaternion ``(x, y, z, w)``."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class Turtlebot:
    """A Turtlebot 2 in one pybullet client.

    Args:
        client: pybullet physics client id (every call goes to it).
        start: start pose ``(x, y, yaw)``; the base origin is spawned ``SPAWN_HEIGHT`` above it.
        model: ``"lean"`` or ``"released"`` (:data:`ROBOTS`).
    """

    LEFT, RIGHT = 0, 1  # joint indices of the wheels in turtlebot.urdf

    def __init__(self, client: int, start: tuple[float, float, float], model: str = "lean"):
        self.client = client
        self.model = check_model(model)
        self.footprint_radius = ROBOTS[model][1]
        x, y, yaw = start
        self.body = p.loadURDF(
            urdf_path(model),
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

    def move_to(self, start: tuple[float, float, float]) -> None:
        """Put the base origin ``SPAWN_HEIGHT`` above ``start`` (x, y, yaw), keeping the base's and
        the wheels' velocities: the released code's reset (``env.reset=released``)."""
        x, y, yaw = start
        q = p.getQuaternionFromEuler([0.0, 0.0, yaw])
        rot = np.asarray(p.getMatrixFromQuaternion(q), dtype=np.float64).reshape(3, 3)
        com = np.array([x, y, SPAWN_HEIGHT]) + rot @ self._com_offset  # pybullet places the inertial frame
        p.resetBasePositionAndOrientation(self.body, com.tolist(), q, physicsClientId=self.client)

    def motion_state(self) -> tuple:
        """The base's linear and angular velocity and the wheels' joint angles and velocities: what
        a released reset carries into the next episode."""
        linear, angular = p.getBaseVelocity(self.body, physicsClientId=self.client)
        wheels = tuple(p.getJointState(self.body, j, physicsClientId=self.client)[:2] for j in (self.LEFT, self.RIGHT))
        return tuple(linear), tuple(angular), wheels

    def set_motion_state(self, state: tuple) -> None:
        linear, angular, wheels = state
        p.resetBaseVelocity(self.body, list(linear), list(angular), physicsClientId=self.client)
        for joint, (angle, velocity) in zip((self.LEFT, self.RIGHT), wheels):
            p.resetJointState(self.body, joint, angle, velocity, physicsClientId=self.client)

    def pose(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Return ``(origin, rotation, yaw)``: base link origin (3,), rotation (3, 3), yaw."""
        pos, q = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        rot = np.asarray(p.getMatrixFromQuaternion(q), dtype=np.float64).reshape(3, 3)
        origin = np.asarray(pos, dtype=np.float64) - rot @ self._com_offset
        return origin, rot, yaw_from_quaternion(q)
