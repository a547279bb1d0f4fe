"""Region grouping: cluster objects that are close and not separated by walls (paper appendix, "Region grouping").

Steps:

1. ``wall_normals``: walls are cells where the height map's gradient (largest height step to an 8-neighbour) is
   at least 1.2 m; each wall cell gets its wall's normal.
2. ``neighbour_links``: for each object its k nearest neighbours (k-d tree over top-down ``x, z``); a link
   survives if it is shorter than ``d_max`` and the segment crosses fewer than ``w_max`` wall cells, counted
   in a narrow rectangular corridor around the segment (``corridor_wall_cells``).
3. ``cluster_links``: connected components of the surviving links; components with at least ``n_min``
   objects (or holding a stair) are regions.
4. ``match_region_ids``: a new cluster inherits the id of the previous region it shares most members with, so
   ids do not churn and a relabelled or new region can be detected.

The corridor count, precisely: the corridor is the rectangle of half-width ``corridor_halfwidth`` around the
segment, sampled every cell along and across it. A wall cell in it counts when its wall *crosses* the segment:
its wall normal (the direction of the height gradient) is within 45 deg of the segment's direction. A wall
crossed head-on counts its thickness times the corridor's width; a doorway narrower than the corridor still
counts the wall beside its jambs, so links through doors are cut, while an opening wider than the corridor is
not a wall; walls running alongside the segment (objects standing against the same wall, narrow rooms) count
nothing. Wall cells inside either end object's own footprint are ignored: tall furniture (wardrobes,
fridges) makes height edges too.

Regrouping is incremental (:class:`IncrementalLinks`, one per floor): the wall normals are kept for the whole
grid and recomputed only next to height cells that changed; the wall count of a pair is cached, keyed by both
objects' cells and footprints, and dropped when a wall normal changes in the tiles its corridor spans. The
links, hence the regions, are exactly those :func:`neighbour_links` computes from scratch.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from sgnav import portable
from sgnav.grid import GridSpec


def wall_normals(height_map: np.ndarray, threshold: float) -> np.ndarray:
    """(rows, cols, 2) float32 unit wall normals ``(d_row, d_col)``; zero where a cell is no wall.

    A cell is a wall when its largest height difference to an 8-neighbour is at least ``threshold`` [m]; its
    normal is the direction of the height gradient (central differences). Unknown cells are never walls, and as
    neighbours they count as floor level (height 0): the floor at the foot of a wall, and the room behind it,
    are often not yet observed, while the wall itself is. Beyond the map's edge the edge cells are replicated.
    """
    heights = np.ascontiguousarray(height_map, dtype=np.float32)
    normals = np.zeros((*heights.shape, 2), np.float32)
    _normals_box(heights, normals, 0, heights.shape[0], 0, heights.shape[1], np.float32(threshold))
    return normals


@numba.njit(cache=True)
def _normal_at(heights, r, c, threshold):
    """Wall normal of cell (r, c) of a float32 height map (neighbours beyond the edge: the edge cells)."""
    rows, cols = heights.shape[0], heights.shape[1]
    zero = np.float32(0.0)
    h = heights[r, c]
    if np.isnan(h):
        return zero, zero
    step = zero
    for dr in range(-1, 2):
        rr = min(max(r + dr, 0), rows - 1)
        for dc in range(-1, 2):
            cc = min(max(c + dc, 0), cols - 1)
            step = max(step, abs(h - _floor_if_unknown(heights[rr, cc])))
    if step < threshold:
        return zero, zero
    up, down = max(r - 1, 0), min(r + 1, rows - 1)
    left, right = max(c - 1, 0), min(c + 1, cols - 1)
    d_row = _floor_if_unknown(heights[down, c]) - _floor_if_unknown(heights[up, c])
    d_col = _floor_if_unknown(heights[r, right]) - _floor_if_unknown(heights[r, left])
    norm = np.hypot(d_row, d_col)
    if norm > 0:
        return d_row / norm, d_col / norm
    return zero, zero


@numba.njit(cache=True)
def _normals_box(heights, normals, r0, r1, c0, c1, threshold):
    """Fill ``normals[r0:r1, c0:c1]`` from the float32 ``heights`` (same shape)."""
    for r in range(r0, r1):
        for c in range(c0, c1):
            nr, nc = _normal_at(heights, r, c, threshold)
            normals[r, c, 0] = nr
            normals[r, c, 1] = nc


@numba.njit(cache=True)
def _floor_if_unknown(h):
    return np.float32(0.0) if np.isnan(h) else h


CROSSING_COS = float(portable.cos(np.deg2rad(45.0)))
"""A wall cell crosses a segment when its normal is within 45 deg of the segment's direction."""


