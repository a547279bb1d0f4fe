"""Mapping: depth -> points -> world -> per-floor maps, on hand-made depth frames."""

import numpy as np
import pytest

from sgnav.errors import ConfigError
from sgnav.mapping import (
    FloorMap,
    FloorMaps,
    MappingConfig,
    camera_to_world,
    depth_to_camera_points,
    grid_around,
    update_floor_map,
)
from sgnav.schema import validate_config
from sgnav.testing import Box, BoxWorld, room
from sgnav.types import CameraIntrinsics, Observation, Pose

INTRINSICS = CameraIntrinsics.from_hfov(64, 48, 79.0)


def observation(depth, pose, semantic=None, intrinsics=INTRINSICS):
    return Observation(
        rgb=np.zeros((*depth.shape, 3), np.uint8),
        depth=depth.astype(np.float32),
        pose=pose,
        gps=np.zeros(2, np.float32),
        compass=0.0,
        goal_category="chair",
        intrinsics=intrinsics,
        step=0,
        semantic=semantic,
    )


def test_centre_pixel_lands_straight_ahead_at_its_depth():
    k = CameraIntrinsics.from_hfov(65, 49, 90.0)  # odd size: an exact centre pixel
    depth = np.full((49, 65), 2.0)
    points = depth_to_camera_points(depth, k, np.array([24]), np.array([32]))
    np.testing.assert_allclose(points, [[0.0, 0.0, -2.0]], atol=1e-6)
    # a pixel at the right edge of a 90 degree camera lies 45 degrees to the right: x == depth
    edge = depth_to_camera_points(depth, k, np.array([24]), np.array([64]))
    assert edge[0, 0] == pytest.approx(2.0 * 32 / k.fx)


@pytest.mark.parametrize(
    "yaw, expected_xz",
    [(0.0, (0.0, -2.0)), (np.pi / 2, (-2.0, 0.0)), (-np.pi / 2, (2.0, 0.0)), (np.pi, (0.0, 2.0))],
)
def test_yaw_turns_left_and_camera_height_is_added(yaw, expected_xz):
    pose = Pose((1.0, 0.5, 1.0), yaw, camera_height=0.88)
    world = camera_to_world(np.array([[0.0, 0.0, -2.0]], np.float32), pose)
    np.testing.assert_allclose(world[0], [1.0 + expected_xz[0], 0.5 + 0.88, 1.0 + expected_xz[1]], atol=1e-5)


def test_pitch_up_raises_points_ahead():
    pose = Pose((0.0, 0.0, 0.0), 0.0, pitch=np.deg2rad(30), camera_height=1.0)
    world = camera_to_world(np.array([[0.0, 0.0, -2.0]], np.float32), pose)
    np.testing.assert_allclose(world[0], [0.0, 1.0 + 2.0 * np.sin(np.deg2rad(30)), -2.0 * np.cos(np.deg2rad(30))], atol=1e-5)


def test_wall_ahead_becomes_occupancy_and_the_floor_before_it_explored():
    world = BoxWorld(room(6.0, 6.0))
    pose = Pose((3.0, 0.0, 4.0), 0.0)  # looking along -z at the wall z = 0, 4 m away
    intrinsics = CameraIntrinsics.from_hfov(160, 120, 79.0)  # 4 cm per pixel at the wall: no gaps
    depth, _ = world.render(pose, intrinsics)
    config = MappingConfig(pixel_stride=1)
    grid = grid_around(3.0, 3.0, config)
    floor = FloorMap.empty(0, 0.0, grid, config.clearance(0.18))
    result = update_floor_map(floor, observation(depth, pose, intrinsics=intrinsics), config)
    assert result.num_points > 0
    wall_row, left_col = grid.world_to_cell(1.0, -0.01)
    _, right_col = grid.world_to_cell(5.0, -0.01)
    occupied_rows, _ = np.nonzero(floor.occupancy[:, left_col:right_col])
    assert set(occupied_rows) <= {int(wall_row), int(wall_row) + 1}  # only the back wall's face, at z ~ 0
    assert floor.occupancy[wall_row:wall_row + 2, left_col:right_col].any(axis=0).all()
    ahead = grid.world_to_cell(3.0, 2.0)
    behind_wall = grid.world_to_cell(3.0, -1.0)
    behind_agent = grid.world_to_cell(3.0, 5.0)
    assert floor.explored[ahead] and not floor.occupancy[ahead]
    assert not floor.explored[behind_wall]
    assert not floor.explored[behind_agent]
    # the floor just in front of the feet is below the camera's view, yet explored through the view fan
    assert floor.explored[grid.world_to_cell(3.0, 3.5)]
    assert floor.navigable()[ahead]
    near_wall = grid.world_to_cell(3.0, 0.1)  # within the agent radius of the wall
    assert not floor.navigable()[near_wall]


