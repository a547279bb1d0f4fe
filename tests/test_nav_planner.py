"""The ``fmm`` planner: distance fields, descent paths, and driving a kinematic agent to a goal."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import ndimage

from sgnav.errors import ConfigError
from sgnav.grid import GridSpec
from sgnav.mapping import segment_clear
from sgnav.schema import validate_config
from sgnav.testing import HABITAT_OBJECTNAV, apply_action
from sgnav.types import Action, Pose
from sgnav_plugins.fmm_planner import (
    FmmPlanner,
    FmmPlannerConfig,
    descend,
    fmm_distance,
    heading_error,
    lookahead_index,
)
from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv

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


def test_at_a_pinch_the_planner_heads_a_forward_move_along_the_path():
    # a one-cell corridor that squeezes round a corner next to the agent: no later point is in a clear line
    path = np.array([(10, 10), (11, 9), (10, 8), (9, 8), (8, 8), (7, 8), (6, 8), (5, 8), (4, 8)])
    corridor = np.zeros((20, 20), bool)
    corridor[path[:, 0], path[:, 1]] = True
    assert lookahead_index(path, corridor, 30.0, 0.0) == 1  # string pulling alone: the cell beside the agent
    assert lookahead_index(path, corridor, 30.0, 5.0) == 7  # the first point a 5-cell move away
    open_floor = np.ones((20, 20), bool)
    assert lookahead_index(path, open_floor, 30.0, 5.0) == len(path) - 1  # in the open: the farthest seen


def test_heading_error_sign_follows_yaw_convention():
    pose = Pose((3.0, 0.0, 3.0), 0.0)  # looking along -z
    left = GRID.world_to_cell(2.0, 3.0)  # -x is to the left when looking along -z
    assert heading_error(pose, GRID, left) == pytest.approx(np.pi / 2, abs=0.05)
    ahead = GRID.world_to_cell(3.0, 1.0)
    assert heading_error(pose, GRID, ahead) == pytest.approx(0.0, abs=0.05)


def test_planner_drives_around_an_obstacle_to_the_goal():
    planner = FmmPlanner(FmmPlannerConfig(), HABITAT_OBJECTNAV)
    walls = ~wall_with_gap()
    traversable = wall_with_gap(clearance=3)  # the agent's radius away from the wall
    goal = np.array([20, 100])
    pose, steps = drive(planner, traversable, Pose((1.0, 0.0, 1.0), 0.0), goal, walls=walls)
    assert pose.position[0] > 3.0  # it crossed the wall through the gap
    assert steps < 120


MAP_MARGIN_CELLS = 2  # the map keeps 10 cm off the simulator's navigable edge, as the agent's inflated map does


def start_and_goal_behind_a_wall(truth, traversable: np.ndarray, level: int):
    """A room centre cell and the nearest traversable cell of another room 2 - 4 m away whose geodesic over
    ``traversable`` is 1.3 to 2.5 times the straight line (a wall in between, a door not far off), and at least
    1.3 times over the simulator's navigable cells too (no shortcut the agent could find walking)."""
    grid = truth.grid
    for room in sorted((r for r in truth.rooms if r.floor == level), key=lambda r: r.room_id):
        start = tuple(int(v) for v in grid.world_to_cell(*room.center))
        if not traversable[start]:
            continue
        field = fmm_distance(traversable, start, grid.resolution)
        walkable = fmm_distance(truth.navigable[level], start, grid.resolution)
        rows, cols = np.nonzero(np.isfinite(field) & traversable)
        x, z = grid.cell_to_world(rows, cols)
        straight = np.hypot(x - room.center[0], z - room.center[1])
        elsewhere = np.array([not room.contains(a, b) for a, b in zip(x, z)])
        detour = field[rows, cols] / np.maximum(straight, 1e-9)
        behind_a_wall = elsewhere & (straight >= 2.0) & (straight <= 4.0) & (detour >= 1.3) & (detour <= 2.5)
        behind_a_wall &= walkable[rows, cols] >= 1.3 * straight
        candidates = np.flatnonzero(behind_a_wall)
        if len(candidates):
            best = candidates[np.argmin(straight[candidates])]
            return start, (int(rows[best]), int(cols[best]))
    raise AssertionError(f"no room of house {truth.house.seed} has a goal behind a wall")


@pytest.fixture(scope="module")
def one_floor_houses():
    return ProcHouseEnv(ProcHouseConfig(num_houses=3, episodes_per_house=1, min_floors=1, max_floors=1))


