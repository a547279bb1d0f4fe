"""Stairs: up/down candidate lists and the appendix's three-stage climbing procedure.

- ``classify_stair``: a stair object node goes to the *up* list when the mean height of its points exceeds
  the floor's base height by ``base_margin`` (0.1 m), else to the *down* list.
- Stage 1, approach: the stair entrance (lowest points of an up stair, highest of a down stair) is the goal
  on the 2D navigable map.
- Stage 2, climb: on the 2.5D traversable map, the goal is the highest (lowest when descending) reachable
  cell within a ``window`` x ``window`` m square around the agent; a forward move on a tread lifts the agent.
  The camera looks down by ``climb_pitch`` meanwhile (our choice; the appendix does not say), since a level
  camera at 0.88 m does not see the treads within about a metre ahead.
- Stage 3, arrival: when more than ``floor_points`` points of a frame lie within the floor band of the
  agent's feet and the feet are ``min_floor_separation`` from the old floor, the agent is on a new floor.

The agent (:mod:`sgnav.agent`) triggers the procedure when its floor has no frontiers left.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from sgnav.association import ObjectMap

STAIR_CATEGORY = "stairs"

Direction = Literal["up", "down"]


@dataclass
class StairConfig:
    """Parameters of the stair procedure.

    Attributes:
        category: detector category of stairs.
        base_margin: a stair whose mean height is this much above the floor leads up [m].
        window: side of the local window searched for the next climbing goal [m].
        floor_points: a frame with more floor points than this marks arrival on a floor [points].
        min_floor_separation: a new floor is at least this far above or below the old one [m].
        entrance_fraction: the share of a stair's tread cells averaged for its entrance point.
        max_climb_steps: steps of approach plus climb before the attempt counts as failed [steps].
        climb_pitch: camera pitch while climbing [deg], a multiple of the env's tilt step; negative looks
            down, so the treads just ahead are seen (0 keeps the camera level).
    """

    category: str = STAIR_CATEGORY
    base_margin: float = 0.1
    window: float = 2.0
    floor_points: int = 800
    min_floor_separation: float = 1.8
    entrance_fraction: float = 0.05
    max_climb_steps: int = 150
    climb_pitch: float = -30.0

    def __post_init__(self) -> None:
        if self.window <= 0:
            raise ValueError(f"stairs.window={self.window} must be > 0 [m]")
        if self.floor_points < 1:
            raise ValueError(f"stairs.floor_points={self.floor_points} must be >= 1")
        if not 0 < self.entrance_fraction <= 1:
            raise ValueError(f"stairs.entrance_fraction={self.entrance_fraction} must be in (0, 1]")
        if not -90.0 <= self.climb_pitch <= 0.0:
            raise ValueError(f"stairs.climb_pitch={self.climb_pitch} must be in [-90, 0] [deg]")
        if self.max_climb_steps < 1:
            raise ValueError(f"stairs.max_climb_steps={self.max_climb_steps} must be >= 1")


def classify_stair(points: np.ndarray, base_height: float, margin: float) -> Direction:
    """``"up"`` when the stair's mean point height is above ``base_height + margin`` [m], else ``"down"``."""
    return "up" if float(points[:, 1].mean()) > base_height + margin else "down"


def stair_candidates(
    objects: ObjectMap, floor: int, base_height: float, config: StairConfig
) -> dict[Direction, list[int]]:
    """The up and down candidate lists (node ids) of stair nodes seen on ``floor``."""
    lists: dict[Direction, list[int]] = {"up": [], "down": []}
    for node in objects.nodes_of(config.category, floor):
        lists[classify_stair(objects.points[node.node_id], base_height, config.base_margin)].append(node.node_id)
    return lists


