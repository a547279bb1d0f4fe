"""Frontier detection on known, hand-made maps; 2.5D traversability of a staircase."""

import numpy as np
import pytest

from sgnav.frontiers import detect_frontiers
from sgnav.grid import GridSpec
from sgnav.traversability import gradient_map, traversable_map
from sgnav_plugins.fmm_planner import fmm_distance

GRID = GridSpec(0.05, 0.0, 0.0, (100, 100))


def corridor_map():
    """Explored room rows 20-60, cols 20-60; walls on three sides; the east side (col 61+) is open, unknown."""
    explored = np.zeros(GRID.shape, bool)
    explored[20:61, 20:61] = True
    navigable = np.zeros(GRID.shape, bool)
    navigable[24:57, 24:61] = True  # walls at the north, south and west, open to the east
    return navigable, explored


def test_one_frontier_on_the_open_side_with_a_reachable_waypoint():
    navigable, explored = corridor_map()
    distance = fmm_distance(navigable, (40, 30), GRID.resolution)
    frontiers = detect_frontiers(navigable, explored, distance, GRID, base_height=0.0, min_size=5)
    assert len(frontiers) == 1
    frontier = frontiers[0]
    assert set(frontier.cells[:, 1]) == {60}  # the cells next to the unknown column 61
    assert frontier.size == 33
    assert frontier.cell == (40, 60)  # nearest to the cluster's centroid
    assert frontier.distance == pytest.approx(30 * 0.05, rel=0.05)
    x, z = GRID.cell_to_world(40, 60)
    assert frontier.position == pytest.approx((x, 0.0, z))


def test_tiny_clusters_and_unreachable_frontiers_are_dropped():
    navigable, explored = corridor_map()
    explored[40, 40] = navigable[40, 40] = False  # a one-cell hole in the room: a frontier of 4 cells
    island = np.zeros_like(navigable)
    island[80:90, 80:90] = True  # explored and navigable, but not connected to the agent
    navigable |= island
    explored[78:92, 78:92] = True
    explored[85, 91] = False
    distance = fmm_distance(navigable, (30, 30), GRID.resolution)
    frontiers = detect_frontiers(navigable, explored, distance, GRID, base_height=0.0, min_size=5)
    assert [f.cell[1] for f in frontiers] == [60]


def test_staircase_is_traversable_and_a_wall_is_not():
    height = np.zeros((60, 60), np.float32)
    for step in range(8):  # 0.17 m rise every 6 cells (0.3 m run) along the rows
        height[10 + 6 * step : 16 + 6 * step, 20:40] = 0.17 * (step + 1)
    height[58:, 20:40] = 0.17 * 8  # the upper landing
    height[10:58, 40:43] = 2.5  # a wall beside the stairs
    height[10:58, 17:20] = 2.5
    height[:, 50:] = np.nan  # unobserved
    gradient = gradient_map(height)
    assert np.nanmax(gradient[12:55, 22:38]) == pytest.approx(0.17, abs=1e-5)
    assert np.isnan(gradient[0, 55])
    traversable = traversable_map(height, np.zeros_like(height, bool), 0.3, clearance_cells=3.6)
    assert traversable[5:55, 26:34].all()  # up the middle of the stairs
    assert not traversable[10:58, 37:46].any()  # the wall and the agent's clearance from it
    assert not traversable[:, 52:].any()  # unknown beyond the 2-cell gap fill
    distance = fmm_distance(traversable, (5, 30), 0.05)
    assert np.isfinite(distance[55, 30])  # the top of the stairs is reachable from the bottom
    assert distance[55, 30] == pytest.approx(50 * 0.05, rel=0.05)


def test_treads_seen_only_by_their_risers_still_connect():
    height = np.zeros((60, 30), np.float32)
    for step in range(8):
        height[10 + 6 * step : 16 + 6 * step, :] = 0.17 * (step + 1)
        height[12 + 6 * step : 15 + 6 * step, :] = np.nan  # the middle of each tread was never seen
    height[58:, :] = 0.17 * 8
    distance = fmm_distance(traversable_map(height, np.zeros_like(height, bool), 0.3, 2), (3, 15), 0.05)
    assert np.isfinite(distance[57, 15])
    no_fill = traversable_map(height, np.zeros_like(height, bool), 0.3, 2, gap_cells=0)
    assert not np.isfinite(fmm_distance(no_fill, (3, 15), 0.05)[57, 15])


def test_a_step_higher_than_the_threshold_blocks():
    height = np.zeros((30, 30), np.float32)
    height[15:, :] = 0.45  # a chair seat high ledge
    traversable = traversable_map(height, np.zeros_like(height, bool), 0.3, clearance_cells=2)
    distance = fmm_distance(traversable, (2, 15), 0.05)
    assert not np.isfinite(distance[25, 15])
