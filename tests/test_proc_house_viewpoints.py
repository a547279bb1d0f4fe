"""Goal view points follow the habitat ObjectNav rule: navigable, near the object, on its floor, and it is in view."""

import math

import numpy as np
import pytest

from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv

VIEW_RADIUS = 1.0  # [m] habitat ObjectNav: horizontal distance from a view point to the object's bounding box
POINTS_PER_GOAL = 12  # view points rendered per goal object (a fixed random sample)
MIN_SEEN_SHARE = 0.9


@pytest.fixture(scope="module")
def env():
    return ProcHouseEnv(ProcHouseConfig(num_houses=2, episodes_per_house=2, min_floors=1, max_floors=2))


def episode_goals(env):
    """(ground truth, goal object, its house object) per goal of every episode, the env reset to that episode."""
    for info in env.episodes():
        env.reset(info.episode_id)
        truth = env.ground_truth()
        objects = {o.object_id: o for o in truth.objects}
        for goal in truth.goals:
            yield truth, goal, objects[goal.object_id]


def horizontal_gap(point, obj) -> float:
    """Horizontal distance [m] from a point to the object's bounding box (0 inside its footprint)."""
    gap_x = max(obj.bbox_min[0] - point[0], point[0] - obj.bbox_max[0], 0.0)
    gap_z = max(obj.bbox_min[2] - point[2], point[2] - obj.bbox_max[2], 0.0)
    return math.hypot(gap_x, gap_z)


def test_view_points_are_navigable_near_the_object_on_its_floor(env):
    checked = 0
    for truth, goal, obj in episode_goals(env):
        assert goal.floor == obj.floor and len(goal.view_points) > 0
        base = truth.floors[obj.floor].base_height
        for point in goal.view_points:
            row, col = truth.grid.world_to_cell(point[0], point[2])
            assert truth.navigable[obj.floor, row, col], f"view point {point} of object {obj.object_id}"
            assert point[1] == pytest.approx(base) == truth.height[obj.floor, row, col]
            assert horizontal_gap(point, obj) <= VIEW_RADIUS + 1e-9
            checked += 1
    assert checked > 100


def test_the_object_is_in_the_semantic_frame_seen_from_its_view_points(env):
    rng = np.random.default_rng(0)
    seen, rendered = 0, 0
    for _, goal, obj in episode_goals(env):
        sample = rng.choice(len(goal.view_points), min(POINTS_PER_GOAL, len(goal.view_points)), replace=False)
        for point in goal.view_points[sample]:
            # stand on the view point facing the object's centre (as an agent stopping there would)
            dx, dz = obj.center[0] - point[0], obj.center[2] - point[2]
            env.position = tuple(float(v) for v in point)
            env.level = obj.floor
            env.yaw = math.atan2(-dx, -dz)
            env.pitch = math.atan2(obj.center[1] - (point[1] + env.config.camera_height), math.hypot(dx, dz))
            obs = env.observe()
            seen += int(obj.object_id in obs.semantic)
            rendered += 1
    assert rendered > 50
    assert seen / rendered >= MIN_SEEN_SHARE, f"object in view from {seen} of {rendered} view points"
