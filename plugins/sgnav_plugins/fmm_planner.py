"""Planner ``fmm``: Fast Marching distance fields (scikit-fmm) and the next discrete action.

One field per step serves both the frontier distances and the action: it is computed *from the agent*
(geodesic distance to every cell), cropped to the bounding box of the traversable cells, and reused while
the agent's cell and the map key stay the same. The action follows the path found by steepest descent
from the goal down to the agent: turn toward the farthest point of it in a clear straight line (within
``lookahead``; at a pinch, where none a forward move away is clear, the path point a move away), else move
forward. A blocked move
starts a recovery: turn ``recovery_turns`` times away from the path side and step forward once (when the
step stays on the traversable map), then follow the path again; successive blocked moves alternate the side. (The agent also marks the bumped
cells in its map, so the next field avoids them.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from sgnav import ComponentSpec, hookimpl, portable
from sgnav.grid import GridSpec
from sgnav.mapping import bounding_window, segment_clear
from sgnav.types import Action, Pose, TaskSpec


@dataclass
class FmmPlannerConfig:
    """Parameters of the ``fmm`` planner (the turn angle and the forward step come from the env's task).

    Attributes:
        lookahead: farthest distance of the path point the agent heads for (the farthest one in a clear
            straight line) [m].
        forward_tolerance: the agent moves forward while the look-ahead point is within this many turn
            steps of its heading, else turns toward it [turns, in [0.5, 1)]; a little over half a turn avoids
            turn-forward zig-zags along paths between two headings (0.6: 18 deg for habitat's 30 deg turns).
        recovery_turns: turns made after a blocked move before one forward step [actions].
    """

    lookahead: float = 1.5
    forward_tolerance: float = 0.6
    recovery_turns: int = 2

    def __post_init__(self) -> None:
        if self.lookahead <= 0:
            raise ValueError(f"planner.lookahead={self.lookahead} must be > 0 [m]")
        if not 0.5 <= self.forward_tolerance < 1.0:
            raise ValueError(
                f"planner.forward_tolerance={self.forward_tolerance} must be in [0.5, 1) [turn steps]: at least "
                "half a turn (else the agent turns back and forth), less than a whole one"
            )
        if self.recovery_turns < 0:
            raise ValueError(f"planner.recovery_turns={self.recovery_turns} must be >= 0")


def fmm_distance(traversable: np.ndarray, source: tuple[int, int], resolution: float) -> np.ndarray:
    """Geodesic distance [m] from ``source`` over ``traversable`` cells (scikit-fmm), inf elsewhere.

    The field is computed only inside the bounding box of the traversable cells; ``source`` is treated as
    traversable.
    """
    import skfmm

    field = np.full(traversable.shape, np.inf, np.float32)
    rows, cols = bounding_window(traversable, 1)
    local = traversable[rows, cols].copy()
    sr, sc = source[0] - rows.start, source[1] - cols.start
    if not (0 <= sr < local.shape[0] and 0 <= sc < local.shape[1]):
        return field
    local[sr, sc] = True
    phi = np.ones(local.shape)
    phi[sr, sc] = -1.0
    try:
        distance = skfmm.distance(np.ma.MaskedArray(phi, ~local), dx=resolution)
    except ValueError:  # the source has no traversable neighbour: nothing else is reachable
        field[source] = 0.0
        return field
    local_field = np.ma.filled(distance, np.inf).astype(np.float32)
    # skfmm measures to the zero contour half a cell from the source's centre; shift so the source is 0
    local_field = np.where(np.isfinite(local_field), np.abs(local_field) + 0.5 * resolution, np.inf)
    local_field[sr, sc] = 0.0
    field[rows, cols] = local_field
    return field


@numba.njit(cache=True)
def descend(field: np.ndarray, start_row: int, start_col: int, max_steps: int) -> np.ndarray:
    """Steepest 8-neighbour descent on ``field`` from a start cell to the field's minimum; (n, 2) cells."""
    rows, cols = field.shape
    path = np.empty((max_steps + 1, 2), np.int64)
    r, c = start_row, start_col
    path[0, 0], path[0, 1] = r, c
    n = 1
    for _ in range(max_steps):
        best, br, bc = field[r, c], -1, -1
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr == 0 and dc == 0) or rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                    continue
                if field[rr, cc] < best:
                    best, br, bc = field[rr, cc], rr, cc
        if br < 0:
            break
        r, c = br, bc
        path[n, 0], path[n, 1] = r, c
        n += 1
    return path[:n]


@numba.njit(cache=True)
def lookahead_index(path_from_agent: np.ndarray, traversable: np.ndarray, max_cells: float, min_cells: float) -> int:
    """Index of the farthest path point within ``max_cells`` of the agent seen along a clear straight line.

    String pulling: an 8-connected descent path bends at 45 degree multiples; heading for the farthest
    visible point of it follows the true shortest path's direction instead. When no point ``min_cells`` (one
    forward move) away is seen (a pinch: the path squeezes round an obstacle's corner), the first path point
    that far: a move toward a nearer point overshoots it, and from there the path leads back (the agent went
    to and fro between two cells for a whole stuck window).
    """
    r0, c0 = path_from_agent[0, 0], path_from_agent[0, 1]
    best = min(1, path_from_agent.shape[0] - 1)
    first_far = -1
    for i in range(1, path_from_agent.shape[0]):
        r, c = path_from_agent[i, 0], path_from_agent[i, 1]
        squared = (r - r0) ** 2 + (c - c0) ** 2
        if squared > max_cells * max_cells:
            break
        if first_far < 0 and squared >= min_cells * min_cells:
            first_far = i
        if segment_clear(traversable, r0, c0, r, c):
            best = i
    r, c = path_from_agent[best, 0], path_from_agent[best, 1]
    if first_far > 0 and (r - r0) ** 2 + (c - c0) ** 2 < min_cells * min_cells:
        return first_far
    return best


def heading_error(pose: Pose, grid: GridSpec, cell: tuple[int, int]) -> float:
    """Signed angle [rad] from the agent's heading to ``cell``; positive means the cell is to the left."""
    x, z = grid.cell_to_world(*cell)
    dx, dz = float(x) - pose.position[0], float(z) - pose.position[2]
    bearing = portable.arctan2(-dx, -dz)  # yaw that would look at the cell (yaw 0 looks along -z, left is +)
    return float((bearing - pose.yaw + np.pi) % (2 * np.pi) - np.pi)


class FmmPlanner:
    """The ``fmm`` planner (see the module docstring).

    Args:
        config: its parameters.
        task: the env's task settings (turn angle, forward step).
    """

    def __init__(self, config: FmmPlannerConfig, task: TaskSpec):
        self.config = config
        self.forward_step = task.forward_step
        self.tolerance = np.deg2rad(config.forward_tolerance * task.turn_angle)
        self.reset()

    def reset(self) -> None:
        self._cache_key: Any = None
        self._field: np.ndarray | None = None
        self._recovery: list[Action] = []
        self._recovery_side = Action.TURN_RIGHT

    def distance_field(
        self, traversable: np.ndarray, source: tuple[int, int], resolution: float, map_key: Any = None
    ) -> np.ndarray:
        key = (map_key, source, resolution) if map_key is not None else None
        if key is None or key != self._cache_key or self._field is None:
            self._field = fmm_distance(traversable, source, resolution)
            self._cache_key = key
        return self._field

    def path(
        self,
        traversable: np.ndarray,
        source: tuple[int, int],
        goal: tuple[int, int],
        resolution: float,
        map_key: Any = None,
    ) -> np.ndarray:
        """Steepest descent from ``goal`` down the distance field from ``source``, reversed: (n, 2) cells from
        ``source`` to ``goal``; (0, 2) when ``goal`` is unreachable."""
        field = self.distance_field(traversable, source, resolution, map_key)
        goal = (int(goal[0]), int(goal[1]))
        if not np.isfinite(field[goal]):
            return np.zeros((0, 2), np.int64)
        return descend(field, goal[0], goal[1], 4 * sum(field.shape))[::-1]

    def act(
        self,
        traversable: np.ndarray,
        grid: GridSpec,
        pose: Pose,
        goal: tuple[int, int],
        collided: bool = False,
        map_key: Any = None,
    ) -> Action | None:
        row, col = grid.world_to_cell(pose.position[0], pose.position[2])
        agent_cell = (int(row), int(col))
        path = self.path(traversable, agent_cell, goal, grid.resolution, map_key)
        if len(path) == 0:
            return None
        visible = lookahead_index(path, traversable, self.config.lookahead / grid.resolution,
                                  self.forward_step / grid.resolution)
        target = (int(path[visible, 0]), int(path[visible, 1]))
        error = heading_error(pose, grid, target) if target != agent_cell else 0.0
        if collided:
            self.start_recovery(error)
        if self._recovery:
            action = self._recovery.pop(0)
            if action != Action.MOVE_FORWARD or self.clear_ahead(traversable, grid, pose):
                return action
        if error > self.tolerance:
            return Action.TURN_LEFT
        if error < -self.tolerance:
            return Action.TURN_RIGHT
        return Action.MOVE_FORWARD

    def clear_ahead(self, traversable: np.ndarray, grid: GridSpec, pose: Pose) -> bool:
        """The straight forward move along the heading stays on traversable cells."""
        distance = self.forward_step
        row, col = grid.world_to_cell(pose.position[0], pose.position[2])
        ahead = grid.world_to_cell(
            pose.position[0] - distance * portable.sin(pose.yaw), pose.position[2] - distance * portable.cos(pose.yaw)
        )
        if not grid.contains(*ahead):
            return False
        return segment_clear(traversable, int(row), int(col), int(ahead[0]), int(ahead[1]))

    def start_recovery(self, error: float) -> None:
        """Turn away from the side the path lies on (alternating when already recovering), then step."""
        if self._recovery:
            side = Action.TURN_LEFT if self._recovery_side == Action.TURN_RIGHT else Action.TURN_RIGHT
        else:
            side = Action.TURN_RIGHT if error >= 0 else Action.TURN_LEFT
        self._recovery_side = side
        self._recovery = [side] * self.config.recovery_turns + [Action.MOVE_FORWARD]


def build(config: FmmPlannerConfig, ctx) -> FmmPlanner:
    return FmmPlanner(config, ctx.task_spec())


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(
            kind="planner",
            name="fmm",
            factory=build,
            schema=FmmPlannerConfig,
            description="Fast Marching (scikit-fmm) distance fields and look-ahead actions on 2D/2.5D maps",
        )
    ]
