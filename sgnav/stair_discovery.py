"""Stair discovery from the 2.5D height map: a run of treads that rises (or falls) from the floor.

A flight in the height map (heights above the floor's base [m], NaN unknown) is a patch of cells off the floor
whose neighbours differ by at most ``max_rise`` (one tread: habitat climbs 0.2 m), that starts at the floor (its
first tread is one rise from the floor and borders floor cells) and climbs steadily, at a stair's slope, by at
least ``min_rise``. Furniture fails one of these: a bed or a 0.4 m step is more than a rise above the floor, a
flat floor has no cells off it, a sofa's back is too steep to join its seat, a wall is too steep for a stair.

Steps of :func:`discover_flights` (inside a window of the map):

1. ``fill_between``: unknown gaps of up to ``gap_cells`` between known cells (along a row or a column) are
   filled from their neighbours: a tread above the camera shows only its riser's edge, so a flight seen from
   below is a comb of riser edges (unlike the 2.5D map's fill, nothing is extended beyond an edge: a wall's top
   would spread over the unknown beside it);
2. ``step_cells``: known cells more than ``floor_band`` above (``up``) or below (``down``) the floor whose
   height gradient is at most ``max_rise``, less one-cell ridges (a wall's top next to a tread);
3. ``connected_components``: their 4-connected components of at least ``min_cells``;
4. ``fit_flight``: the component's top level is the far floor when it lies ``floor_separation`` or more from this
   one (a landing, left out of the fit); its treads start at the floor, climb ``min_rise``, and a plane fit
   explains ``min_steadiness`` of their height variance with a slope in [``min_slope``, ``max_slope``];
5. ``flight_ends``: the bottom and top world points. The near end (the low end of a rising flight, the high end of
   a falling one) is the first treads' centre moved ``landing`` back onto the floor; the far end is the last
   treads' centre, moved ``landing`` on onto the far floor when that is seen.

A flight going up is seen from below only up to the mapping's height cap (1.6 m over the feet), so its top is the
highest tread seen so far; ``reaches_floor`` says whether the far floor is seen.

A flight going down is not seen from afar at all: its treads fall away faster than a level camera's lowest ray
(in the embedded houses, rails guard the sides of the opening). What is seen is the opening: cells the camera
looked across (explored) without ever seeing a surface there (no height), or never explored at all, inside the
explored part of the floor. The floor in a camera's blind zone (below its lowest ray: the disc around where the
agent turned) has no height either, so :func:`find_stairwells` lists as unexplored stairwells:

1. ``unseen_cells``: cells without a height (explored or not);
2. an opening by a disc of ``well_min_width``: strips of floor hidden behind furniture are narrower;
3. components of ``well_min_area`` to ``well_max_area`` that do not reach the edge of the explored part (the
   unknown outside the house, and rooms not explored yet, are larger), mostly outside the blind zones (at least
   ``WELL_SEEN_SHARE`` of their cells);
4. with ``across_openings``: in the components step 3 rejected as too large or reaching the edge, steps 2 and
   3 once more on the cells looked across (explored, no height) alone: an opening the agent walked beside, seen
   across, merges with the unknown of a room next to it not entered yet, and would be found only once that room
   is explored (replays of test houses: agents upstairs that walked the length of the flight down and never
   looked into it). Off by default: with ``agent.mapping.drop_at=crossing`` it won the cross-floor split's val
   sets 0-5 (README, *Stairs and floors*), and the default's figures are measured without it.

The stairs policy looks into one with the camera tilted down before it concludes that no way down is known.

``between_known``, ``connected_components`` and ``near_floor`` are compiled (numba) beside their plain references,
with the same results (``tests/test_fast_paths.py``, ``tests/test_fast_paths_stairs.py``); ``sgnav.fast_paths``
picks. With the fast paths, a direction with fewer off-floor cells than ``min_cells`` is not opened nor labelled.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from scipy import ndimage

from sgnav import fast_paths, morphology, portable
from sgnav.grid import GridSpec
from sgnav.mapping import bounding_window, disk
from sgnav.traversability import fill_small_gaps, gradient_map

Direction = Literal["up", "down"]

FOUR_NEIGHBOURS = ndimage.generate_binary_structure(2, 1)
EIGHT_NEIGHBOURS = ndimage.generate_binary_structure(2, 2)


@dataclass
class StairDiscoveryConfig:
    """``agent.stairs.discovery``: finding flights in the height map.

    Attributes:
        height_map: look for flights in the height map (False: stairs come from detections only).
        every: steps between two searches (and at every stairwell look) [steps].
        window: side of the square searched around the agent [m] (what the last steps saw).
        floor_band: cells within this of the floor are floor [m].
        max_rise: largest height change between neighbouring tread cells [m] (habitat climbs 0.2 m, plus the
            discretisation).
        min_rise: a flight climbs at least this much [m] (about four treads: what a level camera sees of a flight
            before the treads rise above it).
        min_cells: a flight covers at least this many cells [cells].
        min_steadiness: share of the height variance a plane explains (treads rise steadily) [0, 1].
        min_slope: least rise per metre along the flight [m/m] (ramps and floor noise stay out).
        max_slope: largest rise per metre [m/m] (walls and gap-filling artefacts at their feet stay out).
        gap_cells: unknown gaps up to this width are filled before the search [cells].
        landing: the floor end lies this far off the first tread's centre [m].
        well_min_width: a stairwell is at least this wide [m] (a flight is 0.8 m wide or more).
        well_min_area: and covers at least this [m^2] (a storey's flight is about 1 x 3 m).
        well_max_area: and at most this [m^2] (more is a room not explored yet).
        across_openings: step 4 of :func:`find_stairwells` (the looked-across cells of components too large or
            reaching the edge searched on their own), and a stairwell that grew after a look offered again
            (:meth:`sgnav.stairs.StairMemory.looked_into`); off by default (module docstring).
    """

    height_map: bool = True
    every: int = 5
    window: float = 8.0
    floor_band: float = 0.1
    max_rise: float = 0.25
    min_rise: float = 0.7
    min_cells: int = 60
    min_steadiness: float = 0.8
    min_slope: float = 0.4
    max_slope: float = 1.2
    gap_cells: int = 3
    landing: float = 0.35
    well_min_width: float = 0.8
    well_min_area: float = 1.5
    well_max_area: float = 10.0
    across_openings: bool = False

    def __post_init__(self) -> None:
        if self.every < 1:
            raise ValueError(f"stairs.discovery.every={self.every} must be >= 1 [steps]")
        if self.window <= 0:
            raise ValueError(f"stairs.discovery.window={self.window} must be > 0 [m]")
        if not 0 < self.floor_band < self.max_rise < self.min_rise:
            raise ValueError(
                f"stairs.discovery.floor_band={self.floor_band}, max_rise={self.max_rise} and min_rise="
                f"{self.min_rise} must satisfy 0 < floor_band < max_rise < min_rise [m]"
            )
        if self.min_cells < 1:
            raise ValueError(f"stairs.discovery.min_cells={self.min_cells} must be >= 1 [cells]")
        if not 0 <= self.min_steadiness <= 1:
            raise ValueError(f"stairs.discovery.min_steadiness={self.min_steadiness} must be in [0, 1]")
        if not 0 < self.min_slope < self.max_slope:
            raise ValueError(
                f"stairs.discovery.min_slope={self.min_slope} and max_slope={self.max_slope} must satisfy "
                "0 < min_slope < max_slope [m/m]"
            )
        if self.gap_cells < 0 or self.landing < 0:
            raise ValueError(
                f"stairs.discovery.gap_cells={self.gap_cells} and landing={self.landing} must be >= 0"
            )
        if self.well_min_width <= 0:
            raise ValueError(f"stairs.discovery.well_min_width={self.well_min_width} must be > 0 [m]")
        if not 0 < self.well_min_area <= self.well_max_area:
            raise ValueError(
                f"stairs.discovery.well_min_area={self.well_min_area} and well_max_area={self.well_max_area} must "
                "satisfy 0 < well_min_area <= well_max_area [m^2]"
            )


@dataclass(frozen=True)
class Flight:
    """A flight found in the height map of one floor.

    Attributes:
        direction: ``up`` (it rises from the floor) or ``down``.
        bottom: world (x, y, z) of its low end [m].
        top: world (x, y, z) of its high end [m].
        box: (x0, z0, x1, z1) world bounds of its tread cells [m].
        cells: its tread cells [cells].
        reaches_floor: the far floor is seen (a level ``floor_separation`` or more from this floor).
    """

    direction: Direction
    bottom: np.ndarray
    top: np.ndarray
    box: tuple[float, float, float, float]
    cells: int
    reaches_floor: bool


def search_window(grid: GridSpec, x: float, z: float, side: float) -> tuple[slice, slice]:
    """Row and column slices of the square of ``side`` [m] around the world point (x, z), clipped to the grid."""
    row, col = grid.world_to_cell(x, z)
    half = int(np.ceil(side / 2 / grid.resolution))
    return (slice(max(int(row) - half, 0), min(int(row) + half + 1, grid.shape[0])),
            slice(max(int(col) - half, 0), min(int(col) + half + 1, grid.shape[1])))


def gap_reach(known: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """[cells] the distance of every cell to the nearest known cell before it and after it along ``axis``
    (a large number where there is none)."""
    moved = np.moveaxis(known, axis, -1)
    length = moved.shape[-1]
    index = np.broadcast_to(np.arange(length), moved.shape)
    before = np.maximum.accumulate(np.where(moved, index, -10 * length), axis=-1)
    after = np.minimum.accumulate(np.where(moved, index, 11 * length)[..., ::-1], axis=-1)[..., ::-1]
    return np.moveaxis(index - before, -1, axis), np.moveaxis(after - index, -1, axis)


def between_known_reference(known: np.ndarray, gap_cells: int) -> np.ndarray:
    """Cells with a known cell within ``gap_cells`` before them and one within ``gap_cells`` after them, along a
    row or a column (from :func:`gap_reach`: the plain reference of :func:`between_known`)."""
    between = np.zeros_like(known)
    for axis in (0, 1):
        before, after = gap_reach(known, axis)
        between |= (before <= gap_cells) & (after <= gap_cells)
    return between


@numba.njit(cache=True)
def _between_known(known: np.ndarray, gap_cells: int) -> np.ndarray:
    rows, cols = known.shape
    between = np.zeros((rows, cols), np.bool_)
    reach = np.empty(max(rows, cols), np.int64)
    for axis in range(2):
        outer, length = (rows, cols) if axis == 0 else (cols, rows)
        for o in range(outer):
            last = -1  # the nearest known cell before (or at) i
            for i in range(length):
                if (known[o, i] if axis == 0 else known[i, o]):
                    last = i
                reach[i] = i - last if last >= 0 else gap_cells + 1
            nxt = -1  # the nearest known cell after (or at) i
            for i in range(length - 1, -1, -1):
                if (known[o, i] if axis == 0 else known[i, o]):
                    nxt = i
                if reach[i] <= gap_cells and nxt >= 0 and nxt - i <= gap_cells:
                    if axis == 0:
                        between[o, i] = True
                    else:
                        between[i, o] = True
    return between


def between_known(known: np.ndarray, gap_cells: int) -> np.ndarray:
    """:func:`between_known_reference`, compiled (integers only: the same cells)."""
    if not fast_paths.ENABLED or known.ndim != 2 or known.size == 0 or gap_cells >= min(known.shape):  # (the reference's sentinels)
        return between_known_reference(known, gap_cells)
    return _between_known(np.ascontiguousarray(known, dtype=np.bool_), int(gap_cells))


def fill_between(height: np.ndarray, gap_cells: int) -> np.ndarray:
    """Step 1: ``height`` with unknown cells that lie within ``gap_cells`` of known cells on both sides (along
    a row or a column) given the mean of the known cells within ``gap_cells`` (square)."""
    known = ~np.isnan(height)
    between = between_known(known, gap_cells)
    filled = fill_small_gaps(height, gap_cells)
    return np.where(between & ~known, filled, height)


def off_floor_cells(
    height: np.ndarray, gentle: np.ndarray, direction: Direction, config: StairDiscoveryConfig
) -> np.ndarray:
    """Known cells more than ``floor_band`` off the floor on the ``direction`` side that are ``gentle`` (height
    gradient at most ``max_rise``)."""
    sign = 1.0 if direction == "up" else -1.0
    with np.errstate(invalid="ignore"):
        return (sign * height > config.floor_band) & gentle


def step_cells(height: np.ndarray, gentle: np.ndarray, direction: Direction, config: StairDiscoveryConfig) -> np.ndarray:
    """Step 2: :func:`off_floor_cells` without one-cell ridges."""
    return without_ridges(off_floor_cells(height, gentle, direction, config))


def without_ridges(cells: np.ndarray) -> np.ndarray:
    """``cells`` (modified in place) opened by the 8-neighbourhood: one-cell ridges removed."""
    window = bounding_window(cells, 2)  # the opening only where there are cells (the same result, faster)
    cells[window] = morphology.binary_opening(cells[window], EIGHT_NEIGHBOURS)
    return cells


def flight_components(
    height: np.ndarray, gentle: np.ndarray, direction: Direction, config: StairDiscoveryConfig
) -> list[np.ndarray]:
    """Steps 2 and 3: the components of :func:`step_cells` of at least ``min_cells``. Fewer off-floor cells than
    that hold none (the opening only removes cells): the fast path then skips the opening and the labelling (a
    ground floor has next to no cells below it)."""
    cells = off_floor_cells(height, gentle, direction, config)
    if fast_paths.ENABLED and np.count_nonzero(cells) < config.min_cells:
        return []
    return connected_components(without_ridges(cells), config.min_cells)


def connected_components(cells: np.ndarray, min_cells: int) -> list[np.ndarray]:
    """Step 3: 4-connected components of at least ``min_cells`` cells, each as (n, 2) int64 (row, col), in the
    order of their first cell in row-major order (as ``scipy.ndimage.label`` numbers them), each component's
    cells in row-major order. Compiled (:func:`connected_components_reference` labels with scipy)."""
    if not fast_paths.ENABLED or cells.ndim != 2:
        return connected_components_reference(cells, min_cells)
    coords, starts = _components(np.ascontiguousarray(cells, dtype=np.bool_), int(min_cells))
    bounds = starts.tolist()
    return [coords[bounds[k] : bounds[k + 1]] for k in range(len(bounds) - 1)]


@numba.njit(cache=True)
def _components(cells: np.ndarray, min_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """The kept components' cells one after another, and where each starts (one more entry: the end): a flood
    fill from each unlabelled cell in row-major order numbers the components as scipy does."""
    rows, cols = cells.shape
    labels = np.zeros((rows, cols), np.int32)  # 0: not a cell, or not labelled yet
    stack = np.empty(rows * cols, np.int64)
    sizes = [0]  # per label (label 0 unused)
    for r in range(rows):
        for c in range(cols):
            if not cells[r, c] or labels[r, c]:
                continue
            label = len(sizes)
            labels[r, c] = label
            stack[0], top, size = r * cols + c, 1, 0
            while top:
                top -= 1
                sr, sc = divmod(stack[top], cols)
                size += 1
                for nr, nc in ((sr - 1, sc), (sr + 1, sc), (sr, sc - 1), (sr, sc + 1)):
                    if 0 <= nr < rows and 0 <= nc < cols and cells[nr, nc] and not labels[nr, nc]:
                        labels[nr, nc] = label
                        stack[top] = nr * cols + nc
                        top += 1
            sizes.append(size)
    first = np.full(len(sizes), -1, np.int64)  # a kept component's first slot in ``coords``
    starts = [0]
    for label in range(1, len(sizes)):
        if sizes[label] >= min_cells:
            first[label] = starts[-1]
            starts.append(starts[-1] + sizes[label])
    coords = np.empty((starts[-1], 2), np.int64)
    for r in range(rows):  # row-major within each component
        for c in range(cols):
            label = labels[r, c]
            if label and first[label] >= 0:
                coords[first[label], 0] = r
                coords[first[label], 1] = c
                first[label] += 1
    return coords, np.array(starts, np.int64)


def connected_components_reference(cells: np.ndarray, min_cells: int) -> list[np.ndarray]:
    """:func:`connected_components` with scipy's labelling."""
    labels, count = ndimage.label(cells, structure=FOUR_NEIGHBOURS)
    if count == 0:
        return []
    sizes = np.bincount(labels.ravel())
    rows, cols = np.nonzero(labels)
    owners = labels[rows, cols]
    order = np.argsort(owners, kind="stable")
    groups = np.split(np.stack([rows, cols], axis=1)[order], np.cumsum(sizes[1:])[:-1])
    return [group for group in groups if len(group) >= min_cells]


NEAR_FLOOR_STEPS = 2
"""[cells] a flight's first treads lie within this many 4-connected steps of a floor cell."""


def near_floor(floor: np.ndarray, cells: np.ndarray) -> bool:
    """Some of ``cells`` ((n, 2) (row, col)) lies within ``NEAR_FLOOR_STEPS`` 4-connected steps of a ``floor``
    cell. Compiled: the diamond around each cell looked at (:func:`near_floor_reference` dilates the whole map, as
    scipy does, and looks the cells up: the same answer)."""
    if not fast_paths.ENABLED or floor.ndim != 2:
        return near_floor_reference(floor, cells)
    return bool(_near_floor(np.ascontiguousarray(floor, dtype=np.bool_), np.asarray(cells, dtype=np.int64)))


@numba.njit(cache=True)
def _near_floor(floor: np.ndarray, cells: np.ndarray) -> bool:
    rows, cols = floor.shape
    for k in range(cells.shape[0]):
        r, c = cells[k, 0], cells[k, 1]
        for dr in range(-NEAR_FLOOR_STEPS, NEAR_FLOOR_STEPS + 1):
            reach = NEAR_FLOOR_STEPS - abs(dr)
            for dc in range(-reach, reach + 1):
                if 0 <= r + dr < rows and 0 <= c + dc < cols and floor[r + dr, c + dc]:
                    return True
    return False


def near_floor_reference(floor: np.ndarray, cells: np.ndarray) -> bool:
    """:func:`near_floor` by dilating ``floor`` ``NEAR_FLOOR_STEPS`` times by the 4-neighbourhood."""
    near = morphology.binary_dilation(floor, FOUR_NEIGHBOURS, iterations=NEAR_FLOOR_STEPS)
    return bool(near[cells[:, 0], cells[:, 1]].any())


@dataclass(frozen=True)
class FlightFit:
    """A component that is a flight: its treads, the far floor's cells when seen, the unit direction (row, col)
    away from this floor, and its heights counted away from the floor (``+h`` up, ``-h`` down) [m]."""

    treads: np.ndarray
    far_floor: np.ndarray
    away: np.ndarray
    rise: np.ndarray


def fit_flight(
    cells: np.ndarray, height: np.ndarray, floor: np.ndarray, direction: Direction, resolution: float,
    floor_separation: float, config: StairDiscoveryConfig,
) -> FlightFit | None:
    """Step 4: the component as a flight (see the module docstring), or None when it is not one.

    ``floor`` marks the floor cells; the first treads lie within ``NEAR_FLOOR_STEPS`` of one. The component's
    highest level is the far floor when it lies ``floor_separation`` away: a plateau, left out of the fit.
    """
    rise = (1.0 if direction == "up" else -1.0) * height[cells[:, 0], cells[:, 1]].astype(np.float64)
    band = config.max_rise / 2
    far_floor = (rise >= rise.max() - band) & (rise >= floor_separation)
    treads = ~far_floor
    first = treads & (rise <= config.max_rise)
    if not first.any() or rise[treads].max() < config.min_rise:
        return None
    if not near_floor(floor, cells[first]):
        return None
    design = np.column_stack([cells[treads] * resolution, np.ones(int(treads.sum()))])
    coefficients = portable.snap(np.linalg.lstsq(design, rise[treads], rcond=None)[0])  # LAPACK: CPU-dependent
    variance = float(np.var(rise[treads]))
    residual = float(np.var(rise[treads] - portable.dot(design, coefficients)))
    steadiness = 1.0 - residual / variance if variance > 0 else 0.0
    slope = float(portable.hypot(coefficients[0], coefficients[1]))
    if steadiness < config.min_steadiness or not config.min_slope <= slope <= config.max_slope:
        return None
    return FlightFit(cells[treads], cells[far_floor], coefficients[:2] / slope, rise[treads])


def flight_ends(
    fit: FlightFit, far_floor_rise: float | None, direction: Direction, grid: GridSpec, base: float,
    config: StairDiscoveryConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Step 5: the bottom and top world points (x, y, z) [m] of a flight on the floor at ``base`` [m].

    The near end is the first treads' centre moved ``landing`` back onto this floor; the far end the last treads'
    centre, moved ``landing`` on onto the far floor when that is seen (``far_floor_rise`` [m] away).
    """
    band = config.max_rise / 2
    sign = 1.0 if direction == "up" else -1.0

    def end(chosen: np.ndarray, outward: float, rise: float) -> np.ndarray:
        row, col = fit.treads[chosen].mean(axis=0) + outward * fit.away / grid.resolution
        x, z = grid.cell_to_world(row, col)
        return np.array([float(x), base + sign * rise, float(z)])

    near = end(fit.rise <= fit.rise.min() + band, -config.landing, 0.0)
    last = fit.rise >= fit.rise.max() - band
    if far_floor_rise is None:
        far = end(last, 0.0, float(fit.rise[last].mean()))
    else:
        far = end(last, config.landing, far_floor_rise)
    return (near, far) if direction == "up" else (far, near)


def discover_flights(
    height: np.ndarray, grid: GridSpec, base: float, window: tuple[slice, slice], floor_separation: float,
    config: StairDiscoveryConfig,
) -> list[Flight]:
    """The flights of a floor's height map (heights above ``base`` [m]) inside ``window`` (see the module docstring).

    Args:
        height: (rows, cols) height above the floor [m], NaN unknown.
        grid: the map's grid.
        base: the floor's base height [m].
        window: the (row, col) slices searched.
        floor_separation: a level this far from the floor is the next floor [m].
        config: the discovery parameters.
    """
    local = height[window]
    if config.gap_cells > 0:
        local = fill_between(local, config.gap_cells)
    with np.errstate(invalid="ignore"):
        floor = np.abs(local) <= config.floor_band
        gentle = gradient_map(local) <= config.max_rise
    offset = np.array([window[0].start, window[1].start])
    flights = []
    for direction in ("up", "down"):
        for cells in flight_components(local, gentle, direction, config):
            fit = fit_flight(cells, local, floor, direction, grid.resolution, floor_separation, config)
            if fit is None:
                continue
            sign = 1.0 if direction == "up" else -1.0
            far_rise = sign * float(np.mean(local[fit.far_floor[:, 0], fit.far_floor[:, 1]])) if len(fit.far_floor) else None
            fit = FlightFit(fit.treads + offset, fit.far_floor + offset, fit.away, fit.rise)
            bottom, top = flight_ends(fit, far_rise, direction, grid, base, config)
            x, z = grid.cell_to_world(fit.treads[:, 0], fit.treads[:, 1])
            box = (float(x.min()), float(z.min()), float(x.max()), float(z.max()))
            flights.append(Flight(direction, bottom, top, box, len(fit.treads), far_rise is not None))
    return flights


# -- unexplored stairwells ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stairwell:
    """An unexplored stairwell: its cells (n, 2) (row, col), their world centre (x, z) and bounds (x0, z0, x1,
    z1) [m], and its area [m^2]."""

    cells: np.ndarray
    center: tuple[float, float]
    box: tuple[float, float, float, float]
    area: float

    def ends(self) -> np.ndarray:
        """(2, 2) the (row, col) of its two ends along its long axis: a flight is entered at one of them."""
        mean = self.cells.mean(axis=0)
        centred = self.cells - mean
        if len(centred) < 2:
            return np.stack([mean, mean])
        axis = principal_axis(centred.astype(np.float64))
        along = portable.dot(centred, axis)
        return np.stack([mean + along.min() * axis, mean + along.max() * axis])


def principal_axis(centred: np.ndarray) -> np.ndarray:
    """The unit direction of largest spread of centred (n, 2) points, its first component >= 0.

    The closed form for a 2x2 covariance, from the basic operations and :mod:`sgnav.portable`'s arctan2 (an SVD
    is a LAPACK call, CPU-dependent in its last bits and free to flip the axis's sign).
    """
    a, b = centred[:, 0], centred[:, 1]
    angle = 0.5 * portable.arctan2(2.0 * portable.dot(a, b), portable.dot(a, a) - portable.dot(b, b))
    return np.array([float(portable.cos(angle)), float(portable.sin(angle))])


def blind_radius(camera_height: float, pitch: float, vertical_half_fov: float) -> float:
    """[m] the floor within this of the camera is below its lowest ray (``pitch`` and the half field of view [rad];
    0 when the camera sees straight down)."""
    depression = vertical_half_fov - pitch
    return camera_height / float(portable.tan(depression)) if depression < np.pi / 2 else 0.0


WELL_SEEN_SHARE = 0.5
"""A stairwell lies outside the blind zones for at least this share of its cells."""


def unseen_cells(height: np.ndarray) -> np.ndarray:
    """Step 1: cells without a height (explored across, or not explored)."""
    return np.isnan(height)


def find_stairwells(
    explored: np.ndarray, height: np.ndarray, blind: np.ndarray, grid: GridSpec, config: StairDiscoveryConfig
) -> list[Stairwell]:
    """The unexplored stairwells of a floor (see the module docstring); ``blind`` marks the cells that lay in the
    blind zone of a frame."""
    window = bounding_window(explored, 1)
    unseen = unseen_cells(height[window])
    offset = np.array([window[0].start, window[1].start])
    blind_window = blind[window]
    wells, rejected = well_components(unseen, blind_window, offset, grid, config)
    if config.across_openings and rejected:  # step 4: an opening looked across, merged with a room's unknown
        merged = np.zeros(unseen.shape, bool)
        for cells in rejected:
            merged[cells[:, 0], cells[:, 1]] = True
        wells += well_components(unseen & explored[window] & merged, blind_window, offset, grid, config)[0]
    return wells


def well_components(
    unseen: np.ndarray, blind: np.ndarray, offset: np.ndarray, grid: GridSpec, config: StairDiscoveryConfig
) -> tuple[list[Stairwell], list[np.ndarray]]:
    """Steps 2 and 3 in a window of the map (``offset``: its first cell): the stairwells among ``unseen``, and
    the cells (window coordinates) of each component rejected as too large or as reaching the window's edge."""
    radius = config.well_min_width / 2 / grid.resolution
    opened = morphology.binary_opening(unseen, disk(radius))
    min_cells = config.well_min_area / grid.resolution**2
    max_cells = config.well_max_area / grid.resolution**2
    last = np.array(opened.shape) - 1
    wells, rejected = [], []
    for cells in connected_components(opened, int(np.ceil(min_cells))):
        if len(cells) > max_cells or (cells == 0).any() or (cells == last).any():
            rejected.append(cells)
            continue
        if blind[cells[:, 0], cells[:, 1]].mean() > 1.0 - WELL_SEEN_SHARE:
            continue
        world_cells = cells + offset
        x, z = grid.cell_to_world(world_cells[:, 0], world_cells[:, 1])
        wells.append(Stairwell(world_cells, (float(x.mean()), float(z.mean())),
                               (float(x.min()), float(z.min()), float(x.max()), float(z.max())),
                               len(cells) * grid.resolution**2))
    return wells, rejected
