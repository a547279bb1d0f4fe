"""What the learned predictor sees of one prediction round, as plain JSON (a *record*) and as numbers (features).

A record is the :class:`sgnav.interfaces.PredictionRequest` written down (:func:`request_record`): the observed
graph in the prompt form, the unknown regions with their geometry and nearby observed regions, the floor, the
step, the target and the floor's grid (to turn the graph's cell coordinates into metres). The dataset
(:mod:`.dataset`) stores records with the ground truth beside them; the predictor builds the same record from
its request, so training and inference take their features from one function (:func:`region_features`).

Features of one unknown region (all in [0, 1] or small multiples, numpy only, ``+ - * / sqrt``, so they are
the same on every CPU):

1. ``near_caption`` (17): the captions of its nearby observed regions, mixed with weights ``1 / (1 + d)``
   (``d`` their distance [m]), over the 16 room types and ``unknown``;
2. ``nearest_caption`` (17): the caption of the nearest of them;
3. ``near_objects`` (|V|): per object label of the agent's vocabulary, the largest ``1 / (1 + d)`` of an observed
   object with that label within :data:`OBJECT_RADIUS` of the region's centre;
4. ``floor_rooms`` (17): per room type, the largest caption score of an observed region on the agent's floor
   (a house seldom has two kitchens); ``other_rooms`` (17): the same on the other floors;
5. ``floor_objects`` (|V|): the labels observed anywhere on the agent's floor;
6. ``geometry`` (:data:`GEOMETRY`): its visible unknown area, frontiers, nearby regions, nearest distance,
   the floor index (one-hot 0 / 1 / 2+), the step, the observed regions on the floor, its distance to their
   centroid and to the nearest observed object;
7. (version 2) the objects the agent saw but grouped into no region yet, often seen through a door into the very
   room the region lies in: ``loose_near`` (|V|), per label the largest ``1 / (1 + d)`` within
   :data:`LOOSE_RADIUS`, and ``loose_close`` (|V|), the largest ``1 / (1 + d^2)`` at any distance;
   ``region_objects_near`` (|V|): the same ``1 / (1 + d)`` for objects already grouped into an observed region
   (they tell the neighbours, not the room); ``nearby_contents`` (|V|): the contained objects of its nearby
   regions, weighted ``1 / (1 + d)`` by the region's distance; ``nearest_top`` (17): the nearest region's top
   caption, one-hot; and ``loose`` (:data:`LOOSE`): how many loose objects lie within the radius, the distance to
   the nearest one, and how many floors the agent has seen.

Where the maps are concerned, the model reads them only through the unknown region's geometry: the partial maps
themselves are not part of a record (a map crop would add 2 x 32 x 32 numbers per region for little: the room
type of unseen space is told by its neighbours, the house's room list and the floor).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, is_dataclass
from typing import Any

import numpy as np

from sgnav import portable
from sgnav.commonsense import OBJECT_VOCABULARY
from sgnav.types import REGION_TYPES, UNKNOWN_REGION

FEATURE_VERSION = 2
"""Bumped whenever :func:`region_features` changes: a checkpoint records the version it was trained on."""

ROOM_LABELS: tuple[str, ...] = (*REGION_TYPES, UNKNOWN_REGION)
"""Caption answers as features: the 16 room types and ``unknown``."""

OBJECT_LABELS: tuple[str, ...] = OBJECT_VOCABULARY
"""Object labels as features and as the objects head's outputs (the agent's vocabulary, not the generator's)."""

OBJECT_RADIUS = 3.0
"""[m] observed objects this close to an unknown region's centre count as near it."""

GEOMETRY = ("area", "frontiers", "nearby", "nearest_distance", "has_nearby", "floor0", "floor1", "floor2plus",
            "step", "floor_regions", "centroid_distance", "object_distance")

LOOSE_RADIUS = 4.0
"""[m] loose objects (in no observed region) this close to an unknown region's centre count as near it."""

LOOSE = ("loose_count", "loose_distance", "floors_seen")

