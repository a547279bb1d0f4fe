"""The scene graph's floor level: what another floor probably holds, as a node a score can rate.

A floor node's labels are a distribution over room types:

- a visited floor: the caption-weighted mix of its observed regions' captions (its prior when it has none);
- a floor not visited yet: the agent's commonsense of floors (:func:`sgnav.commonsense.floor_prior`): the room
  types of an upper floor (bedrooms, bathrooms) or of a ground floor (kitchen, living room), weighted by how
  common each type is.

``stair_destinations`` lists the stairs seen on a floor with the floor each leads to (up or down, visited or
not). In the exploitation gain a frontier within ``stair_radius`` of a stair takes that floor's node into its
local subgraph (the paper: "detecting stairs on the main floor enables the agent to infer that a bedroom is
located upstairs"); the stairs policy's ``floor_score`` strategy rates the floors the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sgnav.commonsense import ROOM_PRIOR, floor_prior
from sgnav.interfaces import NodeView
from sgnav.stairs import STAIR_CATEGORY, Direction, classify_stair
from sgnav.types import REGION_TYPES
from sgnav.world_model import WorldView

FLOOR_LABELS = 3
"""Room types a floor node lists (its most likely ones)."""

STAIR_MARGIN = 0.1
"""[m] a stair whose mean height is this much above the floor leads up (the appendix's base margin)."""


@dataclass(frozen=True)
class StairDestination:
    """A stair seen on a floor: its top-down position [m], its direction, and the visited floor it leads to
    (None when that floor has not been visited)."""

    x: float
    z: float
    direction: Direction
    floor: int | None


def prior_labels(upper: bool, top: int = FLOOR_LABELS) -> dict[str, float]:
    """The ``top`` room types most likely on an upper (or the ground) floor, renormalised [0, 1]."""
    weights = {room: ROOM_PRIOR.get(room, 0.0) * floor_prior(room, upper) for room in REGION_TYPES}
    best = sorted(weights.items(), key=lambda item: -item[1])[:top]
    total = sum(w for _, w in best)
    return {room: w / total for room, w in best}


def observed_labels(world: WorldView, floor: int, top: int = FLOOR_LABELS) -> dict[str, float]:
    """The caption-weighted mix of a visited floor's observed regions (empty without regions)."""
    graph = world.scene_graph
    mix: dict[str, float] = {}
    for region in graph.regions_on(floor) if graph is not None else []:
        for room, p in region.caption.items():
            mix[room] = mix.get(room, 0.0) + p
    best = sorted(mix.items(), key=lambda item: -item[1])[:top]
    total = sum(w for _, w in best)
    return {room: w / total for room, w in best} if total > 0 else {}


def stair_destinations(world: WorldView, floor: int, separation: float) -> list[StairDestination]:
    """The stairs of ``floor`` with their direction and the visited floor each leads to, if any."""
    floors = world.floors.floors
    base = floors[floor].base_height
    out = []
    for node in world.nodes_of(STAIR_CATEGORY, floor):
        direction = classify_stair(world.objects.points[node.node_id], base, STAIR_MARGIN)
        sign = 1.0 if direction == "up" else -1.0
        beyond = [f for f in floors.values() if sign * (f.base_height - base) > separation / 2]
        nearest = min(beyond, key=lambda f: abs(f.base_height - base), default=None)
        out.append(StairDestination(float(node.center[0]), float(node.center[2]), direction,
                                    nearest.index if nearest is not None else None))
    return out


def destination_labels(world: WorldView, destination: StairDestination) -> dict[str, float]:
    """What the floor a stair leads to probably holds (its observed regions, else the floor prior)."""
    if destination.floor is not None:
        labels = observed_labels(world, destination.floor)
        if labels:
            return labels
    return prior_labels(upper=destination.direction == "up")


def floor_views(world: WorldView, floor: int, separation: float = 1.8) -> list[tuple[float, float, NodeView]]:
    """(stair x, stair z, the node of the floor it leads to) for every stair of ``floor``."""
    views = []
    for destination in stair_destinations(world, floor, separation):
        node_id = destination.floor if destination.floor is not None else f"{destination.direction}_of_{floor}"
        position = np.array([destination.x, world.floors.floors[floor].base_height, destination.z])
        views.append((destination.x, destination.z,
                      NodeView("floor", node_id, destination_labels(world, destination), position, 1.0, floor)))
    return views
