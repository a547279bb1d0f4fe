"""ObjectNav episodes of a house: goal view points, per-goal distance fields and start sampling.

View points (habitat ObjectNav): navigable positions within :data:`VIEW_RADIUS` of an object's footprint,
on the object's floor, from which a ray at camera height reaches one of the object's parts first. They lie
on a 10 cm lattice, so any position inside the view region is within 0.1 m of one and STOP there succeeds.

A start is a navigable floor cell whose geodesic distance to the nearest view point of the target category
lies in ``[min_geodesic, max_geodesic]``; in multi-floor houses a share of the episodes is drawn so that the
nearest goal is on another floor than the start. Where a house offers no start of the wanted kind, a share
strictly between 0 and 1 takes one of the other kind; a share of 0 or 1 gives the house fewer episodes.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from sgnav.types import GOAL_CATEGORIES

from .geodesic import distance_at, distance_field
from .geometry import cast_rays
from .house import House, ObjectInstance
from .navmesh import NavMesh

VIEW_RADIUS = 1.0  # [m]
VIEW_LATTICE = 2  # view points on every 2nd cell of the 5 cm grid (10 cm)
MAX_START_TRIES = 400


@dataclass
class GoalObject:
    object_id: int
    category: str
    position: tuple[float, float, float]  # bbox centre [m]
    room_id: int
    room_name: str
    floor: int
    view_points: np.ndarray  # (K, 3) feet positions [m]
    view_scores: np.ndarray  # (K,) share of the object's parts visible from each view point


@dataclass
class ObjectNavEpisode:
    episode_id: str
    scene_id: str
    start_position: tuple[float, float, float]
    start_yaw: float  # [rad]
    object_category: str
    geodesic_distance: float  # [m] to the nearest view point
    euclidean_distance: float  # [m] to the nearest view point
    info: dict = field(default_factory=dict)  # start_floor, goal_floor, cross_floor


def point3(values: Iterable[float]) -> tuple[float, float, float]:
    """A position [m] as three plain floats (from a numpy row or a JSON list)."""
    x, y, z = values
    return float(x), float(y), float(z)


def view_points(house: House, navmesh: NavMesh, obj: ObjectInstance, camera_height: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3) view points of ``obj`` and the share of its parts each one sees (see the module docstring)."""
    grid = navmesh.grid
    base = house.floors[obj.floor].base_height
    lo = obj.bbox_min[[0, 2]] - VIEW_RADIUS
    hi = obj.bbox_max[[0, 2]] + VIEW_RADIUS
    r0, c0 = grid.world_to_cell(lo[0], lo[1])
    r1, c1 = grid.world_to_cell(hi[0], hi[1])
    first_row, first_col = max(0, int(r0) - int(r0) % VIEW_LATTICE), max(0, int(c0) - int(c0) % VIEW_LATTICE)
    rows = np.arange(first_row, min(grid.shape[0], int(r1) + 1), VIEW_LATTICE)
    cols = np.arange(first_col, min(grid.shape[1], int(c1) + 1), VIEW_LATTICE)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    level = obj.floor
    on_floor = navmesh.navigable[level, rr, cc] & (np.abs(navmesh.height[level, rr, cc] - base) < 1e-3)
    x, z = grid.cell_to_world(rr, cc)
    gap_x = np.maximum(np.maximum(obj.bbox_min[0] - x, x - obj.bbox_max[0]), 0.0)
    gap_z = np.maximum(np.maximum(obj.bbox_min[2] - z, z - obj.bbox_max[2]), 0.0)
    near = on_floor & (np.hypot(gap_x, gap_z) <= VIEW_RADIUS)
    if not near.any():
        return np.zeros((0, 3)), np.zeros(0)
    feet = np.stack([x[near], np.full(near.sum(), base), z[near]], axis=1)
    scene = house.scene
    parts = np.flatnonzero(scene.instance == obj.object_id)
    targets = (scene.lo[parts] + scene.hi[parts]) / 2
    # Rays are at most a few metres long: only boxes near the view region can block them.
    nearby = np.flatnonzero(
        (scene.lo[:, 0] < hi[0]) & (scene.hi[:, 0] > lo[0]) & (scene.lo[:, 2] < hi[1]) & (scene.hi[:, 2] > lo[1])
        & (scene.hi[:, 1] > base - 0.2) & (scene.lo[:, 1] < base + 3.0)
    )
    eyes = np.repeat(feet + [0.0, camera_height, 0.0], len(targets), axis=0)
    directions = np.tile(targets, (len(feet), 1)) - eyes
    _, hit = cast_rays(eyes, directions, scene.lo[nearby], scene.hi[nearby])
    seen = (hit >= 0) & (scene.instance[nearby][np.maximum(hit, 0)] == obj.object_id)
    share = seen.reshape(len(feet), len(targets)).mean(axis=1)
    visible = share > 0
    return feet[visible], share[visible]


