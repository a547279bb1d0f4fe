"""Stairs: the stairs the agent knows of, per floor, and the appendix's three-stage climbing procedure.

Known stairs (:class:`StairMemory`, kept by the world model):

- from detections: a stair object node is a stair *up* when the mean height of its points exceeds the floor's
  base height by ``base_margin`` (0.1 m, ``classify_stair``), else *down*; its ends are the means of its lowest
  and of its highest tread tops (``detected_ends``);
- from the height map: the flights :func:`sgnav.stair_discovery.discover_flights` finds around the agent
  (every ``discovery.every`` steps), and around a stairwell looked into;
- from a climb: arriving on a floor by a stair makes it a known stair of the new floor, leading back.

Observations of one stair (a flight split into two object nodes, a flight both detected and seen in the height
map) are merged when their boxes overlap, within ``merge_margin``, on the same floor and in the same direction:
the merged stair keeps the lower bottom and the higher top. Each known stair has both ends (``bottom`` and
``top``, world points), the floor it leads to once climbed, and a status (``new``, ``climbed``, ``failed``).

The climb (:class:`StairClimber` keeps one :class:`StairAttempt` at a time):

- Stage 1, approach: the stair's entrance (its bottom going up, its top going down) is the goal on the 2D
  navigable map.
- Stage 2, climb: on the 2.5D traversable map, the goal is the highest (lowest when descending) reachable
  cell within a ``window`` x ``window`` m square around the agent and within ``corridor`` of the stair's axis
  (from its entrance to ``run_on`` beyond its far end), so the agent does not wander beside the flight; a
  forward move on a tread lifts the agent. The camera looks down by ``climb_pitch`` meanwhile (our choice; the
  appendix does not say), since a level camera at 0.88 m does not see the treads within about a metre ahead.
- Stage 3, arrival: when more than ``floor_points`` points of a frame lie within the floor band of the
  agent's feet, the feet are ``min_floor_separation`` from the old floor (at the floor's height, for a stair
  climbed before), and the last moves kept them level (off the treads: on a tread near the end, a frame looking
  down sees many points at the feet height too), the agent is on a new floor.

The top-down 2.5D map of the old floor cannot show the landing at the foot of a flight going down when it lies
under the old floor's slab (a cell keeps its highest surface), nor the treads in the blind zone of the tilted
camera at the foot of a flight: when nothing higher (lower) is reachable and the far end is not either, the
agent steps on along the stair (from its entrance toward its far end), a few moves in a row at most.

When the agent leaves a floor is the floor-change policies' decision (:mod:`sgnav.decision.stairs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Literal

import numpy as np

from sgnav import fast_paths, portable
from sgnav.association import ObjectMap
from sgnav.grid import GridSpec
from sgnav.mapping import FloorMap, FloorMaps, disk
from sgnav.stair_discovery import (
    Direction,
    Flight,
    StairDiscoveryConfig,
    Stairwell,
    blind_radius,
    discover_flights,
    find_stairwells,
    search_window,
)
from sgnav.types import Observation

STAIR_CATEGORY = "stairs"

Strategy = Literal["exhaust", "floor_score", "budget", "score_or_budget"]
STRATEGIES: tuple[Strategy, ...] = ("exhaust", "floor_score", "budget", "score_or_budget")
SCORED_STRATEGIES: tuple[Strategy, ...] = ("floor_score", "score_or_budget")
"""The strategies that rate floors with the ``score`` component."""

StairStatus = Literal["new", "climbed", "failed"]

Box = tuple[float, float, float, float]
"""(x0, z0, x1, z1) world bounds [m]."""


@dataclass
class StairConfig:
    """``agent.stairs``: when to leave a floor, the stairs the agent knows of, and the climbing procedure.

    Attributes:
        strategy: when the agent leaves a floor (:mod:`sgnav.decision.stairs`): ``exhaust`` once it has no
            frontier left (the appendix), ``floor_score`` when another floor's expected score beats the best
            frontier here by ``score_margin``, ``budget`` after ``budget_steps`` without a new object category on
            the floor, ``score_or_budget`` by either rule (after the budget, only for a floor whose score is not
            below this floor's by more than ``score_margin``). Every strategy also leaves a floor with no frontier
            left.
        score_margin: ``floor_score`` and ``score_or_budget``: the margin another floor's score must beat this
            floor's by; after the budget (``score_or_budget``), the most it may fall short of it [0, 1].
        budget_steps: ``budget`` and ``score_or_budget``: steps on a floor without a new object category there
            before leaving [steps].
        min_stay: every strategy but ``exhaust`` leaves a floor early only after this many steps on it [steps].
        max_stay: ``budget`` and ``score_or_budget``: a floor counts as fruitless after this many steps on it,
            new object categories or not [steps]; 0 turns it off.
        decide_every: ``floor_score`` weighs the floors every this many steps [steps].
        value_half_life: ``floor_score`` and ``score_or_budget``: this floor's value halves every this many steps
            spent on it without new evidence of the target there (its best frontier's exploitation gain rising
            above the best it had since the agent arrived) [steps]; 0 keeps it (an unvisited floor's prior
            competes with a value that never falls, and a large floor is searched to the end of the budget).
        early_stairwells: leaving a floor early (every strategy but ``exhaust``), unexplored stairwells anywhere on
            the floor count as ways down too; by default only known stairs do, and a stairwell is looked into
            before the floor is explored only when it is near (``well_look_radius``): a wide unexplored hole on a
            ground floor is no way down, and walking across the floor to probe one cost same-floor episodes
            (84/87 same-floor successes without, 82/87 with, on the seed-0 and seed-1 val sets, at 1f1b702).
        early_revisit: leaving a floor early (every strategy but ``exhaust``), a floor visited before and left
            with frontiers counts as a way out; ``false`` leaves early only for floors not visited yet, and goes
            back to a visited floor only once this one has no frontier left.
        floor_priors: the commonsense tables an unvisited floor's labels come from (its room types' shares and
            upper-floor shares; :func:`sgnav.commonsense.priors_named`): ``general`` (hand-written) or
            ``learned`` (estimated from train houses, ``sgnav imagination-priors``), for the floor-change
            strategies and the exploitation gain's floor level.
        well_look_radius: every strategy but ``exhaust`` looks into an unexplored stairwell this near the agent
            while no way down is known, floor explored or not (a flight down is only seen from above its
            opening, and a look from nearby costs a few steps) [m]; 0 turns it off.
        category: detector category of stairs.
        base_margin: a stair whose mean height is this much above the floor leads up [m].
        merge_margin: observations of stairs whose boxes come this close are one stair [m].
        window: side of the local window searched for the next climbing goal [m].
        corridor: climbing goals lie within this of the stair's axis [m].
        run_on: the stair's axis runs on this far beyond its far end (onto the landing) [m].
        floor_points: a frame with more floor points than this marks arrival on a floor [points].
        min_floor_separation: a new floor is at least this far above or below the old one [m].
        entrance_fraction: the share of a stair node's tread tops averaged for each of its ends.
        max_climb_steps: steps of approach plus climb before the attempt counts as failed [steps].
        climb_pitch: camera pitch while climbing and looking into a stairwell [deg], a multiple of the env's
            tilt step; negative looks down, so the treads just ahead are seen (0 keeps the camera level).
        discovery: stairs in the height map (:class:`sgnav.stair_discovery.StairDiscoveryConfig`).
    """

    strategy: Strategy = "score_or_budget"
    score_margin: float = 0.1
    budget_steps: int = 60
    min_stay: int = 40
    max_stay: int = 200
    decide_every: int = 10
    value_half_life: int = 0
    early_stairwells: bool = False
    early_revisit: bool = True
    floor_priors: str = "general"
    well_look_radius: float = 2.5
    category: str = STAIR_CATEGORY
    base_margin: float = 0.1
    merge_margin: float = 0.3
    window: float = 2.0
    corridor: float = 0.8
    run_on: float = 1.0
    floor_points: int = 800
    min_floor_separation: float = 1.8
    entrance_fraction: float = 0.05
    max_climb_steps: int = 150
    climb_pitch: float = -30.0
    discovery: StairDiscoveryConfig = field(default_factory=StairDiscoveryConfig)

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise ValueError(f"stairs.strategy={self.strategy!r} must be one of {', '.join(STRATEGIES)}")
        if not 0 <= self.score_margin <= 1:
            raise ValueError(f"stairs.score_margin={self.score_margin} must be in [0, 1]")
        for name in ("budget_steps", "decide_every", "floor_points", "max_climb_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"stairs.{name}={getattr(self, name)} must be >= 1")
        for name in ("min_stay", "max_stay", "value_half_life"):
            if getattr(self, name) < 0:
                raise ValueError(f"stairs.{name}={getattr(self, name)} must be >= 0 [steps]")
        for name in ("window", "corridor"):
            if getattr(self, name) <= 0:
                raise ValueError(f"stairs.{name}={getattr(self, name)} must be > 0 [m]")
        if self.well_look_radius < 0:
            raise ValueError(f"stairs.well_look_radius={self.well_look_radius} must be >= 0 [m]")
        if self.merge_margin < 0 or self.run_on < 0:
            raise ValueError(f"stairs.merge_margin={self.merge_margin} and run_on={self.run_on} must be >= 0 [m]")
        if not 0 < self.entrance_fraction <= 1:
            raise ValueError(f"stairs.entrance_fraction={self.entrance_fraction} must be in (0, 1]")
        if not -90.0 <= self.climb_pitch <= 0.0:
            raise ValueError(f"stairs.climb_pitch={self.climb_pitch} must be in [-90, 0] [deg]")


def classify_stair(points: np.ndarray, base_height: float, margin: float) -> Direction:
    """``"up"`` when the stair's mean point height is above ``base_height + margin`` [m], else ``"down"``."""
    return "up" if float(points[:, 1].mean()) > base_height + margin else "down"


