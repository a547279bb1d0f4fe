"""Geodesic distances over the navigation grids of all levels (multi-source Dijkstra, numba).

Nodes are navigable cells ``(level, row, col)``. Edges join 16 neighbours on a level (the 8 around plus the
knight moves, which keeps the lattice's overestimate of the Euclidean length below 2.7 %) when the heights
differ by at most the climb limit and the cells passed over are navigable; an edge costs the 3D length over
``cost_height`` (stairs as ramps). A stair cell is on two levels at the same height; those two nodes are
joined at no cost, which is how paths cross floors.
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np

from .navmesh import NavMesh

# (d_row, d_col, via_row_1, via_col_1, via_row_2, via_col_2): the cells an edge passes over besides its ends.
NEIGHBOURS = np.array(
    [
        [dr, dc, *via]
        for dr, dc, via in [
            (0, 1, (0, 1, 0, 1)), (0, -1, (0, -1, 0, -1)), (1, 0, (1, 0, 1, 0)), (-1, 0, (-1, 0, -1, 0)),
            *[(dr, dc, (dr, 0, 0, dc)) for dr in (-1, 1) for dc in (-1, 1)],
            *[(dr, 2 * dc, (0, dc, dr, dc)) for dr in (-1, 1) for dc in (-1, 1)],
            *[(2 * dr, dc, (dr, 0, dr, dc)) for dr in (-1, 1) for dc in (-1, 1)],
        ]
    ],
    dtype=np.int64,
)


@numba.njit(cache=True)
def dijkstra(navigable, height, cost_height, sources, source_cost, source_label, resolution, max_climb, neighbours):
    """Distance [m] from the nearest source to every node, and that source's label (-1 where unreached).

    ``sources`` are flat indices into (L, rows, cols); labels travel with the distances, so one run also tells
    which group of sources (e.g. which goal floor) is nearest.
    """
    levels, rows, cols = navigable.shape
    plane = rows * cols
    dist = np.full(levels * plane, np.inf)
    label = np.full(levels * plane, -1, dtype=np.int64)
    nav = navigable.ravel()
    h = height.ravel()
    ch = cost_height.ravel()
    heap = [(0.0, np.int64(0))]
    heap.pop()
    for k in range(sources.shape[0]):
        s = sources[k]
        if nav[s] and source_cost[k] < dist[s]:
            dist[s] = source_cost[k]
            label[s] = source_label[k]
            heapq.heappush(heap, (source_cost[k], s))
    while len(heap) > 0:
        d, node = heapq.heappop(heap)
        if d > dist[node]:
            continue
        level = node // plane
        rem = node - level * plane
        r = rem // cols
        c = rem - r * cols
        for n in range(neighbours.shape[0]):
            rr = r + neighbours[n, 0]
            cc = c + neighbours[n, 1]
            if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                continue
            other = level * plane + rr * cols + cc
            if not nav[other] or abs(h[other] - h[node]) > max_climb + 1e-6:
                continue
            via1 = level * plane + (r + neighbours[n, 2]) * cols + (c + neighbours[n, 3])
            via2 = level * plane + (r + neighbours[n, 4]) * cols + (c + neighbours[n, 5])
            if not nav[via1] or not nav[via2]:
                continue
            horizontal = resolution * math.sqrt(neighbours[n, 0] ** 2 + neighbours[n, 1] ** 2)
            rise = ch[other] - ch[node]
            nd = d + math.sqrt(horizontal * horizontal + rise * rise)
            if nd < dist[other]:
                dist[other] = nd
                label[other] = label[node]
                heapq.heappush(heap, (nd, other))
        for step in (-1, 1):  # the same stair cell on the level above / below
            lv = level + step
            if lv < 0 or lv >= levels:
                continue
            other = lv * plane + rem
            if nav[other] and abs(h[other] - h[node]) < 1e-4 and d < dist[other]:
                dist[other] = d
                label[other] = label[node]
                heapq.heappush(heap, (d, other))
    return dist.reshape(levels, rows, cols), label.reshape(levels, rows, cols)


def distance_field(navmesh: NavMesh, cells: np.ndarray, labels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic distance [m] of every node to the nearest of ``cells`` ((K, 3) level, row, col), and the label
    (``labels[k]``, default 0) of that nearest cell; -1 where unreachable."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    rows, cols = navmesh.grid.shape
    flat = cells[:, 0] * rows * cols + cells[:, 1] * cols + cells[:, 2]
    labels = np.zeros(len(flat), dtype=np.int64) if labels is None else np.asarray(labels, dtype=np.int64)
    return dijkstra(
        navmesh.navigable, navmesh.height, navmesh.cost_height, flat, np.zeros(len(flat)), labels,
        navmesh.grid.resolution, navmesh.max_climb, NEIGHBOURS,
    )


def distance_at(navmesh: NavMesh, field: np.ndarray, position, level: int) -> float:
    """Field value at a feet position: min over the 4 nearest cell centres of value + horizontal offset [m]."""
    grid = navmesh.grid
    u = (position[0] - grid.origin_x) / grid.resolution - 0.5
    v = (position[2] - grid.origin_z) / grid.resolution - 0.5
    c0, r0 = math.floor(u), math.floor(v)
    best = math.inf
    rows, cols = grid.shape
    for r in (r0, r0 + 1):
        for c in (c0, c0 + 1):
            if 0 <= r < rows and 0 <= c < cols and navmesh.navigable[level, r, c]:
                offset = grid.resolution * math.hypot(u - c, v - r)
                best = min(best, float(field[level, r, c]) + offset)
    return best
