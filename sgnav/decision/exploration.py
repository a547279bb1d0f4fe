"""Exploration gain: the unknown space a frontier's path would reveal (paper appendix, "3D planner", step 1).

Steps, for the planned path from the agent to frontier k:

1. ``subsample_path``: at most ``max_points`` (12) waypoints, evenly spaced by arc length, both ends included.
2. ``cast_rays``: from each waypoint ``num_rays`` (20) rays over 360 deg of ``ray_length`` (4.8 m = 96 cells
   at 5 cm); a ray stops at the first occupied cell (its vertex is that cell) or at the map border (its vertex
   is the last cell inside). The vertices, in angular order, bound a star-shaped polygon: the waypoint's
   visible area, approximately.
3. ``rasterise_polygon``: the polygon's cells are the cells whose centres lie in one of the closed triangles
   (waypoint, vertex j, vertex j+1) of its fan; zero-area triangles add nothing. Vertices and cell centres are
   integers, so the test is exact.
4. ``newly_seen_counts``: ``|A_i|``, the unknown cells of polygon i not in the polygons of waypoints 1..i-1.
5. ``normalised_gain``: the paper's ``sum_i gamma^(i-1) |A_i| / (n pi r^2)`` or the released code's
   ``sum_i |A_i| / ((2r)^2 n)`` (unique unknown cells, no discount); ``n`` waypoints, ``r`` = ``ray_length``
   [cells]; clipped to 1 (for short rays the lattice count of a polygon can exceed ``pi r^2``).

Rays pass through unknown cells: only occupied cells stop them, so the gain estimates what would be seen if the
unknown space were open.

:func:`exploration_gains` computes all frontiers of one decision in a single compiled pass (one occupancy and
unknown map, crops to the union of the waypoints' windows, packs the unknown map into 64-cell words, fills the
triangle fans by exact integer scanlines and counts new cells with word operations).
:func:`reference_exploration_gain` is the plain implementation of the same steps, one boolean mask per
polygon; the tests prove both give the same counts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

from sgnav import fast_paths, portable

Normaliser = Literal["paper", "code"]
NORMALISERS: tuple[str, ...] = ("paper", "code")

DEFAULT_GAMMA = 0.95
"""Discount per waypoint. The paper names gamma but gives no value; the released code has none (gamma = 1).
0.95 makes the frontier's own view (the 12th waypoint of a long path) weigh 0.95^11 = 0.57 of the agent's:
the unknown space seen at the frontier, which is most of a frontier's gain, keeps dominating, while of two
equally open frontiers the one whose unknown space shows up earlier along the path (nearer to the agent, more
likely to be reached before the next decision) wins."""

WORD_BITS = 64
_ALL_BITS = np.uint64(0xFFFFFFFFFFFFFFFF)
_U63 = np.uint64(63)


@dataclass
class ExplorationConfig:
    """``agent.frontier.exploration``: the exploration gain's parameters (see the module docstring).

    Attributes:
        max_points: waypoints of a path, both ends included.
        num_rays: rays per waypoint over 360 deg.
        ray_length: length of a ray [m] (rounded to cells of the map).
        gamma: discount per waypoint (paper form only).
        normaliser: ``paper`` (discounted, over n pi r^2) or ``code`` (unique cells over (2r)^2 n).
    """

    max_points: int = 12
    num_rays: int = 20
    ray_length: float = 4.8
    gamma: float = DEFAULT_GAMMA
    normaliser: Normaliser = "paper"

    def __post_init__(self) -> None:
        if self.ray_length <= 0:
            raise ValueError(f"exploration.ray_length={self.ray_length} must be > 0 [m]")
        check_gain_parameters(self.max_points, self.num_rays, 1, self.gamma, self.normaliser)

    def ray_cells(self, resolution: float) -> int:
        """The ray length in cells of ``resolution`` [m]."""
        return max(1, int(round(self.ray_length / resolution)))


def check_gain_parameters(
    max_points: int = 12,
    num_rays: int = 20,
    ray_length: int = 96,
    gamma: float = DEFAULT_GAMMA,
    normaliser: str = "paper",
) -> None:
    """Raise ``ValueError`` naming the first bad parameter, its value and what is allowed."""
    if max_points < 2:
        raise ValueError(f"max_points={max_points} must be >= 2 (both ends of the path are waypoints)")
    if num_rays < 3:
        raise ValueError(f"num_rays={num_rays} must be >= 3 (the ray ends bound a polygon)")
    if not isinstance(ray_length, int | np.integer) or ray_length < 1:
        raise ValueError(f"ray_length={ray_length} must be an integer >= 1 [cells] (metres / resolution, rounded)")
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"gamma={gamma} must be in (0, 1]")
    if normaliser not in NORMALISERS:
        raise ValueError(f"normaliser={normaliser!r} must be one of {', '.join(NORMALISERS)}")


def subsample_path(path_cells: np.ndarray, max_points: int = 12) -> np.ndarray:
    """At most ``max_points`` waypoints of a path, evenly spaced by arc length, both ends included.

    Args:
        path_cells: (n, 2) int (row, col) cells from the agent to the frontier [cells], n >= 1.
        max_points: most waypoints returned (>= 2).

    Returns:
        (m, 2) int64 path cells, in path order. Repeated consecutive cells are dropped first; a path with at most
        ``max_points`` cells is returned whole; otherwise target ``j`` lies at arc length ``j L / (max_points -
        1)`` (``L`` the path's Euclidean length [cells]) and takes the path cell nearest to it in arc length (the
        earlier on a tie). Two targets taking the same cell give one waypoint.
    """
    path = np.asarray(path_cells, dtype=np.int64)
    if path.ndim != 2 or path.shape[1] != 2 or path.shape[0] == 0:
        raise ValueError(f"path_cells has shape {path.shape}; expected (n, 2) with n >= 1")
    if max_points < 2:
        raise ValueError(f"max_points={max_points} must be >= 2 (both ends of the path are waypoints)")
    return path[_subsample_indices(path, max_points)]


@numba.njit(cache=True)
def _subsample_indices(path: np.ndarray, max_points: int) -> np.ndarray:
    """Indices of :func:`subsample_path`'s waypoints into ``path`` (compiled: it runs once per frontier)."""
    n = path.shape[0]
    kept = np.empty(n, np.int64)
    arc = np.empty(n, np.float64)
    kept[0], arc[0], m = 0, 0.0, 1
    for j in range(1, n):
        d_row, d_col = path[j, 0] - path[kept[m - 1], 0], path[j, 1] - path[kept[m - 1], 1]
        if d_row != 0 or d_col != 0:
            arc[m] = arc[m - 1] + np.sqrt(d_row * d_row + d_col * d_col)
            kept[m] = j
            m += 1
    if m <= max_points:
        return kept[:m].copy()
    chosen = np.empty(max_points, np.int64)
    count, after = 0, 1
    for t in range(max_points):
        target = arc[m - 1] * t / (max_points - 1)
        while after < m - 1 and arc[after] < target:
            after += 1
        nearest = after - 1 if target - arc[after - 1] <= arc[after] - target else after
        if count == 0 or chosen[count - 1] != nearest:
            chosen[count] = nearest
            count += 1
    return kept[chosen[:count]]


