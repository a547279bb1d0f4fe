"""The scene graph as the paper's dict / JSON (appendix, "Observed scene graph example"), and back.

Shape (``detail=False`` gives exactly the paper's keys, the form prompts use)::

    {"floors": [{"id": "0",
                 "regions": [{"id": 4, "caption": {"bathroom": 0.81, "laundry room": 0.15},
                              "center": [308.9, 221.1], "grid_bbox": [[x, y], [x, y], [x, y], [x, y]],
                              "confidence": 0.37, "corr_score": 0.2, "predicted": false,
                              "objects": [{"id": 11, "caption": "sink", "center": [299.0, 235.0],
                                           "confidence": 0.37, "corr_score": 0.44}, ...]},
                             ...predicted regions last, "predicted": true, objects ids "<region id>.<i>"],
                 "objects": [...objects that belong to no region, same keys as region objects]}]}

``center`` and ``grid_bbox`` are continuous grid coordinates [cells] on the floor's map, ``x`` = column
(world x), ``y`` = row (world z): pixel coordinates of the BEV image at scale 1 (:mod:`sgnav.scene_graph.bev`).
``corr_score`` is ``null`` until a score plugin set it.

An object's ``confidence`` is its mean detection confidence (association accumulates the sum).

``detail=True`` (the default) adds what a lossless round trip needs: per floor ``first_step`` and ``grid``; per
region ``position`` (world [m]) and ``updated_step``; per object ``accumulated_confidence``, ``position``,
``extent_min``, ``extent_max``, ``num_detections``, ``frames``, ``frame_scores`` and ``viewpoints``.
``graph_from_dict(graph_to_dict(g))`` restores floors, regions, predictions, objects, grids and scores, and
serialises to the same dict again.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from sgnav.errors import SgnavError
from sgnav.grid import GridSpec
from sgnav.scene_graph.graph import HierarchicalSceneGraph, SceneGraphConfig, mean_confidence
from sgnav.scene_graph.nodes import FloorNode, PredictedObject, RegionNode
from sgnav.types import ObjectNode


def graph_to_dict(graph: HierarchicalSceneGraph, detail: bool = True, include_predicted: bool = True) -> dict:
    """The graph's floors, in index order, with their observed (then predicted) regions and lone objects."""
    floors = []
    for index in sorted(graph.floors):
        grid = graph.grids.get(index)
        regions = [_region_to_dict(graph, r, grid, detail) for r in graph.regions_on(index)]
        if include_predicted:
            regions += [_region_to_dict(graph, r, grid, detail) for r in graph.predicted.get(index, [])]
        floor: dict[str, Any] = {"id": str(index)}
        if detail:
            floor["first_step"] = graph.floors[index].first_step
            floor["grid"] = None if grid is None else _grid_to_dict(grid)
        floor["regions"] = regions
        floor["objects"] = [_object_to_dict(graph, o, grid, detail) for o in graph.lone_objects(index)]
        floors.append(floor)
    return {"floors": floors}


def graph_to_json(graph: HierarchicalSceneGraph, detail: bool = True, include_predicted: bool = True) -> str:
    return json.dumps(graph_to_dict(graph, detail, include_predicted))


def graph_from_dict(data: dict, captioner=None, config: SceneGraphConfig | None = None) -> HierarchicalSceneGraph:
    """Rebuild a graph from the detailed form; ``captioner``/``config`` serve later updates.

    Raises:
        SgnavError: the dict is the prompt form (``detail=False``), which lacks world positions.
    """
    graph = HierarchicalSceneGraph(captioner, config)
    for floor_data in data["floors"]:
        if "grid" not in floor_data:
            raise SgnavError("graph_from_dict needs the detailed form: write it with graph_to_dict(detail=True)")
        index = int(floor_data["id"])
        graph.floors[index] = FloorNode(index=index, first_step=int(floor_data["first_step"]))
        if floor_data["grid"] is not None:
            graph.grids[index] = _grid_from_dict(floor_data["grid"])
        for region_data in floor_data["regions"]:
            region = _region_from_dict(graph, region_data, index)
            if region.predicted:
                graph.predicted.setdefault(index, []).append(region)
            else:
                graph.regions[int(region.region_id)] = region
        for object_data in floor_data["objects"]:
            _object_from_dict(graph, object_data, index)
    graph.next_region_id = 1 + max((r for r in graph.regions), default=-1)
    graph.current_floor = max(graph.floors, key=lambda f: graph.floors[f].first_step, default=0)
    return graph


def graph_from_json(text: str, captioner=None, config: SceneGraphConfig | None = None) -> HierarchicalSceneGraph:
    return graph_from_dict(json.loads(text), captioner, config)


def grid_coordinates(grid: GridSpec | None, x: float, z: float) -> list[float] | None:
    """World ``x, z`` [m] as continuous grid coordinates ``[x, y]`` [cells] (``None`` without a grid)."""
    if grid is None:
        return None
    return [float((x - grid.origin_x) / grid.resolution), float((z - grid.origin_z) / grid.resolution)]


