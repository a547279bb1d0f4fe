"""Per-floor navigability: a 2.5D height grid per level, the agent's disc, and the move rule.

Level ``k`` holds floor ``k``'s slabs and the flights that leave it upwards and arrive from below, so a stair
cell is on two levels at the same height: that is where the agent (and the geodesic graph) changes level.

A cell is navigable where a support lies under its centre at height ``h`` and the agent's disc of
``agent_radius`` centred there meets no box that reaches into the agent's body ``(h + max_climb, h +
agent_height)``, and the cell lies in a band of such cells wide enough for the move lattice to follow. The
lattice moves ``forward_step`` along one of the headings ``start yaw + k turn_angle``: the heading nearest to a
passage's direction is off by up to ``turn_angle / 2``, so following the passage means zig-zagging up to
``forward_step * sin(turn_angle / 2)`` sideways (6.5 cm for 0.25 m and 30 deg). A band of navigable centres
narrower than that can be walked only with a lucky start yaw, and a geodesic through it would promise a path
the agent mostly cannot walk: the free cells are opened by a disc of that diameter (3 cells at 5 cm), which keeps
every gap at least 2 ``agent_radius`` + 0.15 m wide (0.51 m by default) and closes only narrower ones.

The move rule checks a forward move at half-cell intervals along the segment: each sample must lie in a
navigable cell within ``max_climb`` of the previous sample's height, and, in the cells within half a cell
diagonal of an obstacle (where the centre is clear but the rest of the cell may not be), the disc at the sample
itself must be clear of those obstacles. So every position the agent reaches is collision-free for the exact
disc, and every cell the geodesic graph uses is one the agent can stand in (blocked moves do not slide, as in
habitat's ObjectNav setting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sgnav.grid import GridSpec

from .house import SNAP, House

GRID_MARGIN = 0.5  # [m] around the footprint


@dataclass
class NavMesh:
    """Attributes:
    grid: the x-z grid shared by all levels.
    height: (L, rows, cols) walkable surface height [m], nan where there is none.
    navigable: (L, rows, cols) bool.
    cost_height: (L, rows, cols) height used for path costs: ``height`` with stairs smoothed to a ramp, so the
        cost of climbing one tread equals the 3D length of the agent's move [m].
    agent_radius: the disc's radius [m].
    near_start: (L * rows * cols + 1,) offsets into ``near_rects`` per flat cell index (CSR): the obstacles
        within ``agent_radius`` + half a cell diagonal of a navigable cell's centre.
    near_rects: (K, 4) x-z footprints ``(x0, z0, x1, z1)`` [m] of those obstacles.
    """

    grid: GridSpec
    height: np.ndarray
    navigable: np.ndarray
    cost_height: np.ndarray
    max_climb: float
    agent_radius: float
    near_start: np.ndarray
    near_rects: np.ndarray

    @property
    def num_levels(self) -> int:
        return self.height.shape[0]

    def locate(self, position) -> tuple[int, int, int] | None:
        """(level, row, col) of a feet position: the level whose surface there is nearest to ``y``."""
        row, col = self.grid.world_to_cell(position[0], position[2])
        if not self.grid.contains(row, col):
            return None
        gaps = np.abs(self.height[:, row, col] - position[1])
        gaps[~self.navigable[:, row, col]] = np.inf
        level = int(np.argmin(gaps))
        return (level, int(row), int(col)) if gaps[level] < 0.05 else None

    def try_move(self, position, level: int, yaw: float, distance: float):
        """Feet position and level after moving ``distance`` [m] along ``yaw`` [rad], or None when blocked."""
        dx, dz = -math.sin(yaw) * distance, -math.cos(yaw) * distance
        samples = max(1, math.ceil(distance / (self.grid.resolution / 2)))
        x0, height, z0 = position
        res, ox, oz = self.grid.resolution, self.grid.origin_x, self.grid.origin_z
        rows, cols = self.grid.shape
        for i in range(1, samples + 1):
            x, z = x0 + dx * i / samples, z0 + dz * i / samples
            row, col = math.floor((z - oz) / res), math.floor((x - ox) / res)
            if not (0 <= row < rows and 0 <= col < cols):
                return None
            for candidate in (level, level + 1, level - 1):
                if 0 <= candidate < self.num_levels and self.navigable[candidate, row, col]:
                    h = self.height[candidate, row, col]
                    if abs(h - height) <= self.max_climb + 1e-6 and self.disc_is_clear(candidate, row, col, x, z):
                        level, height = candidate, float(h)
                        break
            else:
                return None
        return (x0 + dx, height, z0 + dz), level

    def disc_is_clear(self, level: int, row: int, col: int, x: float, z: float) -> bool:
        """Whether the disc at ``(x, z)`` [m], inside navigable cell ``(level, row, col)``, misses the obstacles
        near that cell (only cells within half a cell diagonal of an obstacle have any)."""
        rows, cols = self.grid.shape
        flat = (level * rows + row) * cols + col
        start, end = self.near_start[flat], self.near_start[flat + 1]
        if start == end:
            return True
        rects = self.near_rects[start:end]
        gap_x = np.maximum(np.maximum(rects[:, 0] - x, x - rects[:, 2]), 0.0)
        gap_z = np.maximum(np.maximum(rects[:, 1] - z, z - rects[:, 3]), 0.0)
        return bool(np.all(gap_x * gap_x + gap_z * gap_z >= self.agent_radius**2))


def build_navmesh(
    house: House,
    agent_radius: float,
    agent_height: float,
    max_climb: float,
    forward_step: float,
    turn_angle: float,
    resolution: float = SNAP,
) -> NavMesh:
    """Rasterise supports and obstacles of every level; ``turn_angle`` in [deg] (see the module docstring)."""
    rows = math.ceil((house.depth + 2 * GRID_MARGIN) / resolution)
    cols = math.ceil((house.width + 2 * GRID_MARGIN) / resolution)
    grid = GridSpec(resolution, -GRID_MARGIN, -GRID_MARGIN, (rows, cols))
    scene = house.scene
    stair_ids = {s.stair_id for s in house.stairs}
    is_step = np.isin(scene.instance, list(stair_ids))
    levels = house.num_floors
    band = lattice_band(forward_step, turn_angle, resolution)
    height = np.full((levels, rows, cols), np.nan)
    navigable = np.zeros((levels, rows, cols), dtype=bool)
    near_cells, near_boxes = [], []
    xs, zs = grid.cell_to_world(np.arange(rows)[:, None], np.arange(cols)[None, :])
    xs, zs = np.broadcast_to(xs, (rows, cols)), np.broadcast_to(zs, (rows, cols))
    for level in range(levels):
        supports = scene.support & ((scene.level == level) | (is_step & (scene.level == level - 1)))
        surface = rasterise_supports(grid, scene.lo[supports], scene.hi[supports], rows, cols)
        blocked, cells, boxes = rasterise_obstacles(
            grid, scene.lo, scene.hi, surface, xs, zs, agent_radius, agent_height, max_climb
        )
        height[level] = surface
        navigable[level] = ndimage.binary_opening(np.isfinite(surface) & ~blocked, structure=band)
        keep = navigable[level].ravel()[cells]
        near_cells.append(level * rows * cols + cells[keep])
        near_boxes.append(boxes[keep])
    near_start, near_rects = index_near_obstacles(
        np.concatenate(near_cells), np.concatenate(near_boxes), scene.lo, scene.hi, levels * rows * cols
    )
    return NavMesh(grid, height, navigable, stair_ramps(house, grid, height), max_climb, agent_radius, near_start,
                   near_rects)


def lattice_band(forward_step: float, turn_angle: float, resolution: float) -> np.ndarray:
    """Disc of cells (structuring element) spanning the move lattice's sideways drift ``forward_step`` [m] x
    sin(``turn_angle`` [deg] / 2) between its outer cell centres."""
    drift = forward_step * math.sin(math.radians(turn_angle) / 2)
    radius = math.ceil(drift / resolution / 2 - 1e-9)
    offsets = np.arange(-radius, radius + 1)
    return offsets[:, None] ** 2 + offsets[None, :] ** 2 <= radius**2


def cell_span(lo: float, hi: float, origin: float, resolution: float, count: int) -> tuple[int, int]:
    """Index range of the cells whose centres lie in ``[lo, hi]``."""
    first = max(0, math.ceil((lo - origin) / resolution - 0.5 - 1e-9))
    last = min(count, math.floor((hi - origin) / resolution - 0.5 + 1e-9) + 1)
    return first, last


def rasterise_supports(grid: GridSpec, lo: np.ndarray, hi: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """Highest support top under each cell centre [m], nan where there is none."""
    surface = np.full((rows, cols), -np.inf)
    for b in range(len(lo)):
        r0, r1 = cell_span(lo[b, 2], hi[b, 2], grid.origin_z, grid.resolution, rows)
        c0, c1 = cell_span(lo[b, 0], hi[b, 0], grid.origin_x, grid.resolution, cols)
        if r1 > r0 and c1 > c0:
            np.maximum(surface[r0:r1, c0:c1], hi[b, 1], out=surface[r0:r1, c0:c1])
    surface[np.isinf(surface)] = np.nan
    return surface


def rasterise_obstacles(grid, lo, hi, surface, xs, zs, radius, agent_height, max_climb):
    """(blocked, near cells, near boxes) of one level.

    ``blocked``: (rows, cols) cells whose centre is closer than ``radius`` [m] to a box inside the agent's body
    span at that cell. The pairs (flat cell index, box index) list every box within ``radius`` + half a cell
    diagonal of a cell's centre that does not block it: the move rule checks those at the exact position.
    """
    rows, cols = surface.shape
    blocked = np.zeros((rows, cols), dtype=bool)
    cells: list[np.ndarray] = []
    boxes: list[np.ndarray] = []
    known = np.isfinite(surface)
    if known.any():
        reach = radius + grid.resolution * math.sqrt(0.5)
        lowest, highest = np.nanmin(surface), np.nanmax(surface)
        relevant = (lo[:, 1] < highest + agent_height) & (hi[:, 1] > lowest + max_climb)
        for b in np.flatnonzero(relevant):
            r0, r1 = cell_span(lo[b, 2] - reach, hi[b, 2] + reach, grid.origin_z, grid.resolution, rows)
            c0, c1 = cell_span(lo[b, 0] - reach, hi[b, 0] + reach, grid.origin_x, grid.resolution, cols)
            if r1 <= r0 or c1 <= c0:
                continue
            h = surface[r0:r1, c0:c1]
            x, z = xs[r0:r1, c0:c1], zs[r0:r1, c0:c1]
            gap_x = np.maximum(np.maximum(lo[b, 0] - x, x - hi[b, 0]), 0.0)
            gap_z = np.maximum(np.maximum(lo[b, 2] - z, z - hi[b, 2]), 0.0)
            with np.errstate(invalid="ignore"):
                in_body = (lo[b, 1] < h + agent_height) & (hi[b, 1] > h + max_climb + 1e-6)
            gap = gap_x**2 + gap_z**2
            blocked[r0:r1, c0:c1] |= in_body & (gap < radius**2)
            near_r, near_c = np.nonzero(in_body & (gap >= radius**2) & (gap < reach**2))
            cells.append((near_r + r0) * cols + near_c + c0)
            boxes.append(np.full(len(near_r), b))
    if not cells:
        return blocked, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return blocked, np.concatenate(cells).astype(np.int64), np.concatenate(boxes).astype(np.int64)


def index_near_obstacles(cells, boxes, lo, hi, num_cells):
    """CSR of the (flat cell, box) pairs: offsets per cell and the boxes' x-z footprints, grouped by cell."""
    order = np.argsort(cells, kind="stable")
    cells, boxes = cells[order], boxes[order]
    start = np.zeros(num_cells + 1, dtype=np.int64)
    np.add.at(start, cells + 1, 1)
    rects = np.stack([lo[boxes, 0], lo[boxes, 2], hi[boxes, 0], hi[boxes, 2]], axis=1)
    return np.cumsum(start), rects


def stair_ramps(house: House, grid: GridSpec, height: np.ndarray) -> np.ndarray:
    """``height`` with each flight replaced by a ramp of slope rise/tread through its steps' mid-points."""
    ramp = height.copy()
    rows, cols = grid.shape
    for stair in house.stairs:
        r0, r1 = cell_span(stair.bbox_min[2], stair.bbox_max[2], grid.origin_z, grid.resolution, rows)
        c0, c1 = cell_span(stair.bbox_min[0], stair.bbox_max[0], grid.origin_x, grid.resolution, cols)
        _, z = grid.cell_to_world(np.arange(r0, r1), 0)
        rising_z = stair.top[2] > stair.bottom[2]
        along = (z - stair.bbox_min[2]) if rising_z else (stair.bbox_max[2] - z)
        tread = (stair.bbox_max[2] - stair.bbox_min[2]) / (stair.num_steps - 1)
        values = house.floors[stair.from_floor].base_height + stair.rise * (along / tread + 0.5)
        for level in (stair.from_floor, stair.to_floor):
            ramp[level, r0:r1, c0:c1] = values[:, None]
    return ramp