def goal_objects(house: House, navmesh: NavMesh, camera_height: float) -> dict[str, list[GoalObject]]:
    """Goal-category objects with at least one view point, by category."""
    rooms = {r.room_id: r for r in house.rooms}
    goals: dict[str, list[GoalObject]] = {}
    for obj in house.objects:
        if obj.category not in GOAL_CATEGORIES:
            continue
        points, scores = view_points(house, navmesh, obj, camera_height)
        if len(points) == 0:
            continue
        goals.setdefault(obj.category, []).append(
            GoalObject(obj.object_id, obj.category, point3(obj.center), obj.room_id,
                       rooms[obj.room_id].type, obj.floor, points, scores)
        )
    return goals


class GoalFields:
    """Per category: the distance field to its view points (all floors) and the floor of the nearest goal."""

    def __init__(self, navmesh: NavMesh, goals: dict[str, list[GoalObject]]) -> None:
        self.navmesh = navmesh
        self.goals = goals
        self._fields: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def field_and_floor(self, category: str) -> tuple[np.ndarray, np.ndarray]:
        if category not in self._fields:
            points = np.concatenate([g.view_points for g in self.goals[category]])
            floors = np.concatenate([np.full(len(g.view_points), g.floor) for g in self.goals[category]])
            rows, cols = self.navmesh.grid.world_to_cell(points[:, 0], points[:, 2])
            self._fields[category] = distance_field(self.navmesh, np.stack([floors, rows, cols], axis=1), floors)
        return self._fields[category]

    def combined(self, category: str) -> np.ndarray:
        """Geodesic distance [m] to the nearest view point of ``category``."""
        return self.field_and_floor(category)[0]

    def nearest_goal_floor(self, category: str, level: int, row: int, col: int) -> int:
        return int(self.field_and_floor(category)[1][level, row, col])

    def has_goal_on_floor(self, category: str, level: int) -> bool:
        return any(goal.floor == level for goal in self.goals.get(category, ()))


def sample_episodes(
    house: House,
    navmesh: NavMesh,
    fields: GoalFields,
    rng: np.random.Generator,
    count: int,
    scene_id: str,
    id_prefix: str,
    min_geodesic: float,
    max_geodesic: float,
    cross_floor_share: float,
    strict_cross_floor: bool = False,
) -> list[ObjectNavEpisode]:
    """Up to ``count`` episodes (fewer when the house offers no valid start).

    A cross-floor episode's nearest goal is on another floor than its start; with ``strict_cross_floor`` the start
    floor also holds no goal of the category at all (no success without changing floors).
    """
    categories = sorted(fields.goals)
    floor_cells = [
        np.argwhere(navmesh.navigable[f] & (np.abs(navmesh.height[f] - house.floors[f].base_height) < 1e-3))
        for f in range(house.num_floors)
    ]
    episodes = []
    for index in range(count):
        if not categories:
            break
        want_cross = house.num_floors > 1 and rng.random() < cross_floor_share
        # A cross-floor episode needs a start floor without the category: prefer categories that allow one.
        pool = [c for c in categories if len({g.floor for g in fields.goals[c]}) < house.num_floors] if want_cross else []
        pool = pool or categories
        category = pool[rng.integers(len(pool))]
        limits = (min_geodesic, max_geodesic, strict_cross_floor)
        start = draw_start(house, navmesh, fields, rng, category, floor_cells, want_cross, *limits)
        if start is None and 0.0 < cross_floor_share < 1.0:  # a share of 0 or 1 is a requirement, not a tendency
            start = draw_start(house, navmesh, fields, rng, category, floor_cells, not want_cross, *limits)
        if start is None:
            continue
        level, row, col, goal_floor = start
        x, z = navmesh.grid.cell_to_world(row, col)
        position = (float(x), float(house.floors[level].base_height), float(z))
        field_all = fields.combined(category)
        points = np.concatenate([g.view_points for g in fields.goals[category]])
        episodes.append(
            ObjectNavEpisode(
                episode_id=f"{id_prefix}_{index:02d}",
                scene_id=scene_id,
                start_position=position,
                start_yaw=float(rng.uniform(-math.pi, math.pi)),
                object_category=category,
                geodesic_distance=distance_at(navmesh, field_all, position, level),
                euclidean_distance=float(np.min(np.linalg.norm(points - np.array(position), axis=1))),
                info={
                    "start_floor": level,
                    "goal_floor": goal_floor,
                    "cross_floor": goal_floor != level,
                    "goal_on_start_floor": fields.has_goal_on_floor(category, level),
                },
            )
        )
    return episodes


def draw_start(house, navmesh, fields, rng, category, floor_cells, cross, min_geodesic, max_geodesic, strict=False):
    """(level, row, col, nearest goal floor) of a random valid start, or None; ``strict``: a cross-floor start's
    floor holds no goal of the category."""
    field_all = fields.combined(category)
    for _ in range(MAX_START_TRIES):
        level = int(rng.integers(house.num_floors))
        cells = floor_cells[level]
        if len(cells) == 0:
            continue
        row, col = cells[rng.integers(len(cells))]
        distance = field_all[level, row, col]
        if not min_geodesic <= distance <= max_geodesic:
            continue
        goal_floor = fields.nearest_goal_floor(category, level, row, col)
        if (goal_floor != level) == cross and not (cross and strict and fields.has_goal_on_floor(category, level)):
            return level, int(row), int(col), goal_floor
    return None
