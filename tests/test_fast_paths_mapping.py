"""The mapping module's fast paths agree bit for bit with the plain references kept beside them.

- :func:`sgnav.mapping.update_floor_map` (one compiled pass over the frame) against
  :func:`~sgnav.mapping.update_floor_map_reference`, on the simulator's frames and on random ones (feet heights of
  every float type, grid borders, frames with nothing below the height cap, ties of range within a column);
- :meth:`sgnav.mapping.FloorMap.navigable` (the clearance zone grown in one compiled pass) against
  :meth:`~sgnav.mapping.FloorMap.navigable_reference`;
- :func:`sgnav.mapping.camera_rotation` (cached per angle bits) and :func:`sgnav.mapping.mark_footprint` against
  their references;
- :meth:`sgnav.grid.GridSpec.world_to_cell` of one point in plain float arithmetic against numpy's array form, and
  :func:`sgnav.scene_graph.bev.explored_window` (the compiled bounding window) against the explored cells' extent;
- :func:`sgnav.visibility.sees` and :func:`sgnav.visibility.view_cell` with the sight blockers tested only in the
  window the lines of sight lie in, against the whole map's.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest

from sgnav import fast_paths
from sgnav.grid import GridSpec
from sgnav.mapping import (
    FloorMap,
    FloorMaps,
    MappingConfig,
    camera_rotation,
    camera_rotation_reference,
    footprint_cells,
    grid_around,
    mark_footprint,
    update_floor_map,
    update_floor_map_reference,
)
from sgnav.scene_graph.bev import explored_window
from sgnav.types import Action, CameraIntrinsics, ObjectNode, Observation, Pose
from sgnav.visibility import sees, view_cell

MAPS = ("occupancy", "explored", "height", "blocked")


def _assert_same_maps(fast: FloorMap, reference: FloorMap, context: object = None) -> None:
    for name in MAPS:
        a, b = getattr(fast, name), getattr(reference, name)
        assert a.dtype == b.dtype and a.shape == b.shape, (name, context)
        assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), (name, context)  # the bits, NaNs included
    assert fast.version == reference.version, context


def _map_both_ways(floor: FloorMap, obs: Observation, config: MappingConfig, context: object = None) -> FloorMap:
    """Map ``obs`` into a copy of ``floor`` with the fast path and into another with the reference; assert both
    agree (maps, result) and return the fast one."""
    fast, reference = copy.deepcopy(floor), copy.deepcopy(floor)
    result = update_floor_map(fast, obs, config)
    assert result == update_floor_map_reference(reference, obs, config), context
    _assert_same_maps(fast, reference, context)
    with fast_paths.references():
        switched = copy.deepcopy(floor)
        assert update_floor_map(switched, obs, config) == result
    _assert_same_maps(switched, reference, context)
    return fast


def _with_feet_type(obs: Observation, cast: type) -> Observation:
    """``obs`` with its pose's position of another float type (the env's are Python floats)."""
    x, y, z = obs.pose.position
    return replace(obs, pose=Pose((cast(x), cast(y), cast(z)), obs.pose.yaw, obs.pose.pitch, obs.pose.camera_height))


@pytest.fixture(scope="module")
def simulator_frames():
    """Frames of the simulator along a scripted walk in two houses (turns, moves, tilts), each episode's
    frames with its mapping config's grid around the start."""
    from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv

    env = ProcHouseEnv(ProcHouseConfig(num_houses=2, episodes_per_house=1))
    script = [Action.TURN_LEFT] * 3 + [Action.MOVE_FORWARD] * 4 + [Action.LOOK_DOWN, Action.TURN_RIGHT,
              Action.MOVE_FORWARD, Action.LOOK_UP, Action.LOOK_UP, Action.TURN_RIGHT, Action.LOOK_DOWN]
    episodes = []
    for info in env.episodes():
        frames = [env.reset(info.episode_id)]
        for action in script * 2:
            frames.append(env.step(action))
        episodes.append(frames)
    return episodes


def test_update_floor_map_is_its_reference_on_simulator_frames(simulator_frames):
    for episode, frames in enumerate(simulator_frames):
        for stride, cast in ((1, float), (2, np.float32), (1, np.float64)):
            config = MappingConfig(pixel_stride=stride)
            x, y, z = frames[0].pose.position
            maps = FloorMaps(grid_around(x, z, config), config, y, config.clearance(0.18))
            floor = maps.active
            for step, obs in enumerate(frames):
                floor = _map_both_ways(floor, _with_feet_type(obs, cast), config, (episode, stride, cast, step))
            assert floor.explored.sum() > 1000 and floor.occupancy.any()


