"""Region and floor nodes of the hierarchical scene graph (object nodes are :class:`sgnav.types.ObjectNode`).

Positions are world coordinates [m] (see :mod:`sgnav.types`); the serialised form adds grid coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class PredictedObject:
    """An object imagined in unknown space by a predictor; never an :class:`~sgnav.types.ObjectNode`."""

    label: str
    center: np.ndarray  # (3,) world [m]
    confidence: float  # [0, 1], the predictor's belief
    corr_score: float | None = None  # relevance to the goal in [0, 1], as the predictor or score plugin gave it


@dataclass
class RegionNode:
    """A region: a group of objects not separated by walls, with a room-type caption.

    Attributes:
        region_id: stable across updates while the members stay mostly the same (``int``); predicted regions
            carry the predictor's string id (``"pred_0"``).
        floor: floor index the region lies on.
        object_ids: ``node_id`` of the member objects, ascending (empty for predicted regions).
        center: (3,) world [m], the mean of the members' centres.
        grid_bbox: (4, 2) corners [cells] of the minimum-area rectangle around the members' footprints, as
            (x = column, y = row) on the floor's grid, the paper's ``grid_bbox``.
        caption: top-K room types -> score, best first (scores of the captioner's full distribution).
        confidence: mean detection confidence of the members [0, 1]; a predictor's own for predicted regions.
        corr_score: relevance to the current goal in [0, 1], set by the score plugin; ``None`` until scored.
        predicted: imagined by a predictor, kept apart from the observed regions.
        objects: the imagined objects of a predicted region.
        updated_step: step of the last grouping that changed the members or the caption.
    """

    region_id: int | str
    floor: int
    object_ids: tuple[int, ...]
    center: np.ndarray
    grid_bbox: np.ndarray
    caption: dict[str, float]
    confidence: float
    corr_score: float | None = None
    predicted: bool = False
    objects: list[PredictedObject] = field(default_factory=list)
    updated_step: int = 0

    @property
    def label(self) -> str:
        """The top-1 caption."""
        return next(iter(self.caption), "unknown")


@dataclass
class FloorNode:
    """A floor visited by the agent; its regions are the graph's regions with ``floor == index``."""

    index: int
    first_step: int
