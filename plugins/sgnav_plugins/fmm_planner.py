"""Planner ``fmm``: Fast Marching distance fields (scikit-fmm) and the next discrete action.

One field per step serves both the frontier distances and the action: it is computed *from the agent*
(geodesic distance to every cell), cropped to the bounding box of the traversable cells, and reused while
the agent's cell and the map key stay the same. The action follows the path found by steepest descent
from the goal down to the agent: turn toward the farthest point of it in a clear straight line (within
``lookahead``; at a pinch, where none a forward move away is clear, the path point a move away), else move
forward. A blocked move
starts a recovery: turn ``recovery_turns`` times away from the path side and step forward once (when the
step stays on the traversable map), then follow the path again; successive blocked moves alternate the side. (The agent also marks the bumped
cells in its map, so the next field avoids them.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from sgnav import ComponentSpec, fast_paths, hookimpl, portable
from sgnav.grid import GridSpec
from sgnav.mapping import bounding_window, segment_clear
from sgnav.types import Action, Pose, TaskSpec


@dataclass
class FmmPlannerConfig:
    """Parameters of the ``fmm`` planner (the turn angle and the forward step come from the env's task).

    Attributes:
        lookahead: farthest distance of the path point the agent heads for (the farthest one in a clear
            straight line) [m].
        forward_tolerance: the agent moves forward while the look-ahead point is within this many turn
            steps of its heading, else turns toward it [turns, in [0.5, 1)]; a little over half a turn avoids
            turn-forward zig-zags along paths between two headings (0.6: 18 deg for habitat's 30 deg turns).
        recovery_turns: turns made after a blocked move before one forward step [actions].
    """

    lookahead: float = 1.5
    forward_tolerance: float = 0.6
    recovery_turns: int = 2

    def __post_init__(self) -> None:
        if self.lookahead <= 0:
            raise ValueError(f"planner.lookahead={self.lookahead} must be > 0 [m]")
        if not 0.5 <= self.forward_tolerance < 1.0:
            raise ValueError(
                f"planner.forward_tolerance={self.forward_tolerance} must be in [0.5, 1) [turn steps]: at least "
                "half a turn (else the agent turns back and forth), less than a whole one"
            )
        if self.recovery_turns < 0:
            raise ValueError(f"planner.recovery_turns={self.recovery_turns} must be >= 0")


def fmm_distance(traversable: np.ndarray, source: tuple[int, int], resolution: float) -> np.ndarray:
    """Geodesic distance [m] from ``source`` over ``traversable`` cells, inf elsewhere: scikit-fmm's second
    order fast marching, compiled for one source (:func:`_source_field_kernel`): the same bits as scikit-fmm
    (:func:`fmm_distance_reference`, which stays beside it; ``tests/test_fast_paths.py``).

    The field is computed only inside the bounding box of the traversable cells; ``source`` is treated as
    traversable.
    """
    if not fast_paths.ENABLED:
        return fmm_distance_reference(traversable, source, resolution)
    field = np.full(traversable.shape, np.inf, np.float32)
    rows, cols = bounding_window(traversable, 1)
    sr, sc = source[0] - rows.start, source[1] - cols.start
    if not (0 <= sr < rows.stop - rows.start and 0 <= sc < cols.stop - cols.start):
        return field
    if _source_field_kernel(traversable, rows.start, rows.stop, cols.start, cols.stop, sr, sc, float(resolution),
                            field):
        field[source] = 0.0  # the source has no traversable neighbour: nothing else is reachable
    return field


def fmm_distance_reference(traversable: np.ndarray, source: tuple[int, int], resolution: float) -> np.ndarray:
    """:func:`fmm_distance` by scikit-fmm itself (``skfmm.distance``, its default order 2)."""
    import skfmm

    field = np.full(traversable.shape, np.inf, np.float32)
    rows, cols = bounding_window(traversable, 1)
    local = traversable[rows, cols].copy()
    sr, sc = source[0] - rows.start, source[1] - cols.start
    if not (0 <= sr < local.shape[0] and 0 <= sc < local.shape[1]):
        return field
    local[sr, sc] = True
    phi = np.ones(local.shape)
    phi[sr, sc] = -1.0
    try:
        distance = skfmm.distance(np.ma.MaskedArray(phi, ~local), dx=resolution)
    except ValueError:  # the source has no traversable neighbour: nothing else is reachable
        field[source] = 0.0
        return field
    field[rows, cols] = _source_field(np.ma.filled(distance, np.inf), sr, sc, resolution)
    return field


def _source_field(distance: np.ndarray, sr: int, sc: int, resolution: float) -> np.ndarray:
    """float32 distance [m] from the source cell's centre, inf where ``distance`` is inf (not reached)."""
    local_field = distance.astype(np.float32)
    # skfmm measures to the zero contour half a cell from the source's centre; shift so the source is 0
    local_field = np.where(np.isfinite(local_field), np.abs(local_field) + 0.5 * resolution, np.inf)
    local_field[sr, sc] = 0.0
    return local_field


# The fast marching method as scikit-fmm (``skfmm.distance``, 2D, order 2) runs it for fmm_distance's level set
# (phi = 1, but -1 at the source), step for step, so that every floating point operation and every tie between
# equal distances goes the same way: the frozen cells at the zero contour, the narrow band pushed in address
# order, scikit-fmm's binary heap (its sift order, its ``set``), the cells of equal distance frozen together, the
# second order update with its quirks (the far value kept from the other side; no root: the first order's
# update; none either: its quadratic's minimum), an update of exactly 0 ignored (scikit-fmm 2021.10.29 and later).
# What the level set makes constant is folded in, not computed: the quadratic's root is always the one on phi's
# positive side (only cells with phi = 1 are ever updated), the zero contour is the source and its unmasked
# neighbours, and the first narrow band lies within two cells of the source; the field is written from the list
# of frozen cells.
_FAR, _NARROW, _FROZEN, _MASK = 0, 1, 2, 3
_MAX_DOUBLE = np.finfo(np.float64).max
_AA = 9.0 / 4.0
_ONE_THIRD = 1.0 / 3.0


# scikit-fmm's binary min-heap (its ``heap.cpp``: the same sift steps, so the same order among equal values);
# an entry is a cell: ``heap[pos]`` the cell at a position, ``keys[pos]`` its value, ``back[cell]`` its position.
@numba.njit(cache=True, inline="always")
def _sift_down(heap, keys, back, start, pos):
    """Move the entry at ``pos`` toward the root while it is smaller than its parent (``_siftDown``)."""
    item = heap[pos]
    key = keys[pos]
    while pos > start:
        parent_pos = (pos - 1) >> 1
        if key < keys[parent_pos]:
            parent = heap[parent_pos]
            heap[pos] = parent
            keys[pos] = keys[parent_pos]
            back[parent] = pos
            pos = parent_pos
            continue
        break
    heap[pos] = item
    keys[pos] = key
    back[item] = pos


@numba.njit(cache=True, inline="always")
def _sift_up(heap, keys, back, pos, length):
    """Move the entry at ``pos`` down to a leaf along the smaller children, then back up (``_siftUp``)."""
    start = pos
    item = heap[pos]
    key = keys[pos]
    child = 2 * pos + 1
    while child < length:
        # the right child when it exists and the left one is not smaller; without a branch (``keys`` has
        # one spare slot, so ``keys[child + 1]`` is always readable)
        child += (child + 1 < length) & (not (keys[child] < keys[child + 1]))
        moved = heap[child]
        heap[pos] = moved
        keys[pos] = keys[child]
        back[moved] = pos
        pos = child
        child = 2 * pos + 1
    heap[pos] = item
    keys[pos] = key
    _sift_down(heap, keys, back, start, pos)


@numba.njit(cache=True, inline="always")
def _heap_set(heap, keys, back, cell, new_key, length):
    """Change a cell's value (``set``)."""
    pos = back[cell]
    old_key = keys[pos]
    keys[pos] = new_key
    if new_key > old_key:
        _sift_up(heap, keys, back, pos, length)
    if keys[pos] != new_key:
        return
    _sift_down(heap, keys, back, 0, pos)


@numba.njit(cache=True, inline="always")
def _heap_push(heap, keys, back, cell, key, length):
    """Add a cell at the end and sift it toward the root (``push``)."""
    heap[length] = cell
    keys[length] = key
    back[cell] = length
    _sift_down(heap, keys, back, 0, length)


@numba.njit(cache=True, inline="always")
def _heap_pop(heap, keys, back, length) -> int:
    """Remove the root (``pop``): the last entry goes to the root and sifts down; the root's cell."""
    cell = heap[0]
    heap[0] = heap[length - 1]
    keys[0] = keys[length - 1]
    back[heap[0]] = 0
    _sift_up(heap, keys, back, 0, length - 1)
    return cell


@numba.njit(cache=True, inline="always")
def _positive_root(a: float, b: float, c: float) -> tuple[bool, float]:
    """scikit-fmm's ``solveQuadratic`` on phi's positive side; False for a negative discriminant."""
    c -= 1
    det = b * b - 4 * a * c
    if det >= 0:
        return True, (-b + np.sqrt(det)) / 2.0 / a
    return False, 0.0


@numba.njit(cache=True, inline="always")
def _update_order_one(i, flag, distance, width, idx2):
    """scikit-fmm's ``updatePointOrderOne`` (no root: the minimum of the quadratic, ``-b / 2a``); ``width``: the
    row stride, ``idx2``: 1 / dx^2 [1/m^2]."""
    a = 0.0
    b = 0.0
    c = 0.0
    for stride in (width, 1):
        value = _MAX_DOUBLE
        for n in (i - stride, i + stride):
            if flag[n] == _FROZEN and abs(distance[n]) < abs(value):
                value = distance[n]
        if value < _MAX_DOUBLE:
            a += idx2
            b -= idx2 * 2 * value
            c += idx2 * (value * value)
    solved, root = _positive_root(a, b, c)
    if solved:
        return root
    return -b / (2.0 * a)


@numba.njit(cache=True, inline="always")
def _update_order_two(i, flag, distance, width, idx2):
    """scikit-fmm's ``updatePointOrderTwo`` (no root: the first order update)."""
    a = 0.0
    b = 0.0
    c = 0.0
    for stride in (width, 1):
        value1 = _MAX_DOUBLE
        value2 = _MAX_DOUBLE
        for j in (-1, 1):
            n = i + j * stride
            if flag[n] == _FROZEN and abs(distance[n]) < abs(value1):
                value1 = distance[n]
                n2 = n + j * stride
                if flag[n2] == _FROZEN and (
                    (distance[n2] <= value1 and value1 >= 0) or (distance[n2] >= value1 and value1 <= 0)
                ):
                    value2 = distance[n2]
        if value2 < _MAX_DOUBLE:
            tp = _ONE_THIRD * (4 * value1 - value2)
            a += idx2 * _AA
            b -= idx2 * 2 * _AA * tp
            c += idx2 * _AA * (tp * tp)
        elif value1 < _MAX_DOUBLE:
            a += idx2
            b -= idx2 * 2 * value1
            c += idx2 * (value1 * value1)
    solved, root = _positive_root(a, b, c)
    if solved:
        return root
    return _update_order_one(i, flag, distance, width, idx2)


@numba.njit(cache=True)
def _source_field_kernel(
    traversable: np.ndarray, r0: int, r1: int, c0: int, c1: int, sr: int, sc: int, resolution: float,
    field: np.ndarray,
) -> int:
    """:func:`fmm_distance`'s field written into ``field`` (float32, inf outside) for the window
    ``[r0, r1) x [c0, c1)`` of ``traversable`` and the source at window cell (sr, sc): scikit-fmm's march from
    phi = 1 with -1 at the source, then :func:`_source_field`'s steps in its types (the float64 distance
    rounded to float32, its absolute value plus half a cell rounded to float32, the source 0). Returns
    scikit-fmm's error (2: the source has no traversable neighbour; ``field`` untouched).

    The window is padded by two masked cells on every side: a masked neighbour and one off the grid are alike
    to every step of the method, and the padded cells keep the real ones in the same (row-major) order."""
    rows, cols = r1 - r0, c1 - c0
    width = cols + 4
    size = (rows + 4) * width
    flag = np.full(size, _MASK, np.int8)
    for r in range(rows):
        base = (r + 2) * width + 2
        for c in range(cols):
            if traversable[r0 + r, c0 + c]:
                flag[base + c] = _FAR
    source = (sr + 2) * width + sc + 2
    flag[source] = _FAR
    distance = np.empty(size, np.float64)  # read only where frozen, written first
    idx2 = 1 / resolution / resolution
    # initalizeFrozen: the cells at the zero contour, the source (phi -1) and its unmasked neighbours (phi 1),
    # in address order; their distances from phi's linear interpolation, as scikit-fmm computes them
    contour = np.empty(5, np.int64)
    contour_distance = np.empty(5, np.float64)
    n_contour = 0
    for i in (source - width, source - 1, source, source + 1, source + width):
        if flag[i] != _FAR:
            continue
        phi_i = -1.0 if i == source else 1.0
        borders = False
        dsum = 0.0
        for stride in (width, 1):
            ld = 0.0
            for n in (i - stride, i + stride):
                phi_n = -1.0 if n == source else 1.0
                if flag[n] != _MASK and phi_i * phi_n < 0:
                    borders = True
                    d = resolution * phi_i / (phi_i - phi_n)
                    if ld == 0 or ld > d:
                        ld = d
            if ld > 0:
                dsum += 1 / ld / ld
        if borders:
            contour[n_contour] = i
            contour_distance[n_contour] = -np.sqrt(1 / dsum) if phi_i < 0 else np.sqrt(1 / dsum)
            n_contour += 1
    if n_contour == 0:
        return 2
    frozen_cells = np.empty(size, np.int32)  # every frozen cell, in the order frozen
    for k in range(n_contour):
        flag[contour[k]] = _FROZEN
        distance[contour[k]] = contour_distance[k]
        frozen_cells[k] = contour[k]
    n_frozen = n_contour
    heap = np.empty(size, np.int32)
    keys = np.empty(size + 1, np.float64)
    keys[size] = 0.0  # the spare slot _sift_up may read
    back = np.empty(size, np.int32)
    length = 0
    # initalizeNarrow: the far cells beside a frozen one, all within two cells of the source, in address order
    for dr in range(-2, 3):
        for dc in range(-2, 3):
            i = source + dr * width + dc
            if flag[i] != _FAR:
                continue
            for n in (i - width, i + width, i - 1, i + 1):
                if flag[n] == _FROZEN and flag[i] == _FAR:
                    flag[i] = _NARROW
                    d = _update_order_two(i, flag, distance, width, idx2)
                    distance[i] = d
                    _heap_push(heap, keys, back, i, abs(d), length)
                    length += 1
    # solve
    while length > 0:
        group = n_frozen
        current = keys[0]
        while n_frozen == group or (length > 0 and current == keys[0]):
            addr = _heap_pop(heap, keys, back, length)
            length -= 1
            flag[addr] = _FROZEN
            frozen_cells[n_frozen] = addr
            n_frozen += 1
        for k in range(group, n_frozen):
            addr = frozen_cells[k]
            for stride in (width, 1):
                for j in (-1, 1):
                    n = addr + j * stride
                    if flag[n] == _NARROW:
                        d = _update_order_two(n, flag, distance, width, idx2)
                        if d != 0.0:
                            _heap_set(heap, keys, back, n, abs(d), length)
                            distance[n] = d
                    elif flag[n] == _FAR:
                        d = _update_order_two(n, flag, distance, width, idx2)
                        if d != 0.0:
                            distance[n] = d
                            flag[n] = _NARROW
                            _heap_push(heap, keys, back, n, abs(d), length)
                            length += 1
                    # the far cell of the second order stencil, over a frozen one
                    if flag[n] == _FROZEN:
                        n2 = n + j * stride
                        if flag[n2] == _NARROW:
                            d = _update_order_two(n2, flag, distance, width, idx2)
                            if d != 0.0:
                                _heap_set(heap, keys, back, n2, abs(d), length)
                                distance[n2] = d
    half = np.float32(0.5 * resolution)
    for k in range(n_frozen):
        i = frozen_cells[k]
        value = np.float32(distance[i])
        if np.isfinite(value):
            r = i // width - 2
            field[r0 + r, c0 + i - (r + 2) * width - 2] = np.float32(abs(value) + half)
    field[r0 + sr, c0 + sc] = 0.0
    return 0


@numba.njit(cache=True)
def descend(field: np.ndarray, start_row: int, start_col: int, max_steps: int) -> np.ndarray:
    """Steepest 8-neighbour descent on ``field`` from a start cell to the field's minimum; (n, 2) cells."""
    rows, cols = field.shape
    path = np.empty((max_steps + 1, 2), np.int64)
    r, c = start_row, start_col
    path[0, 0], path[0, 1] = r, c
    n = 1
    for _ in range(max_steps):
        best, br, bc = field[r, c], -1, -1
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr == 0 and dc == 0) or rr < 0 or rr >= rows or cc < 0 or cc >= cols:
                    continue
                if field[rr, cc] < best:
                    best, br, bc = field[rr, cc], rr, cc
        if br < 0:
            break
        r, c = br, bc
        path[n, 0], path[n, 1] = r, c
        n += 1
    return path[:n]


@numba.njit(cache=True)
def lookahead_index(path_from_agent: np.ndarray, traversable: np.ndarray, max_cells: float, min_cells: float) -> int:
    """Index of the farthest path point within ``max_cells`` of the agent seen along a clear straight line.

    String pulling: an 8-connected descent path bends at 45 degree multiples; heading for the farthest
    visible point of it follows the true shortest path's direction instead. When no point ``min_cells`` (one
    forward move) away is seen (a pinch: the path squeezes round an obstacle's corner), the first path point
    that far: a move toward a nearer point overshoots it, and from there the path leads back (the agent went
    to and fro between two cells for a whole stuck window).
    """
    r0, c0 = path_from_agent[0, 0], path_from_agent[0, 1]
    best = min(1, path_from_agent.shape[0] - 1)
    first_far = -1
    for i in range(1, path_from_agent.shape[0]):
        r, c = path_from_agent[i, 0], path_from_agent[i, 1]
        squared = (r - r0) ** 2 + (c - c0) ** 2
        if squared > max_cells * max_cells:
            break
        if first_far < 0 and squared >= min_cells * min_cells:
            first_far = i
        if segment_clear(traversable, r0, c0, r, c):
            best = i
    r, c = path_from_agent[best, 0], path_from_agent[best, 1]
    if first_far > 0 and (r - r0) ** 2 + (c - c0) ** 2 < min_cells * min_cells:
        return first_far
    return best


def heading_error(pose: Pose, grid: GridSpec, cell: tuple[int, int]) -> float:
    """Signed angle [rad] from the agent's heading to ``cell``; positive means the cell is to the left."""
    x, z = grid.cell_to_world(*cell)
    dx, dz = float(x) - pose.position[0], float(z) - pose.position[2]
    bearing = portable.arctan2(-dx, -dz)  # yaw that would look at the cell (yaw 0 looks along -z, left is +)
    return float((bearing - pose.yaw + np.pi) % (2 * np.pi) - np.pi)


class FmmPlanner:
    """The ``fmm`` planner (see the module docstring).

    Args:
        config: its parameters.
        task: the env's task settings (turn angle, forward step).
    """

    def __init__(self, config: FmmPlannerConfig, task: TaskSpec):
        self.config = config
        self.forward_step = task.forward_step
        self.tolerance = np.deg2rad(config.forward_tolerance * task.turn_angle)
        self.reset()

    def reset(self) -> None:
        self._cache_key: Any = None
        self._field: np.ndarray | None = None
        self._recovery: list[Action] = []
        self._recovery_side = Action.TURN_RIGHT

    def distance_field(
        self, traversable: np.ndarray, source: tuple[int, int], resolution: float, map_key: Any = None
    ) -> np.ndarray:
        key = (map_key, source, resolution) if map_key is not None else None
        if key is None or key != self._cache_key or self._field is None:
            self._field = fmm_distance(traversable, source, resolution)
            self._cache_key = key
        return self._field

    def path(
        self,
        traversable: np.ndarray,
        source: tuple[int, int],
        goal: tuple[int, int],
        resolution: float,
        map_key: Any = None,
    ) -> np.ndarray:
        """Steepest descent from ``goal`` down the distance field from ``source``, reversed: (n, 2) cells from
        ``source`` to ``goal``; (0, 2) when ``goal`` is unreachable."""
        field = self.distance_field(traversable, source, resolution, map_key)
        goal = (int(goal[0]), int(goal[1]))
        if not np.isfinite(field[goal]):
            return np.zeros((0, 2), np.int64)
        return descend(field, goal[0], goal[1], 4 * sum(field.shape))[::-1]

    def act(
        self,
        traversable: np.ndarray,
        grid: GridSpec,
        pose: Pose,
        goal: tuple[int, int],
        collided: bool = False,
        map_key: Any = None,
    ) -> Action | None:
        row, col = grid.world_to_cell(pose.position[0], pose.position[2])
        agent_cell = (int(row), int(col))
        path = self.path(traversable, agent_cell, goal, grid.resolution, map_key)
        if len(path) == 0:
            return None
        visible = lookahead_index(path, traversable, self.config.lookahead / grid.resolution,
                                  self.forward_step / grid.resolution)
        target = (int(path[visible, 0]), int(path[visible, 1]))
        error = heading_error(pose, grid, target) if target != agent_cell else 0.0
        if collided:
            self.start_recovery(error)
        if self._recovery:
            action = self._recovery.pop(0)
            if action != Action.MOVE_FORWARD or self.clear_ahead(traversable, grid, pose):
                return action
        if error > self.tolerance:
            return Action.TURN_LEFT
        if error < -self.tolerance:
            return Action.TURN_RIGHT
        return Action.MOVE_FORWARD

    def clear_ahead(self, traversable: np.ndarray, grid: GridSpec, pose: Pose) -> bool:
        """The straight forward move along the heading stays on traversable cells."""
        distance = self.forward_step
        row, col = grid.world_to_cell(pose.position[0], pose.position[2])
        ahead = grid.world_to_cell(
            pose.position[0] - distance * portable.sin(pose.yaw), pose.position[2] - distance * portable.cos(pose.yaw)
        )
        if not grid.contains(*ahead):
            return False
        return segment_clear(traversable, int(row), int(col), int(ahead[0]), int(ahead[1]))

    def start_recovery(self, error: float) -> None:
        """Turn away from the side the path lies on (alternating when already recovering), then step."""
        if self._recovery:
            side = Action.TURN_LEFT if self._recovery_side == Action.TURN_RIGHT else Action.TURN_RIGHT
        else:
            side = Action.TURN_RIGHT if error >= 0 else Action.TURN_LEFT
        self._recovery_side = side
        self._recovery = [side] * self.config.recovery_turns + [Action.MOVE_FORWARD]


def build(config: FmmPlannerConfig, ctx) -> FmmPlanner:
    return FmmPlanner(config, ctx.task_spec())


@hookimpl
def sgnav_register_components():
    return [
        ComponentSpec(
            kind="planner",
            name="fmm",
            factory=build,
            schema=FmmPlannerConfig,
            description="Fast Marching (scikit-fmm) distance fields and look-ahead actions on 2D/2.5D maps",
        )
    ]
