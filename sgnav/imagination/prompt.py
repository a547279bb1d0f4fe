"""The scene-graph prediction prompt (paper appendix, "Scene graph prediction prompts") and its answer.

:func:`prediction_prompt` writes, in the paper's order: the task (the BEV image's dark area, the target), the
request for top-2 captions with confidences summing to 1 and three typical objects, the layout hints (which
room types usually neighbour which, and which usually do not; ``hints: percentages`` adds the typicality, as
the authors' code does), the room choices plus ``unknown``, the unknown regions with their nearby observed
regions, the output requirements and the output format (JSON between ``# Start`` and ``# End``).
Coordinates are the BEV image's pixels (:class:`sgnav.scene_graph.bev.BevFrame`), so the text and the image
agree. Hints and choices come from the agent's commonsense, never from the simulator.

:func:`read_prediction` turns an answer into :class:`sgnav.interfaces.PredictedRegion` values: each predicted
region must name an unknown region (``pred_3``, ``3`` or ``U3``) and lands on its centre; captions outside the
choices are dropped, the top two renormalised to sum to 1; at most three typical objects, each at its given
pixel (or the region's centre) with its confidence and its correlation with the target.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from sgnav.imagination.unknown_regions import UnknownRegion
from sgnav.interfaces import PredictedRegion
from sgnav.scene_graph.bev import BevFrame
from sgnav.scene_graph.nodes import PredictedObject
from sgnav.types import REGION_TYPES, UNKNOWN_REGION

CODE_ROOM_CHOICES: tuple[str, ...] = ("bedroom", "bathroom", "kitchen", "living room", "dining room", "hallway")
"""The released code's six room choices (our reading of it; ``unknown`` is the seventh answer)."""

NEAR, NOT_NEAR = 0.5, 0.1
"""Typicality from which two room types are "usually near", and up to which they are "usually NOT near"."""

HintStyle = Literal["plain", "percentages"]

PREDICTION_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["regions"],
    "properties": {
        "regions": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["id", "caption"],
                "properties": {
                    "caption": {"type": "object", "additionalProperties": {"type": "number", "minimum": 0}},
                    "center": {"type": "array", "items": {"type": "number"}},
                    "objects": {"type": "array", "items": {"type": "object"}},
                    "reasoning": {"type": "string"},
                },
            },
        }
    },
}
"""What a usable answer looks like: a list of regions, each with an id and a caption distribution."""

EXAMPLE = (
    "dict('regions': [dict('id': pred_#RegionID, 'caption': dict(#RegionType1: #ConfScore1, #RegionType2: "
    "#ConfScore2), 'reasoning': #Reasoning, 'center': [x, y], 'objects': [dict('caption': #ObjectType, "
    "'center': [x, y], 'confidence': #ConfScore, 'corr_score': #CorrelationWithTarget)])])])"
)


def spoken(label: str) -> str:
    return label.replace("_", " ")


def layout_hints(neighbours: Mapping[str, Mapping[str, float]], choices: Sequence[str], style: HintStyle) -> list[str]:
    """One line per room type: the choices it is usually near (typicality >= ``NEAR``), then those it is
    usually not near (<= ``NOT_NEAR``); with ``percentages`` each with its typicality."""

    def listed(rooms: list[tuple[str, float]]) -> str:
        if style == "percentages":
            return ", ".join(f"{room} ({value:.0%})" for room, value in rooms)
        return ", ".join(room for room, _ in rooms)

    near_lines, far_lines = [], []
    for room in choices:
        row = neighbours.get(room, {})
        ranked = sorted(((other, row.get(other, 0.0)) for other in choices if other != room), key=lambda p: -p[1])
        near = [(other, v) for other, v in ranked if v >= NEAR]
        far = [(other, v) for other, v in ranked if v <= NOT_NEAR and other in row]
        if near:
            near_lines.append(f"- {room} is usually near {listed(near)}.")
        if far:
            far_lines.append(f"- {room} is usually NOT near {listed(far)}.")
    return near_lines + far_lines


def nearby_lines(region: UnknownRegion, frame: BevFrame) -> list[str]:
    if not region.nearby:
        return ["None"]
    lines = []
    for near in region.nearby:
        px, py = frame.to_pixel(near.center[0], near.center[2])
        caption = {room: round(score, 3) for room, score in near.caption.items()}
        objects = [spoken(label) for label in near.contained_objects]
        lines.append(f"Region {near.region_id}: {caption} center: [{px:.0f} {py:.0f}] contained objects: {objects}")
    return lines


