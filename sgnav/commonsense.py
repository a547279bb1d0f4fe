"""The agent's commonsense about which objects occur in which room types.

Written for the agent from general knowledge of homes (it is *not* read from, and must never be tuned to, the
simulator's generator tables): ``ROOM_OBJECTS[room][label]`` is how typical ``label`` is in ``room`` on a
0-1 scale (1: almost every such room has one; 0.1: occasional). Labels absent from a room's row get
``ABSENT_WEIGHT``, so no single unexpected object can veto a room.

The captioner ``cooccurrence`` turns the table into a naive-Bayes posterior over room types
(:func:`room_posterior`); score and predictor plugins may reuse :func:`object_room_likelihood` as a prior.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from sgnav.types import REGION_TYPES, UNKNOWN_REGION

ABSENT_WEIGHT = 0.02
"""Typicality of an object in a room whose row does not list it."""

ROOM_OBJECTS: dict[str, dict[str, float]] = {
    "living room": {
        "sofa": 1.0, "chair": 0.7, "table": 0.8, "tv_monitor": 0.7, "tv_stand": 0.5, "plant": 0.6, "lamp": 0.7, "picture": 0.7,
        "shelf": 0.4, "bookshelf": 0.4, "cabinet": 0.4, "rug": 0.6, "fireplace": 0.2, "curtain": 0.5,
        "cushion": 0.6, "clock": 0.3, "mirror": 0.2, "piano": 0.1, "stool": 0.2,
    },
    "study room": {
        "desk": 1.0, "chair": 0.9, "bookshelf": 0.8, "shelf": 0.5, "lamp": 0.6, "tv_monitor": 0.6,
        "computer": 0.6, "cabinet": 0.4, "plant": 0.3, "picture": 0.3, "sofa": 0.2, "printer": 0.3, "clock": 0.2,
    },
    "dining room": {
        "table": 1.0, "chair": 1.0, "cabinet": 0.4, "lamp": 0.3, "picture": 0.5, "plant": 0.4, "shelf": 0.3,
        "sideboard": 0.4, "vase": 0.4, "rug": 0.3, "clock": 0.2,
    },
    "stair hall": {
        "stairs": 1.0, "railing": 0.6, "picture": 0.4, "plant": 0.3, "lamp": 0.2, "cabinet": 0.1, "rug": 0.2,
        "window": 0.3,
    },
    "hallway": {
        "picture": 0.6, "lamp": 0.3, "cabinet": 0.3, "shelf": 0.3, "plant": 0.3, "rug": 0.4, "mirror": 0.3,
        "door": 0.5, "bench": 0.2, "coat_rack": 0.2, "table": 0.15, "clock": 0.1,
    },
    "bedroom": {
        "bed": 1.0, "nightstand": 0.8, "wardrobe": 0.6, "dresser": 0.5, "lamp": 0.7, "pillow": 0.7,
        "chair": 0.3, "tv_monitor": 0.3, "mirror": 0.3, "picture": 0.5, "desk": 0.2, "curtain": 0.5,
        "cabinet": 0.3, "plant": 0.2, "rug": 0.3, "shelf": 0.2,
    },
    "wardrobe area": {
        "wardrobe": 1.0, "clothes": 0.8, "shelf": 0.6, "mirror": 0.5, "dresser": 0.4, "cabinet": 0.5,
        "shoe_rack": 0.3, "hanger": 0.4, "bench": 0.2,
    },
    "balcony": {
        "plant": 0.8, "chair": 0.6, "table": 0.4, "railing": 0.7, "bench": 0.2, "lamp": 0.1, "clothes": 0.2,
    },
    "laundry room": {
        "washer": 1.0, "dryer": 0.7, "sink": 0.5, "cabinet": 0.6, "shelf": 0.5, "basket": 0.5, "towel": 0.4,
        "ironing_board": 0.3, "counter": 0.3, "clothes": 0.4,
    },
    "tv room": {
        "tv_monitor": 1.0, "tv_stand": 0.7, "sofa": 0.9, "chair": 0.4, "table": 0.4, "cabinet": 0.4, "lamp": 0.4, "shelf": 0.3,
        "speaker": 0.4, "rug": 0.4, "cushion": 0.5, "plant": 0.2, "picture": 0.3,
    },
    "gym": {
        "treadmill": 0.8, "exercise_bike": 0.7, "exercise_equipment": 1.0, "dumbbell": 0.5, "bench": 0.5, "mirror": 0.6, "mat": 0.6, "tv_monitor": 0.3,
        "shelf": 0.2, "plant": 0.1,
    },
    "entryway": {
        "door": 0.8, "shoe_rack": 0.6, "coat_rack": 0.5, "bench": 0.4, "mirror": 0.4, "rug": 0.5,
        "cabinet": 0.4, "plant": 0.3, "lamp": 0.2, "picture": 0.3, "table": 0.15,
    },
    "storage": {
        "shelf": 1.0, "box": 0.8, "cabinet": 0.6, "basket": 0.3, "bucket": 0.2, "tool": 0.3, "ladder": 0.2,
    },
    "kitchen": {
        "oven": 0.9, "fridge": 0.9, "counter": 1.0, "sink": 0.9, "cabinet": 0.9, "microwave": 0.6,
        "stove": 0.7, "dishwasher": 0.4, "table": 0.3, "chair": 0.3, "stool": 0.3, "plant": 0.1,
        "kettle": 0.3, "shelf": 0.3,
    },
    "bathroom": {
        "toilet": 1.0, "sink": 1.0, "bathtub": 0.6, "shower": 0.6, "towel": 0.9, "mirror": 0.8, "cabinet": 0.5,
        "bath_mat": 0.4, "shelf": 0.3, "plant": 0.1, "washer": 0.1,
    },
    "garage": {
        "car": 0.7, "tool": 0.6, "shelf": 0.6, "box": 0.5, "bicycle": 0.4, "cabinet": 0.3, "ladder": 0.3,
        "washer": 0.2, "bucket": 0.3,
    },
}

ROOM_PRIOR: dict[str, float] = {
    "living room": 0.11, "study room": 0.06, "dining room": 0.07, "stair hall": 0.04, "hallway": 0.10,
    "bedroom": 0.16, "wardrobe area": 0.03, "balcony": 0.03, "laundry room": 0.04, "tv room": 0.05,
    "gym": 0.02, "entryway": 0.05, "storage": 0.04, "kitchen": 0.08, "bathroom": 0.12, "garage": 0.02,
}
"""How common each room type is in a home; the ``unknown`` answer gets ``UNKNOWN_PRIOR``."""

UNKNOWN_PRIOR = 0.02

ROOM_ANSWERS: tuple[str, ...] = (*REGION_TYPES, UNKNOWN_REGION)
"""Every caption a captioner may answer: the 16 region types, then ``unknown``."""

OBJECT_VOCABULARY: tuple[str, ...] = tuple(sorted({label for row in ROOM_OBJECTS.values() for label in row}))
"""Labels the table knows; any other label has the same typicality in every room (a flat prior)."""

UNKNOWN_ROOM_WEIGHT = 0.1
"""Typicality of every label in the pseudo-room ``unknown``: flat, so it wins only when the labels fit no room."""


def object_room_likelihood(label: str, room: str) -> float:
    """Evidence an object labelled ``label`` gives for ``room``: the chance such a room holds one (typicality).

    A presence model, not a draw from a per-room label distribution: a living room is not penalised for
    holding many kinds of things. Labels outside :data:`OBJECT_VOCABULARY` give the same value for every room,
    so they do not move a posterior.
    """
    if label not in OBJECT_VOCABULARY:
        return 1.0
    if room == UNKNOWN_REGION:
        return UNKNOWN_ROOM_WEIGHT
    return ROOM_OBJECTS[room].get(label, ABSENT_WEIGHT)


def room_posterior(labels: Iterable[str]) -> dict[str, float]:
    """Naive-Bayes posterior over :data:`ROOM_ANSWERS` given the labels of a region's objects (sums to 1).

    Every object is independent evidence :func:`object_room_likelihood` (repeated labels count again: many
    chairs say "dining room" louder than one); the prior is :data:`ROOM_PRIOR`.
    """
    log_scores = _LOG_PRIOR.copy()
    for label in labels:
        log_scores += _LOG_LIKELIHOOD.get(label, 0.0)  # unknown labels: flat, no effect
    weights = np.exp(log_scores - log_scores.max())
    return dict(zip(ROOM_ANSWERS, (weights / weights.sum()).tolist()))


_LOG_PRIOR = np.log([ROOM_PRIOR.get(room, UNKNOWN_PRIOR) for room in ROOM_ANSWERS])
_LOG_LIKELIHOOD = {
    label: np.log([object_room_likelihood(label, room) for room in ROOM_ANSWERS]) for label in OBJECT_VOCABULARY
}
