"""The agent's commonsense about homes: which objects occur in which room types, which rooms neighbour which,
and which rooms lie on an upper floor.

Written for the agent from general knowledge of real homes (it is *not* read from, and must never be tuned to,
the simulator's generator tables; a test checks that this module imports nothing from the simulator). Like any
prior it is good but imperfect on a given benchmark: real homes keep a television in many bedrooms, plants in
kitchens, stairs in entry halls and living rooms, a sink in the laundry and a fridge in the garage.

- ``ROOM_OBJECTS[room][label]``: how typical ``label`` is in ``room`` on a 0-1 scale (1: almost every such
  room has one; 0.1: occasional). Labels absent from a room's row get ``ABSENT_WEIGHT``, so no single
  unexpected object can veto a room.
- ``ROOM_PRIOR[room]``: how common each room type is among the rooms of a home.
- ``ROOM_NEIGHBOURS[room][other]``: how usual it is that the two room types adjoin (share a wall with a door
  or an open-plan opening), 0-1, symmetric; see :func:`neighbour_typicality`.
- ``UPPER_FLOOR_SHARE[room]``: in a home with more than one floor, the share of the rooms of that type that lie
  above the ground floor; see :func:`floor_prior` and :func:`object_upper_floor_share`.

The captioner ``cooccurrence`` turns the object table into a naive-Bayes posterior over room types
(:func:`room_posterior`); score and predictor plugins may reuse :func:`object_room_likelihood` as a prior, and
floor-level decisions :func:`object_upper_floor_share`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from sgnav import portable
from sgnav.types import REGION_TYPES, UNKNOWN_REGION

ABSENT_WEIGHT = 0.02
"""Typicality of an object in a room whose row does not list it."""

ROOM_OBJECTS: dict[str, dict[str, float]] = {
    "living room": {
        "sofa": 0.95, "table": 0.8, "cushion": 0.75, "tv_monitor": 0.75, "rug": 0.65, "curtain": 0.6,
        "lamp": 0.6, "chair": 0.6, "picture": 0.55, "plant": 0.5, "tv_stand": 0.4, "cabinet": 0.4,
        "shelf": 0.35, "bookshelf": 0.3, "speaker": 0.3, "vase": 0.3, "clock": 0.25, "fireplace": 0.2,
        "mirror": 0.2, "stairs": 0.15, "stool": 0.1, "desk": 0.1, "piano": 0.05,
    },
    "study room": {
        "desk": 0.95, "chair": 0.9, "tv_monitor": 0.8, "computer": 0.7, "bookshelf": 0.6, "lamp": 0.5,
        "shelf": 0.5, "cabinet": 0.35, "printer": 0.35, "sofa": 0.2, "picture": 0.2, "plant": 0.2, "rug": 0.2,
        "box": 0.15, "clock": 0.15, "bed": 0.1,
    },
    "dining room": {
        "table": 1.0, "chair": 1.0, "lamp": 0.5, "picture": 0.4, "sideboard": 0.4, "vase": 0.35,
        "cabinet": 0.3, "rug": 0.3, "plant": 0.25, "shelf": 0.2, "clock": 0.15, "mirror": 0.15,
        "tv_monitor": 0.1,
    },
    "stair hall": {
        "stairs": 1.0, "railing": 0.8, "window": 0.4, "picture": 0.3, "lamp": 0.2, "plant": 0.15, "rug": 0.15,
        "cabinet": 0.1, "shoe_rack": 0.1, "coat_rack": 0.1,
    },
    "hallway": {
        "door": 0.7, "picture": 0.4, "rug": 0.4, "mirror": 0.35, "lamp": 0.25, "cabinet": 0.2, "shelf": 0.2,
        "coat_rack": 0.2, "shoe_rack": 0.2, "stairs": 0.2, "bench": 0.15, "plant": 0.1, "table": 0.1,
        "clock": 0.1, "bookshelf": 0.1,
    },
    "bedroom": {
        "bed": 0.97, "nightstand": 0.85, "pillow": 0.8, "lamp": 0.75, "wardrobe": 0.6, "curtain": 0.6,
        "dresser": 0.55, "mirror": 0.45, "tv_monitor": 0.4, "chair": 0.4, "picture": 0.4, "rug": 0.35,
        "desk": 0.3, "cabinet": 0.25, "shelf": 0.25, "bookshelf": 0.2, "plant": 0.15, "clock": 0.15,
        "box": 0.1, "tv_stand": 0.1,
    },
    "wardrobe area": {
        "clothes": 0.9, "shelf": 0.8, "hanger": 0.5, "wardrobe": 0.5, "mirror": 0.5, "shoe_rack": 0.35,
        "cabinet": 0.35, "dresser": 0.3, "box": 0.3, "bench": 0.15, "chair": 0.05,
    },
    "balcony": {
        "railing": 0.85, "plant": 0.75, "chair": 0.7, "table": 0.55, "clothes": 0.2, "bench": 0.15,
        "lamp": 0.1, "sofa": 0.1, "box": 0.05, "washer": 0.05,
    },
    "laundry room": {
        "washer": 0.95, "dryer": 0.75, "basket": 0.6, "shelf": 0.55, "cabinet": 0.5, "clothes": 0.45,
        "sink": 0.45, "ironing_board": 0.35, "counter": 0.3, "towel": 0.3, "box": 0.1, "fridge": 0.05,
    },
    "tv room": {
        "tv_monitor": 0.95, "sofa": 0.85, "cushion": 0.55, "tv_stand": 0.5, "rug": 0.45, "speaker": 0.4,
        "table": 0.4, "chair": 0.35, "lamp": 0.3, "shelf": 0.3, "cabinet": 0.3, "picture": 0.25,
        "bookshelf": 0.15, "plant": 0.1,
    },
    "gym": {
        "exercise_equipment": 1.0, "mat": 0.65, "dumbbell": 0.6, "mirror": 0.5, "treadmill": 0.45,
        "bench": 0.45, "exercise_bike": 0.4, "tv_monitor": 0.25, "towel": 0.25, "shelf": 0.2, "speaker": 0.2,
        "box": 0.1, "plant": 0.05,
    },
    "entryway": {
        "door": 0.9, "rug": 0.55, "shoe_rack": 0.5, "coat_rack": 0.5, "bench": 0.45, "mirror": 0.45,
        "cabinet": 0.4, "picture": 0.3, "stairs": 0.25, "lamp": 0.2, "plant": 0.15, "table": 0.15, "chair": 0.1,
    },
    "storage": {
        "shelf": 0.85, "box": 0.8, "cabinet": 0.35, "basket": 0.3, "tool": 0.25, "bucket": 0.2, "ladder": 0.2,
        "fridge": 0.05, "washer": 0.05, "bookshelf": 0.05,
    },
    "kitchen": {
        "cabinet": 0.95, "counter": 0.95, "sink": 0.95, "fridge": 0.95, "oven": 0.9, "stove": 0.8,
        "microwave": 0.7, "chair": 0.5, "dishwasher": 0.5, "table": 0.45, "kettle": 0.4, "stool": 0.3,
        "shelf": 0.3, "plant": 0.3, "towel": 0.3, "tv_monitor": 0.15, "washer": 0.15,
    },
    "bathroom": {
        "sink": 0.98, "mirror": 0.95, "toilet": 0.9, "towel": 0.9, "cabinet": 0.7, "shower": 0.65,
        "bathtub": 0.45, "bath_mat": 0.45, "counter": 0.4, "shelf": 0.3, "washer": 0.15, "basket": 0.15,
        "plant": 0.1,
    },
    "garage": {
        "car": 0.7, "shelf": 0.65, "box": 0.6, "tool": 0.6, "bicycle": 0.4, "cabinet": 0.4, "ladder": 0.35,
        "bucket": 0.3, "washer": 0.25, "fridge": 0.15, "exercise_equipment": 0.1, "treadmill": 0.05,
    },
}

ROOM_PRIOR: dict[str, float] = {
    "living room": 0.10, "study room": 0.05, "dining room": 0.06, "stair hall": 0.03, "hallway": 0.11,
    "bedroom": 0.185, "wardrobe area": 0.03, "balcony": 0.03, "laundry room": 0.03, "tv room": 0.03,
    "gym": 0.015, "entryway": 0.04, "storage": 0.035, "kitchen": 0.09, "bathroom": 0.14, "garage": 0.025,
}
"""How common each room type is in a home; the ``unknown`` answer gets ``UNKNOWN_PRIOR``."""

UNKNOWN_PRIOR = 0.02

ROOM_ANSWERS: tuple[str, ...] = (*REGION_TYPES, UNKNOWN_REGION)
"""Every caption a captioner may answer: the 16 region types, then ``unknown``."""

OBJECT_VOCABULARY: tuple[str, ...] = tuple(sorted({label for row in ROOM_OBJECTS.values() for label in row}))
"""Labels the table knows; any other label has the same typicality in every room (a flat prior)."""

UNKNOWN_ROOM_WEIGHT = 0.1
"""Typicality of every label in the pseudo-room ``unknown``: flat, so it wins only when the labels fit no room."""


NEIGHBOUR_DEFAULT = 0.2
"""Typicality of a pair of room types that :data:`ROOM_NEIGHBOURS` does not list."""

_NEIGHBOUR_PAIRS: dict[tuple[str, str], float] = {
    # circulation: hallways and stair halls reach most rooms, entryways the day rooms
    ("hallway", "bedroom"): 0.9, ("hallway", "bathroom"): 0.85, ("hallway", "stair hall"): 0.8,
    ("hallway", "entryway"): 0.8, ("hallway", "living room"): 0.7, ("hallway", "study room"): 0.6,
    ("hallway", "storage"): 0.6, ("hallway", "kitchen"): 0.55, ("hallway", "laundry room"): 0.5,
    ("hallway", "tv room"): 0.45, ("hallway", "dining room"): 0.4, ("hallway", "hallway"): 0.4,
    ("hallway", "gym"): 0.35, ("hallway", "garage"): 0.35, ("hallway", "wardrobe area"): 0.3,
    ("hallway", "balcony"): 0.1,
    ("stair hall", "living room"): 0.5, ("stair hall", "entryway"): 0.6, ("stair hall", "bedroom"): 0.3,
    ("stair hall", "storage"): 0.3, ("stair hall", "bathroom"): 0.2, ("stair hall", "garage"): 0.2,
    ("stair hall", "tv room"): 0.2, ("stair hall", "kitchen"): 0.2, ("stair hall", "balcony"): 0.05,
    ("entryway", "living room"): 0.7, ("entryway", "garage"): 0.45, ("entryway", "storage"): 0.35,
    ("entryway", "kitchen"): 0.3, ("entryway", "dining room"): 0.3, ("entryway", "bathroom"): 0.2,
    ("entryway", "bedroom"): 0.05, ("entryway", "balcony"): 0.02, ("entryway", "wardrobe area"): 0.1,
    # day rooms open onto each other
    ("living room", "dining room"): 0.8, ("living room", "kitchen"): 0.6, ("living room", "balcony"): 0.55,
    ("living room", "tv room"): 0.5, ("living room", "study room"): 0.35, ("living room", "bedroom"): 0.2,
    ("living room", "storage"): 0.15, ("living room", "bathroom"): 0.1, ("living room", "gym"): 0.1,
    ("living room", "laundry room"): 0.05, ("living room", "garage"): 0.05, ("living room", "wardrobe area"): 0.02,
    ("kitchen", "dining room"): 0.9, ("kitchen", "laundry room"): 0.45, ("kitchen", "storage"): 0.45,
    ("kitchen", "garage"): 0.3, ("kitchen", "balcony"): 0.2, ("kitchen", "tv room"): 0.2,
    ("kitchen", "study room"): 0.1, ("kitchen", "bathroom"): 0.08, ("kitchen", "bedroom"): 0.05,
    ("kitchen", "gym"): 0.05, ("kitchen", "wardrobe area"): 0.02,
    ("dining room", "tv room"): 0.3, ("dining room", "balcony"): 0.25, ("dining room", "storage"): 0.2,
    ("dining room", "study room"): 0.15, ("dining room", "bedroom"): 0.05, ("dining room", "bathroom"): 0.05,
    ("dining room", "garage"): 0.03, ("dining room", "wardrobe area"): 0.02,
    # night rooms cluster
    ("bedroom", "wardrobe area"): 0.75, ("bedroom", "bathroom"): 0.7, ("bedroom", "bedroom"): 0.4,
    ("bedroom", "balcony"): 0.35, ("bedroom", "study room"): 0.3, ("bedroom", "storage"): 0.2,
    ("bedroom", "tv room"): 0.15, ("bedroom", "laundry room"): 0.1, ("bedroom", "gym"): 0.1,
    ("bedroom", "garage"): 0.02,
    ("bathroom", "wardrobe area"): 0.4, ("bathroom", "laundry room"): 0.35, ("bathroom", "gym"): 0.3,
    ("bathroom", "study room"): 0.1, ("bathroom", "bathroom"): 0.05, ("bathroom", "garage"): 0.05,
    ("bathroom", "balcony"): 0.05,
    # service rooms
    ("garage", "storage"): 0.55, ("garage", "laundry room"): 0.5, ("garage", "gym"): 0.35,
    ("garage", "balcony"): 0.01, ("garage", "study room"): 0.05, ("garage", "wardrobe area"): 0.02,
    ("laundry room", "storage"): 0.4, ("laundry room", "balcony"): 0.15, ("laundry room", "wardrobe area"): 0.15,
    ("wardrobe area", "storage"): 0.3, ("gym", "storage"): 0.2, ("gym", "tv room"): 0.2,
    ("study room", "tv room"): 0.25, ("study room", "storage"): 0.15, ("study room", "balcony"): 0.15,
    ("tv room", "balcony"): 0.1,
}

ROOM_NEIGHBOURS: dict[str, dict[str, float]] = {
    room: {
        other: _NEIGHBOUR_PAIRS.get((room, other), _NEIGHBOUR_PAIRS.get((other, room), NEIGHBOUR_DEFAULT))
        for other in REGION_TYPES
    }
    for room in REGION_TYPES
}
"""``ROOM_NEIGHBOURS[room][other]``: how usual it is that rooms of the two types adjoin (share a wall with a
door or an open-plan opening), 0-1 and symmetric: 0.9 for a kitchen and its dining room, 0.05 for a kitchen
and a bedroom; pairs nobody thinks of either way get :data:`NEIGHBOUR_DEFAULT`."""

UPPER_FLOOR_SHARE: dict[str, float] = {
    "bedroom": 0.75, "wardrobe area": 0.75, "balcony": 0.7, "bathroom": 0.55, "hallway": 0.55,
    "study room": 0.5, "stair hall": 0.5, "storage": 0.4, "tv room": 0.35, "laundry room": 0.35, "gym": 0.3,
    "living room": 0.15, "dining room": 0.08, "kitchen": 0.07, "entryway": 0.03, "garage": 0.02,
}
"""In a home with more than one floor: the share of the rooms of each type that lie above the ground floor
(bedrooms mostly upstairs; kitchens, entryways and garages on the ground floor)."""


def neighbour_typicality(room: str, other: str) -> float:
    """How usual it is that a ``room`` adjoins an ``other`` (:data:`ROOM_NEIGHBOURS`); 0-1, symmetric.

    Pairs with ``unknown`` or a type outside :data:`REGION_TYPES` get :data:`NEIGHBOUR_DEFAULT`.
    """
    return ROOM_NEIGHBOURS.get(room, {}).get(other, NEIGHBOUR_DEFAULT)


def floor_prior(room: str, upper_floor: bool) -> float:
    """Probability that a ``room`` of a multi-floor home lies on an upper floor (``upper_floor``) or on the
    ground floor; 0.5 each for ``unknown`` and types outside :data:`REGION_TYPES`."""
    share = UPPER_FLOOR_SHARE.get(room, 0.5)
    return share if upper_floor else 1.0 - share


def object_upper_floor_share(label: str) -> float:
    """Probability that an object labelled ``label`` in a multi-floor home is above the ground floor.

    Marginalises the room over the rooms whose row lists it (:data:`ROOM_PRIOR` x typicality), each with its
    :data:`UPPER_FLOOR_SHARE`: a bed is mostly upstairs (about 0.7), an oven or a car mostly not. 0.5 for labels
    outside :data:`OBJECT_VOCABULARY`.
    """
    if label not in OBJECT_VOCABULARY:
        return 0.5
    weights = {room: ROOM_PRIOR[room] * ROOM_OBJECTS[room].get(label, 0.0) for room in REGION_TYPES}
    return sum(w * UPPER_FLOOR_SHARE[room] for room, w in weights.items()) / sum(weights.values())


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
    weights = portable.exp(log_scores - log_scores.max())
    return dict(zip(ROOM_ANSWERS, (weights / weights.sum()).tolist()))


_LOG_PRIOR = portable.log([ROOM_PRIOR.get(room, UNKNOWN_PRIOR) for room in ROOM_ANSWERS])
_LOG_LIKELIHOOD = {
    label: portable.log([object_room_likelihood(label, room) for room in ROOM_ANSWERS]) for label in OBJECT_VOCABULARY
}


# -- named priors: the tables above ("general") or others (e.g. "learned" from train houses) -------------------


@dataclass(frozen=True)
class Priors:
    """A set of the four commonsense tables, with the functions above over them.

    ``general`` (:data:`GENERAL_PRIORS`) is this module's hand-written tables; other sets (``learned``: estimated
    from train houses, :mod:`sgnav_plugins.learned_imagination.priors`) register under their own name with
    :func:`register_priors`, and components that read commonsense take a ``priors`` name in their config.

    Attributes:
        name: the registered name.
        room_objects: ``[room][label]`` typicality 0-1 (the share of such rooms holding one).
        room_prior: ``[room]`` share of rooms of a home.
        room_neighbours: ``[other][room]``: how usual it is that a ``room`` adjoins an ``other`` 0-1 (the
            hand-written table is symmetric; a learned one is the share of rooms of type ``room`` with an
            ``other`` next door).
        upper_floor_share: ``[room]`` share above the ground floor in a multi-floor home.
        absent_weight: typicality of a label a room's row does not list.
        neighbour_default: typicality of a pair the neighbour table does not list.
    """

    name: str
    room_objects: Mapping[str, Mapping[str, float]]
    room_prior: Mapping[str, float]
    room_neighbours: Mapping[str, Mapping[str, float]]
    upper_floor_share: Mapping[str, float]
    absent_weight: float = ABSENT_WEIGHT
    neighbour_default: float = NEIGHBOUR_DEFAULT

    @property
    def vocabulary(self) -> frozenset[str]:
        """Labels some room's row lists."""
        return frozenset(label for row in self.room_objects.values() for label in row)

    def typicality(self, label: str, room: str) -> float:
        """How typical ``label`` is in a ``room`` (``absent_weight`` where the row does not list it)."""
        return float(self.room_objects.get(room, {}).get(label, self.absent_weight))

    def neighbour_typicality(self, room: str, other: str) -> float:
        """How usual it is that a ``room`` adjoins an ``other`` (see :func:`neighbour_typicality`)."""
        return float(self.room_neighbours.get(other, {}).get(room, self.neighbour_default))

    def floor_prior(self, room: str, upper_floor: bool) -> float:
        """As :func:`floor_prior`, from this set's upper-floor shares."""
        share = float(self.upper_floor_share.get(room, 0.5))
        return share if upper_floor else 1.0 - share

    def relevance(self, label: str, target: str) -> float:
        """u_s of a label for ``target`` [0, 1], as :func:`sgnav.scoring.cooccurrence_relevance` computes it from
        this set's tables (for ``general`` the very same numbers)."""
        if label == target:
            return 1.0
        if label in self.room_objects:
            return self.typicality(target, label)
        rooms = list(self.room_objects)
        known = label in self.vocabulary
        weights = np.array([self.room_prior.get(room, 0.0) * (self.typicality(label, room) if known else 1.0)
                            for room in rooms])
        values = np.array([self.typicality(target, room) for room in rooms])
        return float(portable.dot(weights, values) / weights.sum()) if weights.sum() > 0 else 0.0


