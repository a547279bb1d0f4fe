"""The ``fmm`` planner: distance fields, descent paths, and driving a kinematic agent to a goal."""

import numpy as np
import pytest

from sgnav.errors import ConfigError
from sgnav.grid import GridSpec
from sgnav.schema import validate_config
from sgnav.types import Action, Pose
from tests.nav_world import apply_action
from sgnav_plugins.fmm_planner import FmmPlanner, FmmPlannerConfig, descend, fmm_distance, heading_error

GRID = GridSpec(0.05, 0.0, 0.0, (120, 120))


def wall_with_gap(clearance: int = 0):
    """Open 6 x 6 m square with a wall across x = 3 m, open only for z in [4.8, 5.6] m."""
    traversable = np.ones(GRID.shape, bool)
    traversable[:, 58 - clearance : 63 + clearance] = False
    traversable[96 + clearance : 112 - clearance, 58 - clearance : 63 + clearance] = True
    return traversable


def drive(planner, traversable, start: Pose, goal_cell, max_steps=300, walls=None):
    """Apply the planner's actions with habitat kinematics; a move into a ``walls`` cell is blocked."""
    walls = ~traversable if walls is None else walls
    pose, collided = start, False
    for step in range(max_steps):
        if np.hypot(*(np.array(GRID.world_to_cell(pose.position[0], pose.position[2])) - goal_cell)) <= 5:
            return pose, step
        # as the agent does: the cells around it that are not walls are open (it stands there)
        row, col = GRID.world_to_cell(pose.position[0], pose.position[2])
        here = traversable.copy()
        here[row - 4 : row + 5, col - 4 : col + 5] |= ~walls[row - 4 : row + 5, col - 4 : col + 5]
        action = planner.act(here, GRID, pose, goal_cell, collided, map_key=(step, "static"))
        if action not in (Action.TURN_LEFT, Action.TURN_RIGHT, Action.MOVE_FORWARD):
            raise AssertionError(f"unexpected action {action}")
        pose, collided = apply_action(pose, action, lambda x, z: walls[GRID.world_to_cell(x, z)])
    raise AssertionError(f"goal not reached in {max_steps} steps, ended at {pose.position}")


def test_distance_field_goes_around_the_wall():
    traversable = wall_with_gap()
    field = fmm_distance(traversable, (20, 20), GRID.resolution)
    assert field[20, 20] == 0.0
    assert not np.isfinite(field[50, 60])  # inside the wall
    straight = 80 * 0.05
    detour = np.hypot(3.0 - 1.0, 5.2 - 1.0) + np.hypot(5.0 - 3.0, 5.2 - 1.0)
    assert field[20, 100] > straight + 1.0
    assert field[20, 100] == pytest.approx(detour, rel=0.08)


def test_descent_path_ends_at_the_source_and_passes_the_gap():
    traversable = wall_with_gap()
    field = fmm_distance(traversable, (20, 20), GRID.resolution)
    path = descend(field, 20, 100, 1000)
    assert tuple(path[-1]) == (20, 20)
    crossing = path[(path[:, 1] >= 58) & (path[:, 1] < 63)]
    assert len(crossing) and (crossing[:, 0] >= 96).all()
    assert traversable[path[:, 0], path[:, 1]].all()


def test_heading_error_sign_follows_yaw_convention():
    pose = Pose((3.0, 0.0, 3.0), 0.0)  # looking along -z
    left = GRID.world_to_cell(2.0, 3.0)  # -x is to the left when looking along -z
    assert heading_error(pose, GRID, left) == pytest.approx(np.pi / 2, abs=0.05)
    ahead = GRID.world_to_cell(3.0, 1.0)
    assert heading_error(pose, GRID, ahead) == pytest.approx(0.0, abs=0.05)


def test_planner_drives_around_an_obstacle_to_the_goal():
    planner = FmmPlanner(FmmPlannerConfig())
    walls = ~wall_with_gap()
    traversable = wall_with_gap(clearance=3)  # the agent's radius away from the wall
    goal = np.array([20, 100])
    pose, steps = drive(planner, traversable, Pose((1.0, 0.0, 1.0), 0.0), goal, walls=walls)
    assert pose.position[0] > 3.0  # it crossed the wall through the gap
    assert steps < 120


def test_unreachable_goal_gives_none_and_blocked_moves_recover():
    planner = FmmPlanner(FmmPlannerConfig(recovery_turns=2))
    traversable = wall_with_gap()
    traversable[90:, 55:66] = False  # close the gap
    assert planner.act(traversable, GRID, Pose((1.0, 0.0, 1.0), 0.0), (20, 100), map_key=1) is None
    open_map = np.ones(GRID.shape, bool)
    pose = Pose((3.0, 0.0, 3.0), 0.0)
    ahead_left = GRID.world_to_cell(2.0, 1.0)  # the path lies to the left: recovery turns right, then steps
    actions = [planner.act(open_map, GRID, pose, ahead_left, collided=True, map_key=2)]
    actions += [planner.act(open_map, GRID, pose, ahead_left, map_key=2) for _ in range(2)]
    assert actions == [Action.TURN_RIGHT, Action.TURN_RIGHT, Action.MOVE_FORWARD]


def test_field_is_reused_for_the_same_map_key_and_source():
    planner = FmmPlanner(FmmPlannerConfig())
    traversable = wall_with_gap()
    first = planner.distance_field(traversable, (20, 20), 0.05, map_key=("floor", 1))
    traversable[:] = True  # changed, but under the same key: the cached field is returned
    assert planner.distance_field(traversable, (20, 20), 0.05, map_key=("floor", 1)) is first
    assert planner.distance_field(traversable, (20, 20), 0.05, map_key=("floor", 2)) is not first


def test_forward_tolerance_outside_its_range_is_a_config_error():
    with pytest.raises(ConfigError, match="forward_tolerance"):
        validate_config(FmmPlannerConfig, {"forward_tolerance": 40.0}, "planner")