# -- to dict ---------------------------------------------------------------------------------------------


def _grid_to_dict(grid: GridSpec) -> dict:
    return {
        "resolution": grid.resolution,
        "origin_x": grid.origin_x,
        "origin_z": grid.origin_z,
        "shape": [int(grid.shape[0]), int(grid.shape[1])],
    }


def _floats(values) -> list[float]:
    return [float(v) for v in values]


def _region_to_dict(graph: HierarchicalSceneGraph, region: RegionNode, grid: GridSpec | None, detail: bool) -> dict:
    if region.predicted:
        objects = [_predicted_object_to_dict(region, i, o, grid, detail) for i, o in enumerate(region.objects)]
    else:
        members = [graph.objects[i] for i in region.object_ids if i in graph.objects]
        objects = [_object_to_dict(graph, node, grid, detail) for node in members]
    out: dict[str, Any] = {
        "id": region.region_id,
        "caption": {room: float(score) for room, score in region.caption.items()},
        "center": grid_coordinates(grid, region.center[0], region.center[2]),
        "grid_bbox": [_floats(corner) for corner in region.grid_bbox],
        "confidence": float(region.confidence),
        "corr_score": None if region.corr_score is None else float(region.corr_score),
        "predicted": region.predicted,
        "objects": objects,
    }
    if detail:
        out["position"] = _floats(region.center)
        out["updated_step"] = int(region.updated_step)
    return out


def _object_to_dict(graph: HierarchicalSceneGraph, node: ObjectNode, grid: GridSpec | None, detail: bool) -> dict:
    score = graph.object_corr_scores.get(node.node_id)
    out: dict[str, Any] = {
        "id": int(node.node_id),
        "caption": node.category,
        "center": grid_coordinates(grid, node.center[0], node.center[2]),
        "confidence": mean_confidence(node),
        "corr_score": None if score is None else float(score),
    }
    if detail:
        out.update(
            accumulated_confidence=float(node.confidence),
            position=_floats(node.center),
            extent_min=_floats(node.extent_min),
            extent_max=_floats(node.extent_max),
            num_detections=int(node.num_detections),
            frames=[int(f) for f in node.frames],
            frame_scores={str(step): float(s) for step, s in node.frame_scores.items()},
            viewpoints=[[int(a), int(b)] for a, b in sorted(node.viewpoints)],
        )
    return out


def _predicted_object_to_dict(
    region: RegionNode, index: int, obj: PredictedObject, grid: GridSpec | None, detail: bool
) -> dict:
    out: dict[str, Any] = {
        "id": f"{region.region_id}.{index}",
        "caption": obj.label,
        "center": grid_coordinates(grid, obj.center[0], obj.center[2]),
        "confidence": float(obj.confidence),
        "corr_score": None if obj.corr_score is None else float(obj.corr_score),
    }
    if detail:
        out["position"] = _floats(obj.center)
    return out


# -- from dict -------------------------------------------------------------------------------------------


def _grid_from_dict(data: dict) -> GridSpec:
    return GridSpec(
        resolution=float(data["resolution"]),
        origin_x=float(data["origin_x"]),
        origin_z=float(data["origin_z"]),
        shape=(int(data["shape"][0]), int(data["shape"][1])),
    )


def _region_from_dict(graph: HierarchicalSceneGraph, data: dict, floor: int) -> RegionNode:
    predicted = bool(data["predicted"])
    if predicted:
        objects = [
            PredictedObject(o["caption"], np.array(o["position"]), float(o["confidence"]), o["corr_score"])
            for o in data["objects"]
        ]
        object_ids: tuple[int, ...] = ()
    else:
        objects = []
        object_ids = tuple(_object_from_dict(graph, o, floor).node_id for o in data["objects"])
    return RegionNode(
        region_id=data["id"],
        floor=floor,
        object_ids=object_ids,
        center=np.array(data["position"]),
        grid_bbox=np.array(data["grid_bbox"], dtype=np.float64).reshape(-1, 2),
        caption=dict(data["caption"]),
        confidence=float(data["confidence"]),
        corr_score=data["corr_score"],
        predicted=predicted,
        objects=objects,
        updated_step=int(data["updated_step"]),
    )


def _object_from_dict(graph: HierarchicalSceneGraph, data: dict, floor: int) -> ObjectNode:
    node = ObjectNode(
        node_id=int(data["id"]),
        category=data["caption"],
        center=np.array(data["position"]),
        extent_min=np.array(data["extent_min"]),
        extent_max=np.array(data["extent_max"]),
        confidence=float(data["accumulated_confidence"]),
        num_detections=int(data["num_detections"]),
        frames=[int(f) for f in data["frames"]],
        frame_scores={int(step): float(s) for step, s in data["frame_scores"].items()},
        floor=floor,
        viewpoints={(int(a), int(b)) for a, b in data.get("viewpoints", [])},
    )
    graph.objects[node.node_id] = node
    if data["corr_score"] is not None:
        graph.object_corr_scores[node.node_id] = float(data["corr_score"])
    return node
