"""An offline imagination: the room type of an unknown region from the rooms observed next to it, and the objects
such a room typically holds, from the agent's own commonsense (deterministic and explainable).

Steps of :func:`imagine_region`:

1. ``room_belief``: ``P(room) ∝ prior(room) · Π_n Σ_c p_n(c) · adjacency(c, room)`` over the nearby observed
   regions ``n`` and their caption distributions ``p_n``; ``adjacency(c, room)`` is how typically a ``room``
   neighbours a ``c`` (never below ``floor``, so one unusual neighbour cannot veto a room). With no nearby
   region the belief is the prior.
2. the top two room types, renormalised to sum to 1, are the caption;
3. ``typical_objects``: the top room's most typical objects, each with confidence ``typicality x caption
   confidence`` and its correlation with the target (:func:`sgnav.scoring.cooccurrence_relevance`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from sgnav import portable
from sgnav.imagination.unknown_regions import UnknownRegion
from sgnav.interfaces import PredictedRegion
from sgnav.scene_graph.nodes import PredictedObject
from sgnav.scoring import cooccurrence_relevance

ADJACENCY_FLOOR = 0.05
"""Least adjacency typicality a room type keeps next to any observed room."""

Table = Mapping[str, Mapping[str, float]]


def room_belief(region: UnknownRegion, neighbours: Table, prior: Mapping[str, float],
                choices: Sequence[str], floor: float = ADJACENCY_FLOOR) -> dict[str, float]:
    """Step 1: the belief over ``choices`` (sums to 1)."""
    log_belief = portable.log(np.array([max(prior.get(room, 0.0), 1e-6) for room in choices]))
    for near in region.nearby:
        total = sum(near.caption.values())
        if total <= 0:
            continue
        evidence = np.zeros(len(choices))
        for caption, p in near.caption.items():
            row = neighbours.get(caption, {})
            evidence += (p / total) * np.array([max(row.get(room, 0.0), floor) for room in choices])
        log_belief += portable.log(evidence)
    belief = portable.exp(log_belief - log_belief.max())
    return dict(zip(choices, (belief / belief.sum()).tolist()))


Relevance = Callable[[str, str], float]
"""u_s(label, target): :func:`sgnav.scoring.cooccurrence_relevance`, or a :class:`sgnav.commonsense.Priors`'s."""


def typical_objects(room: str, confidence: float, target: str, room_objects: Table, center: np.ndarray,
                    limit: int = 3, relevance: Relevance = cooccurrence_relevance) -> tuple[PredictedObject, ...]:
    """Step 3: the ``room``'s ``limit`` most typical objects at the region's centre."""
    ranked = sorted(room_objects.get(room, {}).items(), key=lambda item: (-item[1], item[0]))[:limit]
    return tuple(
        PredictedObject(label, center, float(typicality * confidence), relevance(label, target))
        for label, typicality in ranked
    )


def imagine_region(region: UnknownRegion, floor: int, target: str, neighbours: Table, prior: Mapping[str, float],
                   room_objects: Table, choices: Sequence[str],
                   relevance: Relevance = cooccurrence_relevance) -> PredictedRegion:
    """Steps 1-3 for one unknown region (``neighbours``, ``prior``, ``room_objects``: the tables of a
    :class:`sgnav.commonsense.Priors`; ``neighbours[c][room]`` how typically a ``room`` adjoins a ``c``)."""
    belief = room_belief(region, neighbours, prior, choices)
    top = sorted(belief.items(), key=lambda item: -item[1])[:2]
    total = sum(p for _, p in top)
    caption = {room: p / total for room, p in top}
    best, confidence = top[0][0], caption[top[0][0]]
    names = ", ".join(next(iter(n.caption), "unknown") for n in region.nearby) or "nothing observed"
    center = np.array(region.center, dtype=np.float64)
    return PredictedRegion(
        region_id=f"pred_{region.region_id}",
        floor=floor,
        caption=caption,
        center=center,
        reasoning=f"next to {names}: a {best} is the most typical neighbour",
        objects=typical_objects(best, confidence, target, room_objects, center, relevance=relevance),
    )
