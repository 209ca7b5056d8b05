"""Builds a :class:`~qdrl_torchrl.envs.worlds.World` into one pybullet client and runs it.

The scene owns: the physics settings, the floor, walls and obstacles (static, mass 0), the moving
cylinders (kinematic, moved once per action), the goal disc (visual only), the collision test and
the top-down camera. Every pybullet call goes to the scene's client id.

Speed (what Bullet spends its time on, and what we do about it):

* One ``stepSimulation`` call per action runs the 50 physics steps of dt = 0.01 s
  (``fixedTimeStep = 0.5``, ``numSubSteps = 50``): the same 50 Bullet steps as 50 calls, bit for
  bit, without 49 round trips through the command interface.
* ``numSolverIterations = 15`` (pybullet's default is 50) and pyramid friction
  (``enableConeFriction = 0``): the solver is most of Bullet's time (contact and motor rows
  times iterations). Fewer iterations leave the wheel-floor friction less converged, so the
  robot slips longer when an action changes the wheel velocities; a floor friction of 1.2
  (wheel 1.0 x floor 1.2: Bullet multiplies) gives back the grip. With these, every motion of
  ``robot_motion_reference.csv`` stays within 9 % of the released model (10 iterations: a
  turn after a forward action turns 39 instead of 40.5 degrees, below the 40-50 band).
* ``contactBreakingThreshold = 0.005`` (Bullet's default 0.02): fewer stale contact points
  per rolling wheel in the solver. Bullet keeps it in a process-wide global (see
  :class:`PhysicsSettings`).
* The floor is a plane (cheap convex-plane contacts) and the robot's base cylinder never tests
  against it (``setCollisionFilterPair``): only the two wheels and two casters touch the floor.
  Walls and obstacles are separate static bodies, so the broadphase skips them unless the robot
  is next to one.
* Collision test without contact lists: a vectorised 2-D distance from the robot's footprint
  circle to every obstacle footprint picks the few bodies within 5 cm, and only those get a
  ``getClosestPoints`` query (none at all in open space).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from qdrl_torchrl.envs.robot import BASE_RADIUS
#: ``env.cylinders``: a cylinder obstacle's collision shape, the true cylinder or the released
#: code's sphere of the cylinder's radius centred at half its height.
CYLINDER_SHAPES = ("cylinder", "sphere")
from qdrl_torchrl.envs.worlds import GOAL_RADIUS, HEIGHT, World

_FLOOR_RGBA = (0.93, 0.93, 0.90, 1.0)
_WALL_RGBA = (0.35, 0.35, 0.38, 1.0)
_BOX_RGBA = (0.55, 0.45, 0.35, 1.0)
_CYL_RGBA = (0.35, 0.50, 0.70, 1.0)
_MOVING_RGBA = (0.90, 0.45, 0.10, 1.0)
_GOAL_RGBA = (0.20, 0.75, 0.30, 1.0)


@dataclass(frozen=True)
class PhysicsSettings:
    """Bullet settings. ``time_step`` and ``steps_per_action`` are the paper's facts (Sec. IV-A); the rest is speed.

    Attributes:
        time_step: physics step dt (s), 0.01 (100 Hz).
        steps_per_action: physics steps per action, 50 (0.5 s).
        solver_iterations: constraint solver iterations per step (pybullet default 50).
        cone_friction: Bullet's cone friction (pybullet default) or the cheaper pyramid (False).
        floor_friction: lateral friction of the floor (the wheels have 1.0; Bullet multiplies).
        gravity: m/s^2 along z.
        contact_breaking_threshold: Bullet keeps a contact point while its separation stays
            below this (m; Bullet's default 0.02). A rolling wheel leaves old points behind that
            stay in the solver until they drift this far; 0.005 keeps 1 point per wheel instead
            of 3-4 (a third less solver work). NOTE: Bullet holds this in a process-wide global
            read when a contact manifold is created, so every Scene sets it before it builds.
        collision_distance: robot and an obstacle collide when their closest distance is at or
            below this (m): touching or penetrating.
    """

    time_step: float = 0.01
    steps_per_action: int = 50
    solver_iterations: int = 15
    cone_friction: bool = False
    floor_friction: float = 1.2
    gravity: float = -9.81
    contact_breaking_threshold: float = 0.005
    collision_distance: float = 0.0

    @property
    def action_duration(self) -> float:
        return self.time_step * self.steps_per_action


#: ``env.physics``: ``fast``, this package's settings (the defaults above); ``released``, the
#: released code's, which are pybullet's defaults (50 solver iterations, cone friction, floor
#: friction 1.0, contact breaking threshold 0.02 m). The released collision test (a contact point
#: between robot and obstacle after the action's steps) fires when they touch, as ours does: with
#: the released robot, a uniformly random policy ends as many episodes in 6,000 actions in both
#: (docs/ENVIRONMENTS.md, "The released world").
PHYSICS: dict[str, PhysicsSettings] = {
    "fast": PhysicsSettings(),
    "released": PhysicsSettings(solver_iterations=50, cone_friction=True, floor_friction=1.0,
                                contact_breaking_threshold=0.02),
}


class MovingObstacles:
    """Kinematic state of the moving cylinders: positions, velocities, end point headed for.

    Each cylinder moves at constant velocity; once per action (after the physics steps) it jumps
    by ``velocity * dt`` and is checked: within its tolerance of the end point it heads for, its
    velocity is negated and it heads for the other end point.
    """

    def __init__(self, world: World):
        self._specs = world.moving
        n = len(self._specs)
        self._a = np.array([m.a for m in self._specs], dtype=np.float64).reshape(n, 2)
        self._b = np.array([m.b for m in self._specs], dtype=np.float64).reshape(n, 2)
        self._tol = np.array([m.turn_tolerance for m in self._specs], dtype=np.float64)
        self.radii = np.array([m.r for m in self._specs], dtype=np.float64)
        self.reset()

    def __len__(self) -> int:
        return len(self._specs)

    def reset(self) -> None:
        """Back to the start positions, heading for A."""
        n = len(self._specs)
        self.positions = np.array([m.start for m in self._specs], dtype=np.float64).reshape(n, 2)
        self.velocities = np.array([m.velocity for m in self._specs], dtype=np.float64).reshape(
            n, 2
        )
        self.heading_for_a = np.ones(n, dtype=bool)

    def advance(self, dt: float) -> None:
        """Move every cylinder by ``velocity * dt`` and turn those at their end point."""
        if not len(self._specs):
            return
        self.positions += self.velocities * dt
        target = np.where(self.heading_for_a[:, None], self._a, self._b)
        turn = np.hypot(*(self.positions - target).T) < self._tol
        if turn.any():
            self.velocities[turn] *= -1.0
            self.heading_for_a[turn] = ~self.heading_for_a[turn]

    def get_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.positions.copy(), self.velocities.copy(), self.heading_for_a.copy()

    def set_state(self, state) -> None:
        pos, vel, head = state
        self.positions, self.velocities, self.heading_for_a = pos.copy(), vel.copy(), head.copy()


class Scene:
    """A world built into pybullet client ``client`` (which the caller connected).

    ``footprint_radius``: the robot's (m), within which of an obstacle's footprint the collision
    test asks pybullet; ``cylinders``: a cylinder's collision shape (:data:`CYLINDER_SHAPES`)."""

    def __init__(self, client: int, world: World, settings: PhysicsSettings | None = None, *,
                 footprint_radius: float = BASE_RADIUS, cylinders: str = "cylinder"):
        if cylinders not in CYLINDER_SHAPES:
            raise ValueError(f"cylinders: expected one of {', '.join(CYLINDER_SHAPES)}; got {cylinders!r}")
        self.cylinders = cylinders
        self.client = client
        self.world = world
        self.settings = settings or PhysicsSettings()
        s = self.settings
        c = client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0.0, 0.0, s.gravity, physicsClientId=c)
        p.setPhysicsEngineParameter(
            fixedTimeStep=s.action_duration,
            numSubSteps=s.steps_per_action,
            numSolverIterations=s.solver_iterations,
            enableConeFriction=int(s.cone_friction),
            deterministicOverlappingPairs=1,
            contactBreakingThreshold=s.contact_breaking_threshold,
            physicsClientId=c,
        )
        sx, sy = world.size

        # Floor: collision plane at z = 0, drawn as a thin box over the world.
        self.floor = p.createMultiBody(
            0.0,
            p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c),
            p.createVisualShape(
                p.GEOM_BOX,
                halfExtents=[sx / 2.0 + 0.1, sy / 2.0 + 0.1, 0.005],
                visualFramePosition=[sx / 2.0, sy / 2.0, -0.005],
                rgbaColor=_FLOOR_RGBA,
                physicsClientId=c,
            ),
            physicsClientId=c,
        )
        p.changeDynamics(self.floor, -1, lateralFriction=s.floor_friction, physicsClientId=c)

        boxes = [(b, _WALL_RGBA) for b in world.walls] + [(b, _BOX_RGBA) for b in world.boxes]
        self.box_ids = [self._box(b.x, b.y, b.hx, b.hy, rgba) for b, rgba in boxes]
        self._box_geom = np.array([(b.x, b.y, b.hx, b.hy) for b, _ in boxes], dtype=np.float64)
        self.cylinder_ids = [self._cylinder(o.x, o.y, o.r, _CYL_RGBA) for o in world.cylinders]
        self._cyl_geom = np.array(
            [(o.x, o.y, o.r) for o in world.cylinders], dtype=np.float64
        ).reshape(-1, 3)

        self.moving = MovingObstacles(world)
        self.moving_ids = [
            self._cylinder(m.start[0], m.start[1], m.r, _MOVING_RGBA) for m in world.moving
        ]

        self.goal_marker = p.createMultiBody(
            0.0,
            -1,
            p.createVisualShape(
                p.GEOM_CYLINDER,
                radius=GOAL_RADIUS,
                length=0.004,
                rgbaColor=_GOAL_RGBA,
                physicsClientId=c,
            ),
            basePosition=[world.goals[0][0], world.goals[0][1], 0.002],
            physicsClientId=c,
        )
        #: robot footprint radius + slack within which a body gets an exact distance query
        self._near = float(footprint_radius) + 0.05

    # -- building ---------------------------------------------------------------------------
    def _box(self, x, y, hx, hy, rgba) -> int:
        he = [hx, hy, HEIGHT / 2.0]
        c = self.client
        return p.createMultiBody(
            0.0,
            p.createCollisionShape(p.GEOM_BOX, halfExtents=he, physicsClientId=c),
            p.createVisualShape(p.GEOM_BOX, halfExtents=he, rgbaColor=rgba, physicsClientId=c),
            basePosition=[x, y, HEIGHT / 2.0],
            physicsClientId=c,
        )

    def _cylinder(self, x, y, r, rgba) -> int:
        c = self.client
        shape = (p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=HEIGHT, physicsClientId=c)
                 if self.cylinders == "cylinder" else p.createCollisionShape(p.GEOM_SPHERE, radius=r, physicsClientId=c))
        return p.createMultiBody(
            0.0,
            shape,
            p.createVisualShape(
                p.GEOM_CYLINDER, radius=r, length=HEIGHT, rgbaColor=rgba, physicsClientId=c
            ),
            basePosition=[x, y, HEIGHT / 2.0],
            physicsClientId=c,
        )

    def exclude_from_floor(self, body: int, link: int = -1) -> None:
        """No contacts between ``body``'s ``link`` and the floor."""
        p.setCollisionFilterPair(body, self.floor, link, -1, 0, physicsClientId=self.client)

    # -- running ----------------------------------------------------------------------------
    def step_physics(self) -> None:
        """The physics steps of one action (one call, ``steps_per_action`` Bullet steps)."""
        p.stepSimulation(physicsClientId=self.client)

    def place_moving(self) -> None:
        """Put the moving cylinders' bodies at their kinematic positions."""
        c = self.client
        for body, (x, y) in zip(self.moving_ids, self.moving.positions):
            p.resetBasePositionAndOrientation(
                body, [x, y, HEIGHT / 2.0], [0.0, 0.0, 0.0, 1.0], physicsClientId=c
            )

    def advance_moving(self) -> None:
        """Move the moving cylinders by one action's duration (kinematic jump)."""
        if self.moving_ids:
            self.moving.advance(self.settings.action_duration)
            self.place_moving()

    def place_goal(self, goal: tuple[float, float]) -> None:
        p.resetBasePositionAndOrientation(
            self.goal_marker,
            [goal[0], goal[1], 0.002],
            [0.0, 0.0, 0.0, 1.0],
            physicsClientId=self.client,
        )

    def nearby_bodies(self, x: float, y: float) -> list[int]:
        """Bodies whose footprint comes within the robot's footprint radius + 5 cm of ``(x, y)``."""
        near = []
        g = self._box_geom
        dx = np.maximum(np.abs(g[:, 0] - x) - g[:, 2], 0.0)
        dy = np.maximum(np.abs(g[:, 1] - y) - g[:, 3], 0.0)
        for i in np.flatnonzero(dx * dx + dy * dy < self._near**2):
            near.append(self.box_ids[i])
        if len(self._cyl_geom):
            g = self._cyl_geom
            d = np.hypot(g[:, 0] - x, g[:, 1] - y) - g[:, 2]
            for i in np.flatnonzero(d < self._near):
                near.append(self.cylinder_ids[i])
        if self.moving_ids:
            m = self.moving.positions
            d = np.hypot(m[:, 0] - x, m[:, 1] - y) - self.moving.radii
            for i in np.flatnonzero(d < self._near):
                near.append(self.moving_ids[i])
        return near

    def in_collision(self, robot: int, x: float, y: float) -> bool:
        """True if ``robot`` touches or penetrates a wall or an obstacle (never the floor)."""
        c = self.client
        dist = self.settings.collision_distance
        for body in self.nearby_bodies(x, y):
            if p.getClosestPoints(robot, body, dist, physicsClientId=c):
                return True
        return False

    # -- drawing ----------------------------------------------------------------------------
    def render(self, width: int = 480, height: int | None = None, margin: float = 0.3):
        """Top-down RGB image (H, W, 3) uint8 of the whole world (TinyRenderer).

        Returns ``(image, extent)`` with ``extent = (x_min, x_max, y_min, y_max)`` the world
        rectangle the image covers (for overlays: pixel column = (x - x_min) / (x_max - x_min)
        * W, row 0 at y_max).
        """
        sx, sy = self.world.size
        x0, x1, y0, y1 = -margin, sx + margin, -margin, sy + margin
        if height is None:
            height = int(round(width * (y1 - y0) / (x1 - x0)))
        cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        # A pinhole camera far above with a narrow field of view: nearly orthographic, and the
        # floor plane z = 0 maps linearly onto the image (exact for overlays of floor points).
        # (TinyRenderer does not draw with a hand-made orthographic matrix.)
        dist = 50.0
        view = p.computeViewMatrix(
            [cx, cy, dist], [cx, cy, 0.0], [0.0, 1.0, 0.0], physicsClientId=self.client
        )
        fov_y = 2.0 * math.degrees(math.atan((y1 - y0) / 2.0 / dist))
        proj = p.computeProjectionMatrixFOV(
            fov_y, (x1 - x0) / (y1 - y0), dist - 5.0, dist + 5.0, physicsClientId=self.client
        )
        _, _, rgba, _, _ = p.getCameraImage(
            width,
            height,
            view,
            proj,
            lightDirection=[0.3, 0.2, 1.0],
            shadow=0,
            renderer=p.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        return np.ascontiguousarray(img), (x0, x1, y0, y1)
