"""The stairs policies: the appendix's three-stage climb (:class:`StairsPolicy`), and the decision to leave the
floor (:class:`FloorChangePolicy`).

A climb, step by step (the algorithms are in :mod:`sgnav.stairs`):

1. approach: walk on the 2D map to the reachable cell nearest the stair's entrance;
2. climb: on the 2.5D map, head for the highest (lowest, going down) reachable cell of the window around
   the agent, the camera tilted down by ``climb_pitch`` to see the treads; when nothing higher is reachable,
   head for the stair's far end;
3. arrival: enough floor points at the feet far from the old floor, and nothing higher left to climb: the
   world model enters the new floor, and the agent spins to look around.

An attempt longer than ``max_climb_steps``, or whose goal cannot be reached, fails; its stair is not offered
again. The floor-change policy starts an attempt on an untried stair toward a floor not visited yet, when no
frontier is left on this floor (``exhaust``, the appendix's rule).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sgnav.decision.situation import NavGoal, Situation
from sgnav.decision.spin import SpinPolicy
from sgnav.stairs import Direction, StairAttempt, StairClimber, StairConfig, arrived_on_new_floor, climbing_goal
from sgnav.types import EpisodeInfo
from sgnav.world_model import WorldModel, WorldView

APPROACH_DONE = 0.3
"""[m] the approach ends when the reachable cell nearest the entrance is this close."""


def allowed_stair_directions(world: WorldView, min_floor_separation: float) -> set[Direction]:
    """Directions that may lead to a floor not visited yet."""
    base = world.active_floor.base_height
    floors = world.floors.floors.values()
    allowed: set[Direction] = set()
    if not any(f.base_height > base + min_floor_separation / 2 for f in floors):
        allowed.add("up")
    if not any(f.base_height < base - min_floor_separation / 2 for f in floors):
        allowed.add("down")
    return allowed


class StairsPolicy:
    """A stair climb in progress (see the module docstring).

    Args:
        config: the stair procedure's parameters.
        world: the world model, told when the agent arrives on a floor (the only write a policy makes).
        spin: the spin policy, restarted on arrival.
        floor_band: points within this height of the feet are floor points [m] (the mapping's).
    """

    name: str = "stairs"
    timing_module: str | None = "planning"

    def __init__(self, config: StairConfig, world: WorldModel, spin: SpinPolicy, floor_band: float) -> None:
        self.config = config
        self.world = world
        self.spin = spin
        self.floor_band = floor_band
        self.climb_pitch = float(np.deg2rad(config.climb_pitch))

    def reset(self, episode: EpisodeInfo) -> None:
        self.climber = StairClimber(self.config)
        self.attempts = 0

    @property
    def climbing(self) -> bool:
        """An attempt is in its climbing stage."""
        return self.climber.attempt is not None and self.climber.attempt.phase == "climb"

    def propose(self, situation: Situation) -> NavGoal | None:
        if self.climber.attempt is None:
            return None
        return self.stair_goal(situation)

    def start(self, situation: Situation, allowed: set[Direction]) -> NavGoal | None:
        """Start an attempt on the untried stair of an ``allowed`` direction with most points, if any."""
        floor = situation.world.active_floor
        attempt = self.climber.choose_stair(situation.world.objects, floor.index, floor.base_height, allowed)
        if attempt is None:
            return None
        self.attempts += 1
        return self.stair_goal(situation)

    def stair_goal(self, situation: Situation) -> NavGoal | None:
        """Stages 1 and 2 of the procedure, or the arrival spin; None (attempt failed) when the stair cannot
        be used."""
        attempt = self.climber.attempt
        assert attempt is not None
        attempt.steps += 1
        if attempt.steps > self.config.max_climb_steps:
            self.climber.fail()
            return None
        nav = situation.nav
        floor = situation.world.active_floor
        grid = floor.grid
        if attempt.phase == "approach":
            row, col = grid.world_to_cell(attempt.entrance[0], attempt.entrance[2])
            cell = nav.nearest_reachable((int(row), int(col)))
            agent = nav.agent_cell()
            if cell is not None and np.hypot(cell[0] - agent[0], cell[1] - agent[1]) * grid.resolution > APPROACH_DONE:
                return NavGoal(self.name, cell=cell, node_id=attempt.node_id)
            attempt.phase = "climb"
        distance = nav.distance("2.5d")
        window_cells = int(round(self.config.window / grid.resolution))
        cell = climbing_goal(floor.height, distance, nav.agent_cell(), window_cells, attempt.direction)
        if self.arrived(situation, cell):
            return self.spin.propose(situation)
        if cell is None or cell == nav.agent_cell():
            cell = self.stair_far_end(attempt, situation)
        if cell is None:
            self.climber.fail()
            return None
        return NavGoal(self.name, cell=cell, layers="2.5d", pitch=self.climb_pitch, node_id=attempt.node_id)

    def arrived(self, situation: Situation, climbing_cell: tuple[int, int] | None) -> bool:
        """Stage 3: enough floor points at the feet, far from the old floor, and nothing higher (lower, when
        descending) left to climb in the window, since the camera looks down at the treads while climbing
        and sees many points at the feet height on every tread. On arrival the new floor's maps start."""
        attempt = self.climber.attempt
        assert attempt is not None
        world = situation.world
        mapping = world.last_mapping
        feet = situation.observation.pose.position[1]
        if mapping is None or not arrived_on_new_floor(mapping.floor_points, feet, attempt.start_base, self.config):
            return False
        if climbing_cell is not None:
            floor = world.active_floor
            sign = 1 if attempt.direction == "up" else -1
            if (floor.height[climbing_cell] + floor.base_height - feet) * sign > self.floor_band:
                return False
        self.world.enter_floor(situation.observation)
        self.climber.finish()
        self.spin.restart()
        return True

    def stair_far_end(self, attempt: StairAttempt, situation: Situation) -> tuple[int, int] | None:
        """The reachable cell nearest to the stair's other end (highest point going up, lowest going down)."""
        points = situation.world.objects.points[attempt.node_id]
        end = points[np.argmax(points[:, 1])] if attempt.direction == "up" else points[np.argmin(points[:, 1])]
        row, col = situation.world.floors.grid.world_to_cell(end[0], end[2])
        return situation.nav.nearest_reachable((int(row), int(col)), layers="2.5d")

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        self.climber.fail()

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        """The attempt's own step budget bounds it."""

    def columns(self) -> dict[str, Any]:
        return {"stair_attempts": self.attempts, "stair_failures": self.climber.failures}


class FloorChangePolicy:
    """Leave the floor by stairs when nothing is left to explore on it (the appendix's rule).

    Its goals belong to the stairs policy, which carries the attempt on.
    """

    name: str = "floor_change"
    timing_module: str | None = "planning"

    def __init__(self, stairs: StairsPolicy) -> None:
        self.stairs = stairs

    def reset(self, episode: EpisodeInfo) -> None:
        """The stairs policy keeps the state."""

    def propose(self, situation: Situation) -> NavGoal | None:
        allowed = allowed_stair_directions(situation.world, self.stairs.config.min_floor_separation)
        return self.stairs.start(situation, allowed)

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        """Never owns a goal."""

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        """Never owns a goal."""

    def columns(self) -> dict[str, Any]:
        return {}
