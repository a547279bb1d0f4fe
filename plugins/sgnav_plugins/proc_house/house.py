"""Procedural multi-floor house generator (seeded, deterministic).

Steps:
1. footprint and floor count; every floor shares the footprint;
2. in a multi-floor house, a stair hall at the same place on every floor, cut out first;
3. binary space partition of the rest into rooms, per floor;
4. room types sampled by floor weights, size fitness and adjacency tendencies (the house's own perturbation
   of ``tables``, see :func:`tables.perturbed_tables`);
5. doors on a spanning tree of the room adjacency graph grown from hubs, extra doors, open-plan openings;
6. walls (with openings and lintels), floor and ceiling slabs (with the stair openings), straight flights of
   stairs (rise <= 0.18 m) switching sides from floor to floor, guard rails around the openings;
7. objects from the house's room-conditional tables: against walls, in corners, free-standing, on supports,
   hung.

All coordinates are snapped to :data:`SNAP` (5 cm) so that stair edges align with the navigation grid.
World frame: x in [0, width], z in [0, depth], y up, floor ``k`` at ``floors[k].base_height``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sgnav.types import REGION_TYPES

from . import tables as T
from .geometry import BoxScene, SceneBuilder

SNAP = 0.05  # [m]
END_RECESS = 0.002  # [m]
MAX_FLOORS = T.MAX_FLOORS


def snap(value: float) -> float:
    return round(round(value / SNAP) * SNAP, 6)


Rect = tuple[float, float, float, float]  # (x0, z0, x1, z1) [m]


@dataclass(frozen=True)
class Floor:
    index: int
    base_height: float  # y of the walkable floor surface [m]
    wall_height: float  # floor to ceiling [m]


@dataclass(frozen=True)
class Room:
    room_id: int
    type: str  # one of sgnav.types.REGION_TYPES
    floor: int
    rect: Rect  # axis-aligned, x-z, wall centre lines [m]
    floor_height: float  # [m]

    @property
    def polygon(self) -> np.ndarray:
        """(4, 2) corners in x-z [m], counter-clockwise seen from above."""
        x0, z0, x1, z1 = self.rect
        return np.array([[x0, z0], [x0, z1], [x1, z1], [x1, z0]])

    @property
    def area(self) -> float:
        x0, z0, x1, z1 = self.rect
        return (x1 - x0) * (z1 - z0)

    @property
    def center(self) -> tuple[float, float]:
        x0, z0, x1, z1 = self.rect
        return (x0 + x1) / 2, (z0 + z1) / 2

    def contains(self, x: float, z: float) -> bool:
        x0, z0, x1, z1 = self.rect
        return x0 <= x <= x1 and z0 <= z <= z1


@dataclass(frozen=True)
class ObjectInstance:
    object_id: int  # == semantic instance id
    category: str
    bbox_min: np.ndarray  # (3,) [m]
    bbox_max: np.ndarray  # (3,) [m]
    room_id: int
    floor: int

    @property
    def center(self) -> np.ndarray:
        return (self.bbox_min + self.bbox_max) / 2


@dataclass(frozen=True)
class Stair:
    """A straight flight from ``from_floor`` to ``to_floor``; ``bottom``/``top`` lie on its landings."""

    stair_id: int  # semantic instance id, category "stairs"
    from_floor: int
    to_floor: int
    bbox_min: np.ndarray
    bbox_max: np.ndarray
    bottom: np.ndarray  # (3,) feet position in front of the first step [m]
    top: np.ndarray  # (3,) feet position beyond the last step [m]
    num_steps: int
    rise: float  # per step [m]


@dataclass
class Opening:
    """A door or open-plan opening on a wall line: ``axis`` 0 = wall along z at x = coord, 1 = along x at z = coord."""

    axis: int
    coord: float
    lo: float
    hi: float
    open_plan: bool


@dataclass
class House:
    seed: int
    width: float  # footprint along x [m]
    depth: float  # footprint along z [m]
    floors: list[Floor]
    rooms: list[Room]
    objects: list[ObjectInstance]
    stairs: list[Stair]
    scene: BoxScene
    openings: dict[int, list[Opening]] = field(default_factory=dict)  # per floor
    tables: T.HouseTables = T.GENERATOR_TABLES  # the distributions its rooms and objects were drawn from

    @property
    def num_floors(self) -> int:
        return len(self.floors)

    def floor_of(self, position) -> int:
        """The floor a feet position belongs to: the highest whose base is at most 0.25 m above ``y``."""
        return max([0] + [f.index for f in self.floors if f.base_height <= position[1] + 0.25])

    def room_at(self, position) -> Room | None:
        """The room holding a feet position (x, y, z) [m], or None outside every room."""
        floor = self.floor_of(position)
        return next((r for r in self.rooms if r.floor == floor and r.contains(position[0], position[2])), None)

    def categories(self) -> dict[int, str]:
        """Semantic instance id -> category, stairs included."""
        table = {o.object_id: o.category for o in self.objects}
        table.update({s.stair_id: "stairs" for s in self.stairs})
        return table


# -- 1-2. footprint and stair hall ----------------------------------------------------------------------------


@dataclass(frozen=True)
class StairHallPlan:
    rect: Rect
    num_steps: int
    rise: float


def draw_footprint(rng: np.random.Generator) -> tuple[float, float]:
    """Side lengths [m], biased toward smaller houses (most real houses are 8-15 m a side)."""
    lo, hi = T.FOOTPRINT_SIDE
    width, depth = (snap(lo + (hi - lo) * rng.beta(1.6, 3.2)) for _ in range(2))
    return width, depth


def plan_stair_hall(rng: np.random.Generator, width: float, depth: float, wall_height: float, n_floors: int) -> StairHallPlan:
    """A hall that holds the flights (one per side, alternating) with landings at both ends."""
    storey = wall_height + T.SLAB_THICKNESS
    num_steps = math.ceil(storey / T.STAIR_MAX_RISE - 1e-9)
    flight = (num_steps - 1) * T.STAIR_TREAD
    hall_length = snap(flight + 2 * T.STAIR_LANDING)
    hall_width = T.STAIR_WIDTH + T.STAIR_OPENING_MARGIN + T.STAIR_HALL_GAP
    if n_floors >= 3:
        hall_width += T.STAIR_WIDTH + T.STAIR_OPENING_MARGIN
    hall_width = snap(hall_width + T.WALL_THICKNESS)
    x0 = pick_cut(rng, width, hall_width)
    z0 = pick_cut(rng, depth, hall_length)
    return StairHallPlan((x0, z0, x0 + hall_width, z0 + hall_length), num_steps, storey / num_steps)


def pick_cut(rng: np.random.Generator, total: float, size: float) -> float:
    """Offset of a ``size`` piece in ``[0, total]`` leaving either nothing or at least a room's width beside it."""
    lo, hi = T.ROOM_MIN_SIDE, total - size - T.ROOM_MIN_SIDE
    choices = [0.0, snap(total - size)]
    if hi >= lo:
        choices.append(snap(rng.uniform(lo, hi)))
    return choices[rng.choice(len(choices), p=[0.25, 0.25, 0.5] if len(choices) == 3 else [0.5, 0.5])]


