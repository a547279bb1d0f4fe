"""The generator's distributions: room types, adjacency tendencies, object sizes and room-conditional contents.

These tables belong to the simulator alone. The agent's commonsense (captioner, score, predictor priors) is
written separately and must never read them: otherwise the benchmark would measure how well the agent copies
the generator. Each house is drawn from its own perturbation of them (:func:`perturbed_tables`, strength
``env.table_noise``), so no single table describes every house.

Sizes are [m]; weights are relative (unnormalised).
"""

from __future__ import annotations

from dataclasses import dataclass

MAX_FLOORS = 5
FOOTPRINT_SIDE = (8.0, 25.0)  # house footprint side length range [m]
WALL_HEIGHT = (2.5, 2.9)  # floor-to-ceiling [m]
SLAB_THICKNESS = 0.2  # between floors [m]
WALL_THICKNESS = 0.1  # [m]
DOOR_WIDTH = (0.9, 1.2)  # [m]
DOOR_HEIGHT = 2.1  # [m]
OPEN_PLAN_PROBABILITY = 0.6  # an open-plan pair gets a wide opening instead of a door
EXTRA_DOOR_PROBABILITY = 0.25  # a door beyond the spanning tree, so houses have loops
ROOM_MIN_SIDE = 2.2  # [m]
ROOM_TARGET_AREA = (12.0, 40.0)  # BSP stops splitting below a target drawn from this range [m^2]
BALCONY_WALL_HEIGHT = 1.0  # the balcony's exterior parapet [m]
WALL_MOUNT_HEIGHT = 1.1  # bottom of a wall-mounted tv without a stand [m]
RAILING_HEIGHT = 1.0  # guard rail around a stair opening [m]

STAIR_WIDTH = 1.0  # [m]
STAIR_TREAD = 0.25  # [m] one forward step climbs one tread
STAIR_MAX_RISE = 0.18  # [m], below habitat's 0.2 m climb limit
STAIR_LANDING = 1.1  # free length at both ends of a flight [m]
STAIR_OPENING_MARGIN = 0.3  # the floor opening is this much wider than the flight, on its open side [m]
STAIR_HALL_GAP = 1.1  # free passage beside the flights [m]

HUB_TYPES = ("hallway", "stair hall", "entryway", "living room")
"""Rooms that doors prefer to connect to (the spanning tree grows from hubs)."""

OPEN_PLAN_PAIRS = frozenset(
    frozenset(pair)
    for pair in [
        ("kitchen", "dining room"),
        ("dining room", "living room"),
        ("living room", "hallway"),
        ("entryway", "hallway"),
        ("living room", "entryway"),
        ("tv room", "living room"),
        ("stair hall", "hallway"),
    ]
)

# Relative frequency of a room type on the ground floor / an upper floor, before adjacency and size.
GROUND_FLOOR_WEIGHTS = {
    "living room": 1.0, "study room": 0.5, "dining room": 0.9, "hallway": 0.8, "bedroom": 0.5,
    "wardrobe area": 0.1, "balcony": 0.05, "laundry room": 0.5, "tv room": 0.5, "gym": 0.25,
    "entryway": 0.6, "storage": 0.4, "kitchen": 1.0, "bathroom": 0.7, "garage": 0.35,
}
UPPER_FLOOR_WEIGHTS = {
    "living room": 0.2, "study room": 0.6, "dining room": 0.05, "hallway": 0.9, "bedroom": 2.2,
    "wardrobe area": 0.5, "balcony": 0.4, "laundry room": 0.3, "tv room": 0.4, "gym": 0.3,
    "entryway": 0.0, "storage": 0.4, "kitchen": 0.05, "bathroom": 1.2, "garage": 0.0,
}
SINGLE_FLOOR_BEDROOM_BOOST = 2.5  # a one-floor house needs its bedrooms on the ground floor

