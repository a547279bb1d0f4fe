"""From label scores to node scores: what most score plugins share.

A score function that rates labels (``"bed"``, ``"bedroom"``) against the target rates a node by its labels:
an object by its category; a region by the caption-confidence-weighted mean of its top-``k`` captions (the
authors' code: top-2), so that a region captioned ``{bedroom: 0.5, hallway: 0.4}`` scores between the two.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from sgnav import portable
from sgnav.commonsense import ABSENT_WEIGHT, OBJECT_VOCABULARY, ROOM_OBJECTS, ROOM_PRIOR
from sgnav.interfaces import NodeView

TOP_CAPTIONS = 2
"""Captions of a region that enter its score (the authors' code: the top-2)."""


def top_labels(node: NodeView, k: int = TOP_CAPTIONS) -> list[tuple[str, float]]:
    """The node's ``k`` most likely labels with their probabilities (an object has one)."""
    return list(node.labels.items())[:k]


def labels_of(nodes: Iterable[NodeView], k: int = TOP_CAPTIONS) -> list[str]:
    """Every label that enters the nodes' scores, each once, in first-seen order."""
    return list(dict.fromkeys(label for node in nodes for label, _ in top_labels(node, k)))


def weighted_label_score(node: NodeView, label_score: Callable[[str], float], k: int = TOP_CAPTIONS) -> float:
    """The probability-weighted mean of ``label_score`` over the node's top-``k`` labels (0 without labels)."""
    labels = top_labels(node, k)
    total = sum(max(p, 0.0) for _, p in labels)
    if total <= 0:
        return float(label_score(labels[0][0])) if labels else 0.0
    return sum(max(p, 0.0) * float(label_score(label)) for label, p in labels) / total


def score_nodes(
    nodes: Sequence[NodeView], label_scores: dict[str, float], k: int = TOP_CAPTIONS, default: float = 0.0
) -> list[float]:
    """:func:`weighted_label_score` of each node with the scores of its labels (``default`` when unscored)."""
    return [weighted_label_score(node, lambda label: label_scores.get(label, default), k) for node in nodes]


def typicality(label: str, room: str) -> float:
    """How typical ``label`` is in a ``room`` (the agent's commonsense table; unlisted labels ``ABSENT_WEIGHT``)."""
    return ROOM_OBJECTS.get(room, {}).get(label, ABSENT_WEIGHT)


def cooccurrence_relevance(label: str, target: str) -> float:
    """u_s of a label (a room type or an object category) for ``target`` from the agent's commonsense [0, 1].

    A room type: how typical the target is in such a room. An object: how typical the target is in the rooms
    that hold such objects, weighted by how common each room is and how typical the object is there (an
    object the table does not know weighs every room by its prior alone). The target itself: 1.
    """
    if label == target:
        return 1.0
    if label in ROOM_OBJECTS:
        return typicality(target, label)
    rooms = list(ROOM_OBJECTS)
    known = label in OBJECT_VOCABULARY
    weights = np.array([ROOM_PRIOR.get(room, 0.0) * (typicality(label, room) if known else 1.0) for room in rooms])
    values = np.array([typicality(target, room) for room in rooms])
    return float(portable.dot(weights, values) / weights.sum()) if weights.sum() > 0 else 0.0
