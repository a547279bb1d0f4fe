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

import numpy as np
from scipy import ndimage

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

    Args:
        navigable: (rows, cols) bool, cells the agent may stand on.
        explored: (rows, cols) bool, observed cells.
        distance: (rows, cols) geodesic distance from the agent [m], ``inf`` where unreachable.
        grid: the floor's grid.
        base_height: the floor's height, used for the waypoints' world y [m].
        min_size: smallest cluster kept [cells].
        floor: floor index stored in the frontiers.
    """
    rows, cols = bounding_window(explored, 2)
    cells = frontier_cells(navigable[rows, cols], explored[rows, cols])
    offset = np.array([rows.start, cols.start])
    frontiers = []
    for cluster in cluster_frontier_cells(cells, min_size):
        cluster = cluster + offset
        waypoint = choose_waypoint(cluster, distance)
        if waypoint is None:
            continue
        x, z = grid.cell_to_world(*waypoint)
        frontiers.append(
            Frontier(
                cell=waypoint,
                position=(float(x), float(base_height), float(z)),
                size=len(cluster),
                distance=float(distance[waypoint]),
                cells=cluster,
                floor=floor,
            )
        )
    return frontiers
