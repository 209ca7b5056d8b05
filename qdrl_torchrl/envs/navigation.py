"""The gymnasium environment: a Turtlebot 2 navigating to a goal in one of four worlds.

Reproduces the environments of Hohenfeld, Heimann, Wiebe, Kirchner, "Quantum Deep Reinforcement
Learning for Robot Navigation Tasks", IEEE Access 2024 (Sec. IV-A); facts in
``docs/PAPER.md``. Robot, world and task are kept apart: :mod:`.robot` (wheels and pose),
:mod:`.worlds` (layouts as data), :mod:`.scene` (the world in pybullet), :mod:`.task` (reward and
termination), :mod:`.lidar`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pybullet as p
from gymnasium import spaces
from gymnasium.utils import EzPickle

from qdrl_torchrl.envs.lidar import Lidar
from qdrl_torchrl.envs.robot import ROBOTS, WHEEL_VELOCITIES, Turtlebot, check_model
from qdrl_torchrl.envs.scene import PHYSICS, PhysicsSettings, Scene
from qdrl_torchrl.envs.task import EVENT_NONE, NavigationTask
from qdrl_torchrl.envs.worlds import GOAL_RADIUS, World, get_world


#: ``reset``: exact (the settled start restored bit for bit) or released (see "Starting State").
RESETS = ("exact", "released")


class TurtlebotNavEnv(gym.Env, EzPickle):
    r"""Drive a simulated Turtlebot 2 to a goal disc without touching walls or obstacles.

    ## Description

    A Turtlebot 2 (Kobuki base) stands in a walled world with static obstacles (and, in the
    dynamic world, four moving cylinders). Each action sets its two wheels' target velocities
    and runs 50 physics steps of 0.01 s (pybullet, DIRECT mode). The episode ends when the
    robot's base is within 0.4 m of the goal or touches a wall or obstacle.

    | world   | size (m) | start (x, y, yaw) | goal(s)                               | solved at |
    |---------|----------|-------------------|---------------------------------------|-----------|
    | 3x3     | 3 x 3    | (0.5, 0.5, 0)     | (2.5, 2.5)                            | 10.5      |
    | 4x4     | 4 x 4    | (0.5, 0.5, 0)     | (3.5, 3.5)                            | 11.0      |
    | 5x5     | 5 x 5    | (0.5, 0.5, 0)     | (4.5, 4.5)                            | 10.0      |
    | dynamic | 10 x 12  | (5.0, 6.0, 0)     | one of the four corners' (0.5 m in)   | (none)    |

    ## Action Space

    `Discrete(3)`; each action lasts 0.5 s:

    | Num | Action                       | left wheel (rad/s) | right wheel (rad/s) | effect       |
    |-----|------------------------------|--------------------|---------------------|--------------|
    | 0   | forward                      | 10                 | 10                  | 0.15-0.20 m  |
    | 1   | turn right (clockwise)       | 5                  | -5                  | 40-50 deg    |
    | 2   | turn left (counterclockwise) | -5                 | 5                   | 40-50 deg    |

    Motion depends on the velocity carried in (a turn right after a forward action turns less;
    the first forward action after a turn still turns a few degrees).

    ## Observation Space

    Static worlds (3x3, 4x4, 5x5): `Box(3,)` float32, raw values:

    | Num | Observation                  | Min  | Max |
    |-----|------------------------------|------|-----|
    | 0   | base x (m)                   | 0    | X   |
    | 1   | base y (m)                   | 0    | Y   |
    | 2   | yaw (rad)                    | -pi  | pi  |

    Dynamic world: `Box(12,)` float32:

    | Num  | Observation                                                   | Min | Max       |
    |------|---------------------------------------------------------------|-----|-----------|
    | 0-9  | lidar distances (m), rays at -90, -70, ..., +90 deg (right to  | 0   | 100       |
    |      | left) from the lidar frame (+0.087, 0, 0.45); 100 if no hit    |     |           |
    | 10   | distance from the base to the goal (m)                         | 0   | hypot(X,Y)|
    | 11   | unsigned angle between heading and direction to the goal (rad) | 0   | pi        |

    ## Rewards

    Checked in this order after every action:

    | condition                                                       | reward | terminates |
    |-----------------------------------------------------------------|--------|------------|
    | base (x, y) within 0.4 m of the goal                             | +10.0  | yes        |
    | robot touches a wall or an obstacle (the floor does not count)   | -1.0   | yes        |
    | goal distance decreased by more than `progress_margin` (0.1 m)   | +0.1   | no         |
    | otherwise                                                        | -0.2   | no         |

    ## Starting State

    `reset` restores the robot at the start pose, at rest, after 50 settling steps with the
    motors stopped (a pybullet snapshot of exactly that state, taken at construction, so every
    reset is bit-identical). With `reset="released"` it does what the released code does
    instead: stops the motors, moves the base back to the start pose without stopping it or its
    wheels, and runs the 50 settling steps, so every start differs a little from the one before
    (by the velocity the robot carried when its episode ended). In the dynamic world the goal is drawn uniformly from the four
    corners with the env's own `np_random`.

    **Moving obstacles across resets.** The moving cylinders keep moving across episodes
    (released code), but `reset(seed=...)` with a seed puts them back at their start (heading for A), so
    that a seeded reset is exact: the same seed and the same actions give bit-identical
    observations, rewards and flags however many episodes ran before. `reset()` without a seed
    lets them continue where they were.

    ## Episode End

    * Termination: the goal is reached (`info["event"] == "goal"`) or a collision
      (`info["event"] == "collision"`).
    * Truncation: by gymnasium's `TimeLimit` after `max_episode_steps` actions (200 in the
      registration; `gym.make(id, max_episode_steps=N)` sets any other N), as for CartPole. The
      env itself never truncates. Stepping a terminated episode raises `RuntimeError`.

    ## Info

    Every `reset` and `step` returns `{"goal": float32 array (2,), "event": str}` with event one
    of `""`, `"goal"`, `"collision"`.

    ## Arguments

    ```python
    import gymnasium as gym
    import qdrl_torchrl  # registers the ids
    env = gym.make("qdrl_torchrl/Turtlebot3x3-v0", progress_margin=0.1, render_mode="rgb_array")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(0)
    ```

    * `world`: "3x3", "4x4", "5x5" or "dynamic" (keys of `qdrl_torchrl.envs.WORLDS`), or a
      :class:`~qdrl_torchrl.envs.worlds.World` instance.
    * `render_mode`: None or "rgb_array" (a top-down TinyRenderer image, works headless).
    * `progress_margin`: distance decrease (m) that earns the progress reward (0.1; the paper's
      formula is 0.0).
    * `physics`: :class:`~qdrl_torchrl.envs.scene.PhysicsSettings` (solver iterations etc.), or
      the name of a preset, "fast" or "released" (`qdrl_torchrl.envs.scene.PHYSICS`); None: the
      robot's own ("fast" for the lean robot, "released" for the released one).
    * `robot`: "lean" (the default) or "released": the released URDF's collision body (plates
      reaching 0.23 m from the centre) and wheel radii (0.0352 and 0.0350 m: the robot drifts
      right); `qdrl_torchrl.envs.robot.ROBOTS`.
    * `cylinders`: "cylinder" (the default) or "sphere": cylinders collide as the released code
      built them, spheres of their radius centred at half their height.
    * `reset`: "exact" (the default) or "released" (see "Starting State").
    * `gui`: open the pybullet GUI instead of DIRECT mode (for looking, not for training).

    ## Physics and speed

    Each env owns one pybullet client. One `stepSimulation` call runs the 50 steps; 15 solver
    iterations and pyramid friction instead of pybullet's 50 and cone friction, floor friction
    1.2, contact breaking threshold 5 mm (motion stays within 9 % of the paper's released robot
    model; see :mod:`qdrl_torchrl.envs.scene` and `docs/ENVIRONMENTS.md`). Moving
    cylinders are kinematic and jump once per action by velocity x 0.5 s, after the robot's
    physics steps and before the collision test and the lidar scan.

    ## Version History

    * v0: initial version (this package): the paper's four worlds on a lean 5-link Turtlebot 2;
      the released code's robot, cylinders and resets as options (`robot`, `cylinders`, `reset`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        world: str | World = "3x3",
        render_mode: str | None = None,
        progress_margin: float = 0.1,
        physics: PhysicsSettings | str | None = None,
        gui: bool = False,
        render_width: int = 480,
        robot: str = "lean",
        cylinders: str = "cylinder",
        reset: str = "exact",
    ):
        EzPickle.__init__(
            self, world, render_mode, progress_margin, physics, gui, render_width, robot, cylinders, reset
        )
        self.world = get_world(world)
        check_model(robot)
        if reset not in RESETS:
            raise ValueError(f"reset: expected one of {', '.join(RESETS)}; got {reset!r}")
        self.reset_mode = reset
        if physics is None:
            physics = ROBOTS[robot][2]
        if isinstance(physics, str):
            if physics not in PHYSICS:
                raise ValueError(f"physics: expected a PhysicsSettings or one of {', '.join(PHYSICS)}; got {physics!r}")
            physics = PHYSICS[physics]
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"unknown render_mode {render_mode!r}; expected None or one of "
                f"{', '.join(self.metadata['render_modes'])}"
            )
        self.render_mode = render_mode
        self.render_width = int(render_width)
        self.task = NavigationTask(goal_radius=GOAL_RADIUS, progress_margin=float(progress_margin))

        self._client = -1
        self._client = p.connect(p.GUI if gui else p.DIRECT)
        self.scene = Scene(self._client, self.world, physics, footprint_radius=ROBOTS[robot][1], cylinders=cylinders)
        self.robot = Turtlebot(self._client, self.world.start, model=robot)
        # Only wheels and casters touch the floor; the base cylinder never tests against it.
        self.scene.exclude_from_floor(self.robot.body, -1)
        self.lidar = Lidar(self._client) if self.world.lidar else None

        # Settle once at the start pose with the motors stopped (one action's physics steps);
        # every reset restores this state.
        self.robot.stop()
        self.scene.step_physics()
        self._settled_state = p.saveState(physicsClientId=self._client)

        self.action_space = spaces.Discrete(len(WHEEL_VELOCITIES))
        sx, sy = self.world.size
        if self.world.lidar:
            n = self.lidar.num_rays
            low = np.zeros(n + 2, dtype=np.float32)
            high = np.concatenate(
                [np.full(n, self.lidar.max_range), [math.hypot(sx, sy), math.pi]]
            ).astype(np.float32)
        else:
            low = np.array([0.0, 0.0, -math.pi], dtype=np.float32)
            high = np.array([sx, sy, math.pi], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

        self._goal = np.asarray(self.world.goals[0], dtype=np.float64)
        self._needs_reset = True
        self._ended = ""

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; see the class docstring ("Starting State") for what a seed resets.

        ``options={"goal": i}`` picks goal ``i`` of the world's goal list instead of drawing one.
        """
        super().reset(seed=seed)
        self._check_open()
        c = self._client
        if self.reset_mode == "exact":
            p.restoreState(self._settled_state, physicsClientId=c)
            self.robot.stop()
        else:  # the released reset: the base moved back still moving, then the settling steps
            self.robot.stop()
            self.robot.move_to(self.world.start)
            self.scene.step_physics()
        if seed is not None:
            self.scene.moving.reset()
        self.scene.place_moving()

        goals = self.world.goals
        choice = (options or {}).get("goal")
        if choice is not None:
            if not (isinstance(choice, (int, np.integer)) and 0 <= choice < len(goals)):
                raise ValueError(
                    f"invalid options['goal'] {choice!r}; expected an index in 0..{len(goals) - 1}"
                )
            index = int(choice)
        else:
            index = int(self.np_random.integers(len(goals))) if len(goals) > 1 else 0
        self._goal = np.asarray(goals[index], dtype=np.float64)
        self.scene.place_goal(goals[index])

        origin, rot, yaw = self.robot.pose()
        self.task.reset(origin[0], origin[1], goals[index])
        self._needs_reset = False
        self._ended = ""
        return self._observation(origin, rot, yaw), self._info(EVENT_NONE)

    def step(self, action):
        a = self._check_action(action)
        if self._needs_reset:
            if self._ended:
                raise RuntimeError(
                    f"step() called after the episode ended ({self._ended}); call reset() first"
                )
            raise RuntimeError("step() called before reset(); call reset() first")
        self.robot.apply_action(a)
        self.scene.step_physics()
        self.scene.advance_moving()
        origin, rot, yaw = self.robot.pose()
        x, y = origin[0], origin[1]
        collided = self.scene.in_collision(self.robot.body, x, y)
        reward, terminated, event = self.task.evaluate(x, y, collided)
        obs = self._observation(origin, rot, yaw)
        if terminated:
            self._needs_reset = True
            self._ended = event
        return obs, float(reward), bool(terminated), False, self._info(event)

    def render(self):
        """Top-down RGB image (H, W, 3) uint8 when ``render_mode == "rgb_array"``, else None."""
        if self.render_mode != "rgb_array":
            return None
        self._check_open()
        return self.scene.render(self.render_width)[0]

    def close(self):
        """Disconnect the pybullet client (idempotent)."""
        client = getattr(self, "_client", -1)
        if client >= 0:
            self._client = -1
            try:
                p.disconnect(physicsClientId=client)
            except Exception:  # already gone (interpreter shutdown)
                pass

    def __setstate__(self, state):
        # Rebuild from the constructor arguments (EzPickle's own __setstate__ would build a
        # second env and share its client, which that env's __del__ then disconnects).
        self.__init__(*state["_ezpickle_args"], **state["_ezpickle_kwargs"])

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # -- helpers ----------------------------------------------------------------------------
    @property
    def goal(self) -> np.ndarray:
        """Current goal point (2,) float64."""
        return self._goal.copy()

    @property
    def client_id(self) -> int:
        """The pybullet client id this env owns (-1 once closed)."""
        return self._client

    def pose(self) -> tuple[float, float, float]:
        """Robot base ``(x, y, yaw)`` in float64 (for tests and plots)."""
        origin, _, yaw = self.robot.pose()
        return float(origin[0]), float(origin[1]), float(yaw)

    def get_extra_state(self):
        """What an unseeded ``reset()`` depends on besides ``np_random``: the moving obstacles and,
        with ``reset="released"``, the robot's velocities that the reset carries over.

        Used by training checkpoints (``qdrl_torchrl.training.environments.ResetSnapshot``).
        Bullet's contact cache is not part of it, so a released reset restored from it starts
        the same episode to within the solver's warm start, not bit for bit.
        """
        if self.reset_mode == "exact":
            return self.scene.moving.get_state()
        return {"moving": self.scene.moving.get_state(), "motion": self.robot.motion_state()}

    def set_extra_state(self, state) -> None:
        """Restore :meth:`get_extra_state`'s value (takes effect at the next ``reset()``)."""
        if self.reset_mode == "exact":
            self.scene.moving.set_state(state)
            return
        self.scene.moving.set_state(state["moving"])
        self.robot.set_motion_state(state["motion"])

    def _observation(self, origin: np.ndarray, rot: np.ndarray, yaw: float) -> np.ndarray:
        x, y = origin[0], origin[1]
        if self.lidar is None:
            return np.array([x, y, yaw], dtype=np.float32)
        scan = self.lidar.scan(origin, rot, yaw)
        dx, dy = self._goal[0] - x, self._goal[1] - y
        bearing = math.atan2(dy, dx) - yaw
        angle = abs(math.atan2(math.sin(bearing), math.cos(bearing)))
        obs = np.empty(self.lidar.num_rays + 2, dtype=np.float32)
        obs[:-2] = scan
        obs[-2] = math.hypot(dx, dy)
        obs[-1] = angle
        return obs

    def _info(self, event: str) -> dict[str, Any]:
        return {"goal": self._goal.astype(np.float32), "event": event}

    def _check_action(self, action) -> int:
        try:
            valid = np.ndim(action) == 0 and np.issubdtype(np.asarray(action).dtype, np.integer)
        except Exception:
            valid = False
        if not valid or int(action) not in WHEEL_VELOCITIES:
            raise ValueError(
                f"invalid action {action!r}; expected one of 0 (forward), 1 (turn right), "
                "2 (turn left)"
            )
        return int(action)

    def _check_open(self) -> None:
        if self._client < 0:
            raise RuntimeError("the environment is closed; make a new one")