# Types that should appear once per floor at most (weight multiplied by this once one exists).
REPEAT_PENALTY = {
    "living room": 0.05, "kitchen": 0.02, "dining room": 0.04, "entryway": 0.02, "garage": 0.05,
    "tv room": 0.2, "gym": 0.1, "laundry room": 0.2, "study room": 0.4, "balcony": 0.3, "wardrobe area": 0.4,
    "hallway": 0.5,
}

# Symmetric adjacency tendencies: weight factor when the candidate room touches a room of the other type.
ADJACENCY = {
    ("bedroom", "bathroom"): 2.5,
    ("bedroom", "wardrobe area"): 3.0,
    ("bedroom", "hallway"): 1.8,
    ("bedroom", "balcony"): 2.0,
    ("kitchen", "dining room"): 4.0,
    ("dining room", "living room"): 2.5,
    ("kitchen", "laundry room"): 1.8,
    ("kitchen", "storage"): 1.5,
    ("living room", "tv room"): 1.8,
    ("living room", "entryway"): 2.0,
    ("living room", "balcony"): 1.8,
    ("hallway", "bathroom"): 1.6,
    ("hallway", "entryway"): 2.0,
    ("hallway", "study room"): 1.4,
    ("stair hall", "hallway"): 2.5,
    ("stair hall", "living room"): 1.5,
    ("garage", "laundry room"): 1.8,
    ("garage", "storage"): 1.8,
    ("bathroom", "bathroom"): 0.2,
    ("kitchen", "bathroom"): 0.3,
    ("bedroom", "kitchen"): 0.3,
}

# Size fitness: (min area, max area) [m^2] outside of which a type is unlikely; narrow rooms become hallways.
AREA_RANGE = {
    "living room": (16, 80), "study room": (6, 20), "dining room": (9, 30), "stair hall": (0, 1e9),
    "hallway": (3, 30), "bedroom": (9, 30), "wardrobe area": (3, 10), "balcony": (3, 14),
    "laundry room": (4, 12), "tv room": (9, 30), "gym": (9, 40), "entryway": (3, 14), "storage": (2, 10),
    "kitchen": (7, 30), "bathroom": (3, 12), "garage": (18, 60),
}
EXTERIOR_TYPES = ("balcony", "garage", "entryway")  # must touch the footprint boundary
NARROW_ASPECT = 2.6  # a room this elongated and at most NARROW_WIDTH wide is a hallway
NARROW_WIDTH = 2.6  # [m]

# Per room type: (floor rgb, floor pattern, wall rgb, wall pattern). Patterns: plain, tiles, planks, stripes, noise.
ROOM_STYLE = {
    "living room": ((150, 105, 70), "planks", (225, 215, 190), "plain"),
    "study room": ((120, 85, 55), "planks", (170, 190, 160), "plain"),
    "dining room": ((165, 120, 80), "planks", (215, 190, 160), "stripes"),
    "stair hall": ((140, 140, 135), "tiles", (200, 200, 205), "plain"),
    "hallway": ((175, 165, 150), "tiles", (230, 225, 210), "plain"),
    "bedroom": ((185, 165, 140), "noise", (190, 200, 225), "stripes"),
    "wardrobe area": ((170, 150, 130), "noise", (220, 205, 215), "plain"),
    "balcony": ((130, 125, 120), "tiles", (210, 210, 210), "plain"),
    "laundry room": ((200, 200, 205), "tiles", (185, 215, 225), "plain"),
    "tv room": ((110, 70, 60), "noise", (140, 120, 150), "plain"),
    "gym": ((70, 75, 80), "noise", (205, 200, 120), "plain"),
    "entryway": ((150, 90, 70), "tiles", (230, 200, 170), "plain"),
    "storage": ((120, 120, 115), "noise", (170, 165, 150), "plain"),
    "kitchen": ((220, 220, 215), "tiles", (235, 235, 200), "tiles"),
    "bathroom": ((235, 240, 245), "tiles", (160, 200, 215), "tiles"),
    "garage": ((100, 100, 100), "noise", (150, 150, 150), "plain"),
}
CEILING_RGB = (240, 240, 235)
SLAB_RGB = (160, 155, 150)
FACADE_RGB = (200, 180, 160)
STAIR_RGB = (135, 95, 60)
RAILING_RGB = (70, 60, 55)