def pieces_around(footprint: Rect, hole: Rect) -> list[Rect]:
    """The rectangles of ``footprint`` minus ``hole``: strips left and right, then above and below."""
    fx0, fz0, fx1, fz1 = footprint
    hx0, hz0, hx1, hz1 = hole
    pieces = [(fx0, fz0, hx0, fz1), (hx1, fz0, fx1, fz1), (hx0, fz0, hx1, hz0), (hx0, hz1, hx1, fz1)]
    return [p for p in pieces if p[2] - p[0] > 1e-6 and p[3] - p[1] > 1e-6]


# -- 3. binary space partition ------------------------------------------------------------------------------


def partition(rng: np.random.Generator, rect: Rect) -> list[Rect]:
    """Split recursively until a drawn target area is reached or the pieces would get too narrow."""
    x0, z0, x1, z1 = rect
    w, d = x1 - x0, z1 - z0
    target = rng.uniform(*T.ROOM_TARGET_AREA)
    can_x, can_z = w >= 2 * T.ROOM_MIN_SIDE, d >= 2 * T.ROOM_MIN_SIDE
    if w * d <= target or not (can_x or can_z):
        return [rect]
    split_x = can_x and (not can_z or (w >= d) == (rng.random() < 0.85))
    length = w if split_x else d
    cut = snap(rng.uniform(T.ROOM_MIN_SIDE, length - T.ROOM_MIN_SIDE))
    if split_x:
        return partition(rng, (x0, z0, x0 + cut, z1)) + partition(rng, (x0 + cut, z0, x1, z1))
    return partition(rng, (x0, z0, x1, z0 + cut)) + partition(rng, (x0, z0 + cut, x1, z1))


def shared_edge(a: Rect, b: Rect) -> tuple[int, float, float, float] | None:
    """(axis, coord, lo, hi) of the wall line two rectangles share, or None (axis as in :class:`Opening`)."""
    for axis, (lo_i, hi_i, span_lo, span_hi) in enumerate(((0, 2, 1, 3), (1, 3, 0, 2))):
        if abs(a[hi_i] - b[lo_i]) < 1e-6:
            coord = a[hi_i]
        elif abs(a[lo_i] - b[hi_i]) < 1e-6:
            coord = a[lo_i]
        else:
            continue
        lo, hi = max(a[span_lo], b[span_lo]), min(a[span_hi], b[span_hi])
        if hi - lo > 1e-6:
            return axis, coord, lo, hi
    return None


# -- 4. room types --------------------------------------------------------------------------------------------


