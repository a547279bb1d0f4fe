"""Region grouping on hand-made layouts: walls split groups, doorways do not merge them, n_min, stable ids.

The layout helpers here are shared by the other scene-graph tests.
"""

from __future__ import annotations

import numpy as np
import pytest

from sgnav.grid import GridSpec
from sgnav.scene_graph.graph import HierarchicalSceneGraph, SceneGraphConfig
from sgnav.scene_graph.regions import (
    cluster_links,
    corridor_wall_cells,
    match_region_ids,
    minimum_area_rectangle,
    wall_normals,
)
from sgnav.types import ObjectNode

RES = 0.05
GRID = GridSpec(resolution=RES, origin_x=0.0, origin_z=0.0, shape=(120, 200))  # 10 m (x) by 6 m (z)
WALL_HEIGHT = 1.6  # the mapping caps heights there


def open_floor() -> np.ndarray:
    """Height map of an explored, empty floor [m]."""
    return np.zeros(GRID.shape, np.float32)


def add_wall_x(heights: np.ndarray, x: float, door: tuple[float, float] | None = None, thickness: float = 0.1):
    """A wall along z at world ``x`` [m], optionally with a door opening ``(z_from, z_to)`` [m]."""
    col0, col1 = int(round((x - thickness / 2) / RES)), int(round((x + thickness / 2) / RES))
    heights[:, col0:col1] = WALL_HEIGHT
    if door is not None:
        heights[int(round(door[0] / RES)) : int(round(door[1] / RES)), col0:col1] = 0.0
    return heights


class Counter:
    """A captioner that counts its calls and answers by the first label (fake, tests only)."""

    uses_frames = False

    def __init__(self):
        self.calls = 0

    def caption(self, labels, frames=()):
        self.calls += 1
        return {"bedroom" if "bed" in labels else "bathroom": 0.7, "hallway": 0.2, "unknown": 0.1}


def node(node_id: int, category: str, x: float, z: float, size: float = 0.4, confidence: float = 0.8, floor=0):
    half = size / 2
    return ObjectNode(
        node_id=node_id,
        category=category,
        center=np.array([x, 0.5, z]),
        extent_min=np.array([x - half, 0.0, z - half]),
        extent_max=np.array([x + half, 1.0, z + half]),
        confidence=confidence,
        num_detections=1,
        frames=[node_id],
        frame_scores={node_id: confidence},
        floor=floor,
    )


def grouped(objects, heights, config=None) -> list[set[int]]:
    graph = HierarchicalSceneGraph(Counter(), config)
    graph.update(objects, heights, GRID, floor=0, step=0)
    return sorted((set(r.object_ids) for r in graph.regions.values()), key=min)


LEFT = [node(0, "bed", 3.0, 3.0), node(1, "nightstand", 4.0, 2.5), node(2, "lamp", 4.3, 3.4)]
RIGHT = [node(3, "toilet", 5.8, 3.0), node(4, "sink", 6.6, 2.6), node(5, "towel", 6.5, 3.6)]


def test_a_wall_between_two_groups_makes_two_regions():
    heights = add_wall_x(open_floor(), 5.0)
    assert grouped(LEFT + RIGHT, heights) == [{0, 1, 2}, {3, 4, 5}]


def test_without_the_wall_the_close_groups_merge():
    assert grouped(LEFT + RIGHT, open_floor()) == [{0, 1, 2, 3, 4, 5}]


def test_a_doorway_does_not_merge_the_rooms():
    # Objects 1.5 m apart, the segment between them passes through the middle of a 0.9 m door.
    heights = add_wall_x(open_floor(), 5.0, door=(2.55, 3.45))
    left = LEFT + [node(6, "chair", 4.25, 3.0)]
    right = RIGHT + [node(7, "plant", 5.75, 3.0)]
    assert grouped(left + right, heights) == [{0, 1, 2, 6}, {3, 4, 5, 7}]


def test_a_wide_opening_is_no_wall():
    heights = add_wall_x(open_floor(), 5.0, door=(0.5, 5.5))
    assert grouped(LEFT + RIGHT, heights) == [{0, 1, 2, 3, 4, 5}]


def test_objects_along_the_same_wall_stay_linked():
    heights = add_wall_x(open_floor(), 5.0)
    along = [node(0, "cabinet", 4.65, 0.8, size=0.3), node(1, "cabinet", 4.65, 2.3, size=0.3),
             node(2, "cabinet", 4.65, 3.8, size=0.3)]
    assert grouped(along, heights) == [{0, 1, 2}]


