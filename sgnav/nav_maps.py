"""Navigation maps of the current floor: where the agent can stand, distances from it, paths to a cell.

- ``navigable``: the 2D map (free explored cells beyond the obstacle clearance), with a way out of the
  clearance zone when the agent stands in it;
- ``climbing``: the 2.5D traversable map (height gradient below the threshold, stairs included);
- ``distance``: the planner's geodesic distance field from the agent's cell [m], reused while the map key
  stays the same (see :meth:`NavMaps.map_key`);
- ``nearest_reachable``: the reachable cell nearest to a cell;
- ``path_to``: the planned path to a cell as world points, at most ``max_points`` of them, evenly spaced.

:meth:`NavMaps.begin_step` is called once per step, after the world model's update.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sgnav.decision.exploration import subsample_path
from sgnav.grid import GridSpec
from sgnav.mapping import FloorMap, footprint_cells
from sgnav.traversability import traversable_map
from sgnav.types import Pose
from sgnav.world_model import WorldView

Layers = Literal["2d", "2.5d"]


@dataclass
class NavMapsConfig:
    """Parameters of the navigation maps.

    Attributes:
        traversable_gradient: 2.5D map: traversable below this height gradient [m] (habitat climbs 0.2 m,
            plus discretisation noise).
        gap_cells: 2.5D map: unobserved gaps up to this width are filled from their neighbours [cells].
        exit_radius: when the agent stands within an obstacle's clearance, a straight way out to the nearest
            navigable cell within this distance is added to the 2D map [m].
    """

    traversable_gradient: float = 0.3
    gap_cells: int = 3
    exit_radius: float = 1.0

    def __post_init__(self) -> None:
        if self.traversable_gradient <= 0:
            raise ValueError(f"traversable_gradient={self.traversable_gradient} must be > 0 [m]")
        if self.gap_cells < 0:
            raise ValueError(f"gap_cells={self.gap_cells} must be >= 0 [cells]")
        if self.exit_radius <= 0:
            raise ValueError(f"exit_radius={self.exit_radius} must be > 0 [m]")


def nearest_cell(mask: np.ndarray, cell: tuple[int, int], radius: int) -> tuple[int, int] | None:
    """The True cell of ``mask`` nearest (straight line) to ``cell`` within ``radius`` cells, or None."""
    r0, c0 = max(cell[0] - radius, 0), max(cell[1] - radius, 0)
    rows, cols = np.nonzero(mask[r0 : cell[0] + radius + 1, c0 : cell[1] + radius + 1])
    if rows.size == 0:
        return None
    best = np.argmin((rows + r0 - cell[0]) ** 2 + (cols + c0 - cell[1]) ** 2)
    return int(rows[best]) + r0, int(cols[best]) + c0


class NavMaps:
    """The current floor's navigation maps and distances (see the module docstring).

    Args:
        world: the world model to read the floor maps from.
        planner: the ``planner`` component (distance fields and paths).
        config: map parameters.
        agent_radius: the task's agent radius [m] (the 2.5D map's clearance from steep edges).
    """

    def __init__(self, world: WorldView, planner: Any, config: NavMapsConfig, agent_radius: float) -> None:
        self.world = world
        self.planner = planner
        self.config = config
        self.agent_radius = agent_radius

    def reset(self) -> None:
        self.epoch = 0  # planners reuse their distance field while this stays (see ``map_key``)
        self.epoch_step = 0
        self.step = 0
        self._place: tuple[int, int, int] | None = None
        self.pose: Pose | None = None
        self._agent_cell: tuple[Pose, GridSpec, tuple[int, int]] | None = None  # (pose, grid) -> its cell
        self._climbing: tuple[tuple, np.ndarray] | None = None  # (floor, version, agent cell) -> map
        self._navigable: tuple[tuple, np.ndarray] | None = None

    def begin_step(self, pose: Pose, collided: bool, step: int) -> None:
        """The agent's pose of this step: a new distance-field epoch when it changed cell or floor, or bumped."""
        self.pose = pose
        self.step = step
        place = (self.world.floors.current, *self.agent_cell())
        if place != self._place or collided:
            self.new_epoch()
        self._place = place

    # -- geometry -----------------------------------------------------------------------------------------

    @property
    def resolution(self) -> float:
        return self.world.floors.grid.resolution

    def agent_cell(self) -> tuple[int, int]:
        """The grid cell of this step's pose (computed once per pose and grid: it is asked for many times)."""
        assert self.pose is not None, "begin_step() first"
        grid = self.world.floors.grid
        if self._agent_cell is None or self._agent_cell[0] is not self.pose or self._agent_cell[1] is not grid:
            row, col = grid.world_to_cell(self.pose.position[0], self.pose.position[2])
            self._agent_cell = (self.pose, grid, (int(row), int(col)))
        return self._agent_cell[2]

    def map_key(self, layers: Layers) -> tuple:
        """The key under which planners may reuse their distance field.

        It changes when the agent moves to another cell or floor, or bumps into something, but not while it
        turns in place: the map grows at its edges then, which changes no distance between known cells, so
        the field is recomputed only about every other step. (Frontiers seen during the turn get their
        distances at the next move; when no frontier is reachable on a reused field, the frontier policy
        starts a fresh epoch before concluding anything.)
        """
        return (self.world.floors.current, self.epoch, layers)

    def new_epoch(self) -> None:
        """Make planners recompute their distance fields (the map changed in a way that matters)."""
        self.epoch += 1
        self.epoch_step = self.step

    @property
    def epoch_is_fresh(self) -> bool:
        """The distance fields were renewed during this step."""
        return self.epoch_step == self.step

    # -- maps ---------------------------------------------------------------------------------------------

    def navigable(self) -> np.ndarray:
        """The 2D navigable map; when the agent stands within the clearance of an obstacle (after a graze,
        or an obstacle seen late), the straight line to the nearest navigable cell is added, so that the
        plan leads out of the clearance zone first instead of along the obstacle."""
        floor = self.world.active_floor
        key = (floor.index, floor.version, self.agent_cell())
        if self._navigable is not None and self._navigable[0] == key:
            return self._navigable[1]
        navigable = self._with_exit(floor)
        self._navigable = (key, navigable)
        return navigable

    def _with_exit(self, floor: FloorMap) -> np.ndarray:
        navigable = floor.navigable()
        agent = self.agent_cell()
        if navigable[agent]:
            return navigable
        exit_cell = nearest_cell(navigable, agent, int(np.ceil(self.config.exit_radius / floor.grid.resolution)))
        if exit_cell is None:
            return navigable
        n = max(abs(exit_cell[0] - agent[0]), abs(exit_cell[1] - agent[1])) + 1
        rows = np.rint(np.linspace(agent[0], exit_cell[0], n)).astype(np.int64)
        cols = np.rint(np.linspace(agent[1], exit_cell[1], n)).astype(np.int64)
        line = np.zeros_like(navigable)
        line[rows, cols] = True
        # widened to 4-connectivity: the fast marching front does not pass diagonal-only links
        line |= np.roll(line, 1, axis=0) | np.roll(line, 1, axis=1)
        return navigable | (line & ~floor.obstacles())

    def climbing(self) -> np.ndarray:
        """The 2.5D traversable map of the current floor (stairs included), the agent's footprint added.

        Its clearance from steep edges is the bare agent radius: a flight is only about a metre wide, and
        its side edges are measured from the treads themselves, not from a wall cell's centre.
        """
        floor = self.world.active_floor
        key = (floor.index, floor.version, self.agent_cell())
        if self._climbing is not None and self._climbing[0] == key:
            return self._climbing[1]
        traversable = traversable_map(
            floor.height,
            floor.blocked,
            self.config.traversable_gradient,
            self.agent_radius / floor.grid.resolution,
            self.config.gap_cells,
        )
        assert self.pose is not None
        rows, cols = footprint_cells(floor.grid, self.pose.position[0], self.pose.position[2], floor.clearance)
        traversable[rows, cols] = True
        self._climbing = (key, traversable)
        return traversable

    def traversable(self, layers: Layers) -> np.ndarray:
        return self.navigable() if layers == "2d" else self.climbing()

    def distance(self, layers: Layers = "2d") -> np.ndarray:
        """Geodesic distance [m] from the agent's cell over the ``layers`` map; ``inf`` unreachable."""
        return self.planner.distance_field(
            self.traversable(layers), self.agent_cell(), self.resolution, map_key=self.map_key(layers)
        )

    def nearest_reachable(
        self, cell: tuple[int, int], radius: float = 1.5, layers: Layers = "2d"
    ) -> tuple[int, int] | None:
        """The reachable cell nearest (straight line) to ``cell`` within ``radius`` [m], or None."""
        return nearest_cell(np.isfinite(self.distance(layers)), cell, int(np.ceil(radius / self.resolution)))

    def path_cells(self, cell: tuple[int, int], layers: Layers = "2d") -> np.ndarray:
        """The planned path from the agent to ``cell``: (n, 2) cells, both ends included; (0, 2) unreachable."""
        return self.planner.path(
            self.traversable(layers), self.agent_cell(), cell, self.resolution, map_key=self.map_key(layers)
        )

    def path_to(self, cell: tuple[int, int], max_points: int, layers: Layers = "2d") -> np.ndarray:
        """The planned path to ``cell`` as (n, 3) world points [m] (y: the floor's base height), at most
        ``max_points`` of them evenly spaced by arc length, both ends included; (0, 3) when ``cell`` is
        unreachable."""
        cells = self.path_cells(cell, layers)
        if len(cells):
            cells = subsample_path(cells, max_points)
        floor = self.world.active_floor
        x, z = floor.grid.cell_to_world(cells[:, 0], cells[:, 1])
        return np.stack([x, np.full(len(cells), floor.base_height), z], axis=1).reshape(-1, 3)
