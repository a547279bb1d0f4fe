"""The agent's world model: floor maps, object map, scene graph and the current predictions, behind one update.

One :meth:`WorldModel.update` per step, each part timed under its module name:

1. mapping: a blocked move marks the cell just ahead of the agent's body impassable; depth is fused into the
   current floor's maps (:mod:`sgnav.mapping`);
2. association: detections are lifted to 3D and associated into object nodes (:mod:`sgnav.association`);
3. scene_graph: regions and floors over the object nodes (:mod:`sgnav.scene_graph`), when the agent keeps one;
4. stairs: the stairs known on each floor, from the stair nodes and the height map (:class:`sgnav.stairs.StairMemory`).

It returns a :class:`WorldUpdate` saying what changed. The model also notes the step each map cell was first
explored (:meth:`WorldModel.explored_steps`), so an episode's picture can replay how the map grew. Everything else reads the model through
:class:`WorldView` (read-only by convention); writes go through its methods (``enter_floor``,
``set_predictions``) or the maps' own (``FloorMap.mark_blocked``). Predictions are kept apart: they never
enter the observed graph or the maps, and a prediction whose centre has been observed is dropped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from sgnav import portable
from sgnav.association import AssociationConfig, ObjectMap
from sgnav.interfaces import PredictedRegion
from sgnav.mapping import FloorMap, FloorMaps, MappingConfig, MappingResult, grid_around
from sgnav.scene_graph.graph import GraphChanges, HierarchicalSceneGraph
from sgnav.stairs import KnownStair, StairConfig, StairMemory
from sgnav.telemetry import Telemetry
from sgnav.types import Detection, ObjectNode, Observation, Pose

STAMP_MARGIN = 1.0
"""[m] beyond the depth range around the agent, where a step's newly explored cells are looked for."""


@dataclass
class WorldUpdate:
    """What one step changed.

    Attributes:
        mapping: the mapping step's report (floor points at the feet, points fused).
        changed_objects: ids of object nodes added or changed by association.
        new_objects: ids of the object nodes added.
        graph: the scene graph's changes (None without a scene graph).
        collided: the last move was blocked (a cell was marked blocked).
    """

    mapping: MappingResult
    changed_objects: list[int] = field(default_factory=list)
    new_objects: list[int] = field(default_factory=list)
    graph: GraphChanges | None = None
    collided: bool = False

    @property
    def region_event(self) -> bool:
        """A region appeared or changed its label (the predictor's early trigger)."""
        return self.graph is not None and self.graph.region_event


class WorldView(Protocol):
    """What policies and schedulers may read of the world model."""

    @property
    def floors(self) -> FloorMaps: ...

    @property
    def active_floor(self) -> FloorMap: ...

    @property
    def objects(self) -> ObjectMap: ...

    @property
    def scene_graph(self) -> HierarchicalSceneGraph | None: ...

    @property
    def predictions(self) -> Sequence[PredictedRegion]: ...

    @property
    def last_mapping(self) -> MappingResult | None: ...

    @property
    def stairs(self) -> StairMemory: ...

    def nodes_of(self, category: str, floor: int | None = None) -> list[ObjectNode]: ...