def prediction_prompt(
    target: str,
    unknown_regions: Sequence[UnknownRegion],
    frame: BevFrame,
    neighbours: Mapping[str, Mapping[str, float]],
    choices: Sequence[str] = REGION_TYPES,
    hint_style: HintStyle = "plain",
) -> str:
    """The prompt for ``target`` over the ``unknown_regions`` (see the module docstring)."""
    lines = [
        "You are given the bird eye view of the house, and the goal is to predict what the robot might see when "
        f"it explores the unknown regions (dark area) that can help find {{{spoken(target)}}}.",
        "For each region, infer top 2 most likely captions with confidence scores (sum of two confidence scores "
        "should be 1) and also the top 3 most typical objects within the region.",
        "HINT: Think about the typical layout of a house, here are some examples layout with possibilities:",
        *layout_hints(neighbours, choices, hint_style),
        f"**Available region choices**: {', '.join([*choices, UNKNOWN_REGION])}. Set caption to 'unknown' if you "
        "are uncertain or no choice makes sense.",
        "**Unknown regions locations and nearby regions**:",
    ]
    for region in unknown_regions:
        px, py = frame.to_pixel(region.center[0], region.center[2])
        lines.append(f"Unknown region {region.region_id}, center: [{px:.0f} {py:.0f}], nearby regions:")
        lines += nearby_lines(region, frame)
        lines.append("----------")
    lines += [
        "Output Requirements:",
        "- DO NOT include the observed regions above, ONLY predict the unknown regions.",
        "- DO NOT explain your task, just give the short reasoning and the final prediction.",
        "- The scene graph must follow the given JSON structure. REMOVE spaces in the JSON string.",
        '- Including a start flag of "Start" and an end flag "End", in between is the final scene graph.',
        "- Give a short 20-words-max reasoning for each predicted region.",
        "Output Format:",
        "# Start",
        "```json",
        "```",
        "# End",
        "Example: ",
        EXAMPLE,
    ]
    return "\n".join(lines)


_ID = re.compile(r"(\d+)\s*$")


def unknown_region_index(value: Any) -> int | None:
    """``pred_3``, ``3``, ``"U3"`` -> 3; None when no index can be read."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    match = _ID.search(str(value))
    return int(match.group(1)) if match else None


def normalise_label(label: Any) -> str:
    return " ".join(str(label).lower().replace("_", " ").split())


def read_caption(caption: Mapping[str, Any], choices: Sequence[str], top: int = 2) -> dict[str, float]:
    """The ``top`` allowed room types -> confidence, renormalised to sum to 1; empty when none is allowed."""
    allowed = {*choices, UNKNOWN_REGION}
    scores: dict[str, float] = {}
    for label, value in caption.items():
        room = normalise_label(label)
        if room in allowed and isinstance(value, int | float) and value > 0:
            scores[room] = scores.get(room, 0.0) + float(value)
    best = sorted(scores.items(), key=lambda item: -item[1])[:top]
    total = sum(v for _, v in best)
    return {room: v / total for room, v in best} if total > 0 else {}


def read_objects(
    items: Any, frame: BevFrame, fallback_center: np.ndarray, base_height: float, limit: int = 3
) -> tuple[PredictedObject, ...]:
    """Up to ``limit`` typical objects: label, centre (given pixel or the region's), confidence, correlation."""
    out = []
    for item in items if isinstance(items, list) else []:
        if not isinstance(item, dict) or not str(item.get("caption", "")).strip():
            continue
        center = fallback_center
        position = item.get("center")
        if isinstance(position, list) and len(position) >= 2 and all(isinstance(v, int | float) for v in position[:2]):
            x, z = frame.to_world(float(position[0]), float(position[1]))
            center = np.array([x, base_height, z])
        confidence = item.get("confidence", 0.5)
        corr = item.get("corr_score")
        out.append(PredictedObject(
            label=normalise_label(item["caption"]).replace(" ", "_"),
            center=center,
            confidence=float(np.clip(confidence, 0.0, 1.0)) if isinstance(confidence, int | float) else 0.5,
            corr_score=float(np.clip(corr, 0.0, 1.0)) if isinstance(corr, int | float) else None,
        ))
        if len(out) == limit:
            break
    return tuple(out)


def read_prediction(
    answer: Mapping[str, Any],
    unknown_regions: Sequence[UnknownRegion],
    frame: BevFrame,
    floor: int,
    choices: Sequence[str] = REGION_TYPES,
) -> list[PredictedRegion]:
    """The predicted regions of a decoded answer (valid under :data:`PREDICTION_SCHEMA`); regions that name no
    unknown region, repeat one, or have no allowed caption are dropped."""
    by_index = {region.region_id: region for region in unknown_regions}
    predicted: dict[int, PredictedRegion] = {}
    for item in answer.get("regions", []):
        index = unknown_region_index(item.get("id"))
        region = by_index.get(index) if index is not None else None
        caption = read_caption(item.get("caption", {}), choices)
        if region is None or index in predicted or not caption:
            continue
        center = np.array(region.center, dtype=np.float64)
        predicted[index] = PredictedRegion(
            region_id=f"pred_{index}",
            floor=floor,
            caption=caption,
            center=center,
            reasoning=" ".join(str(item.get("reasoning", "")).split()[:20]),
            objects=read_objects(item.get("objects"), frame, center, float(region.center[1])),
        )
    return [predicted[i] for i in sorted(predicted)]
