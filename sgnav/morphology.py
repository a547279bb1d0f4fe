"""Binary erosion, dilation and opening by symmetric structuring elements, compiled (numba), exact.

The stair discovery opens large boolean windows with a disk of 17x17 cells (stairwells) and with the 3x3
square (flights) every few steps; scipy's ``ndimage`` tests every cell of the structure at every cell of the
window. Here a structure is split into its rows, each a centred run of cells ``[-w, w]``, and a run of the
input is tested in one step from each cell's distance to the nearest True (False) cell along its row: the same result in O(cells x rows of
the structure). The operations are on booleans only, so the fast paths agree with scipy's bit for bit; the
references (:func:`binary_opening_reference` and friends: scipy with ``border_value=0``, as the callers used it)
stay beside them and ``tests/test_morphology.py`` checks both agree.

A structure that is not symmetric or whose rows are not centred runs goes to scipy.
"""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np
from scipy import ndimage

from sgnav import fast_paths


def binary_erosion_reference(mask: np.ndarray, structure: np.ndarray) -> np.ndarray:
    return ndimage.binary_erosion(mask, structure=structure)


def binary_dilation_reference(mask: np.ndarray, structure: np.ndarray, iterations: int = 1) -> np.ndarray:
    return ndimage.binary_dilation(mask, structure=structure, iterations=iterations)


def binary_opening_reference(mask: np.ndarray, structure: np.ndarray) -> np.ndarray:
    return ndimage.binary_opening(mask, structure=structure)


@lru_cache(maxsize=32)
def _row_runs(structure_bytes: bytes, shape: tuple[int, int]) -> np.ndarray | None:
    """(k, 2) int64 ``(row offset, half width)`` of a structure's non-empty rows, or None when the structure
    is not symmetric about its centre or a row is not a run centred on the middle column."""
    structure = np.frombuffer(structure_bytes, dtype=bool).reshape(shape)
    if shape[0] % 2 == 0 or shape[1] % 2 == 0 or not np.array_equal(structure, structure[::-1, ::-1]):
        return None
    centre_row, centre_col = shape[0] // 2, shape[1] // 2
    runs = []
    for i in range(shape[0]):
        cols = np.flatnonzero(structure[i])
        if cols.size == 0:
            continue
        half = centre_col - int(cols[0])
        if int(cols[-1]) != centre_col + half or cols.size != 2 * half + 1:
            return None
        runs.append((i - centre_row, half))
    return np.array(runs, dtype=np.int64).reshape(-1, 2)


def row_runs(structure: np.ndarray) -> np.ndarray | None:
    structure = np.ascontiguousarray(structure, dtype=bool)
    if structure.ndim != 2:
        return None
    return _row_runs(structure.tobytes(), (int(structure.shape[0]), int(structure.shape[1])))


@numba.njit(cache=True)
def _row_gaps(mask: np.ndarray, value: bool, far: int) -> np.ndarray:
    """gaps[r, c]: the distance along row r from column c to the nearest cell equal to ``value`` [cells]
    (``far`` where the row has none; cells beyond the border count as ``not value``)."""
    rows, cols = mask.shape
    gaps = np.empty((rows, cols), np.int32)
    for r in range(rows):
        last = -1
        for c in range(cols):
            if mask[r, c] == value:
                last = c
            gaps[r, c] = c - last if last >= 0 else far
        last = -1
        for c in range(cols - 1, -1, -1):
            if mask[r, c] == value:
                last = c
            if last >= 0 and last - c < gaps[r, c]:
                gaps[r, c] = last - c
    return gaps


@numba.njit(cache=True)
def _erode(mask: np.ndarray, runs: np.ndarray) -> np.ndarray:
    """Erosion, cells beyond the border False: a cell stays True when every run around it is all True (no
    False cell, the border included, within the run's half width along its row)."""
    rows, cols = mask.shape
    far = 2**30  # beyond any half width
    gaps = _row_gaps(mask, False, far)
    out = np.zeros((rows, cols), np.bool_)
    for r in range(rows):
        for c in range(cols):
            if not mask[r, c]:
                continue
            keep = True
            for k in range(runs.shape[0]):
                rr, half = r + runs[k, 0], runs[k, 1]
                if rr < 0 or rr >= rows or c - half < 0 or c + half >= cols or gaps[rr, c] <= half:
                    keep = False
                    break
            out[r, c] = keep
    return out


@numba.njit(cache=True)
def _dilate(mask: np.ndarray, runs: np.ndarray) -> np.ndarray:
    """Dilation by a symmetric structure: a cell is True when a run around it holds a True cell."""
    rows, cols = mask.shape
    far = 2**30  # beyond any half width
    gaps = _row_gaps(mask, True, far)
    out = np.zeros((rows, cols), np.bool_)
    for r in range(rows):
        for c in range(cols):
            for k in range(runs.shape[0]):
                rr = r + runs[k, 0]
                if 0 <= rr < rows and gaps[rr, c] <= runs[k, 1]:
                    out[r, c] = True
                    break
    return out


def binary_erosion(mask: np.ndarray, structure: np.ndarray) -> np.ndarray:
    """``scipy.ndimage.binary_erosion(mask, structure)`` (border False), for 2D masks."""
    runs = row_runs(structure) if fast_paths.ENABLED else None
    if runs is None or mask.ndim != 2 or mask.size == 0:
        return binary_erosion_reference(mask, structure)
    return _erode(np.ascontiguousarray(mask, dtype=np.bool_), runs)


def binary_dilation(mask: np.ndarray, structure: np.ndarray, iterations: int = 1) -> np.ndarray:
    """``scipy.ndimage.binary_dilation(mask, structure, iterations)`` (border False, iterations >= 1)."""
    runs = row_runs(structure) if fast_paths.ENABLED else None
    if runs is None or mask.ndim != 2 or mask.size == 0 or iterations < 1:
        return binary_dilation_reference(mask, structure, iterations)
    out = np.ascontiguousarray(mask, dtype=np.bool_)
    for _ in range(iterations):
        out = _dilate(out, runs)
    return out


def binary_opening(mask: np.ndarray, structure: np.ndarray) -> np.ndarray:
    """``scipy.ndimage.binary_opening(mask, structure)``: erosion, then dilation."""
    runs = row_runs(structure) if fast_paths.ENABLED else None
    if runs is None or mask.ndim != 2 or mask.size == 0:
        return binary_opening_reference(mask, structure)
    return _dilate(_erode(np.ascontiguousarray(mask, dtype=np.bool_), runs), runs)
