"""The released code's world as options: robot, physics, cylinders, resets (qdrl_torchrl.fidelity).

Checked against the released facts: its URDF's wheel radii make a forward action turn the robot
right by about a quarter degree; its collision body ends a random policy's episodes sooner, as
many as the released env itself ends (tests/data/released_random_episodes.csv, measured on the
released env by reference/random_episodes.py); its cylinders collide as spheres; its resets carry
the robot's motion over. Each env is built, measured and closed before the next is built: Bullet
keeps its contact breaking threshold in a process-wide global that every scene sets as it builds.
"""

from __future__ import annotations

import csv
import math

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest

import qdrl_torchrl  # noqa: F401  (registers the ids)
from support import REPO

RELEASED_EPISODES = REPO / "tests" / "data" / "released_random_episodes.csv"


def heading_change_over_forwards(n: int = 6, **kwargs) -> float:
    """Degrees the robot turns over ``n`` forward actions from the start (negative: right)."""
    env = gym.make("qdrl_torchrl/Turtlebot5x5-v0", **kwargs)
    try:
        obs, _ = env.reset(seed=0)
        yaw0 = float(obs[2])
        for _ in range(n):
            obs, *_ = env.step(0)
        return math.degrees(float(obs[2]) - yaw0)
    finally:
        env.close()


def test_the_released_robot_drifts_right_as_its_unequal_wheels_make_it():
    # released reference: -0.24 degrees per forward action (shared robot_motion_reference.csv)
    drift = heading_change_over_forwards(robot="released")
    assert -2.0 <= drift <= -0.8, drift


def test_the_lean_robot_drives_straight_in_the_same_physics():
    # the same solver settings as the released robot: only the wheel radii differ
    assert abs(heading_change_over_forwards(robot="lean", physics="released")) <= 0.3


def test_a_robot_uses_its_own_physics_unless_told():
    env = gym.make("qdrl_torchrl/Turtlebot3x3-v0", robot="released")
    lean = gym.make("qdrl_torchrl/Turtlebot3x3-v0", physics="released")
    try:
        assert env.unwrapped.scene.settings.solver_iterations == 50
        assert env.unwrapped.scene.settings.cone_friction is True
        assert lean.unwrapped.robot.model == "lean" and lean.unwrapped.scene.settings.solver_iterations == 50
    finally:
        env.close()
        lean.close()
    fast = gym.make("qdrl_torchrl/Turtlebot3x3-v0", robot="released", physics="fast")
    try:
        assert fast.unwrapped.scene.settings.solver_iterations == 15
    finally:
        fast.close()


def random_episodes(world: str, seed: int, actions: int = 6000, **kwargs) -> int:
    """Episodes ended by ``actions`` uniformly random actions (those of reference/random_episodes.py)."""
    env = gym.make(f"qdrl_torchrl/Turtlebot{world}-v0", **kwargs)
    try:
        env.reset(seed=seed)
        ended = 0
        for action in np.random.default_rng(seed).integers(3, size=actions):
            _, _, terminated, truncated, _ = env.step(int(action))
            if terminated or truncated:
                ended += 1
                env.reset()
        return ended
    finally:
        env.close()


def released_episodes(world: str) -> float:
    with open(RELEASED_EPISODES) as f:
        rows = [r for r in csv.DictReader(f) if r["world"] == world]
    assert rows, f"no released measurement for {world} in {RELEASED_EPISODES}"
    return float(np.mean([int(r["episodes"]) for r in rows]))


@pytest.mark.slow
@pytest.mark.parametrize("world", ["5x5"])  # 3x3: 335 lean, 408 released robot, 402 released env
def test_the_released_robot_ends_a_random_policys_episodes_as_often_as_the_released_env(world):
    released_robot = random_episodes(world, 0, robot="released")
    lean = random_episodes(world, 0)
    assert released_robot >= 1.07 * lean, (released_robot, lean)
    # within 7 % of what the released env itself ends with the same kind of actions (its own counts
    # vary by about 3 % between seeds and processes: its resets carry state over)
    assert abs(released_robot / released_episodes(world) - 1.0) <= 0.07, (released_robot, released_episodes(world))


def test_cylinders_collide_as_spheres_when_asked():
    # the 4x4 world's cylinder at (1.8, 2.0), r 0.2 (0.6 m high): a lean robot whose base edge is 1 cm
    # inside the cylinder touches it; the sphere of radius 0.2 centred 0.3 m up is 7 cm wide at the
    # top of the base (z 0.114 m), so the same robot is clear of it
    touching = {}
    for shape in ("cylinder", "sphere"):
        env = gym.make("qdrl_torchrl/Turtlebot4x4-v0", cylinders=shape)
        try:
            base = env.unwrapped
            base.reset(seed=0)
            obstacle = base.scene.cylinder_ids[0]
            kind = p.getCollisionShapeData(obstacle, -1, physicsClientId=base.client_id)[0][2]
            assert kind == (p.GEOM_CYLINDER if shape == "cylinder" else p.GEOM_SPHERE)
            x = 1.8 - (0.2 + 0.176 - 0.01)
            base.robot.move_to((x, 2.0, 0.0))
            p.resetBaseVelocity(base.robot.body, [0, 0, 0], [0, 0, 0], physicsClientId=base.client_id)
            p.performCollisionDetection(physicsClientId=base.client_id)
            touching[shape] = base.scene.in_collision(base.robot.body, *base.pose()[:2])
        finally:
            env.close()
    assert touching == {"cylinder": True, "sphere": False}


def start_poses(n_episodes: int, **kwargs) -> np.ndarray:
    """The start observation of ``n_episodes`` episodes of forward actions ended by a crash."""
    env = gym.make("qdrl_torchrl/Turtlebot3x3-v0", **kwargs)
    try:
        starts = [env.reset(seed=0)[0]]
        for _ in range(n_episodes - 1):
            while True:
                _, _, terminated, truncated, _ = env.step(0)
                if terminated or truncated:
                    break
            starts.append(env.reset()[0])
        return np.stack(starts)
    finally:
        env.close()


def test_exact_resets_are_bit_identical_and_released_resets_carry_the_motion_over():
    exact = start_poses(4)
    assert (exact == exact[0]).all()
    released = start_poses(4, reset="released")
    # the first start comes from rest; later ones from a crash at speed: different, but close
    assert not (released[1:] == released[0]).all(axis=1).any()
    assert np.abs(released - exact).max() < 0.05


def test_a_turtlebot_option_is_refused_on_another_world(tmp_path):
    from support import run_module

    out = run_module("qdrl_torchrl.train", "env=frozenlake", "arch=nn", "env.robot=released",
                     f"out_dir={tmp_path}", cwd=tmp_path, timeout=120)
    assert out.returncode != 0
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "env.robot=released" in lines[0] and "Turtlebot" in lines[0], out.stderr
    assert not any(tmp_path.iterdir()) or not any(tmp_path.rglob("config.yaml"))


def test_unknown_option_values_name_what_is_allowed():
    with pytest.raises(ValueError, match="robot: expected one of lean, released; got 'heavy'"):
        gym.make("qdrl_torchrl/Turtlebot3x3-v0", robot="heavy")
    with pytest.raises(ValueError, match="cylinders: expected one of cylinder, sphere"):
        gym.make("qdrl_torchrl/Turtlebot3x3-v0", cylinders="cone")
    with pytest.raises(ValueError, match="reset: expected one of exact, released"):
        gym.make("qdrl_torchrl/Turtlebot3x3-v0", reset="soft")