GENERAL_PRIORS = Priors("general", ROOM_OBJECTS, ROOM_PRIOR, ROOM_NEIGHBOURS, UPPER_FLOOR_SHARE)
"""This module's hand-written tables: the default everywhere."""

_PRIOR_SOURCES: dict[str, Callable[[], Priors]] = {"general": lambda: GENERAL_PRIORS}
_LOADED: dict[str, Priors] = {}


def register_priors(name: str, load: Callable[[], Priors]) -> None:
    """Make a set of priors selectable as ``priors: <name>``; ``load`` runs on first use.

    Raises:
        ValueError: ``name`` is registered already (no silent overwrite).
    """
    if name in _PRIOR_SOURCES:
        raise ValueError(f"priors {name!r} are registered already")
    _PRIOR_SOURCES[name] = load


def prior_names() -> tuple[str, ...]:
    """The registered names of priors, ``general`` first."""
    return tuple(_PRIOR_SOURCES)


def priors_named(name: str) -> Priors:
    """The priors registered as ``name`` (loaded once per process).

    Raises:
        ConfigError: no such name (the message lists the registered ones), or the loader's one-line error.
    """
    if name not in _LOADED:
        if name not in _PRIOR_SOURCES:
            from sgnav.errors import ConfigError

            raise ConfigError(f"priors={name!r} is not registered; choose one of: {', '.join(prior_names())}")
        _LOADED[name] = _PRIOR_SOURCES[name]()
    return _LOADED[name]
