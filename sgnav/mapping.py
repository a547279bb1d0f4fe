"""Depth mapping: depth image -> point cloud -> world frame -> per-floor top-down maps (2.5D).

Every floor the agent visits has its own :class:`FloorMap` on a common :class:`sgnav.grid.GridSpec` (5 cm
cells by default). One step of :func:`update_floor_map`:

1. ``depth_to_camera_points``: back-project valid depth pixels with the pinhole intrinsics (camera frame:
   x right, y up, -z forward, habitat's convention).
2. ``camera_to_world``: tilt by the pitch, turn by the yaw, shift by the camera position.
3. ``scatter_points``: bin the points into cells: *occupancy* from a height band above the floor (and from
   drops below it, such as a stairwell), the *height* map (highest point per cell below a cap over the
   agent's head, so ceilings stay out), and the count of points at the agent's own feet height (the stair
   climber's floor test).
4. ``mark_view_fan``: cells between the camera and the farthest point seen in each image column are
   *explored*, so the floor close to the agent, below the camera's view, does not stay unknown.
5. ``mark_footprint``: the agent stands on its own cells: explored, and their height is the feet height.

Maps of a floor persist when the agent leaves it (:class:`FloorMaps` keeps them all, keyed by floor index).
Heights are stored relative to the floor's base height (the feet height the floor was entered at) [m].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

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
        if self.pixel_stride < 1:
            raise ValueError(f"mapping.pixel_stride={self.pixel_stride} must be >= 1")
        if self.clearance_margin < 0:
            raise ValueError(f"mapping.clearance_margin={self.clearance_margin} must be >= 0 [m]")

    def clearance(self, agent_radius: float) -> float:
        """Distance kept from obstacles by an agent of ``agent_radius`` [m]."""
        return agent_radius + self.clearance_margin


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

    def navigable(self) -> np.ndarray:
        """Free cells farther than ``clearance`` from any obstacle (cached per ``version``).

        Obstacles are never removed, so the clearance zone grows incrementally: only obstacle cells not
        stamped before are dilated.
        """
        if self._navigable_cache is not None and self._navigable_cache[0] == self.version:
            return self._navigable_cache[1]
        if self._near_obstacle is None or self._stamped is None:
            self._near_obstacle = np.zeros(self.grid.shape, bool)
            self._stamped = np.zeros(self.grid.shape, bool)
        new = self.obstacles() & ~self._stamped
        if new.any():
            self._near_obstacle |= dilate_in_window(new, disk(self.clearance / self.grid.resolution), new)
            self._stamped |= new
        result = self.explored & ~self._near_obstacle
        self._navigable_cache = (self.version, result)
        return result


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
    """Rotation camera -> world: pitch about the camera's x axis, then yaw about the world's y axis."""
    cp, sp = float(portable.cos(pose.pitch)), float(portable.sin(pose.pitch))
    cy, sy = float(portable.cos(pose.yaw)), float(portable.sin(pose.yaw))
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
) -> int:
    """Bin world points into the floor's maps in place; return the count of points at feet height.

    Heights are relative to ``base`` [m]; ``height_cap`` and ``floor_band`` are relative to ``feet`` [m].
    """
    rows, cols = occupancy.shape
    floor_points = 0
    for i in range(points.shape[0]):
        y = points[i, 1]
        if y - feet > height_cap:
            continue
        if abs(y - feet) <= floor_band:
            floor_points += 1
        col = int(np.floor((points[i, 0] - origin_x) / resolution))
        row = int(np.floor((points[i, 2] - origin_z) / resolution))
        if row < 0 or row >= rows or col < 0 or col >= cols:
            continue
        h = y - base
        explored[row, col] = True
        if (obstacle_min <= h <= obstacle_max) or h < -drop:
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
    far = ranges[far_row, columns]
    seen = far >= 0
    x_cam = np.zeros(lattice_shape[0] * lattice_shape[1], np.float32)
    z_cam = np.zeros_like(x_cam)
    x_cam[lattice_index], z_cam[lattice_index] = points_camera[:, 0], points_camera[:, 2]
    flat = far_row[seen] * lattice_shape[1] + columns[seen]
    bearing = portable.arctan2(x_cam[flat], -z_cam[flat])  # [rad] right of the optical axis
    far = far[seen]
    world_angle = pose.yaw - bearing  # yaw is counter-clockwise, bearings grow to the right
    cam = pose.camera_position
    x = cam[0] - far * portable.sin(world_angle)
    z = cam[2] - far * portable.cos(world_angle)
    to_cells = 1.0 / grid.resolution
    polygon = [((cam[0] - grid.origin_x) * to_cells, (cam[2] - grid.origin_z) * to_cells)]
    polygon += list(zip(((x - grid.origin_x) * to_cells).tolist(), ((z - grid.origin_z) * to_cells).tolist()))
    polygon.append(polygon[0])
    return polygon


def mark_view_fan(explored: np.ndarray, polygon: list[tuple[float, float]]) -> None:
    """Rasterise the fan polygon into ``explored`` (in place), inside the polygon's bounding box only."""
    xs = np.array([p[0] for p in polygon])
    zs = np.array([p[1] for p in polygon])
    c0, c1 = max(int(np.floor(xs.min())), 0), min(int(np.ceil(xs.max())) + 1, explored.shape[1])
    r0, r1 = max(int(np.floor(zs.min())), 0), min(int(np.ceil(zs.max())) + 1, explored.shape[0])
    if c1 <= c0 or r1 <= r0:
        return
    canvas = Image.new("1", (c1 - c0, r1 - r0), 0)
    if not fast_paths.ENABLED:
        ImageDraw.Draw(canvas).polygon([(x - c0 - 0.5, z - r0 - 0.5) for x, z in polygon], fill=1)
        explored[r0:r1, c0:c1] |= np.asarray(canvas, dtype=bool)
        return
    # the same vertices ((x - c0) - 0.5, float64 as Python's), flat; the bilevel image's packed rows unpacked
    vertices = (np.stack([xs - c0, zs - r0], axis=1) - 0.5).ravel().tolist()
    ImageDraw.Draw(canvas).polygon(vertices, fill=1)
    packed = np.frombuffer(canvas.tobytes(), np.uint8).reshape(r1 - r0, -1)
    explored[r0:r1, c0:c1] |= np.unpackbits(packed, axis=1, count=c1 - c0).view(bool)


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
    rows, cols = footprint_cells(floor.grid, x, z, floor.clearance)
    floor.explored[rows, cols] = True
    floor.height[rows, cols] = y - floor.base_height


@dataclass
class MappingResult:
    """What one mapping step reports besides the updated maps."""

    floor_points: int  # points within ``floor_band`` of the feet height in this frame (stair arrival test)
    num_points: int


def update_floor_map(floor: FloorMap, obs: Observation, config: MappingConfig) -> MappingResult:
    """Fuse one observation into ``floor`` (in place) and bump its version."""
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