def assign_room_types(
    rng: np.random.Generator, rects: list[Rect], hall_index: int | None, floor: int, n_floors: int, footprint: Rect,
    tables: T.HouseTables,
) -> list[str]:
    """Sample a type per room: floor weights x size fitness x adjacency to already typed neighbours."""
    types: list[str | None] = [None] * len(rects)
    if hall_index is not None:
        types[hall_index] = "stair hall"
    neighbours = [[j for j in range(len(rects)) if j != i and shared_edge(rects[i], rects[j])] for i in range(len(rects))]
    order = sorted(range(len(rects)), key=lambda i: -area(rects[i]) * rng.uniform(0.7, 1.3))
    if floor == 0 and rng.random() < 0.85:
        largest = next(i for i in order if types[i] is None)
        types[largest] = "living room"
    base = tables.ground_floor_weights if floor == 0 else tables.upper_floor_weights
    candidates = [t for t in REGION_TYPES if t != "stair hall"]
    for i in order:
        if types[i] is not None:
            continue
        weights = np.array([type_weight(t, i, rects, types, neighbours, base, n_floors, footprint, tables.adjacency)
                            for t in candidates])
        types[i] = candidates[rng.choice(len(candidates), p=weights / weights.sum())]
    return types  # type: ignore[return-value]


def type_weight(kind, i, rects, types, neighbours, base, n_floors, footprint, adjacency) -> float:
    weight = base[kind] + 1e-3
    if kind == "bedroom" and n_floors == 1:
        weight *= T.SINGLE_FLOOR_BEDROOM_BOOST
    lo, hi = T.AREA_RANGE[kind]
    if not lo <= area(rects[i]) <= hi:
        weight *= 0.08
    if kind in T.EXTERIOR_TYPES and not touches_boundary(rects[i], footprint):
        weight *= 0.01
    narrow = is_narrow(rects[i])
    weight *= (6.0 if kind == "hallway" else 0.4) if narrow else (0.25 if kind == "hallway" else 1.0)
    if kind in types:
        weight *= T.REPEAT_PENALTY.get(kind, 1.0)
    for j in neighbours[i]:
        if types[j] is not None:
            weight *= adjacency.get((kind, types[j]), adjacency.get((types[j], kind), 1.0))
    return weight


def area(rect: Rect) -> float:
    return (rect[2] - rect[0]) * (rect[3] - rect[1])


def is_narrow(rect: Rect) -> bool:
    w, d = rect[2] - rect[0], rect[3] - rect[1]
    return min(w, d) <= T.NARROW_WIDTH and max(w, d) / min(w, d) >= T.NARROW_ASPECT


def touches_boundary(rect: Rect, footprint: Rect) -> bool:
    return any(abs(rect[k] - footprint[k]) < 1e-6 for k in range(4))


# -- 5. doors -------------------------------------------------------------------------------------------------


def plan_openings(
    rng: np.random.Generator, rects: list[Rect], types: list[str], allowed: dict[int, list[tuple[int, float, float, float]]]
) -> list[Opening]:
    """Doors on a spanning tree grown from hubs (randomised Prim), plus extra doors and open-plan openings.

    ``allowed[i]`` restricts where room ``i`` may have openings (the stair hall: only at its landings).
    """
    edges = {}
    for i in range(len(rects)):
        for j in range(i + 1, len(rects)):
            edge = shared_edge(rects[i], rects[j])
            if edge is not None:
                span = usable_span(edge, allowed.get(i), allowed.get(j))
                if span is not None and span[3] - span[2] >= T.DOOR_WIDTH[0] + 0.2:
                    edges[(i, j)] = span
    hubs = [i for i, t in enumerate(types) if t in T.HUB_TYPES] or [0]
    connected = {hubs[rng.integers(len(hubs))]}
    chosen = []
    while True:
        frontier = [(i, j) for (i, j) in edges if (i in connected) != (j in connected)]
        if not frontier:
            break
        cost = [rng.random() + (0.0 if {types[i], types[j]} & set(T.HUB_TYPES) else 0.8) for i, j in frontier]
        i, j = frontier[int(np.argmin(cost))]
        chosen.append((i, j))
        connected |= {i, j}
    chosen += [e for e in edges if e not in chosen and rng.random() < T.EXTRA_DOOR_PROBABILITY]
    openings = []
    for i, j in chosen:
        axis, coord, lo, hi = edges[(i, j)]
        if frozenset((types[i], types[j])) in T.OPEN_PLAN_PAIRS and rng.random() < T.OPEN_PLAN_PROBABILITY:
            openings.append(Opening(axis, coord, snap(lo + 0.15), snap(hi - 0.15), True))
            continue
        width = min(snap(rng.uniform(*T.DOOR_WIDTH)), snap(hi - lo - 0.2))
        start = snap(lo + 0.1) + snap(rng.uniform(0.0, max(0.0, hi - lo - 0.2 - width)))
        openings.append(Opening(axis, coord, start, start + width, False))
    return openings


