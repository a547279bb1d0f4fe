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
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

from sgnav.grid import GridSpec


def wall_normals(height_map: np.ndarray, threshold: float) -> np.ndarray:
    """(rows, cols, 2) float32 unit wall normals ``(d_row, d_col)``; zero where a cell is no wall.

    A cell is a wall when its largest height difference to an 8-neighbour is at least ``threshold`` [m]; its
    normal is the direction of the height gradient (central differences). Unknown cells are never walls, and as
    neighbours they count as floor level (height 0): the floor at the foot of a wall, and the room behind it,
    are often not yet observed, while the wall itself is.
    """
    padded = np.pad(np.asarray(height_map, dtype=np.float32), 1, mode="edge")
    return _wall_normals(padded, np.float32(threshold))


@numba.njit(cache=True)
def _wall_normals(padded, threshold):
    """:func:`wall_normals` on a height map padded by one replicated cell (no bounds checks needed)."""
    rows, cols = padded.shape[0] - 2, padded.shape[1] - 2
    normals = np.zeros((rows, cols, 2), np.float32)
    for r in range(1, rows + 1):
        for c in range(1, cols + 1):
            h = padded[r, c]
            if np.isnan(h):
                continue
            step = np.float32(0.0)
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    step = max(step, abs(h - _floor_if_unknown(padded[r + dr, c + dc])))
            if step < threshold:
                continue
            d_row = _floor_if_unknown(padded[r + 1, c]) - _floor_if_unknown(padded[r - 1, c])
            d_col = _floor_if_unknown(padded[r, c + 1]) - _floor_if_unknown(padded[r, c - 1])
            norm = np.hypot(d_row, d_col)
            if norm > 0:
                normals[r - 1, c - 1, 0] = d_row / norm
                normals[r - 1, c - 1, 1] = d_col / norm
    return normals


@numba.njit(cache=True)
def _floor_if_unknown(h):
    return np.float32(0.0) if np.isnan(h) else h


CROSSING_COS = float(np.cos(np.deg2rad(45.0)))
"""A wall cell crosses a segment when its normal is within 45 deg of the segment's direction."""


@numba.njit(cache=True)
def corridor_wall_cells(normals, r0, c0, r1, c1, halfwidth, ignore0, ignore1, limit):
    """Crossing wall cells in the corridor from cell (r0, c0) to (r1, c1), see the module docstring.

    ``normals`` from :func:`wall_normals`; ``halfwidth`` [cells]; ``ignore0``/``ignore1`` are
    (row_min, row_max, col_min, col_max) boxes [cells] whose wall cells do not count (the end objects);
    counting stops once ``limit`` is reached (the link is cut anyway).
    """
    rows, cols = normals.shape[0], normals.shape[1]
    length = np.hypot(r1 - r0, c1 - c0)
    if length < 1e-9:
        return 0
    ur, uc = (r1 - r0) / length, (c1 - c0) / length
    nr, nc = -uc, ur
    total = 0
    for i in range(int(np.ceil(length)) + 1):
        t = min(float(i), length)
        pr, pc = r0 + ur * t, c0 + uc * t
        for j in range(-halfwidth, halfwidth + 1):
            r = int(np.floor(pr + nr * j + 0.5))
            c = int(np.floor(pc + nc * j + 0.5))
            if r < 0 or r >= rows or c < 0 or c >= cols:
                continue
            if abs(normals[r, c, 0] * ur + normals[r, c, 1] * uc) < CROSSING_COS:
                continue  # no wall, or a wall alongside the segment
            if ignore0[0] <= r <= ignore0[1] and ignore0[2] <= c <= ignore0[3]:
                continue
            if ignore1[0] <= r <= ignore1[1] and ignore1[2] <= c <= ignore1[3]:
                continue
            total += 1
            if total >= limit:
                return total
    return total


@numba.njit(cache=True)
def pair_wall_cells(normals, rows, cols, pairs, halfwidth, footprints, limit):
    """:func:`corridor_wall_cells` of each object pair (m, 2), objects at continuous cells ``rows``, ``cols``."""
    counts = np.zeros(len(pairs), np.int64)
    for k in range(len(pairs)):
        i, j = pairs[k, 0], pairs[k, 1]
        counts[k] = corridor_wall_cells(
            normals, rows[i], cols[i], rows[j], cols[j], halfwidth, footprints[i], footprints[j], limit
        )
    return counts