FEATURE_DIM = 5 * len(ROOM_LABELS) + 6 * len(OBJECT_LABELS) + len(GEOMETRY) + len(LOOSE)

_ROOM_INDEX = {label: i for i, label in enumerate(ROOM_LABELS)}
_OBJECT_INDEX = {label: i for i, label in enumerate(OBJECT_LABELS)}


def plain(value: Any) -> Any:
    """Dataclasses, tuples and numpy values as JSON values."""
    if is_dataclass(value) and not isinstance(value, type):
        return plain(asdict(value))
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def request_record(request: Any) -> dict[str, Any]:
    """A :class:`~sgnav.interfaces.PredictionRequest` as a plain JSON record (see the module docstring)."""
    grid = getattr(request.frame, "grid", None)
    return {
        "step": int(request.step),
        "floor": int(request.floor),
        "target": request.target,
        "grid": None if grid is None else {"resolution": float(grid.resolution), "origin_x": float(grid.origin_x),
                                           "origin_z": float(grid.origin_z)},
        "graph": plain(request.graph),
        "regions": [plain(region) for region in request.unknown_regions],
    }


def caption_vector(caption: Mapping[str, float]) -> np.ndarray:
    """A caption over :data:`ROOM_LABELS`, normalised to sum 1 (zeros for an empty one)."""
    out = np.zeros(len(ROOM_LABELS))
    for label, score in caption.items():
        if label in _ROOM_INDEX:
            out[_ROOM_INDEX[label]] += float(score)
    total = out.sum()
    return out / total if total > 0 else out


def _world(grid: Mapping[str, float] | None, center: Sequence[float] | None) -> tuple[float, float] | None:
    """A graph coordinate ``[x, y]`` [cells] as world ``(x, z)`` [m]."""
    if grid is None or center is None:
        return None
    return center[0] * grid["resolution"] + grid["origin_x"], center[1] * grid["resolution"] + grid["origin_z"]


Nodes = tuple[list[tuple[int, dict, tuple[float, float] | None]], list[tuple[int, str, tuple[float, float] | None, bool]]]


def observed_nodes(record: Mapping[str, Any]) -> Nodes:
    """The record's observed regions ``(floor, region, world xz)`` and objects ``(floor, label, world xz, loose)``
    (``loose``: in no observed region)."""
    grid = record.get("grid")
    regions: list[tuple[int, dict, tuple[float, float] | None]] = []
    objects: list[tuple[int, str, tuple[float, float] | None, bool]] = []
    for floor in record["graph"].get("floors", []):
        index = int(floor["id"])
        on_floor = grid if index == record["floor"] else None  # other floors' grids are not in the record
        for region in floor.get("regions", []):
            if region.get("predicted"):
                continue
            regions.append((index, region, _world(on_floor, region.get("center"))))
            objects += [(index, o["caption"], _world(on_floor, o.get("center")), False)
                        for o in region.get("objects", [])]
        objects += [(index, o["caption"], _world(on_floor, o.get("center")), True) for o in floor.get("objects", [])]
    return regions, objects