def tread_tops(points: np.ndarray, cell: float = 0.1) -> np.ndarray:
    """The tread surface of a stair node's points: per top-down cell of ``cell`` [m] its highest point.

    A flight's side face reaches down to the floor all along it, so the lowest *points* would lie anywhere
    along the flight, while the lowest *tops* are the first tread.
    """
    keys = np.floor(points[:, [0, 2]] / cell).astype(np.int64)
    _, owner = np.unique(keys, axis=0, return_inverse=True)
    owner = owner.ravel()
    order = np.lexsort((points[:, 1], owner))  # by cell, then height: the last of each cell is its top
    last = np.r_[np.flatnonzero(np.diff(owner[order])), len(order) - 1]
    return points[order[last]]


def tops_end(tops: np.ndarray, end: Literal["bottom", "top"], fraction: float) -> np.ndarray:
    """The mean (x, y, z) [m] of the ``fraction`` of tread tops that are lowest (``bottom``) or highest."""
    count = max(1, int(round(len(tops) * fraction)))
    by_height = np.argsort(tops[:, 1])
    chosen = by_height[:count] if end == "bottom" else by_height[-count:]
    return tops[chosen].mean(axis=0)


TIE_HEIGHT = 0.05
"""[m] heights this close are one level: two climbing goals of one tread, two ends of a stair (the newer
observation is kept)."""