def _random_observation(rng: np.random.Generator, shape: tuple[int, int], position: tuple[float, float, float],
                        max_depth: float = 5.0) -> Observation:
    depth = rng.uniform(0.3, max_depth, shape).astype(np.float32)
    depth[rng.random(shape) < 0.2] = 0.0
    if rng.random() < 0.3:
        depth = depth.round(1)  # equal ranges within a column: the first (top) row's point is the fan's edge
    if rng.random() < 0.2:
        depth[:, rng.integers(0, shape[1], 3)] = 0.0  # columns with nothing seen
    pose = Pose(position, float(rng.uniform(-math.pi, math.pi)), float(rng.choice([0.0, -0.5236, 0.5236, -1.0472])))
    return Observation(
        rgb=np.zeros((*shape, 3), np.uint8), depth=depth, pose=pose, gps=np.zeros(2, np.float32), compass=0.0,
        goal_category="chair", intrinsics=CameraIntrinsics.from_hfov(shape[1], shape[0], 79.0), step=0,
        min_depth=0.3, max_depth=max_depth,
    )


@pytest.mark.parametrize("seed", range(6))
def test_update_floor_map_is_its_reference_on_random_frames(seed):
    """Random depth and poses, the agent near the grid's corner or off it (points and footprint cut at the
    borders), feet and floor base heights of every float type, cap and band settings."""
    rng = np.random.default_rng(seed)
    grid = GridSpec(0.05, -2.0, -3.0, (120, 136))
    config = MappingConfig(map_size=6.0, height_cap_above_feet=float(rng.choice([1.6, 0.3, 2.0])),
                           pixel_stride=int(rng.choice([1, 3])))
    floor = FloorMap.empty(0, float(rng.uniform(-0.2, 0.2)), grid, 0.25)
    for trial in range(40):
        cast = (float, np.float32, np.float64)[trial % 3]
        corner = trial % 4 == 0
        x = float(rng.uniform(-2.5, -1.5) if corner else rng.uniform(-2.0, 4.8))
        z = float(rng.uniform(-3.5, -2.5) if corner else rng.uniform(-3.0, 3.0))
        y = float(rng.uniform(-0.3, 0.3))
        obs = _random_observation(rng, (int(rng.integers(8, 40)), int(rng.integers(8, 50))), (cast(x), cast(y), cast(z)))
        floor = _map_both_ways(floor, obs, config, (seed, trial))


def test_update_floor_map_is_its_reference_on_frames_with_nothing_below_the_cap():
    rng = np.random.default_rng(11)
    grid = GridSpec(0.05, -3.0, -3.0, (120, 120))
    config = MappingConfig(map_size=6.0, height_cap_above_feet=-5.0)  # every point is a ceiling
    floor = FloorMap.empty(0, 0.0, grid, 0.25)
    obs = _random_observation(rng, (20, 30), (0.0, 0.0, 0.0))
    fast = _map_both_ways(floor, obs, config)
    assert fast.explored.sum() == len(footprint_cells(grid, 0.0, 0.0, 0.25)[0])  # the footprint alone: no fan
    empty = _random_observation(rng, (20, 30), (0.0, 0.0, 0.0))
    empty.depth[:] = 0.0  # nothing in range
    _map_both_ways(floor, empty, MappingConfig(map_size=6.0))


def _navigable_both_ways(fast: FloorMap, reference: FloorMap, context: object = None) -> None:
    result = fast.navigable()
    assert np.array_equal(result, reference.navigable_reference()), context
    assert np.array_equal(fast._near_obstacle, reference._near_obstacle), context
    assert np.array_equal(fast._stamped, reference._stamped), context
    assert fast.navigable() is result  # cached per version


@pytest.mark.parametrize("shape", [(64, 64), (37, 41), (120, 96), (5, 8)])
def test_navigable_is_its_reference_as_obstacles_grow(shape):
    """Obstacles seen and bumped into step by step, at the borders and corners too; a grid whose cell count is no
    multiple of 8 takes the reference."""
    rng = np.random.default_rng(shape[0] * shape[1])
    for clearance in (0.05, 0.25, 0.33):
        grid = GridSpec(0.05, 0.0, 0.0, shape)
        fast = FloorMap.empty(0, 0.0, grid, clearance)
        reference = copy.deepcopy(fast)
        _navigable_both_ways(fast, reference)
        for step in range(25):
            cells = rng.random(shape) < rng.choice([0.0, 0.002, 0.02, 0.2])
            explored = rng.random(shape) < 0.3
            bumped = int(rng.integers(-2, shape[0] + 2)), int(rng.integers(-2, shape[1] + 2))
            for floor in (fast, reference):
                floor.occupancy |= cells
                floor.explored |= explored
                floor.occupancy[0, shape[1] - 1] |= step == 3
                floor.occupancy[shape[0] - 1, 0] |= step == 5
                floor.mark_blocked(*bumped)
            _navigable_both_ways(fast, reference, (clearance, step))


