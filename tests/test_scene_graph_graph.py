"""The hierarchical scene graph's update rates, stable ids, floors, predictions and frame store."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sgnav.errors import ConfigError
from sgnav.scene_graph import HierarchicalSceneGraph, PredictedObject, RegionNode, SceneGraphConfig
from sgnav.scene_graph.frames import FrameStore
from sgnav.schema import validate_config
from tests.test_scene_graph_regions import GRID, LEFT, RIGHT, Counter, add_wall_x, node, open_floor


@pytest.fixture
def heights():
    return add_wall_x(open_floor(), 5.0)


def test_regions_and_captions_update_only_when_objects_change(heights):
    captioner = Counter()
    graph = HierarchicalSceneGraph(captioner)
    first = graph.update(LEFT + RIGHT, heights, GRID, floor=0, step=0)
    assert first.new_floor and first.regrouped and len(first.new_regions) == 2
    assert captioner.calls == 2

    same = graph.update(LEFT + RIGHT, heights, GRID, floor=0, step=1)
    assert not same.regrouped and not same.region_event and captioner.calls == 2

    seen_again = [dataclasses.replace(n, confidence=n.confidence + 0.9, num_detections=2) for n in LEFT + RIGHT]
    assert not graph.update(seen_again, heights, GRID, floor=0, step=2).regrouped

    nudged = [dataclasses.replace(n, center=n.center + [0.3, 0.0, 0.0]) for n in LEFT] + RIGHT
    moved = graph.update(nudged, heights, GRID, floor=0, step=3)
    assert moved.regrouped and not moved.region_event
    assert captioner.calls == 2  # same labels: the caption is reused


def test_region_ids_are_stable_and_changes_are_reported(heights):
    graph = HierarchicalSceneGraph(Counter())
    graph.update(LEFT + RIGHT, heights, GRID, floor=0, step=0)
    ids = {frozenset(r.object_ids): r.region_id for r in graph.regions.values()}

    grown = graph.update(LEFT + RIGHT + [node(9, "dresser", 3.5, 4.2)], heights, GRID, floor=0, step=1)
    assert grown.regrouped and not grown.new_regions
    assert graph.region_of(9).region_id == ids[frozenset({0, 1, 2})]
    assert graph.region_of(3).region_id == ids[frozenset({3, 4, 5})]

    far = [node(20, "sofa", 8.5, 0.5), node(21, "table", 9.0, 1.0), node(22, "chair", 9.4, 0.5)]
    appeared = graph.update(LEFT + RIGHT + far, heights, GRID, floor=0, step=2)
    assert appeared.new_regions == [graph.region_of(20).region_id]
    assert appeared.region_event and appeared.removed_regions == []

    relabelled = [dataclasses.replace(n, category="bed") if n.node_id == 3 else n for n in LEFT + RIGHT + far]
    changed = graph.update(relabelled, heights, GRID, floor=0, step=3)
    assert changed.relabelled_regions == [ids[frozenset({3, 4, 5})]]

    gone = graph.update(LEFT + far, heights, GRID, floor=0, step=4)
    assert gone.removed_regions == [ids[frozenset({3, 4, 5})]]
    assert {r.region_id for r in graph.regions.values()} == {ids[frozenset({0, 1, 2})], graph.region_of(20).region_id}


def test_floors_are_added_on_transitions_and_keep_their_regions(heights):
    graph = HierarchicalSceneGraph(Counter())
    graph.update(LEFT, heights, GRID, floor=0, step=0)
    upstairs = [node(30 + i, n.category, n.center[0], n.center[2], floor=1) for i, n in enumerate(RIGHT)]
    changes = graph.update(LEFT + upstairs, open_floor(), GRID, floor=1, step=40)
    assert changes.new_floor and graph.current_floor == 1
    assert sorted(graph.floors) == [0, 1] and graph.floors[1].first_step == 40
    assert [r.object_ids for r in graph.regions_on(0)] == [(0, 1, 2)]
    assert [r.object_ids for r in graph.regions_on(1)] == [(30, 31, 32)]
    assert not graph.update(LEFT + upstairs, heights, GRID, floor=0, step=41).new_floor


def test_region_geometry_and_caption(heights):
    graph = HierarchicalSceneGraph(Counter())
    graph.update(LEFT, heights, GRID, floor=0, step=5)
    (region,) = graph.regions.values()
    assert np.allclose(region.center, np.mean([n.center for n in LEFT], axis=0))
    assert region.grid_bbox.shape == (4, 2)
    cells = region.grid_bbox * GRID.resolution  # the footprints' corners lie inside the rectangle
    assert cells[:, 0].min() <= 2.8 + 1e-9 and cells[:, 0].max() >= 4.5 - 1e-9
    assert region.label == "bedroom" and region.updated_step == 5
    assert region.confidence == pytest.approx(0.8)


def test_predictions_are_kept_apart_and_flagged(heights):
    graph = HierarchicalSceneGraph(Counter())
    graph.update(LEFT, heights, GRID, floor=0, step=0)
    predicted = RegionNode(
        region_id="pred_0", floor=0, object_ids=(), center=np.array([8.0, 0.0, 3.0]), grid_bbox=np.empty((0, 2)),
        caption={"bathroom": 0.6, "bedroom": 0.4}, confidence=0.6, predicted=True,
        objects=[PredictedObject("toilet", np.array([8.2, 0.4, 3.1]), 0.7, 0.1)],
    )
    graph.set_predictions(0, [predicted])
    assert graph.predicted[0] == [predicted] and "pred_0" not in graph.regions
    graph.update(LEFT + RIGHT, heights, GRID, floor=0, step=1)
    assert all(not r.predicted for r in graph.regions.values())
    with pytest.raises(ValueError, match="predicted regions only"):
        graph.set_predictions(0, list(graph.regions.values()))


class FrameCounter(Counter):
    uses_frames = True

    def caption(self, labels, frames=()):
        self.frames_seen = [f.shape for f in frames]
        return super().caption(labels, frames)


def test_frame_captioners_get_the_top_frames_and_memory_stays_bounded(heights):
    captioner = FrameCounter()
    graph = HierarchicalSceneGraph(captioner, SceneGraphConfig(max_frames=5, frame_size=32))
    rng = np.random.default_rng(0)
    nodes = [node(i, "bed", 1.0 + 0.5 * i, 1.0) for i in range(4)]
    for step in range(12):
        for n in nodes:
            n.frame_scores[step] = float(rng.uniform(0.1, 0.9))
        graph.update(nodes, heights, GRID, floor=0, step=step, rgb=np.full((48, 64, 3), step, np.uint8))
        assert len(graph.frame_store) <= 5
    assert captioner.frames_seen == [(32, 43, 3)] * 3
    assert len(graph.regions) == 1
    expected = sorted(range(12), key=lambda step: -sum(n.frame_scores[step] for n in nodes))[:3]
    assert graph.frame_store.top_frames(nodes, 3) == expected
    assert all(step in graph.frame_store for step in expected)


def test_frame_store_ranks_frames_by_summed_member_confidence():
    store = FrameStore(max_frames=10, frame_size=32)
    for step in range(4):
        store.add(step, np.zeros((32, 32, 3), np.uint8))
    a, b = node(0, "bed", 1, 1), node(1, "lamp", 1, 2)
    a.frame_scores, b.frame_scores = {0: 0.9, 1: 0.5, 2: 0.1}, {1: 0.5, 2: 0.1, 3: 0.8, 7: 1.0}
    assert store.top_frames([a, b], k=3) == [1, 0, 3]  # step 7 is not stored
    store.max_frames = 2
    store.prune([[a, b]], k=1)
    assert len(store) == 2 and 1 in store


def test_config_errors_name_the_bad_value():
    with pytest.raises(ConfigError, match="min_region_objects=0"):
        validate_config(SceneGraphConfig, {"min_region_objects": 0}, "agent.scene_graph")
    with pytest.raises(ConfigError, match="max_link_distance"):
        validate_config(SceneGraphConfig, {"max_link_distance": -1.0}, "agent.scene_graph")