def test_links_longer_than_d_max_are_cut():
    spread = [node(0, "sofa", 1.0, 1.0), node(1, "table", 2.0, 1.0), node(2, "tv_monitor", 3.0, 1.0),
              node(3, "chair", 6.0, 1.0), node(4, "chair", 7.0, 1.0), node(5, "table", 8.0, 1.0)]
    assert grouped(spread, open_floor()) == [{0, 1, 2}, {3, 4, 5}]
    assert grouped(spread, open_floor(), SceneGraphConfig(max_link_distance=3.5)) == [set(range(6))]


def test_n_min_clusters_only_become_regions_with_enough_objects():
    pair = [node(0, "sofa", 1.0, 1.0), node(1, "table", 1.8, 1.0)]
    far_trio = [node(2, "bed", 8.0, 4.0), node(3, "lamp", 8.5, 4.5), node(4, "nightstand", 8.8, 3.8)]
    assert grouped(pair + far_trio, open_floor()) == [{2, 3, 4}]
    assert grouped(pair + far_trio, open_floor(), SceneGraphConfig(min_region_objects=2)) == [{0, 1}, {2, 3, 4}]
    assert grouped(far_trio, open_floor(), SceneGraphConfig(min_region_objects=4)) == []


def test_a_lone_stair_is_a_region():
    assert grouped([node(0, "stairs", 2.0, 2.0, size=1.0)], open_floor()) == [{0}]


def walls_of(heights: np.ndarray, threshold: float = 1.2) -> np.ndarray:
    return np.any(wall_normals(heights, threshold) != 0, axis=-1)


def test_walls_threshold_the_height_gradient():
    heights = open_floor()
    heights[:, 50:] = 1.0  # a 1.0 m step (a counter top) is not a wall
    heights[:, 100:] = 2.3  # a further 1.3 m step is
    heights[:, 150:] = np.nan  # unknown: never a wall, but a floor-level neighbour
    walls = walls_of(heights)
    assert not walls[:, :98].any()
    assert walls[:, 99:101].all()
    assert not walls[:, 102:149].any()
    assert walls[:, 149].all() and not walls[:, 150:].any()
    heights[:, 100:150] = 1.0
    assert not walls_of(heights)[:, 102:].any()  # a low surface next to unknown space is no wall


def test_corridor_counts_walls_that_cross_the_segment_only():
    heights = np.zeros((40, 80), np.float32)
    heights[8:10, :] = WALL_HEIGHT  # a wall 5 cells beside a horizontal segment, along it
    ignore = np.array([-1, -1, -1, -1])

    def count():
        return corridor_wall_cells(wall_normals(heights, 1.2), 15.0, 5.0, 15.0, 70.0, 12,
                                   ignore, ignore, 10**6)

    assert count() == 0
    heights[:, 40:42] = WALL_HEIGHT  # a wall crossed head-on counts its thickness times the corridor width
    assert count() >= 60  # 4 flagged columns x 25 cells, less the junction with the first wall
    before = count()
    ignore_crossing = np.array([0, 39, 38, 43])
    assert corridor_wall_cells(wall_normals(heights, 1.2), 15.0, 5.0, 15.0, 70.0, 12,
                               ignore_crossing, ignore, 10**6) < before


def test_region_ids_follow_the_largest_overlap():
    previous = {7: frozenset({1, 2, 3}), 9: frozenset({10, 11, 12})}
    clusters = [frozenset({10, 11, 12, 13}), frozenset({1, 2}), frozenset({3, 20, 21}), frozenset({30, 31, 32})]
    ids, next_id = match_region_ids(clusters, previous, next_id=12)
    assert ids == [9, 7, 12, 13]
    assert next_id == 14


def test_cluster_links_components_largest_first():
    links = np.array([[0, 1], [3, 4], [4, 5]])
    assert cluster_links(6, links) == [[3, 4, 5], [0, 1], [2]]


@pytest.mark.parametrize("angle", [0.0, 0.3, 1.0])
def test_minimum_area_rectangle_fits_a_rotated_rectangle(angle):
    rectangle = np.array([[0, 0], [4, 0], [4, 1], [0, 1]], float)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    points = np.vstack([rectangle, [[2, 0.5], [1, 0.2]]]) @ rotation.T
    corners = minimum_area_rectangle(points)
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    assert sorted(sides.round(6)) == [1.0, 1.0, 4.0, 4.0]