def usable_span(edge, allowed_a, allowed_b):
    """The longest part of a shared wall line that both rooms allow openings on."""
    axis, coord, lo, hi = edge
    spans = [(lo, hi)]
    for allowed in (allowed_a, allowed_b):
        if allowed is None:
            continue
        spans = [
            (max(s_lo, a_lo), min(s_hi, a_hi))
            for s_lo, s_hi in spans
            for a_axis, a_coord, a_lo, a_hi in allowed
            if a_axis == axis and abs(a_coord - coord) < 1e-6 and min(s_hi, a_hi) > max(s_lo, a_lo)
        ]
    if not spans:
        return None
    best = max(spans, key=lambda s: s[1] - s[0])
    return axis, coord, best[0], best[1]


def stair_hall_allowed(hall: Rect) -> list[tuple[int, float, float, float]]:
    """Openings of the stair hall: anywhere on its short walls, only along the landings on its long walls."""
    x0, z0, x1, z1 = hall
    landing = T.STAIR_LANDING
    return [
        (1, z0, x0, x1),
        (1, z1, x0, x1),
        *[(0, x, z0, z0 + landing) for x in (x0, x1)],
        *[(0, x, z1 - landing, z1) for x in (x0, x1)],
    ]


# -- 6. structure -----------------------------------------------------------------------------------------------