def test_navigable_is_its_reference_on_simulator_frames(simulator_frames):
    config = MappingConfig()
    for frames in simulator_frames:
        x, y, z = frames[0].pose.position
        fast = FloorMaps(grid_around(x, z, config), config, y, config.clearance(0.18)).active
        reference = copy.deepcopy(fast)
        for step, obs in enumerate(frames):
            for floor in (fast, reference):
                update_floor_map(floor, obs, config)
                if step % 5 == 2:
                    floor.mark_blocked(*(int(v) + 3 for v in floor.grid.world_to_cell(obs.pose.position[0], obs.pose.position[2])))
            _navigable_both_ways(fast, reference, step)
        with fast_paths.references():
            fast.version += 1
            assert np.array_equal(fast.navigable(), reference.navigable_reference())


def test_camera_rotation_is_its_reference_and_keys_on_the_angles_bits():
    rng = np.random.default_rng(2)
    angles = [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (math.pi, -0.5236), (np.float32(0.3), 0.1),
              (np.float64(0.3), 0.1), *((float(a), float(b)) for a, b in rng.uniform(-4.0, 4.0, (50, 2)))]
    for yaw, pitch in angles * 2:
        pose = Pose((0.0, 0.0, 0.0), yaw, pitch)
        fast = camera_rotation(pose)
        reference = camera_rotation_reference(yaw, pitch)
        assert np.array_equal(fast.view(np.uint64), reference.view(np.uint64)), (yaw, pitch)  # signed zeros too
        assert not fast.flags.writeable
        with fast_paths.references():
            assert camera_rotation(pose).flags.writeable  # computed, not the cached one
    assert np.signbit(camera_rotation(Pose((0.0, 0.0, 0.0), -0.0, 0.0))[2, 0]) != np.signbit(
        camera_rotation(Pose((0.0, 0.0, 0.0), 0.0, 0.0))[2, 0])


def test_mark_footprint_is_its_reference_at_the_borders_and_for_every_float_type():
    grid = GridSpec(0.05, 0.0, 0.0, (40, 50))
    rng = np.random.default_rng(9)
    for trial in range(60):
        cast = (float, np.float32, np.float64)[trial % 3]
        floor = FloorMap.empty(0, float(rng.uniform(-1.0, 1.0)), grid, float(rng.choice([0.02, 0.25, 0.4])))
        position = (cast(rng.uniform(-0.5, 3.0)), cast(rng.uniform(-1.0, 1.0)), cast(rng.uniform(-0.5, 2.5)))
        fast, reference = copy.deepcopy(floor), copy.deepcopy(floor)
        mark_footprint(fast, Pose(position, 0.0))
        with fast_paths.references():
            mark_footprint(reference, Pose(position, 0.0))
        _assert_same_maps(fast, reference, trial)


@pytest.mark.parametrize("cast", [float, np.float64, np.float32])
def test_the_height_cap_of_the_fan_is_numpy_s_test_in_the_feet_height_s_type(cast):
    """One point swept across the height cap, ulp by ulp of its depth: the fan is drawn (the point is below the
    cap) exactly when numpy's ``world_y - feet <= cap`` says so, in float32 for a Python or float32 feet
    height and in float64 for a float64 one (NEP 50), which disagree for some of these depths."""
    from sgnav.mapping import depth_points_reference, pixel_lattice

    feet, cap = 0.1, 1.6  # neither is a float32: the two tests part within a few ulps of the cap
    grid = GridSpec(0.05, -3.0, -3.0, (120, 120))
    config = MappingConfig(map_size=6.0, height_cap_above_feet=cap)
    intrinsics = CameraIntrinsics.from_hfov(32, 24, 79.0)
    pose = Pose((0.0, cast(feet), 0.0), 0.0, 0.0)
    boundary = (feet + cap - pose.camera_position[1]) * intrinsics.fy / intrinsics.cy  # depth of row 0's point
    depths = np.float32(boundary) + np.arange(-300, 300) * np.spacing(np.float32(boundary))
    parted = 0
    for d in depths:
        obs = _random_observation(np.random.default_rng(0), (24, 32), pose.position)
        obs = replace(obs, pose=pose, depth=np.zeros((24, 32), np.float32))
        obs.depth[0, 16] = d
        fast = _map_both_ways(FloorMap.empty(0, 0.0, grid, 0.25), obs, config, float(d))
        rows, cols, _ = pixel_lattice(obs.depth.shape, 1)
        y = depth_points_reference(obs.depth, intrinsics, rows, cols, pose)[2][0, 1]
        below_in_float32 = bool(np.array([y]) - np.float32(feet) <= np.float32(cap))
        parted += below_in_float32 != (float(y) - feet <= cap)
        fan = fast.explored.sum() > len(footprint_cells(grid, 0.0, 0.0, 0.25)[0])
        assert fan == (below_in_float32 if cast in (float, np.float32) else float(y) - feet <= cap), float(d)
    assert parted > 0