@dataclass(frozen=True)
class Part:
    """One box of an object in the object's unit frame: fractions of (width, height, depth); front is +z."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    rgb: tuple[int, int, int]
    pattern: str = "plain"


@dataclass(frozen=True)
class ObjectKind:
    """A category's size range (width x height x depth [m]), how it is placed, and its parts."""

    size_lo: tuple[float, float, float]
    size_hi: tuple[float, float, float]
    placement: str  # "wall" (back to a wall), "free" (in the open), "corner", "on" (on a support), "hang" (on a wall)
    parts: tuple[Part, ...]
    supports: tuple[str, ...] = ()  # for "on": the categories it stands on
    elevation: float = 0.0  # for "hang": height of the bottom edge [m]


def _legs(top: float, thick: float, rgb: tuple[int, int, int]) -> tuple[Part, ...]:
    """Four legs below ``top`` (fraction of height), ``thick`` a fraction of width/depth."""
    return tuple(
        Part((x0, 0.0, z0), (x0 + thick, top, z0 + thick), rgb)
        for x0 in (0.0, 1.0 - thick)
        for z0 in (0.0, 1.0 - thick)
    )


WOOD = (140, 95, 55)
DARK_WOOD = (90, 60, 40)
WHITE = (235, 235, 230)
STEEL = (180, 182, 185)
BLACK = (25, 25, 30)