@numba.njit(cache=True)
def corridor_wall_cells(normals, r0, c0, r1, c1, halfwidth, ignore0, ignore1, limit):
    """Crossing wall cells in the corridor from cell (r0, c0) to (r1, c1), see the module docstring.

    ``normals`` from :func:`wall_normals`; ``halfwidth`` [cells]; ``ignore0``/``ignore1`` are
    (row_min, row_max, col_min, col_max) boxes [cells] whose wall cells do not count (the end objects);
    counting stops once ``limit`` is reached (the link is cut anyway).
    """
    return _corridor_wall_cells(normals, 0, 0, r0, c0, r1, c1, halfwidth, ignore0, ignore1, limit)


@numba.njit(cache=True)
def _corridor_wall_cells(normals, off_r, off_c, r0, c0, r1, c1, halfwidth, ignore0, ignore1, limit):
    """:func:`corridor_wall_cells` on a crop of the normals whose cell (0, 0) is cell (off_r, off_c) of the grid.

    Positions and ignore boxes are grid cells, so a result does not depend on the crop (the corridor must lie
    in it, or at the grid's edge).
    """
    length = np.hypot(r1 - r0, c1 - c0)
    if length < 1e-9:
        return 0
    ur, uc = (r1 - r0) / length, (c1 - c0) / length
    total = 0
    for i in range(int(np.ceil(length)) + 1):
        t = min(float(i), length)
        total += _cross_section_wall_cells(
            normals, off_r, off_c, r0 + ur * t, c0 + uc * t, ur, uc, halfwidth, ignore0, ignore1, limit - total
        )
        if total >= limit:
            return total
    return total


@numba.njit(cache=True)
def _cross_section_wall_cells(normals, off_r, off_c, pr, pc, ur, uc, halfwidth, ignore0, ignore1, limit):
    """Crossing wall cells of the corridor's cross-section through (pr, pc) [cells] across the unit direction
    (ur, uc), at most ``limit``; ``normals`` a crop whose cell (0, 0) is grid cell (off_r, off_c)."""
    rows, cols = normals.shape[0], normals.shape[1]
    nr, nc = -uc, ur
    found = 0
    for j in range(-halfwidth, halfwidth + 1):
        r = int(np.floor(pr + nr * j + 0.5))
        c = int(np.floor(pc + nc * j + 0.5))
        rr, cc = r - off_r, c - off_c
        if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
            continue
        if abs(normals[rr, cc, 0] * ur + normals[rr, cc, 1] * uc) < CROSSING_COS:
            continue  # no wall, or a wall alongside the segment
        if ignore0[0] <= r <= ignore0[1] and ignore0[2] <= c <= ignore0[3]:
            continue
        if ignore1[0] <= r <= ignore1[1] and ignore1[2] <= c <= ignore1[3]:
            continue
        found += 1
        if found >= limit:
            return found
    return found


@numba.njit(cache=True)
def pair_wall_cells(normals, rows, cols, pairs, halfwidth, footprints, limit, off_r=0, off_c=0):
    """:func:`corridor_wall_cells` of each object pair (m, 2), objects at continuous cells ``rows``, ``cols``.

    ``normals`` may be a crop whose cell (0, 0) is grid cell (``off_r``, ``off_c``); positions and footprints
    are grid cells.
    """
    counts = np.zeros(len(pairs), np.int64)
    for k in range(len(pairs)):
        i, j = pairs[k, 0], pairs[k, 1]
        counts[k] = _corridor_wall_cells(
            normals, off_r, off_c, rows[i], cols[i], rows[j], cols[j], halfwidth, footprints[i], footprints[j], limit
        )
    return counts


