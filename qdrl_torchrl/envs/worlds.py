"""World layouts as data: walls, static and moving obstacles, start pose, goals.

The layouts are those of Hohenfeld et al., IEEE Access 2024, Sec. IV-A (``docs/PAPER.md`` section 1).
A world is a frozen :class:`World`; :data:`WORLDS` maps its name to it. A fifth world takes
three entries: its layout in :data:`WORLDS`, its gymnasium id in ``qdrl_torchrl.envs.ENV_IDS``,
and a ``conf/env/<name>.yaml`` for training (gym id, episode length, solve threshold)::

    WORLDS["6x6"] = World(name="6x6", size=(6.0, 6.0), start=(0.5, 0.5, 0.0),
                          goals=((5.5, 5.5),), boxes=(Box(3.0, 3.0, 0.5, 0.5),))

Units: metres and radians; x right, y up on the floor. The walls enclose ``[0, X] x [0, Y]``
with their inner faces on the border lines.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Height of walls and obstacles (m); boxes have half-extent z = HEIGHT / 2.
HEIGHT = 0.6
#: Wall thickness (m).
WALL_THICKNESS = 0.04
#: Radius of the goal disc (m); it has no collision shape.
GOAL_RADIUS = 0.4


@dataclass(frozen=True)
class Box:
    """Axis-aligned box obstacle standing on the floor: centre (x, y), half-extents (hx, hy)."""

    x: float
    y: float
    hx: float
    hy: float


@dataclass(frozen=True)
class Cylinder:
    """Upright cylinder obstacle standing on the floor: centre (x, y), radius r."""

    x: float
    y: float
    r: float


@dataclass(frozen=True)
class MovingCylinder:
    """Cylinder moving at constant velocity between end points ``a`` and ``b``.

    It starts at ``start`` heading for ``a``. Once per action it is checked: within
    ``turn_tolerance`` of the end point it is heading for, its velocity is negated.
    """

    start: tuple[float, float]
    a: tuple[float, float]
    b: tuple[float, float]
    velocity: tuple[float, float]
    r: float = 0.2
    turn_tolerance: float = 0.1


@dataclass(frozen=True)
class World:
    """One navigation world.

    Attributes:
        name: key in :data:`WORLDS`.
        size: ``(X, Y)``, the inner extent of the walls.
        start: robot start pose ``(x, y, yaw)``.
        goals: candidate goal points; one is drawn uniformly at every reset (from the env's
            ``np_random``) when there are several.
        boxes, cylinders: static obstacles.
        moving: moving cylinders (dynamic world only).
        lidar: observation is lidar + goal distance/angle (True) or the pose [x, y, yaw] (False).
    """

    name: str
    size: tuple[float, float]
    start: tuple[float, float, float]
    goals: tuple[tuple[float, float], ...]
    boxes: tuple[Box, ...] = ()
    cylinders: tuple[Cylinder, ...] = ()
    moving: tuple[MovingCylinder, ...] = ()
    lidar: bool = False
    walls: tuple[Box, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        sx, sy = self.size
        t = WALL_THICKNESS / 2.0
        walls = (
            Box(sx / 2.0, -t, sx / 2.0 + 2 * t, t),  # bottom, inner face y = 0
            Box(sx / 2.0, sy + t, sx / 2.0 + 2 * t, t),  # top, inner face y = Y
            Box(-t, sy / 2.0, t, sy / 2.0),  # left, inner face x = 0
            Box(sx + t, sy / 2.0, t, sy / 2.0),  # right, inner face x = X
        )
        object.__setattr__(self, "walls", walls)

    @property
    def deterministic(self) -> bool:
        """One goal and nothing moving: every episode from a reset is the same episode."""
        return len(self.goals) == 1 and not self.moving


WORLDS: dict[str, World] = {
    "3x3": World(
        name="3x3",
        size=(3.0, 3.0),
        start=(0.5, 0.5, 0.0),
        goals=((2.5, 2.5),),
        boxes=(Box(0.5, 1.5, 0.5, 0.5), Box(2.5, 1.5, 0.5, 0.5)),
    ),
    "4x4": World(
        name="4x4",
        size=(4.0, 4.0),
        start=(0.5, 0.5, 0.0),
        goals=((3.5, 3.5),),
        boxes=(Box(0.75, 1.0, 0.75, 0.1), Box(1.0, 3.5, 1.0, 0.5), Box(3.5, 0.5, 0.5, 0.5)),
        cylinders=(Cylinder(1.8, 2.0, 0.2), Cylinder(3.0, 2.0, 0.2)),
    ),
    "5x5": World(
        name="5x5",
        size=(5.0, 5.0),
        start=(0.5, 0.5, 0.0),
        goals=((4.5, 4.5),),
        boxes=(
            Box(0.75, 1.0, 0.75, 0.1),
            Box(4.5, 0.3, 0.5, 0.3),
            Box(4.5, 3.5, 0.5, 0.1),
            Box(3.0, 4.75, 0.1, 0.25),
        ),
        cylinders=(Cylinder(3.0, 2.0, 0.7), Cylinder(1.0, 2.0, 0.2), Cylinder(1.0, 4.0, 0.2)),
    ),
    "dynamic": World(
        name="dynamic",
        size=(10.0, 12.0),
        start=(5.0, 6.0, 0.0),
        goals=((0.5, 0.5), (9.5, 0.5), (0.5, 11.5), (9.5, 11.5)),
        boxes=(
            Box(1.0, 6.0, 1.0, 0.2),
            Box(2.2, 6.0, 0.2, 2.5),
            Box(2.5, 0.5, 0.5, 0.5),
            Box(3.5, 11.5, 0.5, 0.5),
            Box(8.0, 3.0, 1.2, 0.2),
            Box(8.0, 0.5, 0.2, 0.5),
            Box(8.0, 6.0, 0.4, 0.4),
            Box(7.0, 10.5, 0.2, 1.5),
            Box(9.5, 9.5, 0.5, 0.2),
        ),
        cylinders=(
            Cylinder(4.0, 5.0, 0.2),
            Cylinder(6.0, 5.0, 0.2),
            Cylinder(4.0, 7.0, 0.2),
            Cylinder(6.0, 7.0, 0.2),
        ),
        moving=(
            MovingCylinder(start=(3.0, 2.0), a=(4.5, 0.5), b=(0.5, 4.5), velocity=(0.1, -0.1)),
            MovingCylinder(start=(4.0, 10.0), a=(3.0, 9.0), b=(5.5, 11.5), velocity=(-0.15, -0.15)),
            MovingCylinder(start=(8.0, 5.0), a=(4.5, 1.5), b=(9.5, 6.5), velocity=(-0.1, -0.1)),
            MovingCylinder(start=(8.5, 8.5), a=(9.5, 8.5), b=(3.5, 8.5), velocity=(0.2, 0.0)),
        ),
        lidar=True,
    ),
}


def get_world(name: str | World) -> World:
    """Return the world called ``name`` (a :class:`World` passes through); ValueError otherwise."""
    if isinstance(name, World):
        return name
    if not isinstance(name, str) or name not in WORLDS:
        raise ValueError(f"unknown world {name!r}; expected one of {', '.join(WORLDS)}")
    return WORLDS[name]
