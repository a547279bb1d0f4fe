"""Unknown-region identification, the first step of scene-graph imagination (paper appendix, "Scene graph
prediction and prompts", step i; the released code's procedure).

Steps of :func:`identify_unknown_regions`:

1. ``visible_unknown_areas``: from each frontier cell, ``num_rays`` (600) rays over 360 deg of ``ray_length``
   (3.2 m); a ray visits cells as :func:`sgnav.decision.exploration.ray_offsets` lays them out and stops before
   the first occupied cell or at the map border. Rays cross unknown cells freely (nothing there is known to stop
   them). The unknown cells visited form the frontier's visible unknown area (its size and centroid); 600 rays
   are dense enough that at 3.2 m (64 cells) neighbouring rays are less than a cell apart, so it has no gaps.
   The rays are walked as one prefix tree (:func:`ray_tree`): rays leave the frontier along the same first cells,
   and a blocked cell ends every ray through it at once, so each shared prefix is visited once.
2. ``keep_large_areas``: an area is kept when it covers at least ``min_area_fraction`` (5%) of the *window*: the square of side ``2 r`` cells centred on the
   frontier, ``r`` the ray length in cells, i.e. ``(2 r)^2`` cells (16384 at 3.2 m and 5 cm, so 5% is 819 cells,
   2.05 m^2). The code speaks of a window (a square crop of the map around the frontier), and its exploration
   gain normalises by the same ``(2 r)^2``; the window is never clipped at the map border.
3. ``merge_candidates``: DBSCAN with ``min_samples = 1`` (every centroid is a core point, so a cluster is a
   connected component of the graph linking centroids at most ``merge_distance`` (1 m) apart); a cluster's centre
   is the area-weighted mean of its centroids, its area the number of distinct cells in the union of its members'
   visible unknown areas.
4. ``nearby_regions``: per unknown region, up to ``max_nearby`` (3) observed regions whose centre lies within
   ``nearby_radius`` (4 m) of its centre (top-down ``x, z`` distance), nearest first, with their captions,
   centres and contained objects, as the prediction prompt lists them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numba
import numpy as np

from sgnav import portable
from sgnav.decision.exploration import ray_offsets
from sgnav.grid import GridSpec
from sgnav.scene_graph.nodes import RegionNode


@dataclass(frozen=True)
class NearbyRegion:
    """An observed region near an unknown region, as the prediction prompt shows it.

    Attributes:
        region_id: the observed region's id.
        caption: its top room types -> score, best first.
        center: its centre (x, y, z), world [m].
        distance: top-down distance from the unknown region's centre [m].
        contained_objects: labels of its member objects, in the order of its ``object_ids``.
    """

    region_id: int | str
    caption: dict[str, float]
    center: tuple[float, float, float]
    distance: float
    contained_objects: tuple[str, ...]


@dataclass(frozen=True)
class UnknownRegion:
    """An area of unknown space next to the frontiers, for a predictor to imagine.

    Attributes:
        region_id: 0, 1, ... in the order of the first frontier each region came from.
        cell: the centre's (row, col), rounded [cells].
        center: the centre (x, y, z), world [m]; ``y`` is the floor's base height.
        area: distinct unknown cells visible from its frontiers [cells].
        frontiers: indices, into the frontier cells given, of the frontiers it came from, ascending.
        nearby: observed regions within the nearby radius, nearest first.
    """

    region_id: int
    cell: tuple[int, int]
    center: tuple[float, float, float]
    area: int
    frontiers: tuple[int, ...]
    nearby: tuple[NearbyRegion, ...]


@dataclass(frozen=True, eq=False)  # identity equality: ``cells`` is an array
class UnknownArea:
    """One frontier's visible unknown area (step 2), or a merged group of them (step 3).

    Attributes:
        frontiers: indices of the frontiers it came from, ascending.
        centroid: (row, col) [cells], fractional.
        area: distinct unknown cells [cells].
        cells: flat indices (``row * cols + col``) of those cells, each once, in no particular order.
    """

    frontiers: tuple[int, ...]
    centroid: tuple[float, float]
    area: int
    cells: np.ndarray


def identify_unknown_regions(
    occupied: np.ndarray,
    unknown: np.ndarray,
    frontier_cells: np.ndarray,
    grid: GridSpec,
    regions: Sequence[RegionNode],
    object_labels: Mapping[int, str],
    *,
    base_height: float = 0.0,
    num_rays: int = 600,
    ray_length: float = 3.2,
    min_area_fraction: float = 0.05,
    merge_distance: float = 1.0,
    nearby_radius: float = 4.0,
    max_nearby: int = 3,
) -> list[UnknownRegion]:
    """The unknown regions next to a floor's frontiers (the module docstring gives the steps).

    Args:
        occupied: (rows, cols) bool, cells that stop rays (observed obstacles).
        unknown: (rows, cols) bool, cells not yet observed.
        frontier_cells: (k, 2) int (row, col) of the frontiers' waypoints [cells].
        grid: the floor's grid (cell size and origin, for metres and world centres).
        regions: the floor's regions; predicted ones are skipped, only observed regions are "nearby".
        object_labels: object ``node_id`` -> label, for the regions' contained objects (ids it lacks, e.g. of
            objects removed since the regions were grouped, are left out).
        base_height: the floor's height, the ``y`` of the centres [m].
        num_rays: rays per frontier over 360 deg.
        ray_length: ray length [m].
        min_area_fraction: smallest share of the ``(2 r)^2`` window an area must cover to be kept.
        merge_distance: DBSCAN eps: centroids at most this far apart are linked [m].
        nearby_radius: observed regions with a centre within this distance are nearby [m].
        max_nearby: most nearby regions per unknown region.

    Returns:
        The unknown regions, ``region_id`` 0, 1, ... in order of their first frontier.
    """
    check_parameters(num_rays, ray_length, min_area_fraction, merge_distance, nearby_radius, max_nearby)
    cells = np.asarray(frontier_cells, dtype=np.int64).reshape(-1, 2)
    length = max(1, round(ray_length / grid.resolution))
    areas = visible_unknown_areas(occupied, unknown, cells, num_rays, length)
    candidates = keep_large_areas(areas, min_area_fraction * (2 * length) ** 2)
    merged = merge_candidates(candidates, merge_distance / grid.resolution)
    out = []
    for region_id, area in enumerate(merged):
        x, z = grid.cell_to_world(area.centroid[0], area.centroid[1])
        center = (float(x), float(base_height), float(z))
        out.append(UnknownRegion(
            region_id=region_id,
            cell=(round(area.centroid[0]), round(area.centroid[1])),
            center=center,
            area=area.area,
            frontiers=area.frontiers,
            nearby=nearby_regions(center, regions, object_labels, nearby_radius, max_nearby),
        ))
    return out


def check_parameters(
    num_rays: int, ray_length: float, min_area_fraction: float, merge_distance: float, nearby_radius: float,
    max_nearby: int,
) -> None:
    """Raise ``ValueError`` naming the first bad parameter, its value and what is allowed."""
    if num_rays < 1:
        raise ValueError(f"num_rays={num_rays} must be >= 1")
    if ray_length <= 0:
        raise ValueError(f"ray_length={ray_length} must be > 0 [m]")
    if not 0.0 <= min_area_fraction <= 1.0:
        raise ValueError(f"min_area_fraction={min_area_fraction} must be in [0, 1]")
    if merge_distance < 0:
        raise ValueError(f"merge_distance={merge_distance} must be >= 0 [m]")
    if nearby_radius < 0:
        raise ValueError(f"nearby_radius={nearby_radius} must be >= 0 [m]")
    if max_nearby < 0:
        raise ValueError(f"max_nearby={max_nearby} must be >= 0")


def visible_unknown_areas(
    occupied: np.ndarray, unknown: np.ndarray, frontier_cells: np.ndarray, num_rays: int, ray_length: int
) -> list[UnknownArea]:
    """Per frontier, the unknown cells its rays visit (``ray_length`` [cells]); a frontier that sees no unknown
    cell gets an area of 0 with its own cell as centroid."""
    if occupied.ndim != 2 or occupied.shape != unknown.shape:
        raise ValueError(f"occupied {occupied.shape} and unknown {unknown.shape} must be 2D maps of one shape")
    inside = (frontier_cells >= 0).all(axis=1) & (frontier_cells < np.array(occupied.shape)).all(axis=1)
    if not inside.all():
        raise ValueError(
            f"frontier cell {tuple(int(v) for v in frontier_cells[~inside][0])} lies outside the {occupied.shape} map"
        )
    offsets, subtree_ends = ray_tree(num_rays, ray_length)
    flat, starts, sums = _visible_unknown_kernel(
        np.ascontiguousarray(occupied, dtype=np.bool_), np.ascontiguousarray(unknown, dtype=np.bool_),
        frontier_cells, offsets, subtree_ends,
    )
    areas = []
    for k, (r, c) in enumerate(frontier_cells):
        size = int(starts[k + 1] - starts[k])
        centroid = (sums[k, 0] / size, sums[k, 1] / size) if size else (float(r), float(c))
        areas.append(UnknownArea((k,), centroid, size, flat[starts[k] : starts[k + 1]]))
    return areas


def keep_large_areas(areas: Sequence[UnknownArea], min_area: float) -> list[UnknownArea]:
    """The areas with at least ``min_area`` cells (and at least one), in the order given."""
    return [area for area in areas if area.area > 0 and area.area >= min_area]


@lru_cache(maxsize=8)
def ray_tree(num_rays: int, ray_length: int) -> tuple[np.ndarray, np.ndarray]:
    """The rays of :func:`~sgnav.decision.exploration.ray_offsets` as one prefix tree, in preorder.

    Node ``i`` is the cell ``offsets[i]`` (d_row, d_col) [cells] relative to the origin, reached by every ray
    whose cells up to there are the path from the root to it; ``subtree_ends[i]`` is the index after its subtree,
    where a walk goes on when the cell stops the rays (so no ray goes past it). The origin itself is not a node.
    """
    ray_cells, lengths = ray_offsets(num_rays, ray_length)
    children: list[dict[tuple[int, int], int]] = [{}]
    cell_of: list[tuple[int, int]] = [(0, 0)]
    for k in range(num_rays):
        node = 0
        for d_row, d_col in ray_cells[k, : lengths[k]]:
            key = (int(d_row), int(d_col))
            child = children[node].get(key)
            if child is None:
                child = len(children)
                children[node][key] = child
                children.append({})
                cell_of.append(key)
            node = child
    offsets = np.empty((len(children) - 1, 2), np.int64)
    subtree_ends = np.empty(len(children) - 1, np.int64)
    position = 0

    def visit(node: int) -> None:
        nonlocal position
        index = position
        offsets[index] = cell_of[node]
        position += 1
        for child in children[node].values():
            visit(child)
        subtree_ends[index] = position

    for child in children[0].values():
        visit(child)
    offsets.setflags(write=False)
    subtree_ends.setflags(write=False)
    return offsets, subtree_ends


def merge_candidates(candidates: Sequence[UnknownArea], eps: float) -> list[UnknownArea]:
    """DBSCAN with ``min_samples = 1`` over the centroids (``eps`` [cells]): components of the graph linking
    centroids at most ``eps`` apart; ordered by their first frontier.

    A merged area's centroid is the area-weighted mean of its members' centroids; its area and cells are the
    union of theirs.
    """
    parent = list(range(len(candidates)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    centroids = np.array([c.centroid for c in candidates]).reshape(-1, 2)
    close = portable.hypot(*(centroids[:, None, :] - centroids[None, :, :]).transpose(2, 0, 1)) <= eps
    for i, j in zip(*np.nonzero(np.triu(close, k=1)), strict=True):
        parent[root(int(i))] = root(int(j))
    groups: dict[int, list[UnknownArea]] = {}
    for i, candidate in enumerate(candidates):
        groups.setdefault(root(i), []).append(candidate)
    merged = []
    for members in groups.values():
        if len(members) == 1:
            merged.append(members[0])
            continue
        weights = np.array([m.area for m in members], dtype=float)
        centroid = np.average(np.array([m.centroid for m in members]), axis=0, weights=weights)
        cells = np.sort(np.concatenate([m.cells for m in members]))
        cells = cells[np.concatenate([[True], cells[1:] != cells[:-1]])]  # np.unique, without its slow hashing
        frontiers = tuple(sorted(k for m in members for k in m.frontiers))
        merged.append(UnknownArea(frontiers, (float(centroid[0]), float(centroid[1])), len(cells), cells))
    return sorted(merged, key=lambda area: area.frontiers[0])


def nearby_regions(
    center: tuple[float, float, float],
    regions: Sequence[RegionNode],
    object_labels: Mapping[int, str],
    radius: float,
    max_count: int,
) -> tuple[NearbyRegion, ...]:
    """Up to ``max_count`` observed regions with their centre within ``radius`` [m] of ``center`` (top-down
    ``x, z``), nearest first (ties in the order given)."""
    found = []
    for region in regions:
        if region.predicted:
            continue
        distance = float(portable.hypot(region.center[0] - center[0], region.center[2] - center[2]))
        if distance <= radius:
            found.append((distance, region))
    found.sort(key=lambda item: item[0])
    return tuple(
        NearbyRegion(
            region_id=region.region_id,
            caption=dict(region.caption),
            center=(float(region.center[0]), float(region.center[1]), float(region.center[2])),
            distance=distance,
            contained_objects=tuple(object_labels[i] for i in region.object_ids if i in object_labels),
        )
        for distance, region in found[:max_count]
    )


@numba.njit(cache=True)
def _visible_unknown_kernel(
    occupied: np.ndarray, unknown: np.ndarray, cells: np.ndarray, offsets: np.ndarray, subtree_ends: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unknown cells the rays of each frontier visit, walking :func:`ray_tree`'s nodes: flat indices, frontier
    k's at ``starts[k]:starts[k+1]``, and per frontier the sums of their rows and columns."""
    rows, cols = occupied.shape
    reach = 0
    for i in range(offsets.shape[0]):
        reach = max(reach, abs(offsets[i, 0]), abs(offsets[i, 1]))
    flat = np.empty(cells.shape[0] * (2 * reach + 1) ** 2, np.int64)
    starts = np.zeros(cells.shape[0] + 1, np.int64)
    sums = np.zeros((cells.shape[0], 2), np.float64)
    stamp = np.zeros((rows, cols), np.int32)  # k + 1 where frontier k has counted the cell
    n = 0
    for f in range(cells.shape[0]):
        r0, c0 = cells[f, 0], cells[f, 1]
        mark = f + 1
        row_sum, col_sum = 0, 0
        if unknown[r0, c0] and not occupied[r0, c0]:
            stamp[r0, c0] = mark
            flat[n] = r0 * cols + c0
            n += 1
            row_sum += r0
            col_sum += c0
        i = 0
        while i < offsets.shape[0]:
            r, c = r0 + offsets[i, 0], c0 + offsets[i, 1]
            if r < 0 or r >= rows or c < 0 or c >= cols or occupied[r, c]:
                i = subtree_ends[i]
                continue
            if unknown[r, c] and stamp[r, c] != mark:
                stamp[r, c] = mark
                flat[n] = r * cols + c
                n += 1
                row_sum += r
                col_sum += c
            i += 1
        starts[f + 1] = n
        sums[f, 0], sums[f, 1] = row_sum, col_sum
    return flat[:n], starts, sums
