"""The scene graph's floor level: what another floor probably holds, as a node a score can rate.

A floor node's labels are a distribution over room types:

- a visited floor: the caption-weighted mix of its observed regions' captions (its prior when it has none);
- a floor not visited yet: the agent's commonsense of floors (``Priors.floor_prior`` of ``agent.stairs.floor_priors``:
  the hand-written ``general`` tables, or ``learned`` ones estimated from train houses): the room
  types of an upper floor (bedrooms, bathrooms) or of a ground floor (kitchen, living room), weighted by how
  common each type is.

``stair_destinations`` lists the known stairs of a floor (:class:`sgnav.stairs.StairMemory`: detected, found in
the height map, or climbed) with the floor each leads to (up or down, visited or not). In the exploitation gain a
frontier within ``stair_radius`` of a stair takes that floor's node into its local subgraph (the paper: "detecting
stairs on the main floor enables the agent to infer that a bedroom is located upstairs"); the stairs policy's
``floor_score`` strategy rates the floors with the same nodes (``destination_view``), and the floor it stands on by
that floor's prior (``own_floor_view``: what the unexplored rest of it probably holds).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sgnav.commonsense import GENERAL_PRIORS, Priors
from sgnav.interfaces import NodeView
from sgnav.stairs import Direction, KnownStair
from sgnav.types import REGION_TYPES
from sgnav.world_model import WorldView

FLOOR_LABELS = 3
"""Room types a floor node lists (its most likely ones)."""


@dataclass(frozen=True)
class StairDestination:
    """A known stair of a floor: its top-down position [m], its direction, the visited floor it leads to (None
    when that floor has not been visited), and the stair."""

    x: float
    z: float
    direction: Direction
    floor: int | None
    stair: KnownStair


def prior_labels(upper: bool, top: int = FLOOR_LABELS, priors: Priors = GENERAL_PRIORS) -> dict[str, float]:
    """The ``top`` room types most likely on an upper (or the ground) floor, renormalised [0, 1], from the room
    shares and upper-floor shares of ``priors`` (the hand-written ``general`` tables, or ``learned`` ones)."""
    weights = {room: priors.room_prior.get(room, 0.0) * priors.floor_prior(room, upper) for room in REGION_TYPES}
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


def visited_beyond(world: WorldView, floor: int, direction: Direction, separation: float) -> int | None:
    """The nearest visited floor above (``up``) or below ``floor``, if any."""
    floors = world.floors.floors
    base = floors[floor].base_height
    sign = 1.0 if direction == "up" else -1.0
    beyond = [f for f in floors.values() if sign * (f.base_height - base) > separation / 2]
    nearest = min(beyond, key=lambda f: abs(f.base_height - base), default=None)
    return nearest.index if nearest is not None else None


def stair_destinations(world: WorldView, floor: int, separation: float) -> list[StairDestination]:
    """The usable known stairs of ``floor`` (not failed) with their direction and the visited floor each leads
    to, if any: the one it was climbed to, else the nearest visited floor that way."""
    out = []
    for stair in world.stairs.on_floor(floor):
        if stair.status == "failed":
            continue
        reached = stair.leads_to if stair.leads_to is not None else visited_beyond(world, floor, stair.direction,
                                                                                   separation)
        x, z = stair.center
        out.append(StairDestination(x, z, stair.direction, reached, stair))
    return out


def destination_labels(world: WorldView, reached: int | None, direction: Direction,
                       priors: Priors = GENERAL_PRIORS) -> dict[str, float]:
    """What the floor a way ``direction`` leads to probably holds: the observed regions of the visited floor
    ``reached``, else the floor prior."""
    if reached is not None:
        labels = observed_labels(world, reached)
        if labels:
            return labels
    return prior_labels(upper=direction == "up", priors=priors)


def floor_node(world: WorldView, reached: int | None, direction: Direction, xz: tuple[float, float],
               floor: int, priors: Priors = GENERAL_PRIORS) -> NodeView:
    """The floor node of the floor a way ``direction`` from ``floor`` leads to (the visited floor ``reached``,
    or one not visited yet), placed at the way's top-down position ``xz`` [m]."""
    node_id = reached if reached is not None else f"{direction}_of_{floor}"
    position = np.array([xz[0], world.floors.floors[floor].base_height, xz[1]])
    return NodeView("floor", node_id, destination_labels(world, reached, direction, priors), position, 1.0, floor)


def destination_view(world: WorldView, destination: StairDestination, floor: int,
                     priors: Priors = GENERAL_PRIORS) -> NodeView:
    """The floor node of the floor ``destination`` (a stair of ``floor``) leads to."""
    return floor_node(world, destination.floor, destination.direction, (destination.x, destination.z), floor, priors)


def is_upper_floor(world: WorldView, floor: int, separation: float) -> bool:
    """A floor with a visited floor, a known stair or an unexplored stairwell below it."""
    if visited_beyond(world, floor, "down", separation) is not None:
        return True
    if any(stair.direction == "down" for stair in world.stairs.on_floor(floor)):
        return True
    return bool(world.stairs.stairwells(world.floors.floors[floor]))


def own_floor_view(world: WorldView, floor: int, separation: float, priors: Priors = GENERAL_PRIORS) -> NodeView:
    """The node of ``floor`` itself as its unexplored rest is rated: its prior (upper or ground floor)."""
    position = np.array([0.0, world.floors.floors[floor].base_height, 0.0])
    labels = prior_labels(upper=is_upper_floor(world, floor, separation), priors=priors)
    return NodeView("floor", floor, labels, position, 1.0, floor)


def floor_views(world: WorldView, floor: int, separation: float = 1.8,
                priors: Priors = GENERAL_PRIORS) -> list[tuple[float, float, NodeView]]:
    """(stair x, stair z, the node of the floor it leads to) for every usable stair of ``floor``."""
    return [(d.x, d.z, destination_view(world, d, floor, priors))
            for d in stair_destinations(world, floor, separation)]
