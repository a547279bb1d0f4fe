"""Top-down grids over the world's x-z plane, shared by maps, planners and the scene graph.

Cell ``(row, col)`` covers world ``x`` in ``[origin_x + col * res, origin_x + (col + 1) * res)`` and world ``z`` in
``[origin_z + row * res, ...)``: rows grow with ``z`` (south), columns with ``x`` (east).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    """Geometry of a top-down grid: ``resolution`` [m/cell], ``origin_x``/``origin_z`` [m], ``shape`` [cells]."""

    resolution: float
    origin_x: float
    origin_z: float
    shape: tuple[int, int]  # (rows, cols)

    def world_to_cell(self, x: np.ndarray | float, z: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (int64) of world points; may lie outside the grid."""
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
