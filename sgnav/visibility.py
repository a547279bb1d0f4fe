"""Can the agent see an object from a cell? Top-down line-of-sight tests on a floor's maps.

- ``distance_to_box``: top-down distance of points to an object's box [m].
- ``nearest_box_cell``: the cell of the box nearest to a viewer, where a line of sight must reach.
- ``sight_blockers``: obstacle cells that hide the object (those reaching above its bottom).
- ``sees``: a straight line from a cell to the box crosses no blocker.
- ``view_cell``: the nearest reachable cell within a stop distance of the object that sees it.
"""

from __future__ import annotations

import numpy as np

from sgnav import fast_paths, portable
from sgnav.grid import GridSpec
from sgnav.mapping import FloorMap, bounding_window, segment_clear
from sgnav.types import ObjectNode

SIGHT_MARGIN = 0.05
"""[m] an obstacle hides an object only when it reaches this much above the object's bottom."""


def distance_to_box(x: np.ndarray, z: np.ndarray, node: ObjectNode) -> np.ndarray:
    """Top-down distance of points (x, z) [m] to the node's axis-aligned box [m]; 0 inside."""
    dx = np.maximum(np.maximum(node.extent_min[0] - x, x - node.extent_max[0]), 0.0)
    dz = np.maximum(np.maximum(node.extent_min[2] - z, z - node.extent_max[2]), 0.0)
    return portable.hypot(dx, dz)


def nearest_box_cell(grid: GridSpec, node: ObjectNode, cell: tuple[int, int]) -> tuple[int, int]:
    """The cell of the node's box point nearest to ``cell`` (top-down): where a line of sight must reach.

    Aiming at the nearest face rather than the centre lets an object against a wall (a wall-mounted tv,
    whose box touches the wall's cells) be seen from its own room, and still not through the wall.
    """
    x, z = grid.cell_to_world(*cell)
    nx = float(np.clip(x, node.extent_min[0], node.extent_max[0]))
    nz = float(np.clip(z, node.extent_min[2], node.extent_max[2]))
    row, col = grid.world_to_cell(nx, nz)
    return int(row), int(col)


def sight_blockers(floor: FloorMap, node: ObjectNode, window: tuple[slice, slice] | None = None) -> np.ndarray:
    """Obstacle cells that hide ``node``: those reaching above its bottom (a tv stand under a tv does not),
    except the object's own box. With ``window`` (rows, cols) only its cells are tested, the rest left False:
    enough for lines of sight inside it (a sampled segment stays in its end cells' box), and the whole map is
    not tested for one line (with ``sgnav.fast_paths.references()`` the whole map is)."""
    bottom = node.extent_min[1] - floor.base_height
    with np.errstate(invalid="ignore"):
        if window is None or not fast_paths.ENABLED:
            blockers = floor.occupancy & (floor.height > bottom + SIGHT_MARGIN)
        else:
            blockers = np.zeros(floor.occupancy.shape, bool)
            blockers[window] = floor.occupancy[window] & (floor.height[window] > bottom + SIGHT_MARGIN)
    r0, c0 = floor.grid.world_to_cell(node.extent_min[0], node.extent_min[2])
    r1, c1 = floor.grid.world_to_cell(node.extent_max[0], node.extent_max[2])
    blockers[max(int(r0), 0) : max(int(r1) + 1, 0), max(int(c0), 0) : max(int(c1) + 1, 0)] = False
    return blockers


def sees(floor: FloorMap, node: ObjectNode, cell: tuple[int, int], blockers: np.ndarray | None = None) -> bool:
    """A straight top-down line from ``cell`` reaches the node's box without crossing a sight blocker."""
    end = nearest_box_cell(floor.grid, node, cell)
    if blockers is None:
        line_box = (slice(min(cell[0], end[0]), max(cell[0], end[0]) + 1),
                    slice(min(cell[1], end[1]), max(cell[1], end[1]) + 1))
        blockers = sight_blockers(floor, node, line_box)
    return bool(segment_clear(~blockers, cell[0], cell[1], end[0], end[1]))


def view_cell(
    node: ObjectNode, floor: FloorMap, distance: np.ndarray, stop_distance: float
) -> tuple[int, int] | None:
    """The reachable cell nearest (geodesic) to the agent within ``stop_distance`` [m] of the object that sees it.

    When none is known yet (an object seen from afar, its surroundings unexplored), the reachable cell
    nearest to the object: walking there reveals more. None when nothing is reachable.

    Args:
        distance: geodesic distance from the agent [m], ``inf`` where unreachable.
    """
    grid = floor.grid
    reach = stop_distance + 0.5
    low_row, low_col = grid.world_to_cell(node.extent_min[0] - reach, node.extent_min[2] - reach)
    high_row, high_col = grid.world_to_cell(node.extent_max[0] + reach, node.extent_max[2] + reach)
    r0, c0 = max(int(low_row), 0), max(int(low_col), 0)
    r1, c1 = min(int(high_row) + 1, grid.shape[0]), min(int(high_col) + 1, grid.shape[1])
    rows, cols = np.mgrid[r0:r1, c0:c1]
    x, z = grid.cell_to_world(rows, cols)
    near = np.isfinite(distance[r0:r1, c0:c1]) & (distance_to_box(x, z, node) <= stop_distance - grid.resolution)
    blockers = sight_blockers(floor, node, (slice(r0, r1), slice(c0, c1)))  # the box and every candidate cell
    geodesic = np.where(near, distance[r0:r1, c0:c1], np.inf)
    for index in np.argsort(geodesic, axis=None)[: int(near.sum())]:
        cell = (int(rows.flat[index]), int(cols.flat[index]))
        if sees(floor, node, cell, blockers):
            return cell
    return reachable_cell_nearest_to(node, floor.grid, distance)


def reachable_cell_nearest_to(node: ObjectNode, grid: GridSpec, distance: np.ndarray) -> tuple[int, int] | None:
    """The reachable cell (finite ``distance``) with the smallest top-down distance to the node's box, or None."""
    window = bounding_window(np.isfinite(distance), 0)
    rows, cols = np.nonzero(np.isfinite(distance[window]))
    if rows.size == 0:
        return None
    rows, cols = rows + window[0].start, cols + window[1].start
    x, z = grid.cell_to_world(rows, cols)
    best = int(np.argmin(distance_to_box(x, z, node)))
    return int(rows[best]), int(cols[best])
