"""Frontier detection: explored navigable cells next to unknown cells, clustered, one reachable waypoint each.

Steps of :func:`detect_frontiers`:

1. ``frontier_cells``: navigable cells with an unknown 4-neighbour (Yamauchi 1997).
2. ``cluster_frontier_cells``: 8-connected components; clusters smaller than ``min_size`` cells are dropped
   (single unknown holes between depth samples are not worth a trip).
3. ``choose_waypoint``: per cluster, the reachable cell (finite geodesic distance in the planner's field from
   the agent) nearest to the cluster's centroid; a cluster without a reachable cell is dropped.

The frontier policy (:mod:`sgnav.decision.frontier`) gives each frontier its gains as a
:class:`sgnav.interfaces.FrontierCandidate`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

from sgnav import fast_paths
from sgnav.grid import GridSpec
from sgnav.mapping import bounding_window

EIGHT_NEIGHBOURS = ndimage.generate_binary_structure(2, 2)


@dataclass
class Frontier:
    """One frontier: a cluster of frontier cells and the waypoint the agent would walk to.

    Attributes:
        cell: waypoint (row, col) on the floor's grid [cells].
        position: waypoint in the world (x, y, z) [m]; y is the floor's base height.
        size: number of frontier cells in the cluster [cells].
        distance: geodesic distance from the agent to the waypoint [m].
        cells: (size, 2) int, the cluster's (row, col) cells.
        floor: floor index.
    """

    cell: tuple[int, int]
    position: tuple[float, float, float]
    size: int
    distance: float
    cells: np.ndarray
    floor: int = 0


def frontier_cells(navigable: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """Navigable cells with at least one unknown 4-neighbour (cells beyond the border count as unknown)."""
    unknown = np.pad(~explored, 1, constant_values=True)
    unknown_near = unknown[:-2, 1:-1] | unknown[2:, 1:-1] | unknown[1:-1, :-2] | unknown[1:-1, 2:]
    return navigable & unknown_near


def cluster_frontier_cells(cells: np.ndarray, min_size: int) -> list[np.ndarray]:
    """8-connected clusters of frontier cells with at least ``min_size`` cells, each as (n, 2) (row, col)."""
    labels, count = ndimage.label(cells, structure=EIGHT_NEIGHBOURS)
    if count == 0:
        return []
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    kept = sizes >= min_size
    kept[0] = False
    if not kept.any():
        return []
    coords = np.argwhere(kept[labels])  # the cells of the kept clusters, row-major (np.isin(labels, kept ids))
    owner = labels[coords[:, 0], coords[:, 1]]
    order = np.argsort(owner, kind="stable")
    coords, owner = coords[order], owner[order]
    splits = np.flatnonzero(np.diff(owner)) + 1
    return np.split(coords, splits)


def choose_waypoint(cluster: np.ndarray, distance: np.ndarray) -> tuple[int, int] | None:
    """The reachable cluster cell nearest to the cluster's centroid, or None when no cell is reachable.

    Equally near cells go to the first in ``cluster`` order (row-major). The distances are compared in exact
    integers, ``|n c - sum|^2`` for ``n`` cells summing to ``sum``: a float centroid such as 448.5 comes out a
    bit above or below it depending on the summation order numpy's SIMD loops take on a given CPU, which picked
    one of two equally near cells on one machine and the other on another.
    """
    d = distance[cluster[:, 0], cluster[:, 1]]
    reachable = np.isfinite(d)
    if not reachable.any():
        return None
    candidates = cluster[reachable].astype(np.int64)
    scaled_offsets = len(cluster) * candidates - cluster.sum(axis=0, dtype=np.int64)
    best = candidates[np.argmin((scaled_offsets**2).sum(axis=1))]
    return int(best[0]), int(best[1])


def detect_frontiers(
    navigable: np.ndarray,
    explored: np.ndarray,
    distance: np.ndarray,
    grid: GridSpec,
    base_height: float,
    min_size: int,
    floor: int = 0,
) -> list[Frontier]:
    """All reachable frontiers of a floor.

    The three steps run in one compiled pass over the bounding window of the explored cells
    (:func:`frontier_clusters`); :func:`detect_frontiers_reference` runs them one after the other as written
    above (``sgnav.fast_paths``), and gives the same frontiers.

    Args:
        navigable: (rows, cols) bool, cells the agent may stand on.
        explored: (rows, cols) bool, observed cells.
        distance: (rows, cols) geodesic distance from the agent [m], ``inf`` where unreachable.
        grid: the floor's grid.
        base_height: the floor's height, used for the waypoints' world y [m].
        min_size: smallest cluster kept [cells].
        floor: floor index stored in the frontiers.
    """
    if not fast_paths.ENABLED:
        return detect_frontiers_reference(navigable, explored, distance, grid, base_height, min_size, floor)
    if not navigable.shape == explored.shape == distance.shape or navigable.ndim != 2:
        raise ValueError(f"navigable {navigable.shape}, explored {explored.shape} and distance {distance.shape} "
                         "must be maps of one grid")
    rows, cols = bounding_window(explored, 2)
    cells, starts, waypoints = frontier_clusters(
        _flat_bytes(navigable), _flat_bytes(explored), distance, rows.start, rows.stop, cols.start, cols.stop, min_size
    )
    bounds = starts.tolist()
    return [
        frontier_at(waypoint, cells[bounds[k] : bounds[k + 1]], distance, grid, base_height, floor)
        for k, waypoint in enumerate(map(tuple, waypoints.tolist()))
    ]


def frontier_at(
    waypoint: tuple[int, int], cluster: np.ndarray, distance: np.ndarray, grid: GridSpec, base_height: float, floor: int
) -> Frontier:
    """The frontier of ``cluster`` (its (n, 2) cells) with its ``waypoint`` cell."""
    x, z = grid.cell_to_world(*waypoint)
    return Frontier(
        cell=waypoint,
        position=(float(x), float(base_height), float(z)),
        size=len(cluster),
        distance=float(distance[waypoint]),
        cells=cluster,
        floor=floor,
    )


def _flat_bytes(mask: np.ndarray) -> np.ndarray:
    """A bool map as a flat uint8 array (no copy for a C-contiguous bool map)."""
    return np.ascontiguousarray(mask, dtype=np.bool_).view(np.uint8).reshape(-1)


def detect_frontiers_reference(
    navigable: np.ndarray,
    explored: np.ndarray,
    distance: np.ndarray,
    grid: GridSpec,
    base_height: float,
    min_size: int,
    floor: int = 0,
) -> list[Frontier]:
    """:func:`detect_frontiers` as its three steps: ``frontier_cells``, ``cluster_frontier_cells`` (scipy's
    labelling), ``choose_waypoint``."""
    rows, cols = bounding_window(explored, 2)
    cells = frontier_cells(navigable[rows, cols], explored[rows, cols])
    offset = np.array([rows.start, cols.start])
    frontiers = []
    for cluster in cluster_frontier_cells(cells, min_size):
        cluster = cluster + offset
        waypoint = choose_waypoint(cluster, distance)
        if waypoint is not None:
            frontiers.append(frontier_at(waypoint, cluster, distance, grid, base_height, floor))
    return frontiers


@numba.njit(cache=True)
def frontier_clusters(
    navigable: np.ndarray, explored: np.ndarray, distance: np.ndarray, r0: int, r1: int, c0: int, c1: int,
    min_size: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three steps of :func:`detect_frontiers` in the window ``[r0, r1) x [c0, c1)`` of the floor's grid.

    ``navigable`` and ``explored`` are the floor's (rows, cols) bool maps flattened and viewed as uint8 (row
    stride ``distance.shape[1]``). Frontier cells as in :func:`frontier_cells` (cells beyond the window count as
    unknown), labelled by a flood fill started at each unlabelled cell in row-major order: the clusters come in
    the order of their first cell, as ``scipy.ndimage.label`` numbers them, each cluster's cells in row-major
    order; clusters under ``min_size`` cells are skipped, the waypoint chosen as :func:`choose_waypoint` does
    (exact integers, the first of equally near cells).

    Returns:
        cells: (n, 2) int64, the (row, col) cells of the kept clusters that have a waypoint, one after another.
        starts: (k + 1,) int64, cluster ``i``'s cells are ``cells[starts[i]:starts[i + 1]]``.
        waypoints: (k, 2) int64, each cluster's waypoint.
    """
    stride = distance.shape[1]
    h, w = max(r1 - r0, 0), max(c1 - c0, 0)
    found = np.empty(h * w, np.int64)  # the frontier cells, row-major, as i * w + j in the window
    n = 0
    row = np.empty(w, np.uint8)
    for i in range(h):
        base = (r0 + i) * stride + c0
        nav = navigable[base : base + w]
        if i == 0 or i == h - 1 or w <= 2:
            row[:] = nav  # next to the unknown beyond the window
        else:
            up = explored[base - stride + 1 : base - stride + w - 1]
            down = explored[base + stride + 1 : base + stride + w - 1]
            left = explored[base : base + w - 2]
            right = explored[base + 2 : base + w]
            inner = nav[1 : w - 1]
            for j in range(w - 2):  # a plain loop over row slices: vectorised
                row[j + 1] = inner[j] & (1 ^ (up[j] & down[j] & left[j] & right[j]))
            row[0], row[w - 1] = nav[0], nav[w - 1]
        any_cell = 0
        for j in range(w):
            any_cell |= row[j]
        if any_cell:
            for j in range(w):
                if row[j]:
                    found[n] = i * w + j
                    n += 1
    found = found[:n]
    labels = np.zeros(n, np.int64)  # cluster of found[k] (0: not labelled yet)
    sizes = np.zeros(n + 1, np.int64)
    stack = np.empty(n, np.int64)
    count = 0
    for k in range(n):
        if labels[k] != 0:
            continue
        count += 1
        labels[k] = count
        stack[0] = k
        top = 1
        while top > 0:  # flood fill; a cell's 8 neighbours looked up in ``found`` (row-major: sorted)
            top -= 1
            si, sj = found[stack[top]] // w, found[stack[top]] % w
            sizes[count] += 1
            for ni in range(max(si - 1, 0), min(si + 2, h)):
                last = ni * w + min(sj + 1, w - 1)
                p = np.searchsorted(found, ni * w + max(sj - 1, 0))
                while p < n and found[p] <= last:
                    if labels[p] == 0:
                        labels[p] = count
                        stack[top] = p
                        top += 1
                    p += 1
    first = np.zeros(count + 1, np.int64)  # kept cluster k's cells go to first[k] onwards (row-major)
    total = 0
    for label in range(1, count + 1):
        first[label] = total
        if sizes[label] >= min_size:
            total += sizes[label]
    coords = np.empty((total, 2), np.int64)
    fill = first.copy()
    for k in range(n):
        label = labels[k]
        if sizes[label] >= min_size:
            coords[fill[label], 0] = r0 + found[k] // w
            coords[fill[label], 1] = c0 + found[k] % w
            fill[label] += 1
    cells = np.empty((total, 2), np.int64)
    starts = np.zeros(count + 1, np.int64)
    waypoints = np.empty((count, 2), np.int64)
    kept, used = 0, 0
    for label in range(1, count + 1):
        size = sizes[label]
        if size < min_size:
            continue
        a = first[label]
        sum_r, sum_c = 0, 0
        for m in range(a, a + size):
            sum_r += coords[m, 0]
            sum_c += coords[m, 1]
        best, best_m = 0, -1
        for m in range(a, a + size):
            if not np.isfinite(distance[coords[m, 0], coords[m, 1]]):
                continue
            dr, dc = size * coords[m, 0] - sum_r, size * coords[m, 1] - sum_c
            d2 = dr * dr + dc * dc
            if best_m < 0 or d2 < best:
                best, best_m = d2, m
        if best_m < 0:
            continue  # no reachable cell: the cluster is dropped
        cells[used : used + size] = coords[a : a + size]
        waypoints[kept, 0], waypoints[kept, 1] = coords[best_m, 0], coords[best_m, 1]
        used += size
        kept += 1
        starts[kept] = used
    return cells[:used], starts[: kept + 1], waypoints[:kept]