@numba.njit(cache=True)
def _tiled_pair_wall_cells(normals, rows, cols, pairs, halfwidth, footprints, limit, wall_sums, tile):
    """:func:`pair_wall_cells` on full-grid ``normals``, skipping the corridor's cross-sections that lie in
    tiles without wall cells (``wall_sums``: 2-D prefix sums of wall cells per ``tile`` x ``tile`` tile), so
    the counts are the same."""
    counts = np.zeros(len(pairs), np.int64)
    n_rows, n_cols = normals.shape[0], normals.shape[1]
    t_rows, t_cols = wall_sums.shape[0] - 1, wall_sums.shape[1] - 1
    for k in range(len(pairs)):
        i, j = pairs[k, 0], pairs[k, 1]
        r0, c0, r1, c1 = rows[i], cols[i], rows[j], cols[j]
        ignore0, ignore1 = footprints[i], footprints[j]
        length = np.hypot(r1 - r0, c1 - c0)
        if length < 1e-9:
            continue
        ur, uc = (r1 - r0) / length, (c1 - c0) / length
        nr, nc = -uc, ur
        total = 0
        for s in range(int(np.ceil(length)) + 1):
            t = min(float(s), length)
            pr, pc = r0 + ur * t, c0 + uc * t
            # Tiles holding every cell of this cross-section (one cell to spare): skip it if they hold no wall.
            lo_r = min(pr - nr * halfwidth, pr + nr * halfwidth)
            hi_r = max(pr - nr * halfwidth, pr + nr * halfwidth)
            lo_c = min(pc - nc * halfwidth, pc + nc * halfwidth)
            hi_c = max(pc - nc * halfwidth, pc + nc * halfwidth)
            ta = min(max(int(np.floor(lo_r)) - 1, 0), n_rows - 1) // tile
            tb = min(max(int(np.floor(hi_r)) + 2, 0), n_rows - 1) // tile
            tc = min(max(int(np.floor(lo_c)) - 1, 0), n_cols - 1) // tile
            td = min(max(int(np.floor(hi_c)) + 2, 0), n_cols - 1) // tile
            tb, td = min(tb, t_rows - 1), min(td, t_cols - 1)
            walls = wall_sums[tb + 1, td + 1] - wall_sums[ta, td + 1] - wall_sums[tb + 1, tc] + wall_sums[ta, tc]
            if walls == 0:
                continue
            total += _cross_section_wall_cells(
                normals, 0, 0, pr, pc, ur, uc, halfwidth, ignore0, ignore1, limit - total
            )
            if total >= limit:
                break
        counts[k] = total
    return counts


def object_footprints(extent_min: np.ndarray, extent_max: np.ndarray, grid: GridSpec, margin: float) -> np.ndarray:
    """(n, 4) int boxes ``row_min, row_max, col_min, col_max`` [cells] of objects' top-down extents + ``margin`` [m]."""
    row_min, col_min = grid.world_to_cell(extent_min[:, 0] - margin, extent_min[:, 2] - margin)
    row_max, col_max = grid.world_to_cell(extent_max[:, 0] + margin, extent_max[:, 2] + margin)
    return np.stack([row_min, row_max, col_min, col_max], axis=1).astype(np.int64)


