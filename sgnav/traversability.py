"""2.5D traversability: height map -> gradient map -> traversable map (paper appendix, 3D planner).

A 2D occupancy map calls a staircase an obstacle. Here a cell is traversable when its height differs from
every observed 8-neighbour by less than ``threshold`` [m] (0.3: habitat climbs 0.2 m, plus discretisation
noise), so stair treads join the floor while walls, furniture edges and drops stay out. Cells next to an
untraversable edge are then removed within the agent's radius, as in the 2D navigable map.

Before the gradient, ``fill_small_gaps`` gives unobserved cells that lie within ``gap_cells`` of observed
ones the mean of those: the treads right in front of a climbing agent are below its camera's view, and
without the fill the stair would break into islands at every tread seen only by its riser.

``gradient_map`` and ``fill_small_gaps`` are compiled (numba) beside their plain references (numpy, scipy's
``uniform_filter``), with the same bits (``tests/test_fast_paths_stairs.py``); ``sgnav.fast_paths`` picks.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy import ndimage

from sgnav import fast_paths
from sgnav.mapping import bounding_window, dilate_in_window, disk

NEIGHBOUR_OFFSETS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def gradient_map(height: np.ndarray) -> np.ndarray:
    """Largest absolute height difference to an observed 8-neighbour [m per cell]; NaN where height is NaN.

    Unknown neighbours are ignored, so a cell whose only known neighbours are level with it has gradient 0.
    Compiled (:func:`gradient_map_reference` is the plain numpy; a maximum of exact differences in the map's
    dtype: the same bits).
    """
    if not fast_paths.ENABLED or height.ndim != 2 or height.dtype not in (np.float32, np.float64):
        return gradient_map_reference(height)
    return _gradient_map(np.ascontiguousarray(height))


@numba.njit(cache=True)
def _gradient_map(height: np.ndarray) -> np.ndarray:
    rows, cols = height.shape
    gradient = np.empty_like(height)
    for r in range(rows):
        for c in range(cols):
            h = height[r, c]
            if np.isnan(h):
                gradient[r, c] = np.nan
                continue
            gradient[r, c] = 0.0
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    rr, cc = r + dr, c + dc
                    if (dr or dc) and 0 <= rr < rows and 0 <= cc < cols:
                        step = abs(h - height[rr, cc])  # in the map's dtype, as numpy subtracts
                        if step > gradient[r, c]:  # False for an unknown neighbour (NaN): np.fmax ignores it
                            gradient[r, c] = step
    return gradient


def gradient_map_reference(height: np.ndarray) -> np.ndarray:
    """:func:`gradient_map` in numpy: the eight shifted maps, ``np.fmax`` of their absolute differences."""
    padded = np.pad(height, 1, constant_values=np.nan)
    gradient = np.zeros_like(height)
    rows, cols = height.shape
    for dr, dc in NEIGHBOUR_OFFSETS:
        neighbour = padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
        gradient = np.fmax(gradient, np.abs(height - neighbour))
    gradient[np.isnan(height)] = np.nan
    return gradient


def fill_small_gaps(height: np.ndarray, gap_cells: int) -> np.ndarray:
    """``height`` with NaN cells replaced by the mean of the observed cells within ``gap_cells`` (square).

    Compiled: the box sums of :func:`fill_small_gaps_reference` (scipy's ``uniform_filter``, mode constant) as
    scipy computes them, a running sum along each line that adds the entering cell less the leaving one and
    divides by the box's side at every cell, first down the columns, then along the rows, in float64: the same
    bits.
    """
    if (not fast_paths.ENABLED or gap_cells < 1 or height.ndim != 2 or min(height.shape) == 0
            or height.dtype not in (np.float32, np.float64)):  # (scipy skips a box of one cell: no sums)
        return fill_small_gaps_reference(height, gap_cells)
    return _fill_small_gaps(np.ascontiguousarray(height), int(gap_cells))


@numba.njit(cache=True)
def _box_means_down_columns(values: np.ndarray, side: int) -> np.ndarray:
    """scipy's ``uniform_filter1d(values, side, axis=0, mode="constant")`` of a float64 map."""
    rows, cols = values.shape
    before = side // 2  # cells of the box above its centre (scipy's origin 0)
    means = np.empty((rows, cols), np.float64)
    running = np.zeros(cols, np.float64)
    for k in range(side):  # the box of row 0: rows -before .. side - 1 - before, zero beyond the border
        r = k - before
        if 0 <= r < rows:  # (scipy adds the border's zeros too: no change to a sum that starts at +0.0)
            for c in range(cols):
                running[c] += values[r, c]
    for c in range(cols):
        means[0, c] = running[c] / side
    for r in range(1, rows):
        enter, leave = r + side - 1 - before, r - 1 - before
        for c in range(cols):
            entering = values[enter, c] if enter < rows else 0.0
            leaving = values[leave, c] if leave >= 0 else 0.0
            running[c] += entering - leaving
            means[r, c] = running[c] / side
    return means


@numba.njit(cache=True)
def _fill_small_gaps(height: np.ndarray, gap_cells: int) -> np.ndarray:
    side = 2 * gap_cells + 1
    rows, cols = height.shape
    known_values = np.empty((rows, cols), np.float64)
    known = np.empty((rows, cols), np.float64)
    for r in range(rows):
        for c in range(cols):
            h = height[r, c]
            unknown = np.isnan(h)
            known_values[r, c] = 0.0 if unknown else np.float64(h)
            known[r, c] = 0.0 if unknown else 1.0
    # along the rows: the column pass transposed, so that both passes run down contiguous columns
    total = _box_means_down_columns(_box_means_down_columns(known_values, side).T.copy(), side).T
    count = _box_means_down_columns(_box_means_down_columns(known, side).T.copy(), side).T
    filled = height.copy()
    least = 0.5 / side**2
    for r in range(rows):
        for c in range(cols):
            if known[r, c] == 0.0 and count[r, c] > least:
                filled[r, c] = total[r, c] / count[r, c]
    return filled


def fill_small_gaps_reference(height: np.ndarray, gap_cells: int) -> np.ndarray:
    """:func:`fill_small_gaps` with scipy's ``uniform_filter``."""
    known = ~np.isnan(height)
    size = 2 * gap_cells + 1
    total = ndimage.uniform_filter(np.where(known, height, 0.0).astype(np.float64), size, mode="constant")
    count = ndimage.uniform_filter(known.astype(np.float64), size, mode="constant")
    filled = height.copy()
    fill = ~known & (count > 0.5 / size**2)
    filled[fill] = (total[fill] / count[fill]).astype(height.dtype)
    return filled


def traversable_map(
    height: np.ndarray, blocked: np.ndarray, threshold: float, clearance_cells: float, gap_cells: int = 2
) -> np.ndarray:
    """Cells the agent can stand on according to the height map.

    Args:
        height: (rows, cols) float, height above the floor [m], NaN unknown.
        blocked: (rows, cols) bool, cells known impassable for other reasons (collisions).
        threshold: largest climbable height change between neighbouring cells [m].
        clearance_cells: clearance from untraversable edges [cells].
        gap_cells: unobserved gaps up to this width are filled before the gradient [cells].
    """
    window = bounding_window(~np.isnan(height), gap_cells + 2)
    local = fill_small_gaps(height[window], gap_cells) if gap_cells > 0 else height[window]
    height = np.full(height.shape, np.nan, dtype=height.dtype)
    height[window] = local
    known = ~np.isnan(height)
    gradient = np.full(height.shape, np.nan, dtype=height.dtype)
    gradient[window] = gradient_map(local)
    with np.errstate(invalid="ignore"):
        steep = known & (gradient >= threshold)
    edges = dilate_in_window(steep | blocked, disk(clearance_cells), known)
    return known & ~edges