def object_footprints(extent_min: np.ndarray, extent_max: np.ndarray, grid: GridSpec, margin: float) -> np.ndarray:
    """(n, 4) int boxes ``row_min, row_max, col_min, col_max`` [cells] of objects' top-down extents + ``margin`` [m]."""
    row_min, col_min = grid.world_to_cell(extent_min[:, 0] - margin, extent_min[:, 2] - margin)
    row_max, col_max = grid.world_to_cell(extent_max[:, 0] + margin, extent_max[:, 2] + margin)
    return np.stack([row_min, row_max, col_min, col_max], axis=1).astype(np.int64)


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
    """(m, 2) index pairs ``i < j`` of objects linked by the k-NN, distance and wall tests.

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
    n = len(centers_xz)
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    distances, neighbours = cKDTree(centers_xz).query(centers_xz, k=min(k + 1, n))
    source = np.repeat(np.arange(n), neighbours.shape[1] - 1)
    target = neighbours[:, 1:].ravel()
    keep = (distances[:, 1:].ravel() < max_distance) & (target != source)
    if not keep.any():
        return np.empty((0, 2), dtype=np.int64)
    pairs = np.unique(np.sort(np.stack([source[keep], target[keep]], axis=1), axis=1), axis=0).astype(np.int64)
    # Continuous cell coordinates (cell centres at integers), so the corridor is centred on the true positions.
    rows = (centers_xz[:, 1] - grid.origin_z) / grid.resolution - 0.5
    cols = (centers_xz[:, 0] - grid.origin_x) / grid.resolution - 0.5
    halfwidth = max(1, int(round(corridor_halfwidth / grid.resolution)))
    # Walls are needed only where corridors run: between the objects, plus the corridor's half-width.
    margin = halfwidth + 2
    r0 = max(0, int(np.floor(rows.min())) - margin)
    c0 = max(0, int(np.floor(cols.min())) - margin)
    r1 = min(grid.shape[0], int(np.ceil(rows.max())) + margin + 1)
    c1 = min(grid.shape[1], int(np.ceil(cols.max())) + margin + 1)
    normals = wall_normals(height_map[r0:r1, c0:c1], wall_threshold)
    shifted = footprints - np.array([r0, r0, c0, c0])
    counts = pair_wall_cells(normals, rows - r0, cols - c0, pairs, halfwidth, shifted, max_wall_cells)
    return pairs[counts < max_wall_cells]


def cluster_links(n: int, links: np.ndarray) -> list[list[int]]:
    """Connected components of ``n`` objects under ``links``, each a sorted index list, largest first."""
    if n == 0:
        return []
    adjacency = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(n, n))
    _, labels = connected_components(adjacency, directed=False)
    groups: dict[int, list[int]] = {}
    for index, label in enumerate(labels):
        groups.setdefault(int(label), []).append(index)
    return sorted(groups.values(), key=lambda g: (-len(g), g[0]))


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
    for index, region_id in enumerate(ids):
        if region_id is None:
            ids[index] = next_id
            next_id += 1
    return ids, next_id


def minimum_area_rectangle(points: np.ndarray) -> np.ndarray:
    """(4, 2) corners of the smallest-area rectangle enclosing 2D ``points`` (one side on a hull edge)."""
    points = np.asarray(points, dtype=np.float64)
    try:
        hull = points[ConvexHull(points).vertices]
    except QhullError:  # fewer than 3 distinct or collinear points: the axis-aligned box is minimal
        hull = points
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    cos, sin = np.cos(angles)[:, None], np.sin(angles)[:, None]
    u = hull[:, 0] * cos + hull[:, 1] * sin  # (angles, points): coordinates along the rotated axes
    v = -hull[:, 0] * sin + hull[:, 1] * cos
    low_u, high_u, low_v, high_v = u.min(1), u.max(1), v.min(1), v.max(1)
    best = int(np.argmin((high_u - low_u) * (high_v - low_v)))
    c, s_ = cos[best, 0], sin[best, 0]
    u0, u1, v0, v1 = low_u[best], high_u[best], low_v[best], high_v[best]
    corners_uv = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])
    return np.stack([corners_uv[:, 0] * c - corners_uv[:, 1] * s_, corners_uv[:, 0] * s_ + corners_uv[:, 1] * c], 1)