def candidate_pairs(centers_xz: np.ndarray, k: int, max_distance: float) -> np.ndarray:
    """(m, 2) sorted unique index pairs ``i < j``: one among the other's ``k`` nearest, closer than ``max_distance``."""
    n = len(centers_xz)
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    distances, neighbours = cKDTree(centers_xz).query(centers_xz, k=min(k + 1, n))
    source = np.repeat(np.arange(n), neighbours.shape[1] - 1)
    target = neighbours[:, 1:].ravel()
    keep = (distances[:, 1:].ravel() < max_distance) & (target != source)
    if not keep.any():
        return np.empty((0, 2), dtype=np.int64)
    low, high = np.minimum(source[keep], target[keep]), np.maximum(source[keep], target[keep])
    codes = np.unique(low.astype(np.int64) * n + high)
    return np.stack([codes // n, codes % n], axis=1)


def continuous_cells(centers_xz: np.ndarray, grid: GridSpec) -> tuple[np.ndarray, np.ndarray]:
    """Continuous cell coordinates (cell centres at integers) of top-down points, rows and columns."""
    rows = (centers_xz[:, 1] - grid.origin_z) / grid.resolution - 0.5
    cols = (centers_xz[:, 0] - grid.origin_x) / grid.resolution - 0.5
    return rows, cols


def corridor_halfwidth_cells(corridor_halfwidth: float, grid: GridSpec) -> int:
    return max(1, int(round(corridor_halfwidth / grid.resolution)))


def corridor_box(rows: np.ndarray, cols: np.ndarray, halfwidth: int, grid: GridSpec) -> tuple[int, int, int, int]:
    """Cells ``[r0, r1) x [c0, c1)`` holding every corridor between the points, with one cell to spare."""
    margin = halfwidth + 2
    r0 = max(0, int(np.floor(rows.min())) - margin)
    c0 = max(0, int(np.floor(cols.min())) - margin)
    r1 = min(grid.shape[0], int(np.ceil(rows.max())) + margin + 1)
    c1 = min(grid.shape[1], int(np.ceil(cols.max())) + margin + 1)
    return r0, r1, c0, c1


def neighbour_links(
    centers_xz: np.ndarray,
    footprints: np.ndarray,
    height_map: np.ndarray,
    grid: GridSpec,
    k: int,
    max_distance: float,
    max_wall_cells: int,
    corridor_halfwidth: float,
    wall_threshold: float,
) -> np.ndarray:
    """(m, 2) index pairs ``i < j`` of objects linked by the k-NN, distance and wall tests (from scratch).

    :class:`IncrementalLinks` gives the same links, reusing the wall counts of unchanged pairs.

    Args:
        centers_xz: (n, 2) top-down object centres ``x, z`` [m].
        footprints: (n, 4) boxes from :func:`object_footprints` [cells].
        height_map: the floor's height map on ``grid`` [m], NaN unknown.
        k: neighbours queried per object.
        max_distance: ``d_max`` [m]; links must be strictly shorter.
        max_wall_cells: ``w_max`` [cells]; links must cross strictly fewer.
        corridor_halfwidth: half the corridor's width [m].
        wall_threshold: height step that makes a wall [m].
    """
    pairs = candidate_pairs(centers_xz, k, max_distance)
    if not len(pairs):
        return pairs
    # Continuous cell coordinates, so the corridor is centred on the true positions.
    rows, cols = continuous_cells(centers_xz, grid)
    halfwidth = corridor_halfwidth_cells(corridor_halfwidth, grid)
    # Walls are needed only where corridors run: between the objects, plus the corridor's half-width.
    r0, r1, c0, c1 = corridor_box(rows, cols, halfwidth, grid)
    normals = wall_normals(height_map[r0:r1, c0:c1], wall_threshold)
    counts = pair_wall_cells(normals, rows, cols, pairs, halfwidth, footprints, max_wall_cells, r0, c0)
    return pairs[counts < max_wall_cells]


WALL_TILE = 8
"""Side [cells] of the tiles at which :class:`IncrementalLinks` tracks wall changes."""


@numba.njit(cache=True)
def _differs(new, old):
    """Whether two equally long 1-D uint32 arrays differ anywhere (a branch-free, vectorised scan)."""
    differs = np.uint32(0)
    for c in range(new.shape[0]):
        differs |= new[c] ^ old[c]
    return differs != 0


@numba.njit(cache=True)
def _sync_walls(heights, stored, normals, valid, dirty, walls, tile, r0, r1, c0, c1, threshold):
    """Bring the wall normals of the tiles over cells ``[r0, r1) x [c0, c1)`` up to date with ``heights``.

    ``heights`` and ``stored`` are float32 maps; ``stored`` is the one the normals were computed from, and
    ``valid`` marks tiles whose normals match it. Height cells that changed (bitwise, within one cell of these
    tiles) are copied into ``stored``; the normals of the tiles' cells next to them are recomputed, tiles
    outside whose normals may now be stale become invalid. ``dirty`` marks every tile whose normals changed or
    became invalid; ``walls`` counts the wall cells of each valid tile.
    """
    rows, cols = stored.shape[0], stored.shape[1]
    new_bits, old_bits = heights.view(np.uint32), stored.view(np.uint32)
    tr0, tr1 = r0 // tile, (r1 - 1) // tile + 1
    tc0, tc1 = c0 // tile, (c1 - 1) // tile + 1
    a0, a1 = tr0 * tile, min(rows, tr1 * tile)  # the tiles' cells
    b0, b1 = tc0 * tile, min(cols, tc1 * tile)
    s0, s1 = max(0, a0 - 1), min(rows, a1 + 1)  # and the ring their normals depend on
    q0, q1 = max(0, b0 - 1), min(cols, b1 + 1)
    redo = np.zeros((a1 - a0, b1 - b0), np.bool_)
    redo_tile = np.zeros((tr1 - tr0, tc1 - tc0), np.bool_)
    for r in range(s0, s1):
        if not _differs(new_bits[r, q0:q1], old_bits[r, q0:q1]):  # most rows did not change
            continue
        for c in range(q0, q1):
            if new_bits[r, c] == old_bits[r, c]:
                continue
            old_bits[r, c] = new_bits[r, c]
            for rr in range(max(0, r - 1), min(rows, r + 2)):
                for cc in range(max(0, c - 1), min(cols, c + 2)):
                    ti, tj = rr // tile, cc // tile
                    if a0 <= rr < a1 and b0 <= cc < b1:
                        redo[rr - a0, cc - b0] = True
                        redo_tile[ti - tr0, tj - tc0] = True
                    elif valid[ti, tj]:
                        valid[ti, tj] = False
                        dirty[ti, tj] = True
    for ti in range(tr0, tr1):
        for tj in range(tc0, tc1):
            whole = not valid[ti, tj]
            if not (whole or redo_tile[ti - tr0, tj - tc0]):
                continue
            count = 0
            for r in range(ti * tile, min(rows, (ti + 1) * tile)):
                for c in range(tj * tile, min(cols, (tj + 1) * tile)):
                    if whole or redo[r - a0, c - b0]:
                        nr, nc = _normal_at(stored, r, c, threshold)
                        if nr != normals[r, c, 0] or nc != normals[r, c, 1]:
                            normals[r, c, 0] = nr
                            normals[r, c, 1] = nc
                            dirty[ti, tj] = True
                    if normals[r, c, 0] != 0 or normals[r, c, 1] != 0:
                        count += 1
            walls[ti, tj] = count
            valid[ti, tj] = True


def _prefix_sums(values: np.ndarray) -> np.ndarray:
    """2-D prefix sums with a leading zero row and column."""
    sums = np.zeros((values.shape[0] + 1, values.shape[1] + 1), np.int64)
    sums[1:, 1:] = values.cumsum(0).cumsum(1)
    return sums


def _box_sums(sums: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Sums over inclusive boxes (m, 4) ``row_min, row_max, col_min, col_max``, from :func:`_prefix_sums`."""
    b = boxes
    top, bottom, left, right = b[:, 0], b[:, 1] + 1, b[:, 2], b[:, 3] + 1
    return sums[bottom, right] - sums[top, right] - sums[bottom, left] + sums[top, left]


class IncrementalLinks:
    """:func:`neighbour_links` of one floor, updated incrementally between groupings.

    The k-NN candidate pairs are found anew each time (cheap); the corridor wall count of a pair, the costly
    part, is cached, keyed by the two objects' states (continuous cells and footprints) and dropped when a wall
    normal changes in the tiles its corridor spans. Wall normals are kept for the whole grid and updated only
    where the height map changed. The links are exactly those of :func:`neighbour_links`.
    """

    def __init__(
        self,
        grid: GridSpec,
        k: int,
        max_distance: float,
        max_wall_cells: int,
        corridor_halfwidth: float,
        wall_threshold: float,
    ) -> None:
        self.grid = grid
        self.k, self.max_distance, self.max_wall_cells = k, max_distance, max_wall_cells
        self.halfwidth = corridor_halfwidth_cells(corridor_halfwidth, grid)
        self.threshold = np.float32(wall_threshold)
        self._stored = np.full(grid.shape, np.nan, np.float32)
        self._normals = np.zeros((*grid.shape, 2), np.float32)
        tiles = (-(-grid.shape[0] // WALL_TILE), -(-grid.shape[1] // WALL_TILE))
        self._valid = np.zeros(tiles, bool)
        self._dirty = np.zeros(tiles, bool)
        self._walls = np.zeros(tiles, np.int64)  # wall cells per tile
        # Object states by id (sorted): (row, col, footprint) and a version, new whenever the state changes.
        self._ids = np.empty(0, np.int64)
        self._states = np.empty((0, 6))
        self._versions = np.empty(0, np.int64)
        self._next_version = 0
        # Pair cache, sorted by key (version_i << 32 | version_j): linked?, and the corridor's tile box.
        self._keys = np.empty(0, np.int64)
        self._linked = np.empty(0, bool)
        self._tiles = np.empty((0, 4), np.int64)

    def links(self, ids: np.ndarray, centers_xz: np.ndarray, footprints: np.ndarray, height_map: np.ndarray):
        """:func:`neighbour_links` of the objects ``ids`` (unique) on this grid's ``height_map``."""
        ids = np.asarray(ids, dtype=np.int64)
        rows, cols = continuous_cells(centers_xz, self.grid)
        versions = self._update_versions(ids, rows, cols, footprints)
        pairs = candidate_pairs(centers_xz, self.k, self.max_distance)
        if not len(pairs):
            return pairs
        self._sync(height_map, corridor_box(rows, cols, self.halfwidth, self.grid))
        keys = (versions[pairs[:, 0]] << 32) | versions[pairs[:, 1]]
        at = np.minimum(np.searchsorted(self._keys, keys), max(0, len(self._keys) - 1))
        hit = self._keys[at] == keys if len(self._keys) else np.zeros(len(keys), bool)
        linked = np.zeros(len(pairs), bool)
        linked[hit] = self._linked[at[hit]]
        miss = np.flatnonzero(~hit)
        if len(miss):
            tiles = self._corridor_tiles(rows, cols, pairs[miss])
            wall_sums = _prefix_sums(self._walls)
            scan = miss[_box_sums(wall_sums, tiles) > 0]  # corridors over tiles without walls count 0
            if len(scan):
                counts = _tiled_pair_wall_cells(
                    self._normals, rows, cols, pairs[scan], self.halfwidth, footprints, self.max_wall_cells,
                    wall_sums, WALL_TILE,
                )
                linked[miss] = True
                linked[scan] = counts < self.max_wall_cells
            else:
                linked[miss] = True
            self._insert(keys[miss], linked[miss], tiles, versions)
        return pairs[linked]

    def _update_versions(self, ids, rows, cols, footprints) -> np.ndarray:
        states = np.column_stack([rows, cols, footprints]).astype(np.float64)
        versions = np.empty(len(ids), np.int64)
        same = np.zeros(len(ids), bool)
        if len(self._ids):
            at = np.minimum(np.searchsorted(self._ids, ids), len(self._ids) - 1)
            same = (self._ids[at] == ids) & np.all(self._states[at] == states, axis=1)
            versions[same] = self._versions[at[same]]
        fresh = int((~same).sum())
        versions[~same] = np.arange(self._next_version, self._next_version + fresh)
        self._next_version += fresh
        order = np.argsort(ids, kind="stable")
        self._ids, self._states, self._versions = ids[order], states[order], versions[order]
        return versions

    def _sync(self, height_map, box) -> None:
        if height_map.shape != self.grid.shape:
            raise ValueError(f"height map of shape {height_map.shape} on a grid of shape {self.grid.shape}")
        r0, r1, c0, c1 = box
        if r1 <= r0 or c1 <= c0:
            return
        heights = np.ascontiguousarray(height_map, dtype=np.float32)
        _sync_walls(heights, self._stored, self._normals, self._valid, self._dirty, self._walls, WALL_TILE,
                    r0, r1, c0, c1, self.threshold)
        if not len(self._keys) or not self._dirty.any():
            self._dirty[:] = False
            return
        # Drop the cached pairs whose corridor spans a tile whose walls changed (2-D prefix sums over tiles).
        keep = _box_sums(_prefix_sums(self._dirty), self._tiles) == 0
        self._keys, self._linked, self._tiles = self._keys[keep], self._linked[keep], self._tiles[keep]
        self._dirty[:] = False

    def _corridor_tiles(self, rows, cols, pairs) -> np.ndarray:
        """(m, 4) tile boxes ``row_min, row_max, col_min, col_max`` (inclusive) holding the pairs' corridors."""
        margin = self.halfwidth + 2
        ri, rj, ci, cj = rows[pairs[:, 0]], rows[pairs[:, 1]], cols[pairs[:, 0]], cols[pairs[:, 1]]
        low_r = np.floor(np.minimum(ri, rj)).astype(np.int64) - margin
        high_r = np.ceil(np.maximum(ri, rj)).astype(np.int64) + margin
        low_c = np.floor(np.minimum(ci, cj)).astype(np.int64) - margin
        high_c = np.ceil(np.maximum(ci, cj)).astype(np.int64) + margin
        t_rows, t_cols = self._valid.shape
        return np.stack([
            np.clip(low_r // WALL_TILE, 0, t_rows - 1), np.clip(high_r // WALL_TILE, 0, t_rows - 1),
            np.clip(low_c // WALL_TILE, 0, t_cols - 1), np.clip(high_c // WALL_TILE, 0, t_cols - 1),
        ], axis=1)

    def _insert(self, keys, linked, tiles, current_versions) -> None:
        keys = np.concatenate([self._keys, keys])
        linked = np.concatenate([self._linked, linked])
        tiles = np.concatenate([self._tiles, tiles])
        if len(keys) > 4 * len(current_versions) * (self.k + 1) + 1024:  # forget pairs of past object states
            alive = np.isin(keys >> 32, current_versions) & np.isin(keys & 0xFFFFFFFF, current_versions)
            keys, linked, tiles = keys[alive], linked[alive], tiles[alive]
        order = np.argsort(keys, kind="stable")
        self._keys, self._linked, self._tiles = keys[order], linked[order], tiles[order]


def cluster_links(n: int, links: np.ndarray) -> list[list[int]]:
    """Connected components of ``n`` objects under ``links``, each a sorted index list, largest first."""
    if n == 0:
        return []
    labels = _component_labels(n, np.asarray(links, dtype=np.int64).reshape(-1, 2))
    groups: dict[int, list[int]] = {}
    for index, label in enumerate(labels.tolist()):
        groups.setdefault(label, []).append(index)
    return sorted(groups.values(), key=lambda g: (-len(g), g[0]))


@numba.njit(cache=True)
def _component_labels(n, links):
    """Component label (its smallest member) of each of ``n`` nodes under the undirected ``links``."""
    parent = np.arange(n)
    for k in range(len(links)):
        a, b = links[k, 0], links[k, 1]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    for i in range(n):
        parent[i] = parent[parent[i]]  # roots are smaller than their members: one pass resolves every chain
    return parent


def match_region_ids(
    clusters: list[frozenset[int]], previous: dict[int, frozenset[int]], next_id: int
) -> tuple[list[int], int]:
    """Region id for each cluster of object ids, reusing ``previous`` (id -> members) ids by overlap.

    Pairs are assigned greedily by the number of shared members (ties: higher Jaccard, then lower id); each
    previous id is used at most once; clusters that share nothing get fresh ids from ``next_id`` on.

    Returns:
        the ids, aligned with ``clusters``, and the next unused id.
    """
    pairs = []
    for index, members in enumerate(clusters):
        for region_id, old in previous.items():
            shared = len(members & old)
            if shared:
                pairs.append((-shared, -shared / len(members | old), region_id, index))
    ids: list[int | None] = [None] * len(clusters)
    used: set[int] = set()
    for _, _, region_id, index in sorted(pairs):
        if ids[index] is None and region_id not in used:
            ids[index] = region_id
            used.add(region_id)
    assigned: list[int] = []
    for matched in ids:
        if matched is None:
            matched, next_id = next_id, next_id + 1
        assigned.append(matched)
    return assigned, next_id


def minimum_area_rectangle(points: np.ndarray) -> np.ndarray:
    """(4, 2) corners of the smallest-area rectangle enclosing 2D ``points`` (one side on a hull edge)."""
    points = np.asarray(points, dtype=np.float64)
    try:
        hull = points[ConvexHull(points).vertices]
    except QhullError:  # fewer than 3 distinct or collinear points: the axis-aligned box is minimal
        hull = points
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.mod(portable.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    cos, sin = portable.cos(angles)[:, None], portable.sin(angles)[:, None]
    u = hull[:, 0] * cos + hull[:, 1] * sin  # (angles, points): coordinates along the rotated axes
    v = -hull[:, 0] * sin + hull[:, 1] * cos
    low_u, high_u, low_v, high_v = u.min(1), u.max(1), v.min(1), v.max(1)
    best = int(np.argmin((high_u - low_u) * (high_v - low_v)))
    c, s_ = cos[best, 0], sin[best, 0]
    u0, u1, v0, v1 = low_u[best], high_u[best], low_v[best], high_v[best]
    corners_uv = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])
    return np.stack([corners_uv[:, 0] * c - corners_uv[:, 1] * s_, corners_uv[:, 0] * s_ + corners_uv[:, 1] * c], 1)
