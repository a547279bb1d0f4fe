"""The escape policy: out of an obstacle's clearance zone before concluding that nothing is left to do.

A blocked move marks the cell ahead impassable, and the clearance kept from it can take in the agent's own cell
(a graze at a bed's corner) and leave the agent in a pocket of the navigable map: every frontier then looks
unreachable, and the agent would stop with most of its steps left (``explored_all`` after 15 steps). Asked last,
when no other policy proposes a goal, this policy moves the agent out of the zone, so that the others are asked
again from a cell in the open. Steps:

1. ``boxed_in``: the agent's cell is not navigable on the floor's 2D map (within the clearance of an obstacle);
2. ``escape_point``: the heading whose point ``ESCAPE_DISTANCE`` ahead has the fewest obstacle cells within
   ``radius`` (a blocked move leaves its mark ahead, so the next escape tries another heading);
3. turn toward that point, then one forward move; at most ``max_escapes`` escapes an episode (a floor that is
   really explored is still concluded: the agent stops once its cell is in the open or the escapes are spent).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sgnav import portable
from sgnav.decision.situation import NavGoal, Situation
from sgnav.decision.target import turn_toward
from sgnav.types import Action, EpisodeInfo

ESCAPE_DISTANCE = 0.3
"""[m] a heading is judged by the obstacles around the point this far along it."""


@dataclass
class EscapeConfig:
    """``agent.escape``: ``max_escapes`` moves out of an obstacle's clearance zone an episode when no other
    policy has a goal (0: off, the agent stops at once), looking for obstacle cells within ``radius`` [m]."""

    max_escapes: int = 3
    radius: float = 0.15

    def __post_init__(self) -> None:
        if self.max_escapes < 0:
            raise ValueError(f"agent.escape.max_escapes={self.max_escapes} must be >= 0")
        if not self.radius > 0:
            raise ValueError(f"agent.escape.radius={self.radius} must be > 0 [m]")


def boxed_in(situation: Situation) -> bool:
    """Step 1: the agent's cell lies within the clearance of an obstacle on the floor's 2D map."""
    return not bool(situation.world.active_floor.navigable()[situation.nav.agent_cell()])


def escape_point(situation: Situation, radius: float) -> tuple[float, float]:
    """Step 2: of the points ``ESCAPE_DISTANCE`` away along each heading the agent can turn to, the one with the
    fewest obstacle cells within ``radius`` [m] (a heading whose move was blocked has its blocked cell there), the
    fewest turns away on a tie, left first."""
    floor = situation.world.active_floor
    grid = floor.grid
    obstacles = floor.obstacles()
    pose = situation.observation.pose
    turns = situation.task.turns_per_circle
    reach = int(np.ceil(radius / grid.resolution))
    counts, points = [], []
    for k in sorted(range(turns), key=lambda k: (min(k, turns - k), k > turns // 2)):
        yaw = pose.yaw + 2 * np.pi * k / turns
        x = pose.position[0] - ESCAPE_DISTANCE * float(portable.sin(yaw))
        z = pose.position[2] - ESCAPE_DISTANCE * float(portable.cos(yaw))
        row, col = (int(v) for v in grid.world_to_cell(x, z))
        window = obstacles[max(row - reach, 0) : row + reach + 1, max(col - reach, 0) : col + reach + 1]
        counts.append(int(window.sum()))
        points.append((x, z))
    return points[int(np.argmin(counts))]


class EscapePolicy:
    """Turns away from the obstacles the agent stands too close to and steps forward (see the module docstring)."""

    name: str = "escape"
    timing_module: str | None = "planning"

    def __init__(self, config: EscapeConfig) -> None:
        self.config = config

    def reset(self, episode: EpisodeInfo) -> None:
        self.escapes = 0
        self.point: tuple[float, float] | None = None

    def propose(self, situation: Situation) -> NavGoal | None:
        if self.point is None:
            if self.escapes >= self.config.max_escapes or not boxed_in(situation):
                return None
            self.point = escape_point(situation, self.config.radius)
            self.escapes += 1
        turn = turn_toward(situation.observation.pose, *self.point, situation.task.turn_angle)
        if turn is not None:
            return NavGoal(self.name, action=turn)
        self.point = None
        return NavGoal(self.name, action=Action.MOVE_FORWARD)

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        """Its goals are actions."""

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        """The turns and the step are its own state."""

    def columns(self) -> dict[str, Any]:
        return {"escapes": self.escapes}