def corridor_mask(
    shape: tuple[int, int], window: tuple[slice, slice], start: np.ndarray, end: np.ndarray, half_width: float
) -> np.ndarray:
    """Cells of ``window`` within ``half_width`` [cells] of the segment from ``start`` to ``end`` ((row, col))."""
    rows, cols = np.mgrid[window[0], window[1]]
    points = np.stack([rows, cols], axis=-1).astype(np.float64)
    axis = end - start
    length2 = float(portable.dot(axis, axis))
    t = np.clip(portable.dot(points - start, axis) / length2, 0.0, 1.0) if length2 > 0 else np.zeros(rows.shape)
    nearest = start + t[..., None] * axis
    return portable.hypot(*(points - nearest).transpose(2, 0, 1)) <= half_width


def climbing_goal(
    height: np.ndarray,
    distance: np.ndarray,
    agent_cell: tuple[int, int],
    window_cells: int,
    direction: Direction,
    axis: tuple[np.ndarray, np.ndarray] | None = None,
    corridor_cells: float = 0.0,
) -> tuple[int, int] | None:
    """The highest (up) or lowest (down) reachable cell in the square window around the agent, or None; of
    cells within ``TIE_HEIGHT`` of it (one tread), the nearest to the agent (the tread straight ahead, not one
    corner of it and then the other).

    Args:
        height: (rows, cols) height above the floor [m], NaN unknown.
        distance: (rows, cols) geodesic distance from the agent on the 2.5D map [m], inf unreachable.
        agent_cell: (row, col).
        window_cells: side of the window [cells].
        direction: ``"up"`` or ``"down"``.
        axis: the stair's axis, (row, col) of its two ends; when given only cells within ``corridor_cells``
            of it count.
        corridor_cells: half width of the corridor around ``axis`` [cells].
    """
    half = window_cells // 2
    r0, c0 = max(agent_cell[0] - half, 0), max(agent_cell[1] - half, 0)
    window = (slice(r0, min(agent_cell[0] + half + 1, height.shape[0])),
              slice(c0, min(agent_cell[1] + half + 1, height.shape[1])))
    usable = np.isfinite(distance[window])
    if axis is not None:
        usable &= corridor_mask(height.shape, window, axis[0], axis[1], corridor_cells)
    heights = np.where(usable, height[window], np.nan)
    if np.all(np.isnan(heights)):
        return None
    sign = 1.0 if direction == "up" else -1.0
    with np.errstate(invalid="ignore"):
        top = sign * heights >= np.nanmax(sign * heights) - TIE_HEIGHT
    rows, cols = np.nonzero(top)
    nearest = np.argmin((rows + r0 - agent_cell[0]) ** 2 + (cols + c0 - agent_cell[1]) ** 2)
    return int(rows[nearest]) + r0, int(cols[nearest]) + c0


