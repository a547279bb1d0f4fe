"""The paper's dict/JSON form of the scene graph: shape, prompt form, lossless round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sgnav.errors import SgnavError
from sgnav.scene_graph import HierarchicalSceneGraph, PredictedObject, RegionNode
from sgnav.scene_graph.serialize import graph_from_dict, graph_from_json, graph_to_dict, graph_to_json
from tests.test_scene_graph_regions import GRID, LEFT, RIGHT, Counter, add_wall_x, node, open_floor

PAPER_REGION_KEYS = {"id", "caption", "center", "grid_bbox", "confidence", "corr_score", "predicted", "objects"}
PAPER_OBJECT_KEYS = {"id", "caption", "center", "confidence", "corr_score"}


def two_floor_graph() -> HierarchicalSceneGraph:
    heights = add_wall_x(open_floor(), 5.0)
    graph = HierarchicalSceneGraph(Counter())
    lone = node(8, "picture", 9.5, 5.5, confidence=0.55)
    graph.update(LEFT + RIGHT + [lone], heights, GRID, floor=0, step=3)
    upstairs = [node(40 + i, n.category, n.center[0], n.center[2], floor=1) for i, n in enumerate(LEFT)]
    graph.update(LEFT + RIGHT + [lone] + upstairs, open_floor(), GRID, floor=1, step=60)
    graph.object_corr_scores[0] = 0.9
    graph.regions[graph.region_of(0).region_id].corr_score = 0.75
    graph.set_predictions(1, [RegionNode(
        region_id="pred_0", floor=1, object_ids=(), center=np.array([8.0, 0.0, 3.0]), grid_bbox=np.empty((0, 2)),
        caption={"bathroom": 0.6, "bedroom": 0.4}, confidence=0.6, corr_score=0.2, predicted=True,
        objects=[PredictedObject("toilet", np.array([8.2, 0.4, 3.1]), 0.7, 0.1)],
    )])
    return graph


def test_dict_has_the_papers_shape():
    data = graph_to_dict(two_floor_graph(), detail=False)
    assert [f["id"] for f in data["floors"]] == ["0", "1"]
    ground, upper = data["floors"]
    assert {k for r in ground["regions"] for k in r} == PAPER_REGION_KEYS
    assert {k for r in ground["regions"] for o in r["objects"] for k in o} == PAPER_OBJECT_KEYS
    bedroom = next(r for r in ground["regions"] if r["objects"][0]["id"] == 0)
    assert list(bedroom["caption"]) == ["bedroom", "hallway", "unknown"]
    assert bedroom["corr_score"] == 0.75 and bedroom["predicted"] is False
    assert bedroom["objects"][0] == {"id": 0, "caption": "bed", "center": [60.0, 60.0], "confidence": 0.8,
                                     "corr_score": 0.9}
    assert len(bedroom["grid_bbox"]) == 4
    assert [o["id"] for o in ground["objects"]] == [8]  # lone object, in no region
    predicted = upper["regions"][-1]
    assert predicted["predicted"] is True and predicted["objects"][0]["id"] == "pred_0.0"
    assert predicted["center"] == [160.0, 60.0]
    assert "pred_0" not in json.dumps(graph_to_dict(two_floor_graph(), include_predicted=False))


def test_round_trip_is_lossless():
    graph = two_floor_graph()
    data = graph_to_dict(graph)
    restored = graph_from_dict(data)
    assert graph_to_dict(restored) == data
    text = graph_to_json(graph)
    assert graph_to_json(graph_from_json(text)) == text
    for region_id, region in graph.regions.items():
        other = restored.regions[region_id]
        assert other.object_ids == region.object_ids and other.caption == region.caption
        assert np.array_equal(other.center, region.center) and np.array_equal(other.grid_bbox, region.grid_bbox)
    for node_id, original in graph.objects.items():
        copy = restored.objects[node_id]
        assert copy.category == original.category and copy.floor == original.floor
        assert copy.confidence == original.confidence and copy.frame_scores == original.frame_scores
        assert np.array_equal(copy.extent_max, original.extent_max)
    assert restored.predicted[1][0].objects[0].label == "toilet"
    assert restored.grids == graph.grids and restored.next_region_id == graph.next_region_id


def test_a_restored_graph_keeps_its_region_ids_on_the_next_update():
    graph = two_floor_graph()
    restored = graph_from_dict(graph_to_dict(graph))
    restored.captioner = Counter()
    restored.update(LEFT + RIGHT, add_wall_x(open_floor(), 5.0), GRID, floor=0, step=61)
    assert {r.object_ids: rid for rid, r in restored.regions.items() if r.floor == 0} == {
        r.object_ids: rid for rid, r in graph.regions.items() if r.floor == 0
    }


def test_the_prompt_form_cannot_be_restored():
    with pytest.raises(SgnavError, match="detail=True"):
        graph_from_dict(graph_to_dict(two_floor_graph(), detail=False))