@lru_cache(maxsize=16)
def ray_offsets(num_rays: int, ray_length: int) -> tuple[np.ndarray, np.ndarray]:
    """The cells each ray visits, relative to its origin, shared by every caster.

    Ray ``k`` points at angle ``2 pi k / num_rays`` [rad] towards the cell ``(round(r sin), round(r cos))``,
    ``r = ray_length`` [cells]; it visits ``max(|d_row|, |d_col|)`` cells sampled evenly (rounded) along the
    segment, as :func:`sgnav.mapping.segment_clear` does, so a ray's Euclidean length is ``r`` in every
    direction.

    Returns:
        offsets: (num_rays, steps, 2) int64 (d_row, d_col) [cells], ray ``k``'s visits in order;
        lengths: (num_rays,) int64, how many of ``offsets[k]`` ray ``k`` uses.
    """
    angles = 2.0 * np.pi * np.arange(num_rays) / num_rays
    ends = np.stack([np.round(ray_length * portable.sin(angles)), np.round(ray_length * portable.cos(angles))], axis=1)
    lengths = np.abs(ends).max(axis=1).astype(np.int64)
    offsets = np.zeros((num_rays, int(lengths.max()), 2), np.int64)
    for k, (end, n) in enumerate(zip(ends, lengths, strict=True)):
        steps = np.arange(1, n + 1)[:, None] / n
        offsets[k, :n] = np.round(end[None, :] * steps).astype(np.int64)
    offsets.setflags(write=False)
    lengths.setflags(write=False)
    return offsets, lengths