def arrived_on_new_floor(floor_seen: float | None, feet_height: float, old_base: float, config: StairConfig) -> bool:
    """Stage 3: a frame of this attempt saw enough floor points at the feet's present height (``floor_seen``, the
    feet height [m] at the last such frame: one step later the camera, tilted down, may face a wall), and the feet
    are far enough from the floor the climb started on."""
    return (floor_seen is not None and abs(feet_height - floor_seen) <= LEVEL_TOLERANCE
            and abs(feet_height - old_base) >= config.min_floor_separation)


# -- known stairs ---------------------------------------------------------------------------------------------


def boxes_touch(a: Box, b: Box, margin: float) -> bool:
    """The boxes overlap once grown by ``margin`` [m]."""
    return a[0] - margin <= b[2] and b[0] - margin <= a[2] and a[1] - margin <= b[3] and b[1] - margin <= a[3]


def box_union(a: Box, b: Box) -> Box:
    return min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])


REVIVE_DISTANCE = 1.0
"""[m] a failed stair whose entrance moves this far with a new observation may be tried again."""

WELL_SEARCH_MARGIN = 3.0
"""[m] a stairwell looked into is searched for a flight this far around it (a flight runs on past its
opening's near end)."""

WELL_LOOKS = 3
"""Looks at most into one place: a stairwell shrinking (or growing, with ``discovery.across_openings``) after each
look is looked into again until then."""

WELL_SHRINK = 0.8
"""A stairwell is offered again when its area is at most this share of the place looked into it touches, or (with
``discovery.across_openings``) when that place's area is at most this share of its own (it grew: more of the
opening is known, and its ends moved)."""


