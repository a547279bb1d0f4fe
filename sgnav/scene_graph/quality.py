"""Scene-graph quality against ground truth: region caption Recall@K and Precision@K (paper, Tables 4-6).

Matching, precisely:

- A graph region *matches* the GT room that contains its centre: ``room_at(region.center)`` (world
  position [m]); a centre in no room (a wall, outside) matches nothing.
- A region is *correct at K* when it matches a room and that room's type is among its top-K captions.
- **Precision@K** = correct-at-K regions / all observed graph regions (predicted regions are left out unless
  ``include_predicted``).
- **Recall@K** = GT rooms seen that at least one correct-at-K region matches / GT rooms seen. A GT room is
  *seen* when at least one of the graph's object nodes lies in it (the graph had evidence of it). To judge
  predictions of unexplored space, ``rooms="floors"`` takes instead every GT room of the floors holding an
  object node (in ``region_caption_quality``), so regions imagined in unseen rooms can raise recall.

With no region (or no room seen) the ratio is NaN; the counts are returned too, so a run-level figure can be
the micro average (:func:`aggregate_caption_quality`) rather than a mean of per-episode ratios.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Literal

from sgnav.scene_graph.graph import HierarchicalSceneGraph
from sgnav.scene_graph.nodes import RegionNode

KS = (1, 3)
COUNT_KEYS = (
    "region_n",
    "region_rooms_seen",
    *(f"region_correct@{k}" for k in KS),
    *(f"region_rooms_found@{k}" for k in KS),
)


def caption_quality(
    regions: Sequence[RegionNode],
    room_at: Callable[[Any], Any],
    rooms_seen: Sequence[Any],
    room_type: Callable[[Any], str],
    room_key: Callable[[Any], Any],
) -> dict[str, float]:
    """Recall@K / Precision@K of region captions, K in (1, 3), as flat keys (see the module docstring).

    Args:
        regions: the graph regions to judge.
        room_at: world position (3,) [m] -> the GT room there, or ``None``.
        rooms_seen: the GT rooms recall is computed over.
        room_type: GT room -> its type (one of the 16 region types).
        room_key: GT room -> a hashable identity.

    Returns:
        ``region_p@K``, ``region_r@K``, and the counts ``region_n``, ``region_rooms_seen``,
        ``region_correct@K`` (regions), ``region_rooms_found@K`` (rooms).
    """
    seen = {room_key(room) for room in rooms_seen}
    row: dict[str, float] = {"region_n": len(regions), "region_rooms_seen": len(seen)}
    matches = [(region, room_at(region.center)) for region in regions]
    for k in KS:
        correct = [
            (region, room)
            for region, room in matches
            if room is not None and room_type(room) in list(region.caption)[:k]
        ]
        found = {room_key(room) for _, room in correct} & seen
        row[f"region_correct@{k}"] = len(correct)
        row[f"region_rooms_found@{k}"] = len(found)
    return {**_ratios(row), **row}


def region_caption_quality(
    graph: HierarchicalSceneGraph,
    ground_truth: Any,
    include_predicted: bool = False,
    rooms: Literal["seen", "floors"] = "seen",
) -> dict[str, float]:
    """:func:`caption_quality` of a whole graph against the simulator's ground truth, for the episode's row.

    ``ground_truth`` needs ``room_at(position)`` returning a room (or ``None``) with ``type``, ``room_id`` and
    ``floor`` attributes, and ``rooms`` (the ``proc_house`` env's ``GroundTruth``).

    Args:
        include_predicted: judge the predicted regions too.
        rooms: recall over the rooms holding an object node (``"seen"``), or over all rooms of their floors.
    """
    regions = list(graph.regions.values())
    if include_predicted:
        regions += [r for floor in sorted(graph.predicted) for r in graph.predicted[floor]]
    holding = [room for room in map(ground_truth.room_at, (n.center for n in graph.objects.values())) if room]
    if rooms == "floors":
        floors = {room.floor for room in holding}
        holding = [room for room in ground_truth.rooms if room.floor in floors]
    return caption_quality(
        regions,
        ground_truth.room_at,
        holding,
        room_type=lambda room: room.type,
        room_key=lambda room: room.room_id,
    )


def aggregate_caption_quality(rows: Iterable[dict[str, float]]) -> dict[str, float]:
    """Run-level Recall@K / Precision@K: the counts of the episodes' rows summed, then divided."""
    totals = dict.fromkeys(COUNT_KEYS, 0.0)
    for row in rows:
        for key in COUNT_KEYS:
            totals[key] += row.get(key, 0)
    return {**_ratios(totals), **totals}


def _ratios(counts: dict[str, float]) -> dict[str, float]:
    def ratio(numerator: float, denominator: float) -> float:
        return numerator / denominator if denominator else math.nan

    out = {}
    for k in KS:
        out[f"region_r@{k}"] = ratio(counts[f"region_rooms_found@{k}"], counts["region_rooms_seen"])
        out[f"region_p@{k}"] = ratio(counts[f"region_correct@{k}"], counts["region_n"])
    return out