class StructureBuilder:
    """Turns rooms, openings and stairs into boxes."""

    def __init__(self, builder: SceneBuilder, footprint: Rect) -> None:
        self.builder = builder
        self.footprint = footprint
        self.ceiling = builder.material(T.CEILING_RGB)
        self.slab = builder.material(T.SLAB_RGB, "noise")
        self.facade = builder.material(T.FACADE_RGB, "noise")
        self.railing = builder.material(T.RAILING_RGB)
        self.stair = builder.material(T.STAIR_RGB, "planks")

    def room_materials(self, kind: str) -> tuple[int, int]:
        floor_rgb, floor_pattern, wall_rgb, wall_pattern = T.ROOM_STYLE[kind]
        return self.builder.material(floor_rgb, floor_pattern), self.builder.material(wall_rgb, wall_pattern)

    def walls(self, floor: Floor, rects: list[Rect], types: list[str], openings: list[Opening]) -> None:
        """Interior walls on shared lines, exterior walls on the rest of every room's outline."""
        for i in range(len(rects)):
            for j in range(i + 1, len(rects)):
                edge = shared_edge(rects[i], rects[j])
                if edge is None:
                    continue
                axis, coord, lo, hi = edge
                low, high = (i, j) if rects[i][axis + 2] <= coord + 1e-6 else (j, i)
                cuts = [o for o in openings if o.axis == axis and abs(o.coord - coord) < 1e-6 and lo <= o.lo < hi]
                self.wall_line(floor, axis, coord, lo, hi, cuts, self.room_materials(types[low])[1],
                               self.room_materials(types[high])[1], floor.wall_height)
        for i, rect in enumerate(rects):
            wall = self.room_materials(types[i])[1]
            height = T.BALCONY_WALL_HEIGHT if types[i] == "balcony" else floor.wall_height
            for axis, coord, lo, hi, inside_low in exterior_edges(rect, self.footprint):
                low, high = (wall, self.facade) if inside_low else (self.facade, wall)
                self.wall_line(floor, axis, coord, lo, hi, [], low, high, height)

    def wall_line(self, floor: Floor, axis: int, coord: float, lo: float, hi: float, cuts: list[Opening],
                  low_material: int, high_material: int, height: float) -> None:
        """One straight wall with openings; door openings keep a lintel above ``DOOR_HEIGHT``.

        The wall runs to just short of the centre of the walls it meets, so its end faces stay hidden inside
        them instead of flickering against their faces.
        """
        half = T.WALL_THICKNESS / 2 - END_RECESS
        # Full-height walls reach into the ceiling slab so that no crack shows where they meet.
        overlap = 0.05 if height >= floor.wall_height else 0.0
        # Walls reach down through the whole slab, so none of it is missing where a stair opening cuts the slab.
        base, top = floor.base_height - T.SLAB_THICKNESS, floor.base_height + height + overlap
        faces = (low_material, high_material, low_material, low_material, low_material, low_material) if axis == 0 \
            else (low_material, low_material, low_material, low_material, low_material, high_material)
        start = lo - half
        for cut in sorted(cuts, key=lambda c: c.lo):
            self.wall_box(axis, coord, start, cut.lo, base, top, faces, floor.index)
            lintel = floor.base_height + (floor.wall_height - 0.25 if cut.open_plan else T.DOOR_HEIGHT)
            self.wall_box(axis, coord, cut.lo, cut.hi, lintel, top, faces, floor.index)
            start = cut.hi
        self.wall_box(axis, coord, start, hi + half, base, top, faces, floor.index)

    def wall_box(self, axis, coord, lo, hi, y0, y1, faces, level) -> None:
        half = T.WALL_THICKNESS / 2
        if axis == 0:
            self.builder.add_box((coord - half, y0, lo), (coord + half, y1, hi), faces, level=level)
        else:
            self.builder.add_box((lo, y0, coord - half), (hi, y1, coord + half), faces, level=level)

    def slabs(self, floor: Floor, rect: Rect, kind: str, floor_holes: list[Rect], ceiling_holes: list[Rect]) -> None:
        """The room's floor (its top is the walkable surface) and ceiling, minus the stair openings."""
        floor_material = self.room_materials(kind)[0]
        y = floor.base_height
        for piece in subtract(rect, floor_holes):
            faces = (self.slab, self.slab, self.slab, floor_material, self.slab, self.slab)
            self.builder.add_box((piece[0], y - 0.1, piece[1]), (piece[2], y, piece[3]), faces, level=floor.index,
                                 support=True)
        top = y + floor.wall_height
        for piece in subtract(rect, ceiling_holes):
            faces = (self.slab, self.slab, self.ceiling, self.slab, self.slab, self.slab)
            self.builder.add_box((piece[0], top, piece[1]), (piece[2], top + 0.1, piece[3]), faces, level=floor.index)

    def flight(self, lower: Floor, upper: Floor, plan: StairHallPlan, k: int, stair_id: int) -> tuple[Stair, Rect]:
        """Flight ``k`` (lower -> upper): along the hall's -x side for even ``k`` rising to +z, else +x rising to -z.

        Returns the stair and the opening it needs in the upper floor (and the lower floor's ceiling).
        """
        hx0, hz0, hx1, hz1 = plan.rect
        half = T.WALL_THICKNESS / 2
        n, rise, tread = plan.num_steps, plan.rise, T.STAIR_TREAD
        start = hz0 + T.STAIR_LANDING
        end = start + (n - 1) * tread
        if k % 2 == 0:
            x0, x1 = hx0 + half, hx0 + half + T.STAIR_WIDTH
            hole = (hx0, start, x1 + T.STAIR_OPENING_MARGIN, end)
        else:
            x0, x1 = hx1 - half - T.STAIR_WIDTH, hx1 - half
            hole = (x0 - T.STAIR_OPENING_MARGIN, start, hx1, end)
        for i in range(1, n):
            z_lo, z_hi = (start + (i - 1) * tread, start + i * tread) if k % 2 == 0 else (end - i * tread, end - (i - 1) * tread)
            self.builder.add_box((x0, lower.base_height - 0.1, z_lo), (x1, lower.base_height + i * rise, z_hi),
                                 self.stair, instance=stair_id, level=lower.index, support=True)
        x_mid = (x0 + x1) / 2
        low_z, high_z = (start - 0.4, end + 0.4) if k % 2 == 0 else (end + 0.4, start - 0.4)
        stair = Stair(
            stair_id=stair_id, from_floor=lower.index, to_floor=upper.index,
            bbox_min=np.array([x0, lower.base_height, start]), bbox_max=np.array([x1, upper.base_height, end]),
            bottom=np.array([x_mid, lower.base_height, low_z]), top=np.array([x_mid, upper.base_height, high_z]),
            num_steps=n, rise=rise,
        )
        self.guard_rails(upper, hole, low_end_z=start if k % 2 == 0 else end, open_x=hole[2] if k % 2 == 0 else hole[0])
        return stair, hole

    def guard_rails(self, floor: Floor, hole: Rect, low_end_z: float, open_x: float) -> None:
        """Rails on the open long side and at the low end of an opening, so nobody walks into it."""
        t, y0, y1 = 0.05, floor.base_height, floor.base_height + T.RAILING_HEIGHT
        x0, z0, x1, z1 = hole
        rail_x = (open_x, open_x + t) if open_x >= x1 - 1e-6 else (open_x - t, open_x)
        self.builder.add_box((rail_x[0], y0, z0 - t), (rail_x[1], y1, z1 + t), self.railing, level=floor.index)
        rail_z = (low_end_z - t, low_end_z) if abs(low_end_z - z0) < 1e-6 else (low_end_z, low_end_z + t)
        self.builder.add_box((x0, y0, rail_z[0]), (x1, y1, rail_z[1]), self.railing, level=floor.index)


def exterior_edges(rect: Rect, footprint: Rect):
    """Sides of ``rect`` on the footprint boundary: (axis, coord, lo, hi, room on the low side)."""
    x0, z0, x1, z1 = rect
    if abs(x0 - footprint[0]) < 1e-6:
        yield 0, x0, z0, z1, False
    if abs(x1 - footprint[2]) < 1e-6:
        yield 0, x1, z0, z1, True
    if abs(z0 - footprint[1]) < 1e-6:
        yield 1, z0, x0, x1, False
    if abs(z1 - footprint[3]) < 1e-6:
        yield 1, z1, x0, x1, True