OBJECT_KINDS: dict[str, ObjectKind] = {
    # -- the six goal categories ---------------------------------------------------------------------------
    "chair": ObjectKind(
        (0.42, 0.85, 0.45), (0.55, 1.0, 0.55), "free",
        (Part((0, 0.45, 0), (1, 0.52, 1), (160, 40, 40)), Part((0, 0.52, 0), (1, 1, 0.12), (160, 40, 40)))
        + _legs(0.45, 0.1, DARK_WOOD),
    ),
    "bed": ObjectKind(
        (1.4, 0.9, 1.95), (1.9, 1.1, 2.15), "wall",
        (
            Part((0, 0, 0), (1, 0.35, 1), WOOD),
            Part((0.02, 0.35, 0.05), (0.98, 0.55, 1), (230, 230, 240), "noise"),
            Part((0, 0, 0), (1, 1, 0.05), DARK_WOOD),
            Part((0.1, 0.55, 0.07), (0.9, 0.65, 0.25), (250, 250, 250)),
            Part((0.0, 0.5, 0.45), (1.0, 0.6, 1.0), (70, 100, 170), "stripes"),
        ),
    ),
    "plant": ObjectKind(
        (0.35, 0.6, 0.35), (0.6, 1.5, 0.6), "corner",
        (Part((0.25, 0, 0.25), (0.75, 0.3, 0.75), (170, 90, 50)), Part((0, 0.3, 0), (1, 1, 1), (40, 140, 50), "noise")),
    ),
    "toilet": ObjectKind(
        (0.38, 0.75, 0.65), (0.45, 0.85, 0.75), "wall",
        (Part((0, 0.5, 0), (1, 1, 0.3), WHITE), Part((0.1, 0, 0.2), (0.9, 0.5, 1), WHITE),
         Part((0.1, 0.5, 0.3), (0.9, 0.53, 1), (200, 200, 210))),
    ),
    "tv_monitor": ObjectKind(
        (0.7, 0.45, 0.08), (1.4, 0.85, 0.12), "on",
        (Part((0, 0, 0), (1, 1, 0.7), BLACK), Part((0.03, 0.05, 0.7), (0.97, 0.95, 1), (20, 40, 90), "noise")),
        supports=("tv_stand", "desk"),
    ),
    "sofa": ObjectKind(
        (1.6, 0.8, 0.85), (2.4, 0.95, 1.0), "wall",
        (
            Part((0, 0, 0), (1, 0.5, 1), (90, 110, 80)),
            Part((0, 0, 0), (1, 1, 0.25), (80, 100, 70)),
            Part((0, 0, 0), (0.1, 0.7, 1), (80, 100, 70)),
            Part((0.9, 0, 0), (1, 0.7, 1), (80, 100, 70)),
        ),
    ),
    # -- distractors ---------------------------------------------------------------------------------------
    "tv_stand": ObjectKind(
        (1.2, 0.45, 0.4), (1.8, 0.55, 0.5), "wall", (Part((0, 0, 0), (1, 1, 1), DARK_WOOD, "planks"),),
    ),
    "cabinet": ObjectKind(
        (0.6, 0.8, 0.4), (1.2, 1.2, 0.55), "wall",
        (Part((0, 0, 0), (1, 1, 1), (190, 170, 140)), Part((0.05, 0.1, 1), (0.95, 0.95, 1.02), (170, 150, 120))),
    ),
    "table": ObjectKind(
        (0.9, 0.72, 0.8), (1.8, 0.78, 1.1), "free",
        (Part((0, 0.92, 0), (1, 1, 1), WOOD, "planks"),) + _legs(0.92, 0.07, DARK_WOOD),
    ),
    "sink": ObjectKind(
        (0.5, 0.85, 0.45), (0.8, 0.9, 0.55), "wall",
        (Part((0, 0, 0), (1, 0.9, 1), WHITE), Part((0.15, 0.9, 0.2), (0.85, 1.0, 0.9), STEEL)),
    ),
    "bathtub": ObjectKind(
        (1.5, 0.55, 0.7), (1.8, 0.6, 0.8), "wall",
        (Part((0, 0, 0), (1, 0.8, 1), WHITE), Part((0.05, 0.8, 0.08), (0.95, 1.0, 0.92), (200, 225, 240))),
    ),
    "towel": ObjectKind(
        (0.4, 0.6, 0.03), (0.7, 0.9, 0.05), "hang", (Part((0, 0, 0), (1, 1, 1), (230, 120, 140), "stripes"),),
        elevation=0.9,
    ),
    "lamp": ObjectKind(
        (0.3, 1.4, 0.3), (0.45, 1.7, 0.45), "corner",
        (Part((0.3, 0, 0.3), (0.7, 0.04, 0.7), BLACK), Part((0.46, 0.04, 0.46), (0.54, 0.75, 0.54), STEEL),
         Part((0, 0.75, 0), (1, 1, 1), (250, 230, 170))),
    ),
    "nightstand": ObjectKind(
        (0.4, 0.5, 0.35), (0.55, 0.6, 0.45), "wall", (Part((0, 0, 0), (1, 1, 1), WOOD, "planks"),),
    ),
    "desk": ObjectKind(
        (1.0, 0.72, 0.55), (1.6, 0.78, 0.75), "wall",
        (Part((0, 0.93, 0), (1, 1, 1), (200, 200, 195)), Part((0, 0, 0), (0.06, 0.93, 1), (120, 120, 120)),
         Part((0.94, 0, 0), (1, 0.93, 1), (120, 120, 120))),
    ),
    "bookshelf": ObjectKind(
        (0.8, 1.8, 0.3), (1.2, 2.1, 0.4), "wall",
        (Part((0, 0, 0), (1, 1, 0.3), DARK_WOOD), Part((0.03, 0.02, 0.3), (0.97, 0.98, 0.95), (150, 60, 60), "stripes")),
    ),
    "fridge": ObjectKind(
        (0.6, 1.7, 0.6), (0.9, 1.9, 0.7), "wall",
        (Part((0, 0, 0), (1, 1, 1), (225, 230, 235)), Part((0.85, 0.4, 1), (0.9, 0.9, 1.03), STEEL)),
    ),
    "oven": ObjectKind(
        (0.6, 0.85, 0.6), (0.75, 0.9, 0.65), "wall",
        (Part((0, 0, 0), (1, 1, 1), STEEL), Part((0.1, 0.15, 1), (0.9, 0.7, 1.02), BLACK)),
    ),
    "counter": ObjectKind(
        (1.2, 0.88, 0.6), (2.6, 0.92, 0.65), "wall",
        (Part((0, 0, 0), (1, 0.94, 1), (210, 200, 185)), Part((0, 0.94, 0), (1, 1, 1), (80, 80, 85), "noise")),
    ),
    "washer": ObjectKind(
        (0.6, 0.85, 0.6), (0.65, 0.9, 0.65), "wall",
        (Part((0, 0, 0), (1, 1, 1), WHITE), Part((0.2, 0.25, 1), (0.8, 0.75, 1.02), (60, 70, 90))),
    ),
    "shelf": ObjectKind(
        (0.8, 0.25, 0.25), (1.4, 0.3, 0.3), "hang", (Part((0, 0, 0), (1, 1, 1), WOOD),), elevation=1.4,
    ),
    "picture": ObjectKind(
        (0.5, 0.4, 0.03), (1.2, 0.8, 0.04), "hang",
        (Part((0, 0, 0), (1, 1, 0.5), DARK_WOOD), Part((0.08, 0.08, 0.5), (0.92, 0.92, 1), (200, 150, 60), "noise")),
        elevation=1.35,
    ),
    "wardrobe": ObjectKind(
        (1.0, 1.9, 0.55), (2.0, 2.2, 0.65), "wall",
        (Part((0, 0, 0), (1, 1, 1), (225, 215, 200), "planks"), Part((0.49, 0.05, 1), (0.51, 0.95, 1.02), BLACK)),
    ),
    "dresser": ObjectKind(
        (0.8, 0.8, 0.45), (1.4, 1.0, 0.5), "wall", (Part((0, 0, 0), (1, 1, 1), (160, 120, 90), "stripes"),),
    ),
    "treadmill": ObjectKind(
        (0.8, 1.3, 1.8), (0.9, 1.4, 2.0), "free",
        (Part((0, 0, 0), (1, 0.15, 1), BLACK), Part((0, 0, 0), (1, 1, 0.12), (60, 60, 65))),
    ),
    "exercise_bike": ObjectKind(
        (0.5, 1.1, 1.0), (0.6, 1.3, 1.2), "free",
        (Part((0.3, 0, 0), (0.7, 0.7, 1), (200, 40, 40)), Part((0, 0.7, 0), (1, 1, 0.2), BLACK)),
    ),
    "car": ObjectKind(
        (1.8, 1.4, 4.2), (1.9, 1.5, 4.6), "free",
        (Part((0, 0.15, 0), (1, 0.55, 1), (40, 70, 140)), Part((0.05, 0.55, 0.25), (0.95, 1, 0.75), (50, 80, 150))),
    ),
    "box": ObjectKind(
        (0.4, 0.3, 0.4), (0.7, 0.6, 0.6), "corner", (Part((0, 0, 0), (1, 1, 1), (190, 150, 100), "noise"),),
    ),
    "shoe_rack": ObjectKind(
        (0.7, 0.5, 0.3), (1.1, 0.9, 0.35), "wall", (Part((0, 0, 0), (1, 1, 1), (100, 80, 70), "stripes"),),
    ),
    "coat_rack": ObjectKind(
        (0.4, 1.7, 0.4), (0.5, 1.8, 0.5), "corner",
        (Part((0.4, 0, 0.4), (0.6, 1, 0.6), DARK_WOOD), Part((0, 0.75, 0), (1, 0.95, 1), (90, 60, 120))),
    ),
    "mirror": ObjectKind(
        (0.5, 0.7, 0.03), (0.7, 0.9, 0.04), "hang", (Part((0, 0, 0), (1, 1, 1), (190, 215, 225)),), elevation=1.1,
    ),
}