# -- one point's cell, the explored window ------------------------------------------------------------------


def _cell_both_ways(grid: GridSpec, x: float, z: float) -> tuple[tuple, tuple]:
    with np.errstate(invalid="ignore"):  # numpy's cast of inf or NaN warns (the fast path falls back to it)
        fast = grid.world_to_cell(x, z)
        with fast_paths.references():
            reference = grid.world_to_cell(x, z)
    return fast, reference


def test_one_points_cell_is_numpys_for_every_float64_point_and_falls_back_where_the_cast_would_differ():
    rng = np.random.default_rng(7)
    grids = [GridSpec(0.05, -20.0, -20.0, (800, 800)), GridSpec(0.05, np.float64(-3.3), 1.7, (10, 10)),
             GridSpec(0.1, 0.0, 0.0, (5, 5))]
    points = [(float(x), float(z)) for x, z in rng.uniform(-40, 40, (2000, 2))]
    grid = grids[0]
    on_edges = [(grid.origin_x + k * grid.resolution, grid.origin_z - k * grid.resolution) for k in range(-50, 50)]
    ulps = [(math.nextafter(x, math.inf), math.nextafter(z, -math.inf)) for x, z in on_edges]
    odd = [(-0.0, 0.0), (1e300, 2.0), (2.0, -1e300), (math.inf, 0.0), (0.0, math.nan), (np.float64(1.5), 2.5)]
    for grid in grids:
        for x, z in [*points, *on_edges, *ulps, *odd]:
            fast, reference = _cell_both_ways(grid, x, z)
            assert [type(v) for v in fast] == [type(v) for v in reference] == [np.int64, np.int64], (x, z)
            assert fast == reference, (grid, x, z)


def test_a_point_of_other_types_keeps_numpys_own_arithmetic():
    grid = GridSpec(0.05, -20.0, -20.0, (800, 800))
    x32, z32 = np.float32(1.2345678), np.float32(-7.654321)
    fast, reference = _cell_both_ways(grid, x32, z32)  # float32 points: numpy computes in float32
    assert fast == reference
    rows, cols = grid.world_to_cell(np.array([1.0, 2.0]), np.array([3.0, 4.0]))
    assert rows.dtype == cols.dtype == np.int64 and rows.shape == (2,)


@pytest.mark.parametrize("density", [0.0, 0.0005, 0.01, 0.3])
def test_the_explored_window_is_the_explored_cells_extent_with_its_margin(density):
    rng = np.random.default_rng(int(density * 1e4))
    for shape in [(1, 1), (7, 300), (120, 80)]:
        explored = rng.random(shape) < density
        for margin in (0, 3, 20):
            rows, cols = np.nonzero(explored)
            expected = (0, 0, *shape) if rows.size == 0 else (
                max(0, int(rows.min()) - margin), max(0, int(cols.min()) - margin),
                min(shape[0], int(rows.max()) + margin + 1), min(shape[1], int(cols.max()) + margin + 1))
            assert explored_window(explored, margin) == expected
            assert all(type(v) is int for v in explored_window(explored, margin))


def _cluttered_floor(rng: np.random.Generator, grid: GridSpec) -> FloorMap:
    floor = FloorMap.empty(0, 0.0, grid, 0.2)
    floor.occupancy[:] = rng.random(grid.shape) < 0.08
    floor.height[:] = np.where(rng.random(grid.shape) < 0.9, rng.uniform(-0.5, 2.0, grid.shape), np.nan)
    return floor


def test_lines_of_sight_test_the_blockers_of_their_window_only_and_see_the_same():
    rng = np.random.default_rng(11)
    grid = GridSpec(0.05, 0.0, 0.0, (160, 140))
    for trial in range(40):
        floor = _cluttered_floor(rng, grid)
        distance = np.where(rng.random(grid.shape) < 0.7, rng.uniform(0.0, 9.0, grid.shape), np.inf)
        x, z = rng.uniform(0.3, 6.7, 2)
        half, bottom = rng.uniform(0.05, 0.6), rng.uniform(0.0, 1.2)
        node = ObjectNode(trial, "chair", np.array([x, bottom + 0.3, z]), np.array([x - half, bottom, z - half]),
                          np.array([x + half, bottom + 0.6, z + half]), 0.8, 1)
        centre = np.array(grid.world_to_cell(x, z))
        cells = [tuple(int(v) for v in np.clip(centre + rng.integers(-40, 41, 2), 0, np.array(grid.shape) - 1))
                 for _ in range(25)]
        with fast_paths.references():
            expected = ([sees(floor, node, cell) for cell in cells], view_cell(node, floor, distance, 1.0))
        assert ([sees(floor, node, cell) for cell in cells], view_cell(node, floor, distance, 1.0)) == expected