def subtract(rect: Rect, holes: list[Rect]) -> list[Rect]:
    """``rect`` minus each hole it overlaps (at most four pieces per hole)."""
    pieces = [rect]
    for hole in holes:
        next_pieces = []
        for piece in pieces:
            clipped = (max(piece[0], hole[0]), max(piece[1], hole[1]), min(piece[2], hole[2]), min(piece[3], hole[3]))
            if clipped[2] - clipped[0] <= 1e-6 or clipped[3] - clipped[1] <= 1e-6:
                next_pieces.append(piece)
            else:
                next_pieces += pieces_around(piece, clipped)
        pieces = next_pieces
    return pieces


# -- 7. objects -----------------------------------------------------------------------------------------------


class ObjectPlacer:
    """Places a room's objects from the house's room contents table without blocking its doors."""

    def __init__(self, rng: np.random.Generator, builder: SceneBuilder,
                 contents: dict[str, list[tuple[str, float, tuple[int, int]]]]) -> None:
        self.rng = rng
        self.builder = builder
        self.contents = contents
        self.next_id = 1
        self.objects: list[ObjectInstance] = []

    def new_id(self) -> int:
        self.next_id += 1
        return self.next_id - 1

    def furnish(self, room: Room, floor: Floor, openings: list[Opening]) -> None:
        half = T.WALL_THICKNESS / 2
        x0, z0, x1, z1 = room.rect
        inner = (x0 + half, z0 + half, x1 - half, z1 - half)
        keep_free = [door_zone(o, room.rect) for o in openings if on_outline(o, room.rect)]
        placed: list[tuple[str, Rect, float]] = []  # category, footprint, top height
        floor_budget = T.MAX_ROOM_OCCUPANCY * area(inner)
        for category, probability, (extra_lo, extra_hi) in self.contents[room.type]:
            if self.rng.random() >= probability:
                continue
            for _ in range(1 + int(self.rng.integers(extra_lo, extra_hi + 1))):
                kind = T.OBJECT_KINDS[category]
                size = tuple(self.rng.uniform(lo, hi) for lo, hi in zip(kind.size_lo, kind.size_hi))
                pose = self.find_pose(category, kind, size, inner, keep_free, placed)
                if pose is None:
                    continue
                footprint, y0, quarter_turns = pose
                if kind.placement not in ("on", "hang"):
                    if floor_budget < area(footprint):
                        continue
                    floor_budget -= area(footprint)
                self.add_object(category, kind, size, footprint, floor.base_height + y0, quarter_turns, room)
                placed.append((category, footprint, y0 + size[1]))

    def find_pose(self, category, kind, size, inner, keep_free, placed):
        """(footprint, bottom height above the floor, quarter turns) or None after a few tries."""
        w, h, d = size
        for _ in range(25):
            if kind.placement == "on":
                supports = [(f, top) for c, f, top in placed if c in kind.supports]
                if not supports:  # no stand: mount it on a wall
                    hung = [f for c, f, top in placed if T.OBJECT_KINDS[c].placement == "hang"]
                    pose = self.wall_pose(w, d, inner, keep_free, hung, hang=True)
                    if pose is None:
                        continue
                    return pose[0], T.WALL_MOUNT_HEIGHT, pose[1]
                footprint, top = supports[self.rng.integers(len(supports))]
                turns = facing_turns(footprint, inner)
                cx, cz = (footprint[0] + footprint[2]) / 2, (footprint[1] + footprint[3]) / 2
                fw, fd = (w, d) if turns % 2 == 0 else (d, w)
                return (cx - fw / 2, cz - fd / 2, cx + fw / 2, cz + fd / 2), top, turns
            if kind.placement == "hang":
                hung = [f for c, f, top in placed if T.OBJECT_KINDS[c].placement == "hang"]
                pose = self.wall_pose(w, d, inner, keep_free, hung, hang=True)
                if pose is not None:
                    return pose[0], kind.elevation, pose[1]
                continue
            standing = [f for c, f, top in placed if T.OBJECT_KINDS[c].placement != "hang"]
            if kind.placement == "wall":
                pose = self.wall_pose(w, d, inner, keep_free, standing, hang=False)
            elif kind.placement == "corner":
                pose = self.corner_pose(w, d, inner, keep_free, standing)
            elif category == "chair" and any(c == "table" for c, _, _ in placed):
                pose = self.chair_pose(w, d, [f for c, f, _ in placed if c == "table"], inner, keep_free, standing)
            else:
                pose = self.free_pose(w, d, inner, keep_free, standing)
            if pose is not None:
                return pose[0], 0.0, pose[1]
        return None

    def wall_pose(self, w, d, inner, keep_free, others, hang):
        x0, z0, x1, z1 = inner
        side = int(self.rng.integers(4))  # 0: -z wall, 1: -x wall, 2: +z wall, 3: +x wall; front faces the room
        length = (x1 - x0) if side % 2 == 0 else (z1 - z0)
        if length < w + 0.1:
            return None
        along = self.rng.uniform(0.05, length - w - 0.05)
        if side == 0:
            footprint = (x0 + along, z0, x0 + along + w, z0 + d)
        elif side == 2:
            footprint = (x0 + along, z1 - d, x0 + along + w, z1)
        elif side == 1:
            footprint = (x0, z0 + along, x0 + d, z0 + along + w)
        else:
            footprint = (x1 - d, z0 + along, x1, z0 + along + w)
        return (footprint, side) if fits(footprint, inner, keep_free, others, 0.05) else None

    def corner_pose(self, w, d, inner, keep_free, others):
        x0, z0, x1, z1 = inner
        cx = x0 + 0.05 if self.rng.random() < 0.5 else x1 - 0.05 - w
        cz = z0 + 0.05 if self.rng.random() < 0.5 else z1 - 0.05 - d
        footprint = (cx, cz, cx + w, cz + d)
        return (footprint, int(self.rng.integers(4))) if fits(footprint, inner, keep_free, others, 0.05) else None

    def free_pose(self, w, d, inner, keep_free, others):
        turns = int(self.rng.integers(4))
        fw, fd = (w, d) if turns % 2 == 0 else (d, w)
        x0, z0, x1, z1 = inner[0] + 0.6, inner[1] + 0.6, inner[2] - 0.6 - fw, inner[3] - 0.6 - fd
        if x1 <= x0 or z1 <= z0:
            return None
        cx, cz = self.rng.uniform(x0, x1), self.rng.uniform(z0, z1)
        footprint = (cx, cz, cx + fw, cz + fd)
        return (footprint, turns) if fits(footprint, inner, keep_free, others, T.OBJECT_CLEARANCE) else None

    def chair_pose(self, w, d, tables, inner, keep_free, others):
        """Beside a table, facing it."""
        tx0, tz0, tx1, tz1 = tables[self.rng.integers(len(tables))]
        side = int(self.rng.integers(4))
        gap = 0.05
        if side in (0, 2):  # chair on the table's -z / +z side
            cx = self.rng.uniform(tx0, max(tx0, tx1 - w))
            footprint = (cx, tz0 - gap - d, cx + w, tz0 - gap) if side == 0 else (cx, tz1 + gap, cx + w, tz1 + gap + d)
            turns = 0 if side == 0 else 2
        else:
            cz = self.rng.uniform(tz0, max(tz0, tz1 - w))
            footprint = (tx0 - gap - d, cz, tx0 - gap, cz + w) if side == 1 else (tx1 + gap, cz, tx1 + gap + d, cz + w)
            turns = 1 if side == 1 else 3
        return (footprint, turns) if fits(footprint, inner, keep_free, [o for o in others if o not in tables], 0.02) else None

    def add_object(self, category, kind, size, footprint, y0, quarter_turns, room) -> None:
        object_id = self.new_id()
        jitter = self.rng.uniform(0.85, 1.1)
        lo_all, hi_all = np.full(3, np.inf), np.full(3, -np.inf)
        for part in kind.parts:
            lo, hi = part_box(part, size, footprint, y0, quarter_turns)
            red, green, blue = (int(min(255, c * jitter)) for c in part.rgb)
            self.builder.add_box(tuple(lo), tuple(hi), self.builder.material((red, green, blue), part.pattern),
                                 instance=object_id,
                                 level=room.floor)
            lo_all, hi_all = np.minimum(lo_all, lo), np.maximum(hi_all, hi)
        self.objects.append(ObjectInstance(object_id, category, lo_all, hi_all, room.room_id, room.floor))


