"""A planar, front-facing lidar (``docs/PAPER.md`` section 4).

The lidar frame sits at ``(+0.087, 0, +0.45)`` from the robot's base origin, facing forward. It
casts ``num_rays`` (10) rays in the horizontal plane, evenly spread over [-90, +90] degrees
relative to its heading (20 degrees apart), and returns for each the distance to the first hit,
or ``max_range`` (100 m) if nothing is hit. One ``rayTestBatch`` call per scan, single-threaded.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

#: Lidar frame in the base frame (m).
LIDAR_OFFSET = (0.087, 0.0, 0.45)


class Lidar:
    """Ray-cast lidar in one pybullet client.

    Args:
        client: pybullet client id.
        num_rays: rays spread evenly over ``[-fov/2, +fov/2]``.
        fov: field of view (rad), pi by default.
        max_range: ray length and the value returned on no hit (m).
    """

    def __init__(
        self, client: int, num_rays: int = 10, fov: float = np.pi, max_range: float = 100.0
    ):
        if num_rays < 1:
            raise ValueError(f"num_rays must be >= 1; got {num_rays}")
        self.client = client
        self.num_rays = num_rays
        self.max_range = float(max_range)
        #: Ray angles relative to the lidar heading (rad), right to left.
        self.angles = np.linspace(-fov / 2.0, fov / 2.0, num_rays)
        self._offset = np.asarray(LIDAR_OFFSET, dtype=np.float64)

    def origin(self, base_origin: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """World position of the lidar frame."""
        return base_origin + rotation @ self._offset

    def scan(self, base_origin: np.ndarray, rotation: np.ndarray, yaw: float) -> np.ndarray:
        """Distances (num_rays,) float64 of the rays from the lidar frame of the given pose."""
        start = self.origin(base_origin, rotation)
        theta = yaw + self.angles
        ends = np.empty((self.num_rays, 3))
        ends[:, 0] = start[0] + self.max_range * np.cos(theta)
        ends[:, 1] = start[1] + self.max_range * np.sin(theta)
        ends[:, 2] = start[2]
        starts = np.broadcast_to(start, (self.num_rays, 3))
        hits = p.rayTestBatch(
            starts.tolist(), ends.tolist(), numThreads=1, physicsClientId=self.client
        )
        return np.array(
            [h[2] * self.max_range if h[0] >= 0 else self.max_range for h in hits],
            dtype=np.float64,
        )
