"""Top-down grids over the world's x-z plane, shared by maps, planners and the scene graph.

Cell ``(row, col)`` covers world ``x`` in ``[origin_x + col * res, origin_x + (col + 1) * res)`` and world ``z`` in
``[origin_z + row * res, ...)``: rows grow with ``z`` (south), columns with ``x`` (east).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sgnav import fast_paths

_INT64_SAFE = 2.0**62
"""|cell index| below which ``math.floor`` and numpy's cast to int64 agree (numpy wraps around beyond 2^63)."""


@dataclass(frozen=True)
class GridSpec:
    """Geometry of a top-down grid: ``resolution`` [m/cell], ``origin_x``/``origin_z`` [m], ``shape`` [cells]."""

    resolution: float
    origin_x: float
    origin_z: float
    shape: tuple[int, int]  # (rows, cols)

    def world_to_cell(self, x: np.ndarray | float, z: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (int64) of world points; may lie outside the grid."""
        if fast_paths.ENABLED and _all_float64(x, z, self.origin_x, self.origin_z, self.resolution):
            point = _point_to_cell(x, z, self.origin_x, self.origin_z, self.resolution)  # type: ignore[arg-type]
            if point is not None:
                return point
        col = np.floor((np.asarray(x) - self.origin_x) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(z) - self.origin_z) / self.resolution).astype(np.int64)
        return row, col

    def cell_to_world(self, row: np.ndarray | float, col: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """World ``x``, ``z`` [m] of cell centres."""
        x = self.origin_x + (np.asarray(col) + 0.5) * self.resolution
        z = self.origin_z + (np.asarray(row) + 0.5) * self.resolution
        return x, z

    def contains(self, row: np.ndarray | int, col: np.ndarray | int) -> np.ndarray | bool:
        return (row >= 0) & (row < self.shape[0]) & (col >= 0) & (col < self.shape[1])


def _all_float64(*values: object) -> bool:
    """Every value a Python float or numpy float64 (a subclass of it): numbers numpy computes with in float64."""
    return all(isinstance(value, float) for value in values)


def _point_to_cell(x: float, z: float, origin_x: float, origin_z: float, resolution: float) -> tuple | None:
    """:meth:`GridSpec.world_to_cell` of one point in plain float arithmetic (the same IEEE double subtraction
    and division as numpy's, without its per-call cost: the agent asks for one cell thousands of times an
    episode); None where numpy's cast would differ (not finite, or beyond :data:`_INT64_SAFE`)."""
    col = (x - origin_x) / resolution
    row = (z - origin_z) / resolution
    if not (abs(col) < _INT64_SAFE and abs(row) < _INT64_SAFE):  # also False for NaN
        return None
    return np.int64(math.floor(row)), np.int64(math.floor(col))