def test_height_map_records_a_box_top_relative_to_the_floor_base():
    world = BoxWorld([Box((-0.5, 1.0, -2.5), (0.5, 1.4, -2.0))], floor_height=1.0)  # an upper floor at y = 1
    pose = Pose((0.0, 1.0, 0.0), 0.0)
    intrinsics = CameraIntrinsics.from_hfov(160, 120, 79.0)
    depth, _ = world.render(pose, intrinsics)
    config = MappingConfig(pixel_stride=1)
    floor = FloorMap.empty(0, 1.0, grid_around(0.0, 0.0, config), config.clearance(0.18))
    update_floor_map(floor, observation(depth, pose, intrinsics=intrinsics), config)
    r0, c0 = floor.grid.world_to_cell(-0.45, -2.45)
    r1, c1 = floor.grid.world_to_cell(0.45, -2.05)
    assert np.nanmax(floor.height[r0:r1, c0:c1]) == pytest.approx(0.4, abs=0.01)
    assert floor.height[floor.grid.world_to_cell(0.0, -1.5)] == pytest.approx(0.0, abs=0.02)
    assert floor.occupancy[r0:r1, c0:c1].mean() > 0.3  # 0.4 m is in the obstacle band
    assert not floor.occupancy[floor.grid.world_to_cell(0.0, -1.5)]


def upper_floor_across_a_stair_opening(drop_at: str) -> FloorMap:
    """The map of an upper floor (a 0.1 m slab, its top at y = 3) from a frame at z = 4 looking along -z across
    its stair opening (z 1 to 3) at the floor below's wall (z = -0.5), which stands under the slab beyond; a rail
    along the opening's far edge hides that slab's top near the wall."""
    slab_near = Box((-3.0, 2.9, 3.0), (3.0, 3.0, 6.0))
    slab_far = Box((-3.0, 2.9, -3.0), (3.0, 3.0, 1.0))
    rail = Box((-3.0, 3.0, 0.9), (3.0, 3.5, 1.0))
    wall_below = Box((-3.0, 0.0, -0.6), (3.0, 2.9, -0.5))
    world = BoxWorld([slab_near, slab_far, rail, wall_below])
    pose = Pose((0.0, 3.0, 4.0), 0.0)
    intrinsics = CameraIntrinsics.from_hfov(160, 120, 79.0)
    depth, _ = world.render(pose, intrinsics)
    config = MappingConfig(pixel_stride=1, drop_at=drop_at)
    floor = FloorMap.empty(1, 3.0, grid_around(0.0, 2.0, config), config.clearance(0.18))
    update_floor_map(floor, observation(depth, pose, intrinsics=intrinsics), config)
    return floor


def test_a_drop_blocks_the_opening_its_ray_passed_not_the_floor_above_where_it_landed():
    """Seen across a stair opening from the top of its flight, the floor below's wall lies under this floor's
    slab beyond the opening: ``drop_at=crossing`` blocks the opening's cells (where the rays passed the floor's
    level) and leaves the floor above the wall free, ``point`` blocks the wall's cells (a doorway up there
    would stay blocked)."""
    crossing, point = upper_floor_across_a_stair_opening("crossing"), upper_floor_across_a_stair_opening("point")
    grid = crossing.grid
    (r0, c0), (r1, c1) = grid.world_to_cell(-0.5, -0.6), grid.world_to_cell(0.5, -0.45)
    above_wall = (slice(int(r0), int(r1) + 1), slice(int(c0), int(c1) + 1))
    assert np.nanmax(point.height[above_wall]) < -0.3  # the wall's points: a drop where they landed
    assert point.occupancy[above_wall].any()
    assert not crossing.occupancy[above_wall].any()
    np.testing.assert_array_equal(crossing.height, point.height)  # heights stay where the points landed
    (h0, _), (h1, _) = grid.world_to_cell(0.0, 1.05), grid.world_to_cell(0.0, 2.95)
    opening = (slice(int(h0), int(h1) + 1), slice(int(c0), int(c1) + 1))
    assert crossing.occupancy[opening].sum() > point.occupancy[opening].sum()
    rows, _ = np.nonzero(crossing.occupancy & ~point.occupancy)
    x_rows = grid.world_to_cell(0.0, 1.0)[0], grid.world_to_cell(0.0, 3.0)[0]
    assert len(rows) and x_rows[0] <= rows.min() and rows.max() <= x_rows[1]  # every crossing inside the opening
    # the crossings are holes: they block the way but hide nothing (a look into the opening sees past them)
    assert not point.holes.any() and (crossing.holes >= (crossing.occupancy & ~point.occupancy)).all()
    assert not (crossing.standing_obstacles() & crossing.holes).any()
    np.testing.assert_array_equal(point.standing_obstacles(), point.obstacles())


def test_floor_maps_persist_when_the_agent_leaves_a_floor():
    config = MappingConfig()
    floors = FloorMaps(grid_around(0.0, 0.0, config), config, start_height=0.0, clearance=config.clearance(0.18))
    shape = floors.grid.shape
    floors.active.record_cells(np.eye(shape[0], dtype=bool), np.zeros(shape, np.float32), np.zeros(shape, bool))
    upstairs = floors.enter_floor(3.0)
    assert upstairs.index == 1 and not upstairs.explored.any()
    back = floors.enter_floor(0.1)
    assert back.index == 0 and back.explored[10, 10]


def test_bad_mapping_values_are_config_errors():
    with pytest.raises(ConfigError, match="obstacle_max_height"):
        validate_config(MappingConfig, {"obstacle_min_height": 1.0, "obstacle_max_height": 0.5}, "agent.mapping")
    with pytest.raises(ConfigError, match="pixel_stride"):
        validate_config(MappingConfig, {"pixel_stride": 0}, "agent.mapping")
    with pytest.raises(ConfigError, match="drop_at.*point, crossing"):
        validate_config(MappingConfig, {"drop_at": "below"}, "agent.mapping")