def stair_entrance(points: np.ndarray, direction: Direction, fraction: float, cell: float = 0.1) -> np.ndarray:
    """The stair's entrance (x, y, z) [m]: the mean of its lowest (up) or highest (down) treads.

    Points are binned into top-down cells of ``cell`` [m] and each cell keeps its highest point, the tread
    surface there: a flight's side face reaches down to the floor all along it, so the lowest *points*
    would lie anywhere along the flight, while the lowest *tops* are the first tread. The ``fraction`` of
    cells with the lowest (highest) tops are averaged.
    """
    keys = np.floor(points[:, [0, 2]] / cell).astype(np.int64)
    _, owner = np.unique(keys, axis=0, return_inverse=True)
    owner = owner.ravel()
    order = np.lexsort((points[:, 1], owner))  # by cell, then height: the last of each cell is its top
    last = np.r_[np.flatnonzero(np.diff(owner[order])), len(order) - 1]
    tops = points[order[last]]
    count = max(1, int(round(len(tops) * fraction)))
    by_height = np.argsort(tops[:, 1])
    chosen = by_height[:count] if direction == "up" else by_height[-count:]
    return tops[chosen].mean(axis=0)


def climbing_goal(
    height: np.ndarray,
    distance: np.ndarray,
    agent_cell: tuple[int, int],
    window_cells: int,
    direction: Direction,
) -> tuple[int, int] | None:
    """The highest (up) or lowest (down) reachable cell in the square window around the agent, or None.

    Args:
        height: (rows, cols) height above the floor [m], NaN unknown.
        distance: (rows, cols) geodesic distance from the agent on the 2.5D map [m], inf unreachable.
        agent_cell: (row, col).
        window_cells: side of the window [cells].
        direction: ``"up"`` or ``"down"``.
    """
    half = window_cells // 2
    r0, c0 = max(agent_cell[0] - half, 0), max(agent_cell[1] - half, 0)
    window = (slice(r0, agent_cell[0] + half + 1), slice(c0, agent_cell[1] + half + 1))
    heights = np.where(np.isfinite(distance[window]), height[window], np.nan)
    if np.all(np.isnan(heights)):
        return None
    sign = 1.0 if direction == "up" else -1.0
    best = np.nanargmax(sign * heights)
    row, col = np.unravel_index(best, heights.shape)
    return int(row) + r0, int(col) + c0


def arrived_on_new_floor(floor_points: int, feet_height: float, old_base: float, config: StairConfig) -> bool:
    """Stage 3: enough floor points at the feet, and far enough from the floor the climb started on."""
    return floor_points > config.floor_points and abs(feet_height - old_base) >= config.min_floor_separation


@dataclass
class StairAttempt:
    """The state of one climbing attempt.

    Attributes:
        node_id: the stair node being used.
        direction: up or down.
        entrance: world (x, y, z) of the entrance [m].
        start_floor: floor index the attempt started on.
        start_base: that floor's base height [m].
        phase: ``"approach"`` (stage 1) or ``"climb"`` (stage 2).
        steps: steps spent so far.
    """

    node_id: int
    direction: Direction
    entrance: np.ndarray
    start_floor: int
    start_base: float
    phase: Literal["approach", "climb"] = "approach"
    steps: int = 0


@dataclass
class StairClimber:
    """Bookkeeping of the climbing procedure across an episode.

    Attributes:
        config: the procedure's parameters.
        attempt: the attempt in progress, or None.
        tried: stair node ids already used or failed (not offered again).
        failures: number of failed attempts.
    """

    config: StairConfig
    attempt: StairAttempt | None = None
    tried: set[int] = field(default_factory=set)
    failures: int = 0

    def choose_stair(
        self,
        objects: ObjectMap,
        floor: int,
        base_height: float,
        allowed: set[Direction],
    ) -> StairAttempt | None:
        """Start an attempt on the untried stair candidate of an ``allowed`` direction with most points."""
        lists = stair_candidates(objects, floor, base_height, self.config)
        options = [(d, i) for d in ("up", "down") if d in allowed for i in lists[d] if i not in self.tried]
        if not options:
            return None
        direction, node_id = max(options, key=lambda option: len(objects.points[option[1]]))
        entrance = stair_entrance(objects.points[node_id], direction, self.config.entrance_fraction)
        self.attempt = StairAttempt(node_id, direction, entrance, floor, base_height)
        self.tried.add(node_id)
        return self.attempt

    def fail(self) -> None:
        self.failures += 1
        self.attempt = None

    def finish(self) -> None:
        self.attempt = None
