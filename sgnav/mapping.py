"""Depth mapping: depth image -> point cloud -> world frame -> per-floor top-down maps (2.5D).

Every floor the agent visits has its own :class:`FloorMap` on a common :class:`sgnav.grid.GridSpec` (5 cm
cells by default). One step of :func:`update_floor_map`:

1. ``depth_to_camera_points``: back-project valid depth pixels with the pinhole intrinsics (camera frame:
   x right, y up, -z forward, habitat's convention).
2. ``camera_to_world``: tilt by the pitch, turn by the yaw, shift by the camera position.
3. ``scatter_points``: bin the points into cells: *occupancy* from a height band above the floor (and from
   drops below it, such as a stairwell, at the cell where the drop's ray passed the floor's level), the
   *height* map (highest point per cell below a cap over the agent's head, so ceilings stay out), and the
   count of points at the agent's own feet height (the stair climber's floor test).
4. ``mark_view_fan``: cells between the camera and the farthest point seen in each image column are
   *explored*, so the floor close to the agent, below the camera's view, does not stay unknown.
5. ``mark_footprint``: the agent stands on its own cells: explored, and their height is the feet height.

Maps of a floor persist when the agent leaves it (:class:`FloorMaps` keeps them all, keyed by floor index).
Heights are stored relative to the floor's base height (the feet height the floor was entered at) [m].
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal

import numba
import numpy as np
from PIL import Image, ImageDraw

from sgnav import fast_paths, portable
from sgnav.grid import GridSpec
from sgnav.types import CameraIntrinsics, Observation, Pose


@dataclass
class MappingConfig:
    """Geometry of the maps.

    Attributes:
        resolution: cell size [m].
        map_size: side of the square map around the episode's start [m].
        obstacle_min_height: lowest obstacle point above the floor [m] (habitat climbs 0.2 m steps).
        obstacle_max_height: highest obstacle point above the floor [m]; anything above can be walked under.
        drop_height: a point this far below the floor is a drop (stairwell, balcony edge) and blocks [m].
        drop_at: the cell a drop blocks. ``point`` (default): the point's own cell. ``crossing``: the cell where
            its ray from the camera passed the floor's level, the hole it was seen through (one of ``holes``).
            Seen across a stair opening from the top of its flight, the floor below's wall lies under this
            floor's slab beyond the opening: ``point`` blocks the floor above it for good (occupancy is never
            cleared), a doorway on the far side of an upper stair hall among it, and leaves the opening's
            unseen cells free.
        height_cap_above_feet: points higher than this over the agent's feet (ceilings) are ignored [m].
        clearance_margin: extra distance kept from obstacles on top of the agent's radius (the task's
            ``agent_radius``): obstacle cells are marked at the cell, not at the surface, so without it paths
            graze walls [m].
        pixel_stride: use every n-th depth pixel in both directions for mapping [pixels].
        floor_band: points within this height of the feet count as floor points (stair arrival test) [m].
    """

    resolution: float = 0.05
    map_size: float = 40.0
    obstacle_min_height: float = 0.2
    obstacle_max_height: float = 1.5
    drop_height: float = 0.3
    drop_at: Literal["point", "crossing"] = "point"
    height_cap_above_feet: float = 1.6
    clearance_margin: float = 0.07
    pixel_stride: int = 1
    floor_band: float = 0.1

    def __post_init__(self) -> None:
        if self.resolution <= 0:
            raise ValueError(f"mapping.resolution={self.resolution} must be > 0 [m]")
        if self.map_size < 20 * self.resolution:
            raise ValueError(f"mapping.map_size={self.map_size} must be at least 20 cells of {self.resolution} m")
        if self.obstacle_max_height <= self.obstacle_min_height:
            raise ValueError(
                f"mapping.obstacle_max_height={self.obstacle_max_height} must exceed "
                f"obstacle_min_height={self.obstacle_min_height}"
            )
        if self.drop_at not in DROP_CELLS:
            raise ValueError(f"mapping.drop_at={self.drop_at!r} is not allowed; choose one of {', '.join(DROP_CELLS)}")
        if self.pixel_stride < 1:
            raise ValueError(f"mapping.pixel_stride={self.pixel_stride} must be >= 1")
        if self.clearance_margin < 0:
            raise ValueError(f"mapping.clearance_margin={self.clearance_margin} must be >= 0 [m]")

    def clearance(self, agent_radius: float) -> float:
        """Distance kept from obstacles by an agent of ``agent_radius`` [m]."""
        return agent_radius + self.clearance_margin


DROP_CELLS = ("point", "crossing")
"""The choices of :attr:`MappingConfig.drop_at`."""


def disk(radius_cells: float) -> np.ndarray:
    """Boolean disk structuring element of the given radius [cells]."""
    r = int(np.ceil(radius_cells))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return (yy * yy + xx * xx) <= radius_cells * radius_cells + 1e-9


@dataclass
class FloorMap:
    """The top-down maps of one floor.

    Attributes:
        index: floor index (0 = the floor the episode starts on; entering a new floor adds the next index).
        base_height: world height of the floor [m] (feet height when it was entered).
        grid: the grid geometry (shared by every floor of an episode).
        occupancy: (rows, cols) bool, an obstacle point was seen in the cell.
        explored: (rows, cols) bool, the cell has been observed.
        height: (rows, cols) float32, highest observed surface above ``base_height`` [m], NaN unknown.
        blocked: (rows, cols) bool, cells found impassable by a blocked move (collision), not by sight.
        holes: (rows, cols) bool, cells a drop's ray passed the floor's level in (``drop_at=crossing``): no floor
            there; they are in ``occupancy`` too, but hide nothing below them (they are no rail).
        clearance: distance from obstacles kept by :meth:`navigable` [m].
        version: increments on every change, so consumers can cache derived maps.
    """

    index: int
    base_height: float
    grid: GridSpec
    occupancy: np.ndarray
    explored: np.ndarray
    height: np.ndarray
    blocked: np.ndarray
    holes: np.ndarray
    clearance: float = 0.25
    version: int = 0
    _navigable_cache: tuple[int, np.ndarray] | None = field(default=None, repr=False, compare=False)
    _near_obstacle: np.ndarray | None = field(default=None, repr=False, compare=False)
    _stamped: np.ndarray | None = field(default=None, repr=False, compare=False)

    @classmethod
    def empty(cls, index: int, base_height: float, grid: GridSpec, clearance: float) -> FloorMap:
        shape = grid.shape
        return cls(
            index=index,
            base_height=float(base_height),
            grid=grid,
            occupancy=np.zeros(shape, bool),
            explored=np.zeros(shape, bool),
            height=np.full(shape, np.nan, np.float32),
            blocked=np.zeros(shape, bool),
            holes=np.zeros(shape, bool),
            clearance=clearance,
        )

    def record_cells(self, cells: np.ndarray, height: np.ndarray, occupied: np.ndarray) -> None:
        """Cells observed by other means than a depth frame (a hand-made map, another robot's map): ``cells``
        (rows, cols) bool become explored with ``height`` above the base [m] and ``occupied`` where True."""
        self.explored |= cells
        self.height[cells] = height[cells]
        self.occupancy |= cells & occupied
        self.version += 1

    def mark_blocked(self, row: int, col: int) -> None:
        """A blocked move showed cell (row, col) impassable (cells outside the grid are ignored)."""
        if self.grid.contains(row, col):
            self.blocked[row, col] = True
        self.version += 1

    def obstacles(self) -> np.ndarray:
        """Cells that block the agent: seen obstacles and cells it bumped into."""
        return self.occupancy | self.blocked

    def standing_obstacles(self) -> np.ndarray:
        """Obstacles that stand above the floor or were bumped into: what hides the floor behind them (a rail
        around an opening), unlike the opening's own holes."""
        return (self.occupancy & ~self.holes) | self.blocked

    def navigable(self) -> np.ndarray:
        """Free cells farther than ``clearance`` from any obstacle (cached per ``version``).

        Obstacles are never removed, so the clearance zone grows incrementally: only obstacle cells not
        stamped before are dilated (compiled: :meth:`navigable_reference`'s bits).
        """
        if self._navigable_cache is not None and self._navigable_cache[0] == self.version:
            return self._navigable_cache[1]
        near, stamped = self._clearance_zone()
        maps = (self.occupancy, self.blocked, stamped, near)
        if fast_paths.ENABLED and all(m.dtype == bool and m.flags.c_contiguous for m in maps) and near.size % 8 == 0:
            occupied, blocked, stamped_flat, near_flat = (m.reshape(-1) for m in maps)
            _stamp_new_obstacles(
                occupied.view(np.uint64), blocked.view(np.uint64), stamped_flat.view(np.uint64),
                occupied, blocked, stamped_flat, near_flat, self.grid.shape[1],
                disk_offsets(self.clearance / self.grid.resolution),
            )
            result = np.greater(self.explored, near)  # explored & ~near in one pass
        else:
            result = self.navigable_reference()
        self._navigable_cache = (self.version, result)
        return result

    def navigable_reference(self) -> np.ndarray:
        """:meth:`navigable` uncached, from :func:`dilate_in_window` and whole-map operations."""
        near, stamped = self._clearance_zone()
        new = self.obstacles() & ~stamped
        if new.any():
            near |= dilate_in_window(new, disk(self.clearance / self.grid.resolution), new)
            stamped |= new
        return self.explored & ~near

    def _clearance_zone(self) -> tuple[np.ndarray, np.ndarray]:
        """The cells within ``clearance`` of an obstacle stamped so far, and the obstacle cells stamped."""
        if self._near_obstacle is None or self._stamped is None:
            self._near_obstacle = np.zeros(self.grid.shape, bool)
            self._stamped = np.zeros(self.grid.shape, bool)
        return self._near_obstacle, self._stamped


@numba.njit(cache=True)
def _stamp_new_obstacles(
    occupied_words: np.ndarray, blocked_words: np.ndarray, stamped_words: np.ndarray,
    occupied: np.ndarray, blocked: np.ndarray, stamped: np.ndarray, near: np.ndarray, cols: int, offsets: np.ndarray,
) -> None:
    """:meth:`FloorMap.navigable_reference`'s growth of the clearance zone in place: every obstacle cell (occupied or
    blocked) not ``stamped`` yet marks itself plus ``offsets`` (n, 2) [cells] in ``near`` (clipped to the grid of
    ``cols`` columns) and becomes stamped. The maps are flat bool; ``*_words`` are the same bytes as uint64, so
    that 8 cells without a new obstacle are passed over in one test.
    """
    rows = occupied.shape[0] // cols
    for w in range(occupied_words.shape[0]):
        if not (occupied_words[w] | blocked_words[w]) & ~stamped_words[w]:
            continue
        for i in range(8 * w, 8 * w + 8):
            if not (occupied[i] or blocked[i]) or stamped[i]:
                continue
            r, c = i // cols, i % cols
            for k in range(offsets.shape[0]):
                rr, cc = r + offsets[k, 0], c + offsets[k, 1]
                if 0 <= rr < rows and 0 <= cc < cols:
                    near[rr * cols + cc] = True
            stamped[i] = True


def bounding_window(mask: np.ndarray, margin: int) -> tuple[slice, slice]:
    """Row and column slices of ``mask``'s True cells, widened by ``margin`` cells and clipped to the grid.

    The columns are looked for in the rows between the first and the last with a True cell only (the same
    columns: no other row has one); :func:`bounding_window_reference` looks in every row.
    """
    if not fast_paths.ENABLED:
        return bounding_window_reference(mask, margin)
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return slice(0, mask.shape[0]), slice(0, mask.shape[1])
    cols = np.flatnonzero(mask[rows[0] : rows[-1] + 1].any(axis=0))
    return (
        slice(max(rows[0] - margin, 0), min(rows[-1] + margin + 1, mask.shape[0])),
        slice(max(cols[0] - margin, 0), min(cols[-1] + margin + 1, mask.shape[1])),
    )


def bounding_window_reference(mask: np.ndarray, margin: int) -> tuple[slice, slice]:
    """:func:`bounding_window` with the columns looked for in every row."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return slice(0, mask.shape[0]), slice(0, mask.shape[1])
    cols = np.flatnonzero(mask.any(axis=0))
    return (
        slice(max(rows[0] - margin, 0), min(rows[-1] + margin + 1, mask.shape[0])),
        slice(max(cols[0] - margin, 0), min(cols[-1] + margin + 1, mask.shape[1])),
    )


def dilate_in_window(mask: np.ndarray, structure: np.ndarray, region: np.ndarray) -> np.ndarray:
    """Binary dilation of ``mask`` by a centred ``structure``, computed only inside the bounding box of
    ``region`` (for speed; the maps are mostly empty)."""
    pad = structure.shape[0] // 2 + 1
    window = bounding_window(region, pad)
    out = np.zeros_like(mask)
    offsets = (np.argwhere(structure) - structure.shape[0] // 2).astype(np.int64)
    out[window] = stamp_offsets(np.ascontiguousarray(mask[window]), offsets)
    return out


@numba.njit(cache=True)
def stamp_offsets(mask: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Dilation by stamping: every True cell of ``mask`` marks itself plus ``offsets`` (n, 2) [cells].

    Obstacle cells are a small share of a map, so this beats a sliding structuring element.
    """
    rows, cols = mask.shape
    out = np.zeros_like(mask)
    for r in range(rows):
        for c in range(cols):
            if not mask[r, c]:
                continue
            for k in range(offsets.shape[0]):
                rr, cc = r + offsets[k, 0], c + offsets[k, 1]
                if 0 <= rr < rows and 0 <= cc < cols:
                    out[rr, cc] = True
    return out


@numba.njit(cache=True)
def segment_clear(passable: np.ndarray, r0: int, c0: int, r1: int, c1: int) -> bool:
    """Every cell sampled along the straight segment between two cells is ``passable``."""
    n = max(abs(r1 - r0), abs(c1 - c0))
    for i in range(1, n + 1):
        r = int(round(r0 + (r1 - r0) * i / n))
        c = int(round(c0 + (c1 - c0) * i / n))
        if not passable[r, c]:
            return False
    return True


def depth_to_camera_points(
    depth: np.ndarray, intrinsics: CameraIntrinsics, rows: np.ndarray, cols: np.ndarray
) -> np.ndarray:
    """Back-project pixels (``rows``, ``cols``) with depth > 0 into the camera frame [m].

    Camera frame: x right, y up, z backwards (the camera looks along -z). Pixels with depth 0 (out of
    range) are dropped. Returns (N, 3) float32.
    """
    d = depth[rows, cols]
    valid = d > 0
    d, r, c = d[valid], rows[valid], cols[valid]
    x = (c - intrinsics.cx) * d / intrinsics.fx
    y = -(r - intrinsics.cy) * d / intrinsics.fy
    return np.stack([x, y, -d], axis=1).astype(np.float32)


def camera_rotation(pose: Pose) -> np.ndarray:
    """Rotation camera -> world: pitch about the camera's x axis, then yaw about the world's y axis.

    Cached per angle bits (read-only; mapping and association ask for the same pose's several times a step):
    :func:`camera_rotation_reference`'s matrix.
    """
    if not fast_paths.ENABLED:
        return camera_rotation_reference(pose.yaw, pose.pitch)
    return _cached_camera_rotation(struct.pack("<2d", pose.yaw, pose.pitch))


@lru_cache(maxsize=64)
def _cached_camera_rotation(angles: bytes) -> np.ndarray:
    """The rotation of the yaw and pitch packed as two float64 [rad] (keyed by their bits: 0.0 and -0.0 differ,
    as their sines do)."""
    rotation = camera_rotation_reference(*struct.unpack("<2d", angles))
    rotation.flags.writeable = False
    return rotation


def camera_rotation_reference(yaw: float, pitch: float) -> np.ndarray:
    """:func:`camera_rotation` of ``yaw`` and ``pitch`` [rad], computed."""
    cp, sp = float(portable.cos(pitch)), float(portable.sin(pitch))
    cy, sy = float(portable.cos(yaw)), float(portable.sin(yaw))
    # yaw @ pitch written out (a BLAS product sums in a CPU-dependent order: sgnav.portable)
    return np.array([[cy, sy * sp, sy * cp], [0.0, cp, -sp], [-sy, cy * sp, cy * cp]])


def camera_to_world(points: np.ndarray, pose: Pose) -> np.ndarray:
    """Camera-frame points (N, 3) -> world frame (N, 3) [m]."""
    return (portable.rotate(points, camera_rotation(pose)) + pose.camera_position).astype(np.float32)


def depth_points_reference(
    depth: np.ndarray, intrinsics: CameraIntrinsics, rows: np.ndarray, cols: np.ndarray, pose: Pose
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels with depth among (``rows``, ``cols``): their positions in the list (M,), their camera-frame
    points and their world points, (M, 3) float32 each (:func:`depth_to_camera_points`, :func:`camera_to_world`)."""
    valid = np.flatnonzero(depth[rows, cols] > 0)
    camera = depth_to_camera_points(depth, intrinsics, rows, cols)
    return valid, camera, camera_to_world(camera, pose)


@numba.njit(cache=True)
def _depth_points_kernel(
    depth: np.ndarray, rows: np.ndarray, cols: np.ndarray, cx: float, cy: float, fx: float, fy: float,
    rotation: np.ndarray, position: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`depth_points_reference` in one loop, with numpy's operations in numpy's order and types: the
    camera point in float64 rounded to float32, rotated in float64 as :func:`sgnav.portable.rotate` sums,
    shifted, rounded to float32 (products and sums only, no fused multiply-adds without ``fastmath``)."""
    n = rows.shape[0]
    valid = np.empty(n, np.int64)
    m = 0
    for i in range(n):
        if depth[rows[i], cols[i]] > 0:
            valid[m] = i
            m += 1
    camera = np.empty((m, 3), np.float32)
    world = np.empty((m, 3), np.float32)
    for k in range(m):
        i = valid[k]
        d32 = depth[rows[i], cols[i]]
        d = np.float64(d32)
        x = np.float32((np.float64(cols[i]) - cx) * d / fx)
        y = np.float32(-(np.float64(rows[i]) - cy) * d / fy)
        z = np.float32(-d32)
        camera[k, 0], camera[k, 1], camera[k, 2] = x, y, z
        p0, p1, p2 = np.float64(x), np.float64(y), np.float64(z)
        for j in range(3):
            total = p0 * rotation[j, 0]
            total += p1 * rotation[j, 1]
            total += p2 * rotation[j, 2]
            world[k, j] = np.float32(total + position[j])
    return valid[:m], camera, world


def depth_points(
    depth: np.ndarray, intrinsics: CameraIntrinsics, rows: np.ndarray, cols: np.ndarray, pose: Pose
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`depth_points_reference`, compiled (the same bits: ``tests/test_fast_paths.py``)."""
    if not fast_paths.ENABLED or depth.dtype != np.float32 or depth.ndim != 2:
        return depth_points_reference(depth, intrinsics, rows, cols, pose)
    return _depth_points_kernel(
        depth, np.ascontiguousarray(rows, dtype=np.int64), np.ascontiguousarray(cols, dtype=np.int64),
        float(intrinsics.cx), float(intrinsics.cy), float(intrinsics.fx), float(intrinsics.fy),
        np.ascontiguousarray(camera_rotation(pose), dtype=np.float64),
        np.ascontiguousarray(pose.camera_position, dtype=np.float64),
    )


@lru_cache(maxsize=8)
def pixel_lattice(shape: tuple[int, int], stride: int) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """Flattened row and column indices of every ``stride``-th pixel of an image, and the lattice's shape
    (cached per image shape: read-only arrays)."""
    rr, cc = np.mgrid[0 : shape[0] : stride, 0 : shape[1] : stride]
    rows, cols = rr.ravel(), cc.ravel()
    rows.flags.writeable = False
    cols.flags.writeable = False
    return rows, cols, rr.shape


@numba.njit(cache=True)
def scatter_points(
    points: np.ndarray,
    origin_x: float,
    origin_z: float,
    resolution: float,
    base: float,
    feet: float,
    obstacle_min: float,
    obstacle_max: float,
    drop: float,
    height_cap: float,
    floor_band: float,
    occupancy: np.ndarray,
    height: np.ndarray,
    explored: np.ndarray,
    holes: np.ndarray,
    camera: np.ndarray,
    drop_at_crossing: bool,
) -> int:
    """Bin world points into the floor's maps in place; return the count of points at feet height.

    Heights are relative to ``base`` [m]; ``height_cap`` and ``floor_band`` are relative to ``feet`` [m].
    A drop (a point more than ``drop`` below the floor) blocks the cell where its ray from ``camera`` (world
    x, y, z [m]) passed the floor's level when ``drop_at_crossing`` (and the camera is above that level), and
    that cell is one of the floor's ``holes``; else its own cell (see :class:`MappingConfig`).
    """
    rows, cols = occupancy.shape
    floor_points = 0
    for i in range(points.shape[0]):
        y = points[i, 1]
        if y - feet > height_cap:
            continue
        if abs(y - feet) <= floor_band:
            floor_points += 1
        h = y - base
        below = h < -drop
        drop_here = below and not (drop_at_crossing and camera[1] > base)  # else the drop blocks its hole
        if below and not drop_here:
            along = (camera[1] - base) / (camera[1] - y)  # the ray's fraction from the camera to the floor's level
            hole_col = int(np.floor((camera[0] + along * (points[i, 0] - camera[0]) - origin_x) / resolution))
            hole_row = int(np.floor((camera[2] + along * (points[i, 2] - camera[2]) - origin_z) / resolution))
            if 0 <= hole_row < rows and 0 <= hole_col < cols:
                occupancy[hole_row, hole_col] = True
                holes[hole_row, hole_col] = True
        col = int(np.floor((points[i, 0] - origin_x) / resolution))
        row = int(np.floor((points[i, 2] - origin_z) / resolution))
        if row < 0 or row >= rows or col < 0 or col >= cols:
            continue
        explored[row, col] = True
        if (obstacle_min <= h <= obstacle_max) or drop_here:
            occupancy[row, col] = True
        if np.isnan(height[row, col]) or h > height[row, col]:
            height[row, col] = h
    return floor_points


def view_fan_polygon(
    points_camera: np.ndarray, lattice_index: np.ndarray, lattice_shape: tuple[int, int], pose: Pose, grid: GridSpec,
    max_range: float,
) -> list[tuple[float, float]]:
    """Polygon (in fractional cell coordinates ``(col, row)``) of the area seen in this frame.

    For every image column the farthest horizontal range of a seen point is the fan's edge in that bearing;
    the polygon starts and ends at the camera. ``lattice_index`` is each point's flat index in the pixel
    lattice of ``lattice_shape`` (rows, cols), which groups the points by column without sorting.
    """
    ranges = np.full(lattice_shape[0] * lattice_shape[1], -1.0, np.float32)
    ranges[lattice_index] = np.minimum(portable.hypot(points_camera[:, 0], points_camera[:, 2]), max_range)
    ranges = ranges.reshape(lattice_shape)
    far_row = np.argmax(ranges, axis=0)
    columns = np.arange(lattice_shape[1])
    x_cam = np.zeros(lattice_shape[0] * lattice_shape[1], np.float32)
    z_cam = np.zeros_like(x_cam)
    x_cam[lattice_index], z_cam[lattice_index] = points_camera[:, 0], points_camera[:, 2]
    flat = far_row * lattice_shape[1] + columns
    xs, zs = fan_vertices(ranges[far_row, columns], x_cam[flat], z_cam[flat], pose, grid)
    return list(zip(xs.tolist(), zs.tolist()))


def fan_vertices(
    far: np.ndarray, far_x: np.ndarray, far_z: np.ndarray, pose: Pose, grid: GridSpec
) -> tuple[np.ndarray, np.ndarray]:
    """The view fan's vertices as fractional cell columns and rows (float64), the camera first and last.

    ``far`` (float32) is each image column's farthest horizontal range [m] (negative or NaN: nothing seen in
    the column), ``far_x`` and ``far_z`` (float32) the camera-frame x and z of that point [m].
    """
    seen = far >= 0
    bearing = portable.arctan2(far_x[seen], -far_z[seen])  # [rad] right of the optical axis
    far = far[seen]
    world_angle = pose.yaw - bearing  # yaw is counter-clockwise, bearings grow to the right
    cam = pose.camera_position
    x = cam[0] - far * portable.sin(world_angle)
    z = cam[2] - far * portable.cos(world_angle)
    to_cells = 1.0 / grid.resolution
    apex_x, apex_z = (cam[0] - grid.origin_x) * to_cells, (cam[2] - grid.origin_z) * to_cells
    xs = np.concatenate([[apex_x], (x - grid.origin_x) * to_cells, [apex_x]])
    zs = np.concatenate([[apex_z], (z - grid.origin_z) * to_cells, [apex_z]])
    return xs, zs


def mark_view_fan(explored: np.ndarray, polygon: list[tuple[float, float]]) -> None:
    """Rasterise the fan polygon into ``explored`` (in place), inside the polygon's bounding box only."""
    xs = np.array([p[0] for p in polygon])
    zs = np.array([p[1] for p in polygon])
    if fast_paths.ENABLED:
        fill_fan(explored, xs, zs)
        return
    window = fan_window(explored.shape, xs, zs)
    if window is None:
        return
    r0, r1, c0, c1 = window
    canvas = Image.new("1", (c1 - c0, r1 - r0), 0)
    ImageDraw.Draw(canvas).polygon([(x - c0 - 0.5, z - r0 - 0.5) for x, z in polygon], fill=1)
    explored[r0:r1, c0:c1] |= np.asarray(canvas, dtype=bool)


def fill_fan(explored: np.ndarray, xs: np.ndarray, zs: np.ndarray) -> None:
    """:func:`mark_view_fan`'s fast path for the polygon of vertices (``xs``, ``zs``) (float64 cells): the same
    vertices ((x - c0) - 0.5, float64 as Python's), flat; the bilevel image's packed rows unpacked."""
    window = fan_window(explored.shape, xs, zs)
    if window is None:
        return
    r0, r1, c0, c1 = window
    canvas = Image.new("1", (c1 - c0, r1 - r0), 0)
    vertices = (np.stack([xs - c0, zs - r0], axis=1) - 0.5).ravel().tolist()
    ImageDraw.Draw(canvas).polygon(vertices, fill=1)
    packed = np.frombuffer(canvas.tobytes(), np.uint8).reshape(r1 - r0, -1)
    explored[r0:r1, c0:c1] |= np.unpackbits(packed, axis=1, count=c1 - c0).view(bool)


def fan_window(shape: tuple[int, ...], xs: np.ndarray, zs: np.ndarray) -> tuple[int, int, int, int] | None:
    """``(row0, row1, col0, col1)`` [cells, end exclusive] of the polygon's bounding box on a grid of ``shape``;
    None when it lies off the grid."""
    c0, c1 = max(int(np.floor(xs.min())), 0), min(int(np.ceil(xs.max())) + 1, shape[1])
    r0, r1 = max(int(np.floor(zs.min())), 0), min(int(np.ceil(zs.max())) + 1, shape[0])
    return None if c1 <= c0 or r1 <= r0 else (r0, r1, c0, c1)


def footprint_cells(grid: GridSpec, x: float, z: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Cells within ``radius`` [m] of the world point (x, z), clipped to the grid."""
    row, col = grid.world_to_cell(x, z)
    offsets = disk_offsets(max(radius / grid.resolution, 1.0))
    rows, cols = offsets[:, 0] + int(row), offsets[:, 1] + int(col)
    inside = grid.contains(rows, cols)
    return rows[inside], cols[inside]


@lru_cache(maxsize=16)
def disk_offsets(radius_cells: float) -> np.ndarray:
    """(n, 2) (row, col) offsets of the cells of :func:`disk` (cached per radius: read-only)."""
    structure = disk(radius_cells)
    offsets = np.argwhere(structure) - structure.shape[0] // 2
    offsets.flags.writeable = False
    return offsets


def mark_footprint(floor: FloorMap, pose: Pose) -> None:
    """The agent's own cells: explored, and at its feet height (it stands there, so they bear it)."""
    x, y, z = pose.position
    if not fast_paths.ENABLED:
        rows, cols = footprint_cells(floor.grid, x, z, floor.clearance)
        floor.explored[rows, cols] = True
        floor.height[rows, cols] = y - floor.base_height
        return
    row, col = floor.grid.world_to_cell(x, z)
    offsets = disk_offsets(max(floor.clearance / floor.grid.resolution, 1.0))
    # the height as numpy writes it: the difference in its own type (float32 for a float32 ``y``), then cast
    _mark_footprint_kernel(floor.explored, floor.height, int(row), int(col), offsets, float(y - floor.base_height))


@numba.njit(cache=True)
def _mark_footprint_kernel(
    explored: np.ndarray, height: np.ndarray, row: int, col: int, offsets: np.ndarray, feet_height: float
) -> None:
    """:func:`mark_footprint` at cell (``row``, ``col``): the cells of ``offsets`` (n, 2) around it inside the grid
    become explored, at ``feet_height`` above the base [m] (rounded to float32 as numpy's assignment)."""
    rows, cols = explored.shape
    for k in range(offsets.shape[0]):
        r, c = row + offsets[k, 0], col + offsets[k, 1]
        if 0 <= r < rows and 0 <= c < cols:
            explored[r, c] = True
            height[r, c] = feet_height


@dataclass
class MappingResult:
    """What one mapping step reports besides the updated maps."""

    floor_points: int  # points within ``floor_band`` of the feet height in this frame (stair arrival test)
    num_points: int


def update_floor_map(floor: FloorMap, obs: Observation, config: MappingConfig) -> MappingResult:
    """Fuse one observation into ``floor`` (in place) and bump its version.

    Compiled: :func:`update_floor_map_reference`'s steps up to the fan polygon in one call, without its whole-frame
    numpy passes (the same bits: ``tests/test_fast_paths_mapping.py``); the fan's trigonometry (numpy's, snapped)
    and its rasterisation (PIL's) stay as they are.
    """
    if not fast_paths.ENABLED or obs.depth.dtype != np.float32 or obs.depth.ndim != 2:
        return update_floor_map_reference(floor, obs, config)
    rows, cols, lattice_shape = pixel_lattice(obs.depth.shape, config.pixel_stride)
    feet = obs.pose.position[1]
    # the reference's height cap test of the fan, ``world[:, 1] - feet <= cap``, in numpy's types: float32 for a
    # Python float ``feet``, float64 for a numpy one (NEP 50), the cap cast to the difference's type
    band_type = np.result_type(np.float32, feet)
    cap_type = np.result_type(band_type, config.height_cap_above_feet)
    intrinsics, grid = obs.intrinsics, floor.grid
    floor_points, num_points, below_cap, far, far_x, far_z = _map_frame_kernel(
        obs.depth, np.ascontiguousarray(rows, dtype=np.int64), np.ascontiguousarray(cols, dtype=np.int64),
        float(intrinsics.cx), float(intrinsics.cy), float(intrinsics.fx), float(intrinsics.fy),
        np.ascontiguousarray(camera_rotation(obs.pose), dtype=np.float64),
        np.ascontiguousarray(obs.pose.camera_position, dtype=np.float64),
        grid.origin_x, grid.origin_z, grid.resolution, floor.base_height, feet,
        config.obstacle_min_height, config.obstacle_max_height, config.drop_height, config.height_cap_above_feet,
        config.floor_band, floor.occupancy, floor.height, floor.explored, floor.holes, config.drop_at == "crossing",
        float(np.asarray(feet).astype(band_type)), bool(band_type == np.float32),
        float(np.asarray(config.height_cap_above_feet).astype(cap_type)),
        lattice_shape[0], lattice_shape[1], float(obs.max_depth),
    )
    if below_cap:
        fill_fan(floor.explored, *fan_vertices(far, far_x, far_z, obs.pose, grid))
    mark_footprint(floor, obs.pose)
    floor.version += 1
    return MappingResult(floor_points=int(floor_points), num_points=int(num_points))


@numba.njit(cache=True)
def _map_frame_kernel(
    depth: np.ndarray, rows: np.ndarray, cols: np.ndarray, cx: float, cy: float, fx: float, fy: float,
    rotation: np.ndarray, position: np.ndarray, origin_x: float, origin_z: float, resolution: float, base: float,
    feet: float, obstacle_min: float, obstacle_max: float, drop: float, height_cap: float, floor_band: float,
    occupancy: np.ndarray, height: np.ndarray, explored: np.ndarray, holes: np.ndarray, drop_at_crossing: bool,
    band_feet: float, band_float32: bool, band_cap: float, lattice_rows: int, lattice_cols: int, max_range: float,
) -> tuple[int, int, bool, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`update_floor_map_reference` up to the fan polygon: the world points (:func:`_depth_points_kernel`)
    binned (:func:`scatter_points`, the same arguments), then the points below the height cap by the reference's
    float32 or float64 test (``band_feet``, ``band_cap``: numpy's operands) and, per lattice column, the
    farthest one as :func:`view_fan_polygon` picks it (its range, float32, ``np.argmax``'s first maximum or
    first NaN; -1 when the column has none) with its camera-frame x and z.

    Returns the count of points at feet height, of points, whether any point is below the cap, and per
    column the farthest range [m], x and z [m].
    """
    valid, camera, world = _depth_points_kernel(depth, rows, cols, cx, cy, fx, fy, rotation, position)
    floor_points = scatter_points(world, origin_x, origin_z, resolution, base, feet, obstacle_min, obstacle_max,
                                  drop, height_cap, floor_band, occupancy, height, explored, holes, position,
                                  drop_at_crossing)
    ranges = np.full(lattice_rows * lattice_cols, -1.0, np.float32)
    x_cam = np.zeros(lattice_rows * lattice_cols, np.float32)
    z_cam = np.zeros(lattice_rows * lattice_cols, np.float32)
    below_cap = False
    for k in range(world.shape[0]):
        above_feet = world[k, 1] - band_feet
        if band_float32:
            above_feet = np.float64(np.float32(above_feet))  # float64 then float32: the float32 difference's bits
        if not above_feet <= band_cap:
            continue
        below_cap = True
        x, z = np.float64(camera[k, 0]), np.float64(camera[k, 2])
        horizontal = np.sqrt(x * x + z * z)
        ranges[valid[k]] = max_range if horizontal > max_range else horizontal  # np.minimum, NaN kept
        x_cam[valid[k]], z_cam[valid[k]] = camera[k, 0], camera[k, 2]
    far = np.empty(lattice_cols, np.float32)
    far_x = np.empty(lattice_cols, np.float32)
    far_z = np.empty(lattice_cols, np.float32)
    for c in range(lattice_cols):
        best_row, best = 0, ranges[c]
        if not np.isnan(best):
            for r in range(1, lattice_rows):
                value = ranges[r * lattice_cols + c]
                if np.isnan(value):
                    best_row = r
                    break
                if value > best:
                    best_row, best = r, value
        flat = best_row * lattice_cols + c
        far[c], far_x[c], far_z[c] = ranges[flat], x_cam[flat], z_cam[flat]
    return floor_points, world.shape[0], below_cap, far, far_x, far_z


def update_floor_map_reference(floor: FloorMap, obs: Observation, config: MappingConfig) -> MappingResult:
    """:func:`update_floor_map` step by step (see the module docstring)."""
    rows, cols, lattice_shape = pixel_lattice(obs.depth.shape, config.pixel_stride)
    valid, camera_points, world = depth_points(obs.depth, obs.intrinsics, rows, cols, obs.pose)
    feet = obs.pose.position[1]
    grid = floor.grid
    floor_points = scatter_points(
        world,
        grid.origin_x,
        grid.origin_z,
        grid.resolution,
        floor.base_height,
        feet,
        config.obstacle_min_height,
        config.obstacle_max_height,
        config.drop_height,
        config.height_cap_above_feet,
        config.floor_band,
        floor.occupancy,
        floor.height,
        floor.explored,
        floor.holes,
        np.ascontiguousarray(obs.pose.camera_position, dtype=np.float64),
        config.drop_at == "crossing",
    )
    below_cap = world[:, 1] - feet <= config.height_cap_above_feet
    if below_cap.any():
        lattice_index = valid[below_cap]
        polygon = view_fan_polygon(camera_points[below_cap], lattice_index, lattice_shape, obs.pose, grid, obs.max_depth)
        mark_view_fan(floor.explored, polygon)
    mark_footprint(floor, obs.pose)
    floor.version += 1
    return MappingResult(floor_points=int(floor_points), num_points=len(world))


def grid_around(x: float, z: float, config: MappingConfig) -> GridSpec:
    """A square grid of side ``config.map_size`` [m] centred on the world point (x, z)."""
    cells = int(round(config.map_size / config.resolution))
    half = cells * config.resolution / 2.0
    return GridSpec(config.resolution, x - half, z - half, (cells, cells))


class FloorMaps:
    """The maps of every floor of an episode; a floor is found again by its base height.

    Attributes:
        floors: floor index -> :class:`FloorMap`.
        current: index of the floor the agent is on.
    """

    def __init__(
        self,
        grid: GridSpec,
        config: MappingConfig,
        start_height: float,
        clearance: float,
        same_floor_tolerance: float = 0.5,
    ):
        self.grid = grid
        self.config = config
        self.clearance = clearance
        self.same_floor_tolerance = same_floor_tolerance
        self.floors: dict[int, FloorMap] = {0: FloorMap.empty(0, start_height, grid, clearance)}
        self.current = 0

    @property
    def active(self) -> FloorMap:
        return self.floors[self.current]

    def floor_at(self, height: float) -> FloorMap | None:
        """The known floor whose base is within ``same_floor_tolerance`` of ``height`` [m], if any."""
        for floor in self.floors.values():
            if abs(floor.base_height - height) <= self.same_floor_tolerance:
                return floor
        return None

    def enter_floor(self, height: float) -> FloorMap:
        """Switch to the floor at ``height`` [m], creating its (empty) maps when it is new."""
        floor = self.floor_at(height)
        if floor is None:
            index = len(self.floors)
            floor = FloorMap.empty(index, height, self.grid, self.clearance)
            self.floors[index] = floor
        self.current = floor.index
        return floor

    def update(self, obs: Observation) -> MappingResult:
        return update_floor_map(self.active, obs, self.config)
