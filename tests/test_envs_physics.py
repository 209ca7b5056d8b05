"""Physics of the Turtlebot worlds against docs/PAPER.md sections 1-3 and the released robot's motion."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from qdrl_torchrl.config import CONF_DIR
from qdrl_torchrl.envs import WORLDS, NavigationTask, TurtlebotNavEnv, World
from qdrl_torchrl.envs.scene import MovingObstacles
from qdrl_torchrl.envs.worlds import Cylinder, MovingCylinder

_HERE = Path(__file__).resolve()
_SHARED_CSV = _HERE.parents[1].parent / "shared" / "robot_motion_reference.csv"
_LOCAL_CSV = _HERE.parent / "data" / "robot_motion_reference.csv"
REFERENCE_CSV = _SHARED_CSV if _SHARED_CSV.exists() else _LOCAL_CSV

#: Open space as in the reference measurement: rest at (5, 5, yaw 0), nothing near.
OPEN = World(name="open", size=(10.0, 10.0), start=(5.0, 5.0, 0.0), goals=((9.5, 9.5),))

#: Hand-made free paths (straight, turn, straight ...) that solve each static world.
PATHS = {
    "3x3": "0,0,0,2,0,2,0,0,0,0,0,1,0,0,0,0,0,0,0,0",
    "4x4": "0,0,0,0,0,2,0,0,0,0,0,0,2,0,0,0,0,0,0,0,0,0,0,1,0,0,0,0,0,0",
    "5x5": "0,0,0,0,0,0,0,2,2,0,0,0,0,0,0,0,0,0,0,0,0,1,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0",
}
#: A free path to the corner goal (9.5, 11.5) of the dynamic world (seed 0: obstacles at start).
DYNAMIC_PATH = (
    "0,0,0,2,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,2,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,1,0,0,0,0,0,0,0,0,0,0,0"
)


def _angle(a: float) -> float:
    return math.degrees(math.atan2(math.sin(a), math.cos(a)))


def _reference() -> dict[str, list[dict[str, str]]]:
    seqs: dict[str, list[dict[str, str]]] = {}
    with open(REFERENCE_CSV, newline="") as f:
        for row in csv.DictReader(f):
            seqs.setdefault(row["sequence"], []).append(row)
    return seqs


@pytest.fixture(scope="module")
def open_env():
    env = TurtlebotNavEnv(OPEN)
    yield env
    env.close()


def _motion(env, actions):
    """(moved m, turned deg) per action from reset."""
    env.reset(seed=0)
    x, y, yaw = env.pose()
    out = []
    for a in actions:
        env.step(a)
        x2, y2, yaw2 = env.pose()
        out.append((math.hypot(x2 - x, y2 - y), _angle(yaw2 - yaw)))
        x, y, yaw = x2, y2, yaw2
    return out


def test_reference_file_is_there():
    seqs = _reference()
    assert len(seqs) == 8 and sum(len(v) for v in seqs.values()) == 64


@pytest.mark.parametrize("sequence", sorted(_reference()))
def test_matches_released_robot_motion(open_env, sequence):
    rows = _reference()[sequence]
    actions = [int(r["action"]) for r in rows[1:]]
    for (moved, turned), r in zip(_motion(open_env, actions), rows[1:]):
        ref_moved, ref_turned = float(r["moved_m"]), float(r["turned_deg"])
        where = f"{sequence} step {r['step']}"
        if ref_moved > 0.05:  # forward actions
            assert moved == pytest.approx(ref_moved, rel=0.10), where
        else:
            assert moved < 0.03, where
        if abs(ref_turned) > 10.0:  # turns
            assert turned == pytest.approx(ref_turned, rel=0.10), where
        else:  # forward: at most a few degrees of carried-over rotation, same sign when large
            assert abs(turned - ref_turned) < 4.0, where


def test_spec_bands(open_env):
    # forward from rest, forward after forward
    (f0, _), (f1, _) = _motion(open_env, [0, 0])
    assert 0.15 <= f0 <= 0.20 and 0.15 <= f1 <= 0.20
    # turns from rest, and after a forward action; the sign gives the direction
    for action, sign in ((1, -1.0), (2, 1.0)):
        (_, t0), *_ = _motion(open_env, [action])
        (_, _), (_, t1) = _motion(open_env, [0, action])
        for t in (t0, t1):
            assert 40.0 <= sign * t <= 50.0, (action, t0, t1)


def test_motion_depends_on_velocity_carried_in(open_env):
    (_, t_rest), = _motion(open_env, [2])
    (_, _), (_, t_after_fwd) = _motion(open_env, [0, 2])
    (_, _), (_, t_after_turn) = _motion(open_env, [2, 2])
    assert t_after_fwd < t_rest < t_after_turn
    (_, _), (m, t) = _motion(open_env, [2, 0])  # the first forward after a turn still turns
    assert 1.0 < t < 8.0 and m > 0.15


def test_forward_heads_along_yaw(open_env):
    open_env.reset(seed=0)
    x0, y0, _ = open_env.pose()
    for _ in range(6):
        open_env.step(0)
    x, y, yaw = open_env.pose()
    assert x - x0 == pytest.approx(6 * 0.176, rel=0.05)
    assert abs(y - y0) < 0.02 and abs(yaw) < math.radians(2)


@pytest.mark.parametrize("world", ["3x3", "4x4", "5x5"])
def test_hand_made_path_solves_static_world(world):
    env = TurtlebotNavEnv(world)
    env.reset(seed=0)
    actions = [int(a) for a in PATHS[world].split(",")]
    total, rewards = 0.0, []
    for i, a in enumerate(actions):
        _, r, terminated, truncated, info = env.step(a)
        total += r
        rewards.append(r)
        if terminated:
            break
    env.close()
    assert info["event"] == "goal" and i == len(actions) - 1 and rewards[-1] == 10.0
    assert total > OmegaConf.load(CONF_DIR / "env" / f"{world}.yaml").solved_threshold  # the training threshold
    assert set(rewards[:-1]) <= {0.1, -0.2}


def test_dynamic_world_free_path_reaches_goal():
    env = TurtlebotNavEnv("dynamic")
    _, info = env.reset(seed=0, options={"goal": 3})
    assert tuple(info["goal"]) == (9.5, 11.5)
    total = 0.0
    for a in DYNAMIC_PATH.split(","):
        obs, r, terminated, _, info = env.step(int(a))
        total += r
        if terminated:
            break
    env.close()
    assert info["event"] == "goal" and total > 10.0


def test_progress_rewards_follow_distance():
    env = TurtlebotNavEnv(OPEN)
    env.reset(seed=0)
    goal = np.array(OPEN.goals[0])
    d = np.hypot(*(goal - env.pose()[:2]))
    seen = set()
    for a in [0, 0, 2, 0, 2, 2, 0, 0, 1, 1, 0, 1, 1, 0, 0, 2, 0]:
        _, r, terminated, _, _ = env.step(a)
        assert not terminated
        d2 = np.hypot(*(goal - env.pose()[:2]))
        assert r == (0.1 if d - d2 > 0.1 else -0.2)
        seen.add(r)
        d = d2
    env.close()
    assert seen == {0.1, -0.2}


def test_task_order_and_memory():
    task = NavigationTask()
    task.reset(0.0, 0.0, (3.0, 0.0))
    assert task.evaluate(0.15, 0.0, False) == (0.1, False, "")
    assert task.evaluate(0.2, 0.0, False) == (-0.2, False, "")  # 0.05 m < margin
    assert task.evaluate(0.31, 0.0, False) == (0.1, False, "")  # memory moved to 0.2
    assert task.evaluate(0.5, 0.0, True) == (-1.0, True, "collision")
    assert task.evaluate(2.65, 0.0, True) == (10.0, True, "goal")  # goal before collision
    loose = NavigationTask(progress_margin=0.0)
    loose.reset(0.0, 0.0, (3.0, 0.0))
    assert loose.evaluate(0.01, 0.0, False)[0] == 0.1
    with pytest.raises(ValueError, match="progress_margin"):
        NavigationTask(progress_margin=-1.0)


def _drive_until_end(env, actions, limit=40):
    env.reset(seed=0)
    for i in range(limit):
        _, r, terminated, truncated, info = env.step(actions[i] if i < len(actions) else 0)
        if terminated or truncated:
            return r, terminated, truncated, info, env.pose()
    raise AssertionError("episode did not end")


def test_drive_into_wall_is_collision():
    env = TurtlebotNavEnv("3x3")
    r, terminated, truncated, info, (x, _, _) = _drive_until_end(env, [])
    env.close()
    assert (r, terminated, truncated, info["event"]) == (-1.0, True, False, "collision")
    assert 3.0 - 0.176 - 0.2 < x < 3.0 - 0.17  # it got there, and did not pass through


def test_drive_into_obstacle_is_collision():
    env = TurtlebotNavEnv("3x3")  # face +y (two left turns), box (0.5, 1.5; 0.5, 0.5) ahead
    r, terminated, truncated, info, (_, y, _) = _drive_until_end(env, [2, 2])
    env.close()
    assert (r, terminated, truncated, info["event"]) == (-1.0, True, False, "collision")
    assert 1.0 - 0.176 - 0.2 < y < 1.0 - 0.17


def test_drive_into_cylinder_is_collision():
    world = World(
        name="cyl", size=(4.0, 4.0), start=(1.0, 2.0, 0.0), goals=((3.5, 0.5),),
        cylinders=(Cylinder(2.0, 2.0, 0.2),),
    )  # fmt: skip
    env = TurtlebotNavEnv(world)
    r, terminated, _, info, (x, _, _) = _drive_until_end(env, [])
    env.close()
    assert info["event"] == "collision" and r == -1.0 and x < 2.0 - 0.2 - 0.17


def test_moving_obstacles_kinematics():
    m = MovingObstacles(WORLDS["dynamic"])
    start = m.positions.copy()
    v = m.velocities.copy()
    for _ in range(5):
        m.advance(0.5)
    np.testing.assert_allclose(m.positions, start + 5 * 0.5 * v)
    # obstacle 3: (8.5, 8.5) -> A (9.5, 8.5) at 0.2 m/s: there after 10 actions, then turns
    for _ in range(5):
        m.advance(0.5)
    np.testing.assert_allclose(m.positions[3], [9.5, 8.5], atol=1e-9)
    assert tuple(m.velocities[3]) == (-0.2, 0.0) and not m.heading_for_a[3]
    m.advance(0.5)
    np.testing.assert_allclose(m.positions[3], [9.4, 8.5], atol=1e-9)
    # every obstacle stays on its segment for a long time
    for _ in range(2000):
        m.advance(0.5)
    for spec, pos in zip(WORLDS["dynamic"].moving, m.positions):
        a, b = np.array(spec.a), np.array(spec.b)
        t = np.dot(pos - a, b - a) / np.dot(b - a, b - a)
        assert -0.1 < t < 1.1
        assert np.linalg.norm(a + t * (b - a) - pos) < 1e-6


def test_moving_obstacles_in_env_and_across_resets():
    import pybullet as p

    env = TurtlebotNavEnv("dynamic")
    env.reset(seed=0)
    start = env.scene.moving.positions.copy()
    for _ in range(4):
        env.step(2)  # turn in place at the start: free for a long time
    moved = env.scene.moving.positions.copy()
    np.testing.assert_allclose(moved, start + 4 * 0.5 * env.scene.moving.velocities)
    for body, (x, y) in zip(env.scene.moving_ids, moved):
        pos = p.getBasePositionAndOrientation(body, physicsClientId=env.client_id)[0]
        np.testing.assert_allclose(pos[:2], [x, y])
    env.reset()  # no seed: they keep going
    np.testing.assert_allclose(env.scene.moving.positions, moved)
    env.reset(seed=1)  # seed: back to their start
    np.testing.assert_allclose(env.scene.moving.positions, start)
    env.close()


def test_collision_with_moving_obstacle_ends_episode():
    world = World(
        name="oncoming", size=(4.0, 4.0), start=(1.0, 2.0, 0.0), goals=((3.5, 0.5),),
        moving=(MovingCylinder(start=(2.5, 2.0), a=(0.5, 2.0), b=(3.5, 2.0),
                               velocity=(-0.2, 0.0)),),
        lidar=True,
    )  # fmt: skip
    env = TurtlebotNavEnv(world)
    env.reset(seed=0)
    for i in range(20):
        obs, r, terminated, truncated, info = env.step(2)  # turning in place; it comes to us
        if terminated:
            break
    env.close()
    # gap 1.5 - 0.2 - 0.176 = 1.12 m at 0.1 m per action: the 12th action touches
    assert info["event"] == "collision" and r == -1.0 and i == 11