# Per room type: (category, probability of at least one, extra count range (lo, hi)). Rows are sampled
# independently, so every room varies; goal categories also appear off their typical rooms with small odds.
ROOM_CONTENTS: dict[str, list[tuple[str, float, tuple[int, int]]]] = {
    "living room": [("sofa", 0.95, (0, 1)), ("tv_stand", 0.7, (0, 0)), ("tv_monitor", 0.7, (0, 0)),
                    ("table", 0.7, (0, 0)), ("chair", 0.5, (0, 2)), ("plant", 0.6, (0, 1)), ("lamp", 0.5, (0, 1)),
                    ("picture", 0.7, (0, 2)), ("bookshelf", 0.4, (0, 0)), ("cabinet", 0.3, (0, 0))],
    "study room": [("desk", 0.95, (0, 0)), ("chair", 0.95, (0, 1)), ("bookshelf", 0.8, (0, 1)),
                   ("tv_monitor", 0.5, (0, 0)), ("plant", 0.3, (0, 0)), ("lamp", 0.5, (0, 0)),
                   ("picture", 0.4, (0, 1)), ("sofa", 0.15, (0, 0)), ("shelf", 0.4, (0, 1))],
    "dining room": [("table", 0.98, (0, 0)), ("chair", 0.98, (2, 5)), ("cabinet", 0.5, (0, 0)),
                    ("plant", 0.4, (0, 1)), ("picture", 0.6, (0, 1)), ("lamp", 0.2, (0, 0))],
    "stair hall": [("plant", 0.35, (0, 0)), ("picture", 0.5, (0, 1)), ("chair", 0.1, (0, 0))],
    "hallway": [("cabinet", 0.3, (0, 0)), ("plant", 0.3, (0, 0)), ("picture", 0.6, (0, 2)),
                ("mirror", 0.2, (0, 0)), ("chair", 0.08, (0, 0)), ("shelf", 0.2, (0, 0))],
    "bedroom": [("bed", 0.97, (0, 0)), ("nightstand", 0.85, (0, 1)), ("wardrobe", 0.6, (0, 0)),
                ("dresser", 0.4, (0, 0)), ("chair", 0.35, (0, 0)), ("desk", 0.25, (0, 0)),
                ("tv_monitor", 0.15, (0, 0)), ("lamp", 0.5, (0, 1)), ("plant", 0.25, (0, 0)),
                ("picture", 0.6, (0, 1)), ("mirror", 0.3, (0, 0))],
    "wardrobe area": [("wardrobe", 0.95, (0, 2)), ("mirror", 0.6, (0, 0)), ("dresser", 0.4, (0, 0)),
                      ("chair", 0.15, (0, 0)), ("box", 0.3, (0, 1))],
    "balcony": [("plant", 0.9, (0, 3)), ("chair", 0.7, (0, 1)), ("table", 0.4, (0, 0))],
    "laundry room": [("washer", 0.95, (0, 1)), ("cabinet", 0.6, (0, 1)), ("sink", 0.5, (0, 0)),
                     ("shelf", 0.5, (0, 1)), ("towel", 0.4, (0, 1)), ("box", 0.3, (0, 1))],
    "tv room": [("tv_stand", 0.95, (0, 0)), ("tv_monitor", 0.95, (0, 0)), ("sofa", 0.9, (0, 1)),
                ("chair", 0.4, (0, 1)), ("table", 0.4, (0, 0)), ("lamp", 0.4, (0, 0)), ("plant", 0.3, (0, 0))],
    "gym": [("treadmill", 0.7, (0, 1)), ("exercise_bike", 0.6, (0, 1)), ("tv_stand", 0.25, (0, 0)),
            ("tv_monitor", 0.25, (0, 0)), ("mirror", 0.5, (0, 1)), ("towel", 0.3, (0, 0)), ("plant", 0.2, (0, 0))],
    "entryway": [("shoe_rack", 0.8, (0, 0)), ("coat_rack", 0.6, (0, 0)), ("cabinet", 0.3, (0, 0)),
                 ("mirror", 0.5, (0, 0)), ("plant", 0.4, (0, 0)), ("chair", 0.15, (0, 0))],
    "storage": [("shelf", 0.8, (0, 2)), ("box", 0.9, (1, 4)), ("cabinet", 0.5, (0, 1))],
    "kitchen": [("counter", 0.98, (0, 1)), ("fridge", 0.95, (0, 0)), ("oven", 0.9, (0, 0)),
                ("sink", 0.9, (0, 0)), ("table", 0.3, (0, 0)), ("chair", 0.35, (0, 2)), ("cabinet", 0.5, (0, 1)),
                ("plant", 0.2, (0, 0)), ("tv_monitor", 0.08, (0, 0))],
    "bathroom": [("toilet", 0.95, (0, 0)), ("sink", 0.95, (0, 0)), ("bathtub", 0.5, (0, 0)),
                 ("towel", 0.8, (0, 1)), ("mirror", 0.7, (0, 0)), ("cabinet", 0.3, (0, 0)), ("plant", 0.1, (0, 0))],
    "garage": [("car", 0.7, (0, 0)), ("shelf", 0.7, (0, 2)), ("box", 0.7, (0, 3)), ("cabinet", 0.4, (0, 1)),
               ("washer", 0.2, (0, 0))],
}
MAX_ROOM_OCCUPANCY = 0.35  # share of a room's floor that furniture may cover, so rooms stay walkable
OBJECT_CLEARANCE = 0.45  # free gap kept between free-standing objects [m]
DOOR_CLEARANCE = 1.0  # no furniture this deep in front of a door [m]