def cast_rays(occupied: np.ndarray, cell: tuple[int, int], num_rays: int, ray_length: int) -> np.ndarray:
    """(num_rays, 2) int64 vertices of the visibility polygon of ``cell`` [cells], in angular order.

    A ray's vertex is the first occupied cell it visits, else the last cell it visits inside the map.
    """
    offsets, lengths = ray_offsets(num_rays, ray_length)
    rows, cols = occupied.shape
    vertices = np.empty((num_rays, 2), np.int64)
    for k in range(num_rays):
        vertex = (int(cell[0]), int(cell[1]))
        for d_row, d_col in offsets[k, : lengths[k]]:
            r, c = cell[0] + d_row, cell[1] + d_col
            if not (0 <= r < rows and 0 <= c < cols):
                break
            vertex = (int(r), int(c))
            if occupied[r, c]:
                break
        vertices[k] = vertex
    return vertices


def rasterise_polygon(cell: tuple[int, int], vertices: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(rows, cols) bool: the cells in a closed fan triangle ``(cell, vertex j, vertex j+1)`` of nonzero area."""
    inside = np.zeros(shape, bool)
    origin = np.asarray(cell, dtype=np.int64)
    for j in range(len(vertices)):
        a, b = vertices[j], vertices[(j + 1) % len(vertices)]
        if _cross(origin, a, b) == 0:
            continue
        corners = np.stack([origin, a, b])
        low, high = corners.min(axis=0), corners.max(axis=0)
        rr, cc = np.mgrid[low[0] : high[0] + 1, low[1] : high[1] + 1]
        points = np.stack([rr, cc], axis=-1)
        sides = np.stack([_cross(origin, a, points), _cross(a, b, points), _cross(b, origin, points)])
        in_triangle = (sides >= 0).all(axis=0) | (sides <= 0).all(axis=0)
        inside[rr[in_triangle], cc[in_triangle]] = True
    return inside


def _cross(p: np.ndarray, q: np.ndarray, points: np.ndarray) -> np.ndarray:
    """z of ``(q - p) x (points - p)`` in (row, col) coordinates; its sign says which side of p->q a point is."""
    return (q[0] - p[0]) * (points[..., 1] - p[1]) - (q[1] - p[1]) * (points[..., 0] - p[0])


def reference_newly_seen_counts(
    occupied: np.ndarray, unknown: np.ndarray, waypoints: np.ndarray, num_rays: int = 20, ray_length: int = 96
) -> np.ndarray:
    """(n,) int64 ``|A_i|`` per waypoint: unknown cells of polygon i not in the polygons of waypoints before it."""
    counted = np.zeros(unknown.shape, bool)
    counts = np.zeros(len(waypoints), np.int64)
    for i, (r, c) in enumerate(waypoints):
        vertices = cast_rays(occupied, (int(r), int(c)), num_rays, ray_length)
        new = rasterise_polygon((int(r), int(c)), vertices, unknown.shape) & unknown & ~counted
        counts[i] = new.sum()
        counted |= new
    return counts


def normalised_gain(counts: np.ndarray, ray_length: int, gamma: float, normaliser: str) -> float:
    """The gain in [0, 1] from the per-waypoint counts ``|A_i|`` (see the module docstring for both forms).

    The paper's discounted sum in Python floats, with the discounts cached per (gamma, n): the products and
    the left-to-right sum of :func:`sgnav.portable.dot`, each an IEEE operation, so the same bits for counts
    below 2^53 (cells of a map), without a dozen numpy calls per frontier.
    """
    n = len(counts)
    if normaliser == "paper" and fast_paths.ENABLED and n:
        discounts, values = _discounts(gamma, n), np.asarray(counts).tolist()
        total = discounts[0] * values[0]
        for k in range(1, n):
            total += discounts[k] * values[k]
        value = total / (n * math.pi * ray_length**2)
    elif normaliser == "paper":
        value = float(portable.dot(portable.power(gamma, np.arange(n)), counts)) / (n * math.pi * ray_length**2)
    else:
        value = float(np.sum(counts)) / ((2 * ray_length) ** 2 * n)
    return min(value, 1.0)


@lru_cache(maxsize=64)
def _discounts(gamma: float, n: int) -> tuple[float, ...]:
    """``gamma^i`` for i < n, as :func:`sgnav.portable.power` gives them."""
    return tuple(portable.power(gamma, np.arange(n)).tolist())


def reference_exploration_gain(
    occupied: np.ndarray,
    unknown: np.ndarray,
    path_cells: np.ndarray,
    *,
    max_points: int = 12,
    num_rays: int = 20,
    ray_length: int = 96,
    gamma: float = DEFAULT_GAMMA,
    normaliser: Normaliser = "paper",
) -> float:
    """Exploration gain in [0, 1] of one path, step by step with a boolean mask per polygon (for tests and the
    benchmark); arguments as :func:`exploration_gains`."""
    check_gain_parameters(max_points, num_rays, ray_length, gamma, normaliser)
    _check_maps(occupied, unknown)
    waypoints = subsample_path(path_cells, max_points)
    _check_inside(waypoints, occupied.shape)
    counts = reference_newly_seen_counts(occupied, unknown, waypoints, num_rays, ray_length)
    return normalised_gain(counts, ray_length, gamma, normaliser)


def exploration_gains(
    occupied: np.ndarray,
    unknown: np.ndarray,
    paths: Sequence[np.ndarray],
    *,
    max_points: int = 12,
    num_rays: int = 20,
    ray_length: int = 96,
    gamma: float = DEFAULT_GAMMA,
    normaliser: Normaliser = "paper",
) -> np.ndarray:
    """Exploration gains of many frontiers over one map, in one compiled pass.

    Args:
        occupied: (rows, cols) bool, cells that stop rays (observed obstacles).
        unknown: (rows, cols) bool, cells not yet observed.
        paths: per frontier, (n, 2) int (row, col) cells of its planned path from the agent to the frontier.
        max_points: most waypoints per path (the paper: 12).
        num_rays: rays per waypoint over 360 deg (the paper: 20).
        ray_length: ray length ``r`` [cells] (4.8 m = 96 cells at 5 cm).
        gamma: discount per waypoint in (0, 1] (paper form only; the code form counts every cell once,
            undiscounted); see :data:`DEFAULT_GAMMA`.
        normaliser: ``"paper"`` (``n pi r^2``, discounted) or ``"code"`` (``(2r)^2 n``, undiscounted).

    Returns:
        (len(paths),) float64 gains in [0, 1], equal to :func:`reference_exploration_gain` path by path.
    """
    check_gain_parameters(gamma=gamma, normaliser=normaliser)
    counts = newly_seen_counts(
        occupied, unknown, paths, max_points=max_points, num_rays=num_rays, ray_length=ray_length
    )
    return np.array([normalised_gain(c, ray_length, gamma, normaliser) for c in counts], dtype=np.float64)


def newly_seen_counts(
    occupied: np.ndarray,
    unknown: np.ndarray,
    paths: Sequence[np.ndarray],
    *,
    max_points: int = 12,
    num_rays: int = 20,
    ray_length: int = 96,
) -> list[np.ndarray]:
    """Per path, (n,) int64 ``|A_i|`` of its subsampled waypoints: the compiled pass behind
    :func:`exploration_gains` (arguments as there)."""
    check_gain_parameters(max_points=max_points, num_rays=num_rays, ray_length=ray_length)
    _check_maps(occupied, unknown)
    if not paths:
        return []
    waypoint_lists = [subsample_path(path, max_points) for path in paths]
    waypoints = np.concatenate(waypoint_lists)
    _check_inside(waypoints, occupied.shape)
    starts = np.concatenate([[0], np.cumsum([len(w) for w in waypoint_lists])]).astype(np.int64)
    row0 = max(int(waypoints[:, 0].min()) - ray_length, 0)
    row1 = min(int(waypoints[:, 0].max()) + ray_length + 1, occupied.shape[0])
    col0 = max(int(waypoints[:, 1].min()) - ray_length, 0)
    col1 = min(int(waypoints[:, 1].max()) + ray_length + 1, occupied.shape[1])
    unknown_words = pack_rows(unknown[row0:row1, col0:col1])
    offsets, lengths = ray_offsets(num_rays, ray_length)
    counts = _newly_seen_counts_kernel(
        np.ascontiguousarray(occupied, dtype=np.bool_), unknown_words, _word_occupancy_table(unknown_words),
        row0, col0, waypoints, starts, offsets, lengths,
    )
    return [counts[starts[k] : starts[k + 1]] for k in range(len(paths))]


def pack_rows(mask: np.ndarray) -> np.ndarray:
    """(rows, ceil(cols / 64)) uint64: bit ``b`` of word ``w`` of a row is ``mask[row, 64 w + b]``."""
    rows, cols = mask.shape
    words = -(-cols // WORD_BITS) if cols else 0
    padded = np.zeros((rows, words * WORD_BITS), bool)
    padded[:, :cols] = mask
    packed = np.packbits(padded, axis=1, bitorder="little")
    return packed.view("<u8").astype(np.uint64)  # little-endian words, in native byte order


def _word_occupancy_table(words: np.ndarray) -> np.ndarray:
    """Summed-area table of nonzero words, (rows + 1, words + 1) int32: any unknown cell in a box in O(1)."""
    table = np.zeros((words.shape[0] + 1, words.shape[1] + 1), np.int32)
    table[1:, 1:] = np.cumsum(np.cumsum(words != 0, axis=0, dtype=np.int32), axis=1, dtype=np.int32)
    return table


def _check_maps(occupied: np.ndarray, unknown: np.ndarray) -> None:
    if occupied.ndim != 2 or occupied.shape != unknown.shape:
        raise ValueError(f"occupied {occupied.shape} and unknown {unknown.shape} must be 2D maps of one shape")


def _check_inside(cells: np.ndarray, shape: tuple[int, ...]) -> None:
    outside = (cells[:, 0] < 0) | (cells[:, 0] >= shape[0]) | (cells[:, 1] < 0) | (cells[:, 1] >= shape[1])
    if outside.any():
        raise ValueError(f"path cell {tuple(int(v) for v in cells[outside][0])} lies outside the {shape} map")


@intrinsic
def _popcount(typingctx, word):
    """Set bits of a uint64 as one instruction (LLVM ``ctpop``); numba has no popcount of its own."""
    signature = types.uint64(types.uint64)

    def codegen(context, builder, sig, args):
        return builder.ctpop(args[0])

    return signature, codegen


@numba.njit(cache=True)
def _any_unknown(table: np.ndarray, r0: int, r1: int, w0: int, w1: int) -> bool:
    """Any nonzero word in rows ``r0..r1`` and words ``w0..w1`` (inclusive)."""
    return table[r1 + 1, w1 + 1] - table[r0, w1 + 1] - table[r1 + 1, w0] + table[r0, w0] > 0


@numba.njit(cache=True)
def _take_span(remaining: np.ndarray, row: int, left: int, right: int) -> int:
    """Clear the bits of cells ``left..right`` of a row of the not-yet-counted unknown cells; return how many
    were set."""
    first, last = left >> 6, right >> 6
    count = 0
    for w in range(first, last + 1):
        mask = _ALL_BITS
        if w == first:
            mask &= _ALL_BITS << np.uint64(left & 63)
        if w == last:
            mask &= _ALL_BITS >> (_U63 - np.uint64(right & 63))
        new = remaining[row, w] & mask
        remaining[row, w] ^= new
        count += int(_popcount(new))  # type: ignore[call-arg]
    return count


@numba.njit(cache=True)
def _take_triangle(
    remaining: np.ndarray, table: np.ndarray,
    ar: int, ac: int, br: int, bc: int, cr: int, cc: int,
) -> int:
    """Take (count and clear) the remaining unknown cells of the closed triangle a, b, c (crop coordinates,
    nonzero area); ``table`` is the unknown map's :func:`_word_occupancy_table`, for skipping known space.

    Exact integer scanlines: per row, each edge's crossing ``x`` is a rational tracked as quotient and remainder,
    so its ceiling and floor bound the lattice cells exactly as the reference's cross-product test does.
    """
    if ar > br:
        ar, ac, br, bc = br, bc, ar, ac
    if br > cr:
        br, bc, cr, cc = cr, cc, br, bc
    if ar > br:
        ar, ac, br, bc = br, bc, ar, ac
    low_col, high_col = min(ac, bc, cc), max(ac, bc, cc)
    if not _any_unknown(table, ar, cr, low_col >> 6, high_col >> 6):
        return 0
    # long edge a -> c
    long_dy = cr - ar
    long_step = (cc - ac) // long_dy
    long_rstep = (cc - ac) - long_step * long_dy
    long_q, long_rem = 0, 0
    # short edge: a -> b above b's row, then b -> c
    on_upper = br > ar
    if on_upper:
        s_x0, s_dy, s_dx = ac, br - ar, bc - ac
    else:
        s_x0, s_dy, s_dx = bc, cr - br, cc - bc
    s_step = s_dx // s_dy
    s_rstep = s_dx - s_step * s_dy
    s_q, s_rem = 0, 0
    count = 0
    for y in range(ar, cr + 1):
        if on_upper and y == br and br < cr:
            on_upper = False
            s_x0, s_dy, s_dx = bc, cr - br, cc - bc
            s_step = s_dx // s_dy
            s_rstep = s_dx - s_step * s_dy
            s_q, s_rem = 0, 0
        long_floor = ac + long_q
        long_ceil = long_floor + (1 if long_rem > 0 else 0)
        s_floor = s_x0 + s_q
        s_ceil = s_floor + (1 if s_rem > 0 else 0)
        left = min(long_ceil, s_ceil)
        right = max(long_floor, s_floor)
        if left <= right:
            count += _take_span(remaining, y, left, right)
        long_q += long_step
        long_rem += long_rstep
        if long_rem >= long_dy:
            long_rem -= long_dy
            long_q += 1
        s_q += s_step
        s_rem += s_rstep
        if s_rem >= s_dy:
            s_rem -= s_dy
            s_q += 1
    return count


@numba.njit(cache=True)
def _newly_seen_counts_kernel(
    occupied: np.ndarray, unknown_words: np.ndarray, table: np.ndarray, row0: int, col0: int,
    waypoints: np.ndarray, starts: np.ndarray, offsets: np.ndarray, lengths: np.ndarray,
) -> np.ndarray:
    """``|A_i|`` of every waypoint; path p's waypoints are ``waypoints[starts[p]:starts[p+1]]`` (map cells),
    the unknown words and their table cover the crop whose first cell is ``(row0, col0)``."""
    rows, cols = occupied.shape
    crop_rows, words = unknown_words.shape
    num_rays = offsets.shape[0]
    reach = 0
    for k in range(num_rays):
        for j in range(lengths[k]):
            reach = max(reach, abs(offsets[k, j, 0]), abs(offsets[k, j, 1]))
    counts = np.zeros(waypoints.shape[0], np.int64)
    remaining = np.empty((crop_rows, words), np.uint64)  # unknown cells no earlier waypoint of the path saw
    vertices = np.empty((num_rays, 2), np.int64)
    for p in range(starts.shape[0] - 1):
        remaining[:, :] = unknown_words
        for i in range(starts[p], starts[p + 1]):
            r0, c0 = waypoints[i, 0], waypoints[i, 1]
            wr0, wr1 = max(r0 - reach, 0) - row0, min(r0 + reach, rows - 1) - row0
            wc0, wc1 = max(c0 - reach, 0) - col0, min(c0 + reach, cols - 1) - col0
            if not _any_unknown(table, wr0, wr1, wc0 >> 6, wc1 >> 6):
                continue  # nothing unknown within reach: |A_i| = 0
            for k in range(num_rays):
                vr, vc = r0, c0
                for j in range(lengths[k]):
                    r, c = r0 + offsets[k, j, 0], c0 + offsets[k, j, 1]
                    if r < 0 or r >= rows or c < 0 or c >= cols:
                        break
                    vr, vc = r, c
                    if occupied[r, c]:
                        break
                vertices[k, 0], vertices[k, 1] = vr - row0, vc - col0
            orow, ocol = r0 - row0, c0 - col0
            total = 0
            for k in range(num_rays):
                ar, ac = vertices[k, 0], vertices[k, 1]
                br, bc = vertices[(k + 1) % num_rays, 0], vertices[(k + 1) % num_rays, 1]
                if (ar - orow) * (bc - ocol) - (ac - ocol) * (br - orow) == 0:
                    continue
                total += _take_triangle(remaining, table, orow, ocol, ar, ac, br, bc)
            counts[i] = total
    return counts