def part_box(part, size, footprint, y0, quarter_turns) -> tuple[np.ndarray, np.ndarray]:
    """World box of a part: unit fractions scaled to ``size``, turned ``quarter_turns`` x 90 deg about +y."""
    w, h, d = size
    corners = np.array([[x, y, z] for x in (part.lo[0], part.hi[0]) for y in (part.lo[1], part.hi[1])
                        for z in (part.lo[2], part.hi[2])]) * [w, h, d] - [w / 2, 0, d / 2]
    angle = quarter_turns * np.pi / 2
    c, s = round(np.cos(angle)), round(np.sin(angle))
    # Rotation about +y maps the unit frame's front (+z) to (sin, 0, cos): 1 turn faces +x, 2 face -z.
    x = corners[:, 0] * c + corners[:, 2] * s
    z = -corners[:, 0] * s + corners[:, 2] * c
    center = np.array([(footprint[0] + footprint[2]) / 2, y0, (footprint[1] + footprint[3]) / 2])
    world = np.stack([x, corners[:, 1], z], axis=1) + center
    return world.min(axis=0), world.max(axis=0)


def facing_turns(footprint: Rect, inner: Rect) -> int:
    """Quarter turns that make an object on ``footprint`` face away from the nearest wall."""
    distances = [footprint[1] - inner[1], footprint[0] - inner[0], inner[3] - footprint[3], inner[2] - footprint[2]]
    return int(np.argmin(distances))