class WorldModel:
    """The maps, objects, scene graph and predictions of one episode (see the module docstring).

    Args:
        mapping: map geometry.
        association: object association parameters.
        agent_radius: the task's agent radius [m] (clearance, the cell a blocked move marks).
        scene_graph: the graph to keep over the object nodes, or None (the geometric baseline).
        telemetry: where module times go.
        stairs: how stairs are found and merged (default: :class:`sgnav.stairs.StairConfig`'s).
    """

    def __init__(
        self,
        mapping: MappingConfig,
        association: AssociationConfig,
        agent_radius: float,
        scene_graph: HierarchicalSceneGraph | None,
        telemetry: Telemetry,
        stairs: StairConfig | None = None,
    ) -> None:
        self.mapping_config = mapping
        self.association_config = association
        self.agent_radius = agent_radius
        self._scene_graph = scene_graph
        self.telemetry = telemetry
        self._stairs = StairMemory(stairs or StairConfig())

    def reset(self, observation: Observation) -> None:
        """Start an episode at the observation's pose: empty maps around it, no objects, no graph."""
        x, y, z = observation.pose.position
        config = self.mapping_config
        self._floors = FloorMaps(grid_around(x, z, config), config, y, config.clearance(self.agent_radius))
        self._objects = ObjectMap(self.association_config)
        if self._scene_graph is not None:
            self._scene_graph.reset()
        self._stairs.reset()
        self._predictions: list[PredictedRegion] = []
        self.retired_predictions: list[dict] = []  # predictions dropped once observed, for the measures
        self._last_mapping: MappingResult | None = None
        self._step = 0
        self._explored_step: dict[int, np.ndarray] = {}  # floor index -> step each cell was first explored, -1

    # -- read access (WorldView) ------------------------------------------------------------------------

    @property
    def floors(self) -> FloorMaps:
        return self._floors

    @property
    def active_floor(self) -> FloorMap:
        return self._floors.active

    @property
    def objects(self) -> ObjectMap:
        return self._objects

    @property
    def scene_graph(self) -> HierarchicalSceneGraph | None:
        return self._scene_graph

    @property
    def predictions(self) -> Sequence[PredictedRegion]:
        return tuple(self._predictions)

    @property
    def last_mapping(self) -> MappingResult | None:
        return self._last_mapping

    @property
    def stairs(self) -> StairMemory:
        return self._stairs

    def nodes_of(self, category: str, floor: int | None = None) -> list[ObjectNode]:
        return self._objects.nodes_of(category, floor)

    # -- updates -------------------------------------------------------------------------------------------

    def update(self, observation: Observation, detections: list[Detection]) -> WorldUpdate:
        """One step: mapping, association, scene graph (see the module docstring)."""
        self._step = observation.step
        with self.telemetry.time("mapping"):
            if observation.collided:
                self.mark_blocked_ahead(observation.pose)
            mapping = self._floors.update(observation)
            self._last_mapping = mapping
            self._stamp_explored(observation)
            self._drop_observed_predictions()
        with self.telemetry.time("association"):
            known = set(self._objects.nodes)
            changed = self._objects.update(detections, observation, self._floors.current)
        graph_changes = None
        if self._scene_graph is not None:
            with self.telemetry.time("scene_graph"):
                floor = self._floors.active
                graph_changes = self._scene_graph.update(
                    list(self._objects.nodes.values()), floor.height, floor.grid, floor.index, observation.step,
                    rgb=observation.rgb,
                )
        with self.telemetry.time("stairs"):
            self._stairs.observe(self._floors, self._objects, observation)
        return WorldUpdate(
            mapping=mapping,
            changed_objects=changed,
            new_objects=[i for i in changed if i not in known],
            graph=graph_changes,
            collided=observation.collided,
        )

    def mark_blocked_ahead(self, pose: Pose) -> None:
        """A blocked forward move: the cell just ahead of the agent's body is impassable (one cell: with the
        clearance around it, more would close doorways after a graze)."""
        floor = self._floors.active
        reach = self.agent_radius + floor.grid.resolution
        ahead_x = pose.position[0] - reach * portable.sin(pose.yaw)
        ahead_z = pose.position[2] - reach * portable.cos(pose.yaw)
        row, col = floor.grid.world_to_cell(ahead_x, ahead_z)
        floor.mark_blocked(int(row), int(col))

    def enter_floor(self, observation: Observation, via: KnownStair | None = None) -> MappingResult:
        """The agent arrived on the floor at its feet (new maps when it is new), by the stair ``via`` if known;
        the frame is mapped there."""
        arrived = self._floors.enter_floor(observation.pose.position[1])
        if via is not None:
            self._stairs.link(via, arrived)
        self._last_mapping = self._floors.update(observation)
        self._stamp_explored(observation)
        return self._last_mapping

    def explored_steps(self) -> dict[int, np.ndarray]:
        """Floor index -> (rows, cols) int32: the step each cell was first explored, -1 for never."""
        for floor in self._floors.floors.values():
            stamps = self._stamps(floor)
            stamps[floor.explored & (stamps < 0)] = self._step  # marked beyond the window: seen by now
        return dict(self._explored_step)

    def _stamps(self, floor: FloorMap) -> np.ndarray:
        if floor.index not in self._explored_step:
            self._explored_step[floor.index] = np.full(floor.grid.shape, -1, np.int32)
        return self._explored_step[floor.index]

    def _stamp_explored(self, observation: Observation) -> None:
        """Stamp the active floor's newly explored cells with the step; a frame explores within its depth
        range of the agent, so only that window is looked at."""
        floor = self._floors.active
        stamps = self._stamps(floor)
        reach = int(np.ceil((observation.max_depth + STAMP_MARGIN) / floor.grid.resolution))
        row, col = (int(v) for v in floor.grid.world_to_cell(observation.pose.position[0], observation.pose.position[2]))
        window = np.s_[max(0, row - reach) : max(0, row + reach + 1), max(0, col - reach) : max(0, col + reach + 1)]
        stamped = stamps[window]
        stamped[floor.explored[window] & (stamped < 0)] = self._step

    def set_predictions(self, predictions: Sequence[PredictedRegion]) -> None:
        """Replace the current predictions (kept apart from the observed graph; see the module docstring)."""
        self._predictions = list(predictions)
        self._drop_observed_predictions()
        if self._scene_graph is not None:
            self._scene_graph.set_predicted_regions(self._predictions)

    def _drop_observed_predictions(self) -> None:
        """Hallucination handling: a predicted region whose centre cell has been explored is discarded."""
        if not self._predictions:
            return
        kept = [p for p in self._predictions if not self._observed(p)]
        kept_ids = {id(p) for p in kept}
        for retired in (p for p in self._predictions if id(p) not in kept_ids):
            self.retired_predictions.append({
                "region_id": retired.region_id, "caption": dict(retired.caption), "floor": retired.floor,
                "center": [float(v) for v in retired.center], "step": self._step,
            })
        if len(kept) != len(self._predictions):
            self._predictions = kept
            if self._scene_graph is not None:
                self._scene_graph.set_predicted_regions(kept)

    def _observed(self, prediction: PredictedRegion) -> bool:
        floor = self._floors.floors.get(prediction.floor)
        if floor is None:
            return False
        row, col = floor.grid.world_to_cell(prediction.center[0], prediction.center[2])
        return bool(floor.grid.contains(row, col)) and bool(floor.explored[int(row), int(col)])