def region_features(record: Mapping[str, Any], index: int, nodes: Nodes | None = None) -> np.ndarray:
    """The :data:`FEATURE_DIM` features of unknown region ``index`` of ``record`` (see the module docstring)."""
    regions, objects = nodes if nodes is not None else observed_nodes(record)
    unknown = record["regions"][index]
    ux, uz = float(unknown["center"][0]), float(unknown["center"][2])
    floor = int(record["floor"])

    near_caption, nearest_caption = np.zeros(len(ROOM_LABELS)), np.zeros(len(ROOM_LABELS))
    total_weight = 0.0
    nearby = unknown.get("nearby", [])
    for i, near in enumerate(nearby):
        weight = 1.0 / (1.0 + float(near["distance"]))
        vector = caption_vector(near["caption"])
        near_caption += weight * vector
        total_weight += weight
        if i == 0:
            nearest_caption = vector
    if total_weight > 0:
        near_caption /= total_weight

    v = len(OBJECT_LABELS)
    near_objects, floor_objects = np.zeros(v), np.zeros(v)
    loose_near, loose_close, region_objects_near = np.zeros(v), np.zeros(v), np.zeros(v)
    object_distance = OBJECT_RADIUS * 2
    loose_count, loose_distance = 0, 2 * LOOSE_RADIUS
    for object_floor, label, xz, loose in objects:
        if object_floor != floor or label not in _OBJECT_INDEX:
            continue
        j = _OBJECT_INDEX[label]
        floor_objects[j] = 1.0
        if xz is None:
            continue
        d = float(portable.hypot(xz[0] - ux, xz[1] - uz))
        object_distance = min(object_distance, d)
        if d <= OBJECT_RADIUS:
            near_objects[j] = max(near_objects[j], 1.0 / (1.0 + d))
        if loose:
            loose_close[j] = max(loose_close[j], 1.0 / (1.0 + d * d))
            loose_distance = min(loose_distance, d)
            if d <= LOOSE_RADIUS:
                loose_near[j] = max(loose_near[j], 1.0 / (1.0 + d))
                loose_count += 1
        elif d <= LOOSE_RADIUS:
            region_objects_near[j] = max(region_objects_near[j], 1.0 / (1.0 + d))

    nearby_contents, nearest_top = np.zeros(v), np.zeros(len(ROOM_LABELS))
    for near in nearby:
        weight = 1.0 / (1.0 + float(near["distance"]))
        for label in near.get("contained_objects", ()):
            if label in _OBJECT_INDEX:
                nearby_contents[_OBJECT_INDEX[label]] = max(nearby_contents[_OBJECT_INDEX[label]], weight)
    if nearby and nearby[0]["caption"]:
        top = min(nearby[0]["caption"].items(), key=lambda kv: (-float(kv[1]), kv[0]))[0]
        nearest_top[_ROOM_INDEX.get(top, len(ROOM_LABELS) - 1)] = 1.0

    floor_rooms, other_rooms = np.zeros(len(ROOM_LABELS)), np.zeros(len(ROOM_LABELS))
    centres = []
    for region_floor, region, xz in regions:
        vector = caption_vector(region.get("caption", {}))
        target = floor_rooms if region_floor == floor else other_rooms
        np.maximum(target, vector, out=target)
        if region_floor == floor and xz is not None:
            centres.append(xz)
    if centres:
        cx = sum(c[0] for c in centres) / len(centres)
        cz = sum(c[1] for c in centres) / len(centres)
        centroid_distance = float(portable.hypot(cx - ux, cz - uz))
    else:
        centroid_distance = 0.0

    resolution = record["grid"]["resolution"] if record.get("grid") else 0.05
    geometry = np.array([
        min(float(unknown["area"]) * resolution * resolution / 10.0, 3.0),
        min(len(unknown.get("frontiers", ())) / 5.0, 2.0),
        len(nearby) / 3.0,
        min(float(nearby[0]["distance"]) / 4.0, 1.5) if nearby else 1.5,
        float(bool(nearby)),
        float(floor == 0), float(floor == 1), float(floor >= 2),
        min(float(record["step"]) / 500.0, 1.0),
        min(len(centres) / 10.0, 2.0),
        min(centroid_distance / 10.0, 2.0),
        min(object_distance / (2 * OBJECT_RADIUS), 1.0),
    ])
    loose_summary = np.array([min(loose_count / 5.0, 2.0), loose_distance / (2 * LOOSE_RADIUS),
                              min(len(record["graph"].get("floors", [])) / 3.0, 1.0)])
    return np.concatenate([near_caption, nearest_caption, near_objects, floor_rooms, other_rooms, floor_objects,
                           geometry, loose_near, loose_close, region_objects_near, nearby_contents, nearest_top,
                           loose_summary])


def record_features(record: Mapping[str, Any]) -> np.ndarray:
    """(n, :data:`FEATURE_DIM`) float32 features of every unknown region of ``record``."""
    nodes = observed_nodes(record)
    rows = [region_features(record, i, nodes) for i in range(len(record["regions"]))]
    return np.array(rows, dtype=np.float32).reshape(len(rows), FEATURE_DIM)
