"""Lidar and goal features of the dynamic world against plain 2-D geometry."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from qdrl_torchrl.envs import MovingCylinder, TurtlebotNavEnv, World
from qdrl_torchrl.envs.lidar import LIDAR_OFFSET, Lidar
from qdrl_torchrl.envs.worlds import Box


def _ray_box(o, d, box: Box) -> float:
    """Distance along unit ray (o, d) to an axis-aligned rectangle (slab method); inf if none."""
    lo = np.array([box.x - box.hx, box.y - box.hy])
    hi = np.array([box.x + box.hx, box.y + box.hy])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    tmin = np.nanmax(np.minimum(t1, t2))
    tmax = np.nanmin(np.maximum(t1, t2))
    return tmin if tmax >= max(tmin, 0.0) and tmin > 0 else math.inf


def _ray_circle(o, d, c, r) -> float:
    f = o - np.asarray(c)
    b = f @ d
    disc = b * b - (f @ f - r * r)
    if disc < 0:
        return math.inf
    t = -b - math.sqrt(disc)
    return t if t > 0 else math.inf


def _expected_scan(env: TurtlebotNavEnv) -> np.ndarray:
    origin, rot, yaw = env.robot.pose()
    o = (origin + rot @ np.array(LIDAR_OFFSET))[:2]  # the frame follows the base's slight tilt
    w = env.world
    circles = [(c.x, c.y, c.r) for c in w.cylinders]
    circles += [(px, py, m.r) for (px, py), m in zip(env.scene.moving.positions, w.moving)]
    out = []
    for a in np.radians(np.linspace(-90.0, 90.0, 10)):
        d = np.array([math.cos(yaw + a), math.sin(yaw + a)])
        t = min(_ray_box(o, d, b) for b in (*w.walls, *w.boxes))
        t = min([t] + [_ray_circle(o, d, (cx, cy), r) for cx, cy, r in circles])
        out.append(min(t, 100.0))
    return np.array(out)


def test_rays_span_minus_90_to_90():
    c = p.connect(p.DIRECT)
    try:
        lidar = Lidar(c)
        np.testing.assert_allclose(np.degrees(lidar.angles), np.arange(-90.0, 91.0, 20.0))
        # nothing to hit: every ray reports its maximum range
        scan = lidar.scan(np.array([0.0, 0.0, 0.0]), np.eye(3), 0.3)
        np.testing.assert_array_equal(scan, np.full(10, 100.0))
    finally:
        p.disconnect(c)


def test_facing_a_wall_at_known_distance():
    world = World(
        name="hall", size=(4.0, 4.0), start=(2.0, 2.0, 0.0), goals=((3.5, 3.5),), lidar=True
    )
    env = TurtlebotNavEnv(world)
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(obs[:10], _expected_scan(env), atol=2e-3)
    env.close()
    ahead = 4.0 - (2.0 + LIDAR_OFFSET[0])  # wall face x = 4, lidar 0.087 m ahead of the base
    expected = [
        min(ahead / abs(math.cos(a)) if math.cos(a) > 1e-9 else math.inf, 2.0 / abs(math.sin(a)))
        for a in np.radians(np.linspace(-90.0, 90.0, 10))
    ]
    # nominal geometry; the base rests tilted by 0.4 deg, which moves the lidar 3 mm back
    np.testing.assert_allclose(obs[:10], expected, atol=6e-3)
    assert obs[4] == pytest.approx(ahead / math.cos(math.radians(10)), abs=6e-3)
    assert obs[0] == pytest.approx(2.0, abs=3e-3) and obs[9] == pytest.approx(2.0, abs=3e-3)


@pytest.mark.parametrize("actions", [[], [2, 2, 0, 0, 1], [1, 1, 1, 0, 2, 2, 2, 2, 2, 2]])
def test_dynamic_scan_matches_geometry(actions):
    env = TurtlebotNavEnv("dynamic")
    obs, info = env.reset(seed=4)
    for a in actions:
        obs, _, terminated, _, info = env.step(a)
        assert not terminated
    np.testing.assert_allclose(obs[:10], _expected_scan(env), atol=5e-3)
    x, y, yaw = env.pose()
    gx, gy = info["goal"].astype(np.float64)
    assert obs[10] == pytest.approx(math.hypot(gx - x, gy - y), abs=1e-5)
    bearing = math.atan2(gy - y, gx - x) - yaw
    assert obs[11] == pytest.approx(abs(math.atan2(math.sin(bearing), math.cos(bearing))), abs=1e-5)
    assert 0.0 <= obs[11] <= math.pi
    env.close()


def test_lidar_sees_moving_obstacles_where_they_are():
    world = World(
        name="oncoming", size=(6.0, 4.0), start=(1.0, 2.0, 0.0), goals=((5.5, 0.5),),
        moving=(MovingCylinder(start=(4.0, 2.0), a=(2.0, 2.0), b=(5.0, 2.0),
                               velocity=(-0.2, 0.0)),),
        lidar=True,
    )  # fmt: skip
    env = TurtlebotNavEnv(world)
    env.reset(seed=0)
    for _ in range(3):
        obs, *_ = env.step(2)
        obs, *_ = env.step(1)  # wiggle in place, keep facing +x
        np.testing.assert_allclose(obs[:10], _expected_scan(env), atol=5e-3)
    env.close()
