"""2.5D traversability: height map -> gradient map -> traversable map (paper appendix, 3D planner).

A 2D occupancy map calls a staircase an obstacle. Here a cell is traversable when its height differs from
every observed 8-neighbour by less than ``threshold`` [m] (0.3: habitat climbs 0.2 m, plus discretisation
noise), so stair treads join the floor while walls, furniture edges and drops stay out. Cells next to an
untraversable edge are then removed within the agent's radius, as in the 2D navigable map.

Before the gradient, ``fill_small_gaps`` gives unobserved cells that lie within ``gap_cells`` of observed
ones the mean of those: the treads right in front of a climbing agent are below its camera's view, and
without the fill the stair would break into islands at every tread seen only by its riser.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from sgnav.mapping import bounding_window, dilate_in_window, disk

NEIGHBOUR_OFFSETS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def gradient_map(height: np.ndarray) -> np.ndarray:
    """Largest absolute height difference to an observed 8-neighbour [m per cell]; NaN where height is NaN.

    Unknown neighbours are ignored, so a cell whose only known neighbours are level with it has gradient 0.
    """
    padded = np.pad(height, 1, constant_values=np.nan)
    gradient = np.zeros_like(height)
    rows, cols = height.shape
    for dr, dc in NEIGHBOUR_OFFSETS:
        neighbour = padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
        gradient = np.fmax(gradient, np.abs(height - neighbour))
    gradient[np.isnan(height)] = np.nan
    return gradient


def fill_small_gaps(height: np.ndarray, gap_cells: int) -> np.ndarray:
    """``height`` with NaN cells replaced by the mean of the observed cells within ``gap_cells`` (square)."""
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