def fits(footprint: Rect, inner: Rect, keep_free: list[Rect], others: list[Rect], clearance: float) -> bool:
    x0, z0, x1, z1 = footprint
    if x0 < inner[0] - 1e-6 or z0 < inner[1] - 1e-6 or x1 > inner[2] + 1e-6 or z1 > inner[3] + 1e-6:
        return False
    if any(overlaps(footprint, zone, 0.0) for zone in keep_free):
        return False
    return not any(overlaps(footprint, other, clearance) for other in others)


def overlaps(a: Rect, b: Rect, clearance: float) -> bool:
    return a[0] < b[2] + clearance and b[0] < a[2] + clearance and a[1] < b[3] + clearance and b[1] < a[3] + clearance


def on_outline(opening: Opening, rect: Rect) -> bool:
    lo_i, hi_i = (0, 2) if opening.axis == 0 else (1, 3)
    span = (rect[1], rect[3]) if opening.axis == 0 else (rect[0], rect[2])
    on_line = abs(rect[lo_i] - opening.coord) < 1e-6 or abs(rect[hi_i] - opening.coord) < 1e-6
    return on_line and opening.lo < span[1] and opening.hi > span[0]


def door_zone(opening: Opening, rect: Rect) -> Rect:
    """The area in front of an opening, inside ``rect``, that furniture must leave free."""
    depth = T.DOOR_CLEARANCE
    lo, hi = opening.lo - 0.15, opening.hi + 0.15
    if opening.axis == 0:
        x = opening.coord
        return (x, lo, x + depth, hi) if abs(rect[0] - x) < 1e-6 else (x - depth, lo, x, hi)
    z = opening.coord
    return (lo, z, hi, z + depth) if abs(rect[1] - z) < 1e-6 else (lo, z - depth, hi, z)


# -- the generator ------------------------------------------------------------------------------------------


def generate_house(seed: int, num_floors: int, table_noise: float = 0.0) -> House:
    """The house of ``seed`` with ``num_floors`` floors (1 to :data:`MAX_FLOORS`), drawn from its own perturbation
    of the generator's tables (``table_noise`` in [0, 1), 0: the tables as they are); the same inputs, the same
    house."""
    if not 1 <= num_floors <= MAX_FLOORS:
        raise ValueError(f"num_floors={num_floors} is not allowed; choose 1 to {MAX_FLOORS}")
    if not 0.0 <= table_noise < 1.0:
        raise ValueError(f"table_noise={table_noise} is not allowed; choose 0 to below 1")
    tables = T.perturbed_tables(np.random.default_rng([seed, 13]), table_noise)
    rng = np.random.default_rng([seed, num_floors])
    width, depth = draw_footprint(rng)
    wall_height = snap(rng.uniform(*T.WALL_HEIGHT))
    footprint = (0.0, 0.0, width, depth)
    floors = [Floor(k, round(k * (wall_height + T.SLAB_THICKNESS), 6), wall_height) for k in range(num_floors)]
    hall = plan_stair_hall(rng, width, depth, wall_height, num_floors) if num_floors > 1 else None
    builder = SceneBuilder()
    structure = StructureBuilder(builder, footprint)
    placer = ObjectPlacer(rng, builder, tables.room_contents)
    stairs: list[Stair] = []
    holes_above: list[list[Rect]] = [[] for _ in floors]  # openings in the ceiling of each floor
    if hall is not None:
        for k in range(num_floors - 1):
            stair, hole = structure.flight(floors[k], floors[k + 1], hall, k, placer.new_id())
            stairs.append(stair)
            holes_above[k].append(hole)
    rooms: list[Room] = []
    openings_per_floor: dict[int, list[Opening]] = {}
    for floor in floors:
        rects = [] if hall is None else [hall.rect]
        for piece in ([footprint] if hall is None else pieces_around(footprint, hall.rect)):
            rects += partition(rng, piece)
        hall_index = 0 if hall is not None else None
        types = assign_room_types(rng, rects, hall_index, floor.index, num_floors, footprint, tables)
        allowed = {} if hall is None else {0: stair_hall_allowed(hall.rect)}
        openings = plan_openings(rng, rects, types, allowed)
        openings_per_floor[floor.index] = openings
        structure.walls(floor, rects, types, openings)
        floor_holes = holes_above[floor.index - 1] if floor.index > 0 else []
        for rect, kind in zip(rects, types):
            room = Room(len(rooms), kind, floor.index, rect, floor.base_height)
            rooms.append(room)
            structure.slabs(floor, rect, kind, floor_holes, holes_above[floor.index])
            if kind != "stair hall":
                placer.furnish(room, floor, openings)
    return House(seed, width, depth, floors, rooms, placer.objects, stairs, builder.build(), openings_per_floor,
                 tables)
