"""The navigation task: reward and termination per action (``docs/PAPER.md`` section 3; paper Sec. IV-A).

Checked in this order after every action:

===== ============================================================ ========== ===========
order condition                                                    reward     terminates
===== ============================================================ ========== ===========
1     base (x, y) within ``goal_radius`` (0.4 m) of the goal         +10.0      yes, "goal"
2     any contact with a wall or an obstacle                         -1.0       yes, "collision"
3     distance to the goal decreased by more than ``progress_margin`` +0.1       no
4     otherwise                                                      -0.2       no
===== ============================================================ ========== ===========

The "previous distance" starts at the start-to-goal distance at reset and is updated after every
step that was neither goal nor collision. The paper's formula says "decreased"; the released
code, with which the paper's solve thresholds were set, requires more than 0.1 m, so
``progress_margin`` defaults to 0.1 (0.0 gives the paper's formula).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Values of ``info["event"]``.
EVENT_NONE, EVENT_GOAL, EVENT_COLLISION = "", "goal", "collision"


@dataclass
class NavigationTask:
    """Reward and termination of goal-reaching with collision penalty."""

    goal_radius: float = 0.4
    progress_margin: float = 0.1
    goal_reward: float = 10.0
    collision_reward: float = -1.0
    progress_reward: float = 0.1
    step_reward: float = -0.2

    def __post_init__(self) -> None:
        if not math.isfinite(self.progress_margin) or self.progress_margin < 0.0:
            raise ValueError(
                f"progress_margin must be a finite number >= 0; got {self.progress_margin!r}"
            )
        self._goal = (0.0, 0.0)
        self._prev_distance = 0.0

    def distance(self, x: float, y: float) -> float:
        """Euclidean distance of ``(x, y)`` to the goal."""
        return math.hypot(self._goal[0] - x, self._goal[1] - y)

    def reset(self, x: float, y: float, goal: tuple[float, float]) -> None:
        """Set the goal and the distance memory to the start-to-goal distance."""
        self._goal = (float(goal[0]), float(goal[1]))
        self._prev_distance = self.distance(x, y)

    def evaluate(self, x: float, y: float, collided: bool) -> tuple[float, bool, str]:
        """Return ``(reward, terminated, event)`` for the pose after an action."""
        d = self.distance(x, y)
        if d < self.goal_radius:
            return self.goal_reward, True, EVENT_GOAL
        if collided:
            return self.collision_reward, True, EVENT_COLLISION
        progressed = self._prev_distance - d > self.progress_margin
        self._prev_distance = d
        return (self.progress_reward if progressed else self.step_reward), False, EVENT_NONE