# -- per-house perturbation --------------------------------------------------------------------------------


@dataclass(frozen=True)
class HouseTables:
    """The distributions one house is drawn from: the tables above, or a per-house perturbation of them."""

    ground_floor_weights: dict[str, float]
    upper_floor_weights: dict[str, float]
    adjacency: dict[tuple[str, str], float]
    room_contents: dict[str, list[tuple[str, float, tuple[int, int]]]]


GENERATOR_TABLES = HouseTables(GROUND_FLOOR_WEIGHTS, UPPER_FLOOR_WEIGHTS, ADJACENCY, ROOM_CONTENTS)


def perturbed_tables(rng, noise: float) -> HouseTables:
    """The generator's tables, each value redrawn around itself (``noise`` in [0, 1); 0: the tables as they are).

    A presence probability ``p`` of a category in a room type is replaced by a draw from the Beta distribution
    (the two-outcome Dirichlet) with mean ``p`` and concentration ``1 / noise^2 - 1``: it keeps its mean and
    gets the standard deviation ``noise * sqrt(p (1 - p))``. Room-type weights and adjacency factors are
    multiplied by Gamma draws with mean 1 and standard deviation ``noise`` (normalised, independent Gamma draws
    are a Dirichlet: the room-type mix of a floor is resampled around the table's). Zero weights stay zero.
    """
    if noise == 0:
        return GENERATOR_TABLES
    concentration = 1.0 / noise**2 - 1.0

    def scaled(value: float) -> float:
        return value * float(rng.gamma(1.0 / noise**2, noise**2))

    return HouseTables(
        {kind: scaled(weight) for kind, weight in GROUND_FLOOR_WEIGHTS.items()},
        {kind: scaled(weight) for kind, weight in UPPER_FLOOR_WEIGHTS.items()},
        {pair: scaled(factor) for pair, factor in ADJACENCY.items()},
        {
            room: [(category, float(rng.beta(concentration * p, concentration * (1 - p))), extra)
                   for category, p, extra in rows]
            for room, rows in ROOM_CONTENTS.items()
        },
    )