@dataclass
class KnownStair:
    """A stair the agent knows of on one floor.

    Attributes:
        stair_id: its id in the episode.
        floor: the floor it was seen on (its entrance lies there).
        direction: up or down from that floor.
        bottom: world (x, y, z) of its low end [m].
        top: world (x, y, z) of its high end [m].
        box: world bounds of what was seen of it [m].
        sources: how it was seen: ``detection``, ``height_map``, ``climb``.
        leads_to: the floor it was found to lead to (None until climbed).
        status: ``new`` (not used yet), ``climbed`` (used: ``leads_to`` is known), ``failed`` (an attempt failed:
            not offered again).
    """

    stair_id: int
    floor: int
    direction: Direction
    bottom: np.ndarray
    top: np.ndarray
    box: Box
    sources: set[str] = field(default_factory=set)
    leads_to: int | None = None
    status: StairStatus = "new"

    @property
    def entrance(self) -> np.ndarray:
        """The end on its own floor: the bottom of a stair up, the top of a stair down."""
        return self.bottom if self.direction == "up" else self.top

    @property
    def far_end(self) -> np.ndarray:
        return self.top if self.direction == "up" else self.bottom

    @property
    def center(self) -> tuple[float, float]:
        """World (x, z) of its box's centre [m]."""
        return (self.box[0] + self.box[2]) / 2, (self.box[1] + self.box[3]) / 2

    def absorb(self, bottom: np.ndarray, top: np.ndarray, box: Box, sources: set[str]) -> None:
        """Merge another observation of the stair: the lower bottom, the higher top (the newer on a tie). A
        failed stair whose entrance moves by ``REVIVE_DISTANCE`` is new again: the attempt went to the wrong
        place."""
        entrance = self.entrance
        if bottom[1] <= self.bottom[1] + TIE_HEIGHT:
            self.bottom = np.asarray(bottom, dtype=np.float64)
        if top[1] >= self.top[1] - TIE_HEIGHT:
            self.top = np.asarray(top, dtype=np.float64)
        self.box = box_union(self.box, box)
        self.sources |= sources
        if self.status == "failed" and float(portable.norm(self.entrance - entrance)) >= REVIVE_DISTANCE:
            self.status = "new"


