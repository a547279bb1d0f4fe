"""Per-floor navigability: a 2.5D height grid per level, eroded by the agent's footprint, and the move rule.

Level ``k`` holds floor ``k``'s slabs and the flights that leave it upwards and arrive from below, so a stair
cell is on two levels at the same height: that is where the agent (and the geodesic graph) changes level.

A cell is navigable where a support lies under its centre at height ``h`` and no box that reaches into the
agent's body ``(h + max_climb, h + agent_height)`` comes within ``agent_radius + half a cell diagonal`` of
the centre: so every point of a navigable cell is collision-free for the exact disc of ``agent_radius``.
Moves are checked at half-cell intervals along the segment: each sample must be navigable and within
``max_climb`` of the previous one (blocked moves do not slide, as in habitat's ObjectNav setting).

Slivers narrower than :data:`MIN_PASSAGE` (between furniture, say) are removed by a morphological opening:
the 0.25 m x 30 deg move lattice cannot thread them, and a geodesic through them would promise a path that
no agent can walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sgnav.grid import GridSpec

from .house import SNAP, House

GRID_MARGIN = 0.5  # [m] around the footprint
MIN_PASSAGE = 0.2  # [m] narrowest band of navigable cell centres kept


@dataclass
class NavMesh:
    """Attributes:
    grid: the x-z grid shared by all levels.
    height: (L, rows, cols) walkable surface height [m], nan where there is none.
    navigable: (L, rows, cols) bool.
    cost_height: (L, rows, cols) height used for path costs: ``height`` with stairs smoothed to a ramp, so the
        cost of climbing one tread equals the 3D length of the agent's move [m].
    """

    grid: GridSpec
    height: np.ndarray
    navigable: np.ndarray
    cost_height: np.ndarray
    max_climb: float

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
                    if abs(h - height) <= self.max_climb + 1e-6:
                        level, height = candidate, float(h)
                        break
            else:
                return None
        return (x0 + dx, height, z0 + dz), level


def build_navmesh(
    house: House, agent_radius: float, agent_height: float, max_climb: float, resolution: float = SNAP
) -> NavMesh:
    """Rasterise supports and obstacles of every level (see the module docstring)."""
    rows = math.ceil((house.depth + 2 * GRID_MARGIN) / resolution)
    cols = math.ceil((house.width + 2 * GRID_MARGIN) / resolution)
    grid = GridSpec(resolution, -GRID_MARGIN, -GRID_MARGIN, (rows, cols))
    scene = house.scene
    stair_ids = {s.stair_id for s in house.stairs}
    is_step = np.isin(scene.instance, list(stair_ids))
    reach = agent_radius + resolution * math.sqrt(0.5)
    levels = house.num_floors
    radius = round(MIN_PASSAGE / 2 / resolution)
    offsets = np.arange(-radius, radius + 1)
    passage = offsets[:, None] ** 2 + offsets[None, :] ** 2 <= radius**2
    height = np.full((levels, rows, cols), np.nan)
    navigable = np.zeros((levels, rows, cols), dtype=bool)
    xs, zs = grid.cell_to_world(np.arange(rows)[:, None], np.arange(cols)[None, :])
    xs, zs = np.broadcast_to(xs, (rows, cols)), np.broadcast_to(zs, (rows, cols))
    for level in range(levels):
        supports = scene.support & ((scene.level == level) | (is_step & (scene.level == level - 1)))
        surface = rasterise_supports(grid, scene.lo[supports], scene.hi[supports], rows, cols)
        blocked = rasterise_obstacles(grid, scene.lo, scene.hi, surface, xs, zs, reach, agent_height, max_climb)
        height[level] = surface
        navigable[level] = ndimage.binary_opening(np.isfinite(surface) & ~blocked, structure=passage)
    return NavMesh(grid, height, navigable, stair_ramps(house, grid, height), max_climb)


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


def rasterise_obstacles(grid, lo, hi, surface, xs, zs, reach, agent_height, max_climb) -> np.ndarray:
    """Cells whose disc of radius ``reach`` meets a box inside the agent's body span at that cell."""
    rows, cols = surface.shape
    blocked = np.zeros((rows, cols), dtype=bool)
    known = np.isfinite(surface)
    if not known.any():
        return blocked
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
        blocked[r0:r1, c0:c1] |= in_body & (gap_x**2 + gap_z**2 < reach**2)
    return blocked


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
