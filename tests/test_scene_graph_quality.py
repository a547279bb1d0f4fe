"""Region caption Recall@K / Precision@K against a hand-made ground truth."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from sgnav.scene_graph import HierarchicalSceneGraph, RegionNode
from sgnav.scene_graph.quality import aggregate_caption_quality, caption_quality, region_caption_quality
from tests.test_scene_graph_regions import GRID, LEFT, RIGHT, Counter, add_wall_x, node, open_floor


@dataclass(frozen=True)
class Room:
    room_id: int
    type: str
    x_min: float
    x_max: float
    floor: int = 0


class GroundTruth:
    """Three rooms side by side along x (fake, tests only)."""

    rooms = (
        Room(0, "bedroom", 0.0, 5.0),
        Room(1, "bathroom", 5.0, 8.0),
        Room(2, "kitchen", 8.0, 10.0),
        Room(3, "bedroom", 0.0, 10.0, floor=1),  # on a floor the agent never reached
        Room(4, "gym", 10.0, 12.0),  # no object seen there
    )

    def room_at(self, position):
        return next((r for r in self.rooms if r.floor == 0 and r.x_min <= position[0] < r.x_max), None)


def region(region_id, x, caption):
    return RegionNode(region_id, 0, (), np.array([x, 0.5, 3.0]), np.empty((0, 2)), caption, 0.8)


def judge(regions, rooms_seen):
    gt = GroundTruth()
    return caption_quality(regions, gt.room_at, rooms_seen, lambda r: r.type, lambda r: r.room_id)


def test_precision_and_recall_follow_the_docstring_matching():
    rooms = GroundTruth.rooms[:3]
    regions = [
        region(0, 2.0, {"bedroom": 0.6, "hallway": 0.3, "bathroom": 0.1}),  # right at 1
        region(1, 4.0, {"hallway": 0.5, "bedroom": 0.4, "unknown": 0.1}),  # same room, right at 3 only
        region(2, 6.0, {"kitchen": 0.5, "laundry room": 0.3, "bathroom": 0.2}),  # right at 3 only
        region(3, 13.0, {"bedroom": 1.0}),  # centre in no room: never right
    ]
    row = judge(regions, rooms)
    assert row["region_p@1"] == pytest.approx(1 / 4) and row["region_p@3"] == pytest.approx(3 / 4)
    assert row["region_r@1"] == pytest.approx(1 / 3) and row["region_r@3"] == pytest.approx(2 / 3)
    assert row["region_n"] == 4 and row["region_rooms_seen"] == 3
    assert row["region_correct@3"] == 3 and row["region_rooms_found@3"] == 2


def test_empty_graph_gives_nan_ratios_and_zero_counts():
    row = judge([], [])
    assert math.isnan(row["region_p@1"]) and math.isnan(row["region_r@3"]) and row["region_n"] == 0


def test_run_level_figures_are_micro_averages():
    rooms = GroundTruth.rooms[:3]
    good = judge([region(0, 2.0, {"bedroom": 1.0})], rooms[:1])
    bad = judge([region(0, 6.0, {"bedroom": 1.0}), region(1, 9.0, {"bedroom": 1.0})], rooms[1:])
    run = aggregate_caption_quality([good, bad])
    assert run["region_p@1"] == pytest.approx(1 / 3) and run["region_r@1"] == pytest.approx(1 / 3)


def test_region_caption_quality_of_a_graph_counts_rooms_with_objects_as_seen():
    graph = HierarchicalSceneGraph(Counter())
    kitchen_lone = node(9, "oven", 9.0, 1.0)  # seen, but no region: lowers recall
    graph.update(LEFT + RIGHT + [kitchen_lone], add_wall_x(open_floor(), 5.0), GRID, floor=0, step=0)
    row = region_caption_quality(graph, GroundTruth())
    assert row["region_rooms_seen"] == 3 and row["region_n"] == 2
    assert row["region_p@1"] == 1.0 and row["region_r@1"] == pytest.approx(2 / 3)


def test_recall_over_the_visited_floors_counts_unseen_rooms():
    graph = HierarchicalSceneGraph(Counter())
    graph.update(LEFT + RIGHT, add_wall_x(open_floor(), 5.0), GRID, floor=0, step=0)
    assert region_caption_quality(graph, GroundTruth())["region_rooms_seen"] == 2
    floors = region_caption_quality(graph, GroundTruth(), rooms="floors")
    assert floors["region_rooms_seen"] == 4 and floors["region_r@1"] == pytest.approx(2 / 4)