def detected_ends(points: np.ndarray, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """The bottom and top (x, y, z) [m] of a stair object node's points: the means of the ``fraction`` of its
    lowest and of its highest tread tops."""
    tops = tread_tops(points)
    return tops_end(tops, "bottom", fraction), tops_end(tops, "top", fraction)


class StairMemory:
    """Every stair seen in an episode, per floor, and the floors' unexplored stairwells (see the module docstring).

    Args:
        config: the stair parameters (merging, discovery).
    """

    def __init__(self, config: StairConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.stairs: list[KnownStair] = []
        self._node_keys: dict[int, tuple[int, int]] = {}  # node id -> (points, detections) when last read
        self._blind: dict[int, np.ndarray] = {}  # floor -> cells that lay in a frame's blind zone
        self._explored: dict[int, np.ndarray] = {}  # floor -> its explored cells before this frame
        self._probed: list[tuple[int, Box, float]] = []  # (floor, box, area [m^2]) of the places looked into
        self._wells: dict[int, tuple[int, list[Stairwell]]] = {}  # floor -> (step found, its stairwells)
        self._merged_into: dict[int, int] = {}  # stair id -> the id of the stair it was merged into
        self._next_id = 0
        self._step = 0
        self.first_seen_step: int | None = None
        """The step the first stair of the episode was mapped (None: none yet)."""

    def on_floor(self, floor: int) -> list[KnownStair]:
        """The known stairs whose entrance lies on ``floor``."""
        return [stair for stair in self.stairs if stair.floor == floor]

    # -- observing ----------------------------------------------------------------------------------------

    def observe(self, floors: FloorMaps, objects: ObjectMap, observation: Observation) -> None:
        """One step: the frame's blind zone; every ``discovery.every`` steps, the stair nodes of the current
        floor that changed and the flights of the height map around the agent."""
        self._step += 1
        floor = floors.active
        self.mark_blind_zone(floor, observation)
        if (self._step - 1) % self.config.discovery.every:
            return
        for node in objects.nodes_of(self.config.category, floor.index):
            key = (len(objects.points[node.node_id]), node.num_detections)
            if self._node_keys.get(node.node_id) != key:
                self._node_keys[node.node_id] = key
                self.observe_node(objects.points[node.node_id], floor)
        x, _, z = observation.pose.position
        self.search_height_map(floor, x, z, self.config.discovery.window)

    def search_height_map(self, floor: FloorMap, x: float, z: float, side: float) -> None:
        """The flights of ``floor``'s height map in the square of ``side`` [m] around (x, z) [m]."""
        discovery = self.config.discovery
        if not discovery.height_map:
            return
        window = search_window(floor.grid, x, z, side)
        for flight in discover_flights(floor.height, floor.grid, floor.base_height, window,
                                       self.config.min_floor_separation, discovery):
            self.observe_flight(flight, floor.index)

    def observe_node(self, points: np.ndarray, floor: FloorMap) -> KnownStair:
        direction = classify_stair(points, floor.base_height, self.config.base_margin)
        bottom, top = detected_ends(points, self.config.entrance_fraction)
        (x0, _, z0), (x1, _, z1) = points.min(axis=0), points.max(axis=0)
        return self.add(floor.index, direction, bottom, top, (float(x0), float(z0), float(x1), float(z1)),
                        {"detection"})

    def observe_flight(self, flight: Flight, floor: int) -> KnownStair:
        return self.add(floor, flight.direction, flight.bottom, flight.top, flight.box, {"height_map"})

    def add(self, floor: int, direction: Direction, bottom: np.ndarray, top: np.ndarray, box: Box,
            sources: set[str]) -> KnownStair:
        """Merge an observation into the known stairs of ``floor`` it touches (all of them: it may bridge two
        parts of one flight), or remember it as a new stair."""
        touching = [s for s in self.stairs if s.floor == floor and s.direction == direction
                    and boxes_touch(s.box, box, self.config.merge_margin)]
        if not touching:
            stair = KnownStair(self._next_id, floor, direction, np.asarray(bottom, dtype=np.float64),
                               np.asarray(top, dtype=np.float64), box, set(sources))
            self._next_id += 1
            self.stairs.append(stair)
            if self.first_seen_step is None:
                self.first_seen_step = self._step
            return stair
        kept = touching[0]
        for other in touching[1:]:
            kept.absorb(other.bottom, other.top, other.box, other.sources)
            kept.leads_to = kept.leads_to if kept.leads_to is not None else other.leads_to
            kept.status = merged_status(kept.status, other.status)
            self.stairs.remove(other)
            self._merged_into[other.stair_id] = kept.stair_id
        kept.absorb(bottom, top, box, sources)
        return kept

    def get(self, stair_id: int) -> KnownStair:
        """The known stair ``stair_id`` is now (the stair it was merged into, if it was)."""
        while stair_id in self._merged_into:
            stair_id = self._merged_into[stair_id]
        return next(stair for stair in self.stairs if stair.stair_id == stair_id)

    def link(self, stair: KnownStair, arrived: FloorMap) -> KnownStair:
        """A climb by ``stair`` arrived on ``arrived``: the stair leads there, and it is a known stair of that
        floor leading back."""
        stair.leads_to, stair.status = arrived.index, "climbed"
        back: Direction = "down" if stair.direction == "up" else "up"
        reverse = self.add(arrived.index, back, stair.bottom, stair.top, stair.box, {"climb"})
        reverse.leads_to, reverse.status = stair.floor, "climbed"
        return reverse

    # -- stairwells ---------------------------------------------------------------------------------------

    def mark_blind_zone(self, floor: FloorMap, observation: Observation) -> None:
        """The floor this frame explored without seeing it: cells it made explored (its view fan) within the
        blind radius of the camera (below its lowest ray). Cells explored by an earlier frame, or hidden behind
        a wall, are not this frame's."""
        blind = floor_mask(self._blind, floor)
        before = floor_mask(self._explored, floor)
        intrinsics, pose = observation.intrinsics, observation.pose
        radius = camera_blind_radius(pose.camera_height, pose.pitch, intrinsics.cy, intrinsics.fy)
        x, _, z = pose.position
        row, col = (int(v) for v in floor.grid.world_to_cell(x, z))
        stamp = cached_disk(int(np.ceil(radius / floor.grid.resolution)))
        half = stamp.shape[0] // 2
        r0, c0 = max(row - half, 0), max(col - half, 0)
        r1, c1 = min(row + half + 1, blind.shape[0]), min(col + half + 1, blind.shape[1])
        if radius > 0 and r1 > r0 and c1 > c0:
            window = (slice(r0, r1), slice(c0, c1))
            disc = stamp[r0 - row + half : r1 - row + half, c0 - col + half : c1 - col + half]
            blind[window] |= disc & floor.explored[window] & ~before[window]
        np.copyto(before, floor.explored)

    def stairwells(self, floor: FloorMap) -> list[Stairwell]:
        """The unexplored stairwells of ``floor`` not looked into yet and not holding a known stair (searched
        again every ``discovery.every`` steps at most)."""
        cached = self._wells.get(floor.index)
        if cached is None or self._step - cached[0] >= self.config.discovery.every:
            blind = floor_mask(self._blind, floor)
            cached = (self._step, find_stairwells(floor.explored, floor.height, blind, floor.grid,
                                                  self.config.discovery))
            self._wells[floor.index] = cached
        margin = self.config.merge_margin
        return [
            well for well in cached[1]
            if not self.looked_into(floor.index, well.box, well.area)
            and not any(boxes_touch(s.box, well.box, margin) for s in self.on_floor(floor.index))
        ]

    def looked_into(self, floor: int, box: Box, area: float | None = None) -> bool:
        """A place of ``floor`` touching ``box`` was looked into. A stairwell (its ``area`` given [m^2]) is
        offered again, up to ``WELL_LOOKS`` looks, when it shrank to ``WELL_SHRINK`` of the smallest place it
        touches (the look mapped the near part of an unexplored area wider than the opening, and the rest is now
        seen from nearer its edge: a flight down is seen only from within about a metre of its top), or, with
        ``discovery.across_openings``, when the largest place it touches is at most ``WELL_SHRINK`` of it (the
        place looked into was the part of an opening known then, and the flight's top may lie in the part found
        since)."""
        touched = [probed_area for f, probed, probed_area in self._probed if f == floor and boxes_touch(probed, box, 0.0)]
        if not touched:
            return False
        if area is None or len(touched) >= WELL_LOOKS:
            return True
        grew = self.config.discovery.across_openings and max(touched) <= WELL_SHRINK * area
        return WELL_SHRINK * min(touched) < area and not grew

    def mark_probed(self, floor: FloorMap, well: Stairwell) -> None:
        """``well`` was looked into: not offered again unless it shrinks (:meth:`looked_into`), and its
        surroundings are searched for a flight now."""
        self._probed.append((floor.index, well.box, well.area))
        x0, z0, x1, z1 = well.box
        self.search_height_map(floor, (x0 + x1) / 2, (z0 + z1) / 2, max(x1 - x0, z1 - z0) + WELL_SEARCH_MARGIN)


def region_of_box(box: Box, grid: GridSpec) -> Stairwell:
    """The cells of a box as a place to look at (a stair seen only from its far end: its box)."""
    r0, c0 = (int(v) for v in grid.world_to_cell(box[0], box[1]))
    r1, c1 = (int(v) for v in grid.world_to_cell(box[2], box[3]))
    rows, cols = np.mgrid[max(r0, 0) : max(r1, r0) + 1, max(c0, 0) : max(c1, c0) + 1]
    cells = np.stack([rows.ravel(), cols.ravel()], axis=1)
    area = (box[2] - box[0]) * (box[3] - box[1])
    return Stairwell(cells, ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2), box, area)


def floor_mask(masks: dict[int, np.ndarray], floor: FloorMap) -> np.ndarray:
    """``floor``'s mask in ``masks``, all False when it has none yet (made only then: a map-sized array)."""
    if floor.index not in masks:
        masks[floor.index] = np.zeros(floor.grid.shape, bool)
    return masks[floor.index]


def camera_blind_radius(camera_height: float, pitch: float, cy: float, fy: float) -> float:
    """[m] :func:`sgnav.stair_discovery.blind_radius` of a camera at ``camera_height`` [m] and ``pitch`` [rad] with
    the principal point's row ``cy`` and focal length ``fy`` [pixels] (its vertical half field of view reaches the
    frame's edge, ``cy + 0.5`` pixels below the centre). Remembered by its arguments: a few pitches repeat all
    episode (:func:`camera_blind_radius_reference` computes it every time)."""
    if not fast_paths.ENABLED:
        return camera_blind_radius_reference(camera_height, pitch, cy, fy)
    return _remembered_blind_radius(camera_height, pitch, cy, fy)


def camera_blind_radius_reference(camera_height: float, pitch: float, cy: float, fy: float) -> float:
    half_fov = float(portable.arctan2(cy + 0.5, fy))
    return blind_radius(camera_height, pitch, half_fov)


_remembered_blind_radius = lru_cache(maxsize=64)(camera_blind_radius_reference)


@lru_cache(maxsize=16)
def cached_disk(radius_cells: int) -> np.ndarray:
    """A disk structuring element of ``radius_cells`` (the blind zones repeat a few radii)."""
    return disk(radius_cells)


def merged_status(a: StairStatus, b: StairStatus) -> StairStatus:
    """The status of two merged observations: climbed beats failed beats new."""
    statuses: tuple[StairStatus, ...] = ("climbed", "failed")
    for status in statuses:
        if status in (a, b):
            return status
    return "new"


# -- the climb -----------------------------------------------------------------------------------------------

LEVEL_TOLERANCE = 0.05
"""[m] a move that changes the feet height by less than this is level."""

MIN_MOVE = 0.15
"""[m] the least displacement that counts as a move (turns do not)."""


@dataclass
class StairAttempt:
    """The state of one climbing attempt.

    Attributes:
        stair: the stair being used.
        start_floor: floor index the attempt started on.
        start_base: that floor's base height [m].
        phase: ``"approach"`` (stage 1) or ``"climb"`` (stage 2).
        steps: steps spent so far.
        position: the feet's world (x, y, z) at the last climbing step [m].
        level_moves: moves since the feet last rose or fell (moves on a landing; stage 3 wants two).
        changed_level: the last climbing step rose or fell (by more than ``LEVEL_TOLERANCE``).
        floor_seen: the feet height at the last frame with more than ``floor_points`` floor points [m].
        steps_on: level moves in a row stepped on blindly toward the far end (:mod:`sgnav.decision.stairs`).
    """

    stair: KnownStair
    start_floor: int
    start_base: float
    phase: Literal["approach", "climb"] = "approach"
    steps: int = 0
    position: tuple[float, float, float] | None = None
    level_moves: int = 0
    changed_level: bool = False
    floor_seen: float | None = None
    steps_on: int = 0

    @property
    def direction(self) -> Direction:
        return self.stair.direction

    def record_motion(self, position: tuple[float, float, float]) -> None:
        """Count a move that kept the feet level (a move of at least ``MIN_MOVE``); a rise or fall restarts."""
        self.changed_level = False
        if self.position is not None:
            moved = float(portable.hypot(position[0] - self.position[0], position[2] - self.position[2]))
            if abs(position[1] - self.position[1]) > LEVEL_TOLERANCE:
                self.level_moves = 0
                self.changed_level = True
            elif moved >= MIN_MOVE:
                self.level_moves += 1
        self.position = position


@dataclass
class StairClimber:
    """Bookkeeping of the climbing procedure across an episode.

    Attributes:
        config: the procedure's parameters.
        attempt: the attempt in progress, or None.
        attempts: attempts started.
        climbs: attempts that arrived on another floor.
        failures: attempts that failed (their stair is not offered again).
    """

    config: StairConfig
    attempt: StairAttempt | None = None
    attempts: int = 0
    climbs: int = 0
    failures: int = 0

    def start(self, stair: KnownStair, floor: FloorMap) -> StairAttempt:
        self.attempt = StairAttempt(stair, floor.index, floor.base_height)
        self.attempts += 1
        return self.attempt

    def fail(self) -> None:
        if self.attempt is not None:
            self.attempt.stair.status = "failed"
        self.failures += 1
        self.attempt = None

    def finish(self) -> None:
        self.climbs += 1
        self.attempt = None