@pytest.mark.parametrize("house", range(3))
def test_planner_reaches_a_goal_behind_a_wall_in_the_simulator(one_floor_houses, house):
    env = one_floor_houses
    env.reset(env.episodes()[house].episode_id)
    truth = env.ground_truth()
    grid, navigable = truth.grid, truth.navigable[0]
    traversable = ndimage.binary_erosion(navigable, iterations=MAP_MARGIN_CELLS)
    start, goal = start_and_goal_behind_a_wall(truth, traversable, 0)
    assert not segment_clear(navigable, *start, *goal)  # the straight line crosses a wall
    x, z = grid.cell_to_world(*start)
    env.position, env.level, env.yaw = (float(x), truth.floors[0].base_height, float(z)), 0, 0.0
    obs = env.observe()
    goal_x, goal_z = grid.cell_to_world(*goal)
    straight = math.hypot(goal_x - x, goal_z - z)
    planner = FmmPlanner(FmmPlannerConfig(), HABITAT_OBJECTNAV)
    for _ in range(120):
        if math.hypot(goal_x - obs.pose.position[0], goal_z - obs.pose.position[2]) <= 0.3:
            break
        # as the agent does: the navigable cells around it are open (it stands there)
        row, col = grid.world_to_cell(obs.pose.position[0], obs.pose.position[2])
        here = traversable.copy()
        here[row - 4 : row + 5, col - 4 : col + 5] |= navigable[row - 4 : row + 5, col - 4 : col + 5]
        obs = env.step(planner.act(here, grid, obs.pose, goal, obs.collided))
    else:
        raise AssertionError(f"goal {goal} not reached in 120 steps, ended at {obs.pose.position}")
    assert env.path_length > 1.2 * straight  # it went around the wall


def test_unreachable_goal_gives_none_and_blocked_moves_recover():
    planner = FmmPlanner(FmmPlannerConfig(recovery_turns=2), HABITAT_OBJECTNAV)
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
    planner = FmmPlanner(FmmPlannerConfig(), HABITAT_OBJECTNAV)
    traversable = wall_with_gap()
    first = planner.distance_field(traversable, (20, 20), 0.05, map_key=("floor", 1))
    traversable[:] = True  # changed, but under the same key: the cached field is returned
    assert planner.distance_field(traversable, (20, 20), 0.05, map_key=("floor", 1)) is first
    assert planner.distance_field(traversable, (20, 20), 0.05, map_key=("floor", 2)) is not first


def test_forward_tolerance_outside_its_range_is_a_config_error():
    with pytest.raises(ConfigError, match="forward_tolerance"):
        validate_config(FmmPlannerConfig, {"forward_tolerance": 1.2}, "planner")


def test_path_query_runs_from_the_source_through_the_gap_to_the_goal():
    planner = FmmPlanner(FmmPlannerConfig(), HABITAT_OBJECTNAV)
    traversable = wall_with_gap()
    path = planner.path(traversable, (20, 20), (20, 100), 0.05, map_key="k")
    assert tuple(path[0]) == (20, 20) and tuple(path[-1]) == (20, 100)
    assert np.all(np.abs(np.diff(path, axis=0)) <= 1)  # 8-connected steps
    assert traversable[path[:, 0], path[:, 1]].all()
    traversable[90:, 55:66] = False  # close the gap
    assert planner.path(traversable, (20, 20), (20, 100), 0.05, map_key="closed").shape == (0, 2)


def test_the_planner_turns_in_the_task_s_turn_steps():
    """The forward tolerance is a share of the env's turn: 0.6 x 30 = 18 deg, 0.6 x 15 = 9 deg."""
    open_map = np.ones(GRID.shape, bool)
    pose = Pose((3.0, 0.0, 3.0), 0.0)  # looking along -z
    bearing = np.deg2rad(12)  # to the left, 1.2 m away
    goal = GRID.world_to_cell(3.0 - 1.2 * np.sin(bearing), 3.0 - 1.2 * np.cos(bearing))
    habitat = FmmPlanner(FmmPlannerConfig(), HABITAT_OBJECTNAV)
    fine = FmmPlanner(FmmPlannerConfig(), dataclasses.replace(HABITAT_OBJECTNAV, turn_angle=15.0))
    assert habitat.act(open_map, GRID, pose, goal, map_key=1) == Action.MOVE_FORWARD
    assert fine.act(open_map, GRID, pose, goal, map_key=1) == Action.TURN_LEFT
