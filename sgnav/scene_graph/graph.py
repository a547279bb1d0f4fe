"""The hierarchical scene graph: floors -> regions -> objects, updated bottom-up (paper appendix, "Update mechanism").

Update rates, as in the paper:

- object level, every step: the graph takes the association's current object nodes;
- region level, only when the objects of a floor changed (a node added, removed, relabelled, or moved by more
  than ``move_tolerance``): regions are regrouped (:mod:`sgnav.scene_graph.regions`; incrementally: only the
  wall counts of new or moved object pairs, or of pairs near changed walls, are recomputed) and a region is recaptioned
  only when its members' labels changed; for frame captioners (CLIP) also when a region seen in the new frame
  has new top frames;
- floor level, on transitions: a floor node is added the first time the agent is on that floor.

Predicted regions (from a predictor) are kept apart in ``predicted``, flagged ``predicted=True``, and never
grouped with, nor allowed to replace, observed regions.

Wiring into an agent (one call per step, after association)::

    changes = graph.update(object_map.nodes(), floor_map.height, floor_map.grid, floor, step, rgb=obs.rgb)
    if changes.region_event: ...  # the predictor's "a region appears or changes label" trigger
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sgnav import portable
from sgnav.grid import GridSpec
from sgnav.scene_graph.frames import FrameStore
from sgnav.scene_graph.nodes import FloorNode, RegionNode
from sgnav.scene_graph.regions import (
    IncrementalLinks,
    cluster_links,
    match_region_ids,
    minimum_area_rectangle,
    object_footprints,
)
from sgnav.types import ObjectNode

if TYPE_CHECKING:
    from sgnav.interfaces import PredictedRegion


@dataclass
class SceneGraphConfig:
    """Parameters of region grouping and captioning (defaults: the paper's appendix).

    Attributes:
        k_neighbours: k of the k-d tree query.
        max_link_distance: d_max [m]; linked objects are strictly closer (top-down distance).
        max_wall_cells: w_max [cells]; linked objects' corridor holds strictly fewer wall cells.
        min_region_objects: n_min; smaller clusters stay lone objects (unless they hold a stair).
        wall_threshold: height-gradient threshold for wall cells [m].
        corridor_halfwidth: half-width of the corridor in which wall cells are counted [m]. A door of width D
            leaves 2 * halfwidth - D of wall in the corridor: 0.8 m (16 cells per wall face, above w_max) for a
            1.2 m door at the default, so links through doors are cut.
        footprint_margin: growth of an end object's footprint whose wall cells are ignored [m].
        move_tolerance: an object moving less than this does not trigger regrouping [m].
        stair_labels: object labels that are stairs; a cluster holding one is a region at any size.
        frames_per_region: frames a frame captioner sees per region (the paper's top-3).
        max_frames: frames kept for frame captioners (bounded memory).
        frame_size: short side of a kept frame [pixels].
    """

    k_neighbours: int = 5
    max_link_distance: float = 2.5
    max_wall_cells: int = 15
    min_region_objects: int = 3
    wall_threshold: float = 1.2
    corridor_halfwidth: float = 1.0
    footprint_margin: float = 0.1
    move_tolerance: float = 0.1
    stair_labels: list[str] = field(default_factory=lambda: ["stairs"])
    frames_per_region: int = 3
    max_frames: int = 48
    frame_size: int = 224

    def __post_init__(self) -> None:
        for name in ("k_neighbours", "max_wall_cells", "min_region_objects", "frames_per_region", "max_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}={getattr(self, name)} must be >= 1")
        for name in ("max_link_distance", "wall_threshold", "corridor_halfwidth", "move_tolerance"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name}={getattr(self, name)} must be > 0 [m]")
        if self.footprint_margin < 0:
            raise ValueError(f"footprint_margin={self.footprint_margin} must be >= 0 [m]")
        if self.frame_size < 32:
            raise ValueError(f"frame_size={self.frame_size} must be >= 32 [pixels]")


PREDICTED_EXTENT = 1.0
"""[m] side of the square a predicted region is drawn as (it has no member objects to span)."""


def predicted_region_node(prediction: PredictedRegion, grid: GridSpec | None) -> RegionNode:
    """A predictor's region as a ``predicted=True`` :class:`RegionNode` on ``grid`` (a 1-cell box without one)."""
    x, z = float(prediction.center[0]), float(prediction.center[2])
    half = PREDICTED_EXTENT / 2.0
    if grid is None:
        corners = np.array([[x, z]] * 4)
    else:
        corners = (np.array([[x - half, z - half], [x + half, z - half], [x + half, z + half], [x - half, z + half]])
                   - [grid.origin_x, grid.origin_z]) / grid.resolution
    return RegionNode(
        region_id=prediction.region_id,
        floor=prediction.floor,
        object_ids=(),
        center=np.asarray(prediction.center, dtype=np.float64),
        grid_bbox=corners,
        caption=dict(prediction.caption),
        confidence=float(max(prediction.caption.values(), default=0.0)),
        predicted=True,
        objects=list(prediction.objects),
    )


def mean_confidence(node: ObjectNode) -> float:
    """An object's mean detection confidence [0, 1] (association accumulates the sum in ``confidence``)."""
    return float(node.confidence) / max(1, node.num_detections)


@dataclass
class GraphChanges:
    """What one :meth:`HierarchicalSceneGraph.update` changed (ids of observed regions)."""

    new_floor: bool = False
    regrouped: bool = False
    new_regions: list[int] = field(default_factory=list)
    relabelled_regions: list[int] = field(default_factory=list)  # top-1 caption changed
    removed_regions: list[int] = field(default_factory=list)

    @property
    def region_event(self) -> bool:
        """A region appeared or changed its label: the paper's early trigger for prediction."""
        return bool(self.new_regions or self.relabelled_regions)


class HierarchicalSceneGraph:
    """Floors -> regions -> objects of one episode.

    Attributes:
        floors: floor index -> :class:`FloorNode`.
        regions: region id -> observed :class:`RegionNode`.
        predicted: floor index -> predicted regions (``predicted=True``), kept apart from ``regions``.
        objects: node id -> the latest :class:`~sgnav.types.ObjectNode` (not copied: association owns them).
        grids: floor index -> the floor map's grid at the last update on that floor.
        object_corr_scores: node id -> relevance to the goal in [0, 1], set by the score plugin.
        current_floor: the floor of the last update.
    """

    def __init__(self, captioner, config: SceneGraphConfig | None = None) -> None:
        self.captioner = captioner
        self.config = config or SceneGraphConfig()
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new episode)."""
        self.floors: dict[int, FloorNode] = {}
        self.regions: dict[int, RegionNode] = {}
        self.predicted: dict[int, list[RegionNode]] = {}
        self.objects: dict[int, ObjectNode] = {}
        self.grids: dict[int, GridSpec] = {}
        self.object_corr_scores: dict[int, float] = {}
        self.current_floor = 0
        self.next_region_id = 0
        self.frame_store = FrameStore(self.config.max_frames, self.config.frame_size)
        self._height_maps: dict[int, np.ndarray] = {}  # floor -> its last height map, for regrouping
        self._grouped_as: dict[int, tuple] = {}  # floor -> (ids, labels, centres) at its last grouping
        self._caption_keys: dict[int, tuple] = {}  # region id -> the captioner's input of its caption
        self._extents: dict[int, np.ndarray] = {}  # region id -> the member extents of its grid_bbox
        self._linkers: dict[int, IncrementalLinks] = {}  # floor -> its links, cached between groupings

    # -- queries ---------------------------------------------------------------------------------------

    def regions_on(self, floor: int) -> list[RegionNode]:
        """Observed regions of ``floor``, by id."""
        return [r for _, r in sorted(self.regions.items()) if r.floor == floor]

    def region_of(self, node_id: int) -> RegionNode | None:
        """The observed region an object belongs to, if any."""
        return next((r for r in self.regions.values() if node_id in r.object_ids), None)

    def lone_objects(self, floor: int) -> list[ObjectNode]:
        """Objects of ``floor`` that belong to no region (clusters smaller than n_min), by id."""
        grouped = {i for r in self.regions.values() for i in r.object_ids}
        return [o for i, o in sorted(self.objects.items()) if o.floor == floor and i not in grouped]

    # -- updates ---------------------------------------------------------------------------------------

    def update(
        self,
        objects: Sequence[ObjectNode],
        height_map: np.ndarray,
        grid: GridSpec,
        floor: int,
        step: int,
        rgb: np.ndarray | None = None,
    ) -> GraphChanges:
        """One step of bottom-up updating.

        Args:
            objects: all current object nodes (every floor).
            height_map: (rows, cols) heights of the agent's floor above its base [m], NaN unknown.
            grid: geometry of ``height_map``.
            floor: the floor the agent is on.
            step: the episode step.
            rgb: this step's frame; kept only when the captioner uses frames.
        """
        changes = GraphChanges()
        if floor not in self.floors:
            self.floors[floor] = FloorNode(index=floor, first_step=step)
            changes.new_floor = True
        self.current_floor = floor
        self.grids[floor] = grid
        self.objects = {node.node_id: node for node in objects}
        uses_frames = getattr(self.captioner, "uses_frames", False)
        if uses_frames and rgb is not None:
            self.frame_store.add(step, rgb)

        by_floor: dict[int, list[ObjectNode]] = {f: [] for f in {*self._grouped_as, floor}}
        for node in self.objects.values():
            by_floor.setdefault(node.floor, []).append(node)
        for f, nodes in sorted(by_floor.items()):
            if f == floor:
                self._height_maps[f] = height_map
            if f not in self._height_maps or not self._objects_changed(f, nodes):
                continue
            self._regroup(f, nodes, step, changes)
            changes.regrouped = True
        if uses_frames:
            if not changes.regrouped:
                self._recaption_seen_regions(floor, step, changes)
            self.frame_store.prune(self._frame_groups(), self.config.frames_per_region)
        return changes

    def set_predictions(self, floor: int, regions: Sequence[RegionNode]) -> None:
        """Replace the predicted regions of ``floor`` (each must have ``predicted=True``)."""
        if any(not r.predicted for r in regions):
            raise ValueError("set_predictions takes predicted regions only (predicted=True)")
        self.predicted[floor] = list(regions)

    def set_predicted_regions(self, predictions: Sequence[PredictedRegion]) -> None:
        """Replace every floor's predicted regions with a predictor's output (as ``predicted=True`` regions).

        A predicted region has no members; its ``grid_bbox`` is a square of ``PREDICTED_EXTENT`` around its
        centre on its floor's grid (the BEV image and the prompt JSON show it there).
        """
        by_floor: dict[int, list[RegionNode]] = {floor: [] for floor in self.predicted}
        for prediction in predictions:
            grid = self.grids.get(prediction.floor)
            by_floor.setdefault(prediction.floor, []).append(predicted_region_node(prediction, grid))
        for floor, regions in by_floor.items():
            self.set_predictions(floor, regions)

    def _objects_changed(self, floor: int, nodes: Sequence[ObjectNode]) -> bool:
        """Whether grouping may differ from the last one: ids or labels changed, or a centre moved too far."""
        last = self._grouped_as.get(floor)
        ids = [n.node_id for n in nodes]
        if last is None or last[0] != sorted(ids):
            return True
        order = np.argsort(ids)
        if [nodes[i].category for i in order] != last[1]:
            return True
        centers = np.array([nodes[i].center for i in order]).reshape(-1, 3)
        moved = portable.hypot(centers[:, 0] - last[2][:, 0], centers[:, 2] - last[2][:, 2])
        return bool(np.any(moved > self.config.move_tolerance))

    def _regroup(self, floor: int, nodes: list[ObjectNode], step: int, changes: GraphChanges) -> None:
        config = self.config
        grid = self.grids[floor]
        nodes = sorted(nodes, key=lambda n: n.node_id)
        self._grouped_as[floor] = (
            [n.node_id for n in nodes],
            [n.category for n in nodes],
            np.array([n.center for n in nodes]).reshape(-1, 3),
        )
        previous = {rid: r for rid, r in self.regions.items() if r.floor == floor}
        clusters: list[list[ObjectNode]] = []
        arrays: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # per cluster: centres, extents, confidences
        if nodes:
            centers = self._grouped_as[floor][2]
            # Per-object inputs of the regions' geometry, gathered once (the same values _region would take).
            extents = np.array([[n.extent_min[0], n.extent_min[2], n.extent_max[0], n.extent_max[2]] for n in nodes])
            confidences = np.array([mean_confidence(n) for n in nodes])
            stairs = set(config.stair_labels)
            for members in self._clusters(floor, nodes, grid):
                group = [nodes[i] for i in members]
                if len(group) >= config.min_region_objects or any(n.category in stairs for n in group):
                    clusters.append(group)
                    arrays.append((centers[members], extents[members], confidences[members]))
        member_sets = [frozenset(n.node_id for n in group) for group in clusters]
        ids, self.next_region_id = match_region_ids(
            member_sets, {rid: frozenset(r.object_ids) for rid, r in previous.items()}, self.next_region_id
        )
        for region_id, group, values in zip(ids, clusters, arrays):
            old = previous.pop(region_id, None)
            region = self._region(region_id, floor, group, grid, step, old, values)
            if old is None:
                changes.new_regions.append(region_id)
            elif old.label != region.label:
                changes.relabelled_regions.append(region_id)
            self.regions[region_id] = region
        for region_id in previous:
            del self.regions[region_id]
            self._caption_keys.pop(region_id, None)
            self._extents.pop(region_id, None)
            changes.removed_regions.append(region_id)

    def _clusters(self, floor: int, nodes: list[ObjectNode], grid: GridSpec) -> list[np.ndarray]:
        """Index arrays into ``nodes`` (sorted by id) of the linked groups: near, not separated by walls."""
        centers = self._grouped_as[floor][2]
        footprints = object_footprints(
            np.array([n.extent_min for n in nodes]), np.array([n.extent_max for n in nodes]), grid,
            self.config.footprint_margin,
        )
        links = self._linker(floor, grid).links(
            np.array([n.node_id for n in nodes]), centers[:, [0, 2]], footprints, self._height_maps[floor]
        )
        return [np.asarray(members) for members in cluster_links(len(nodes), links)]

    def _caption(self, group: list[ObjectNode], labels: list[str], frame_steps: list[int]) -> dict[str, float]:
        """The captioner's caption of a region of ``group`` (its sorted ``labels``, its top frames)."""
        return dict(self.captioner.caption(labels, self.frame_store.frames(frame_steps)))

    def _linker(self, floor: int, grid: GridSpec) -> IncrementalLinks:
        """The floor's incremental links; a new one when its grid changed (its caches are per grid)."""
        linker = self._linkers.get(floor)
        if linker is None or linker.grid != grid:
            c = self.config
            linker = IncrementalLinks(grid, c.k_neighbours, c.max_link_distance, c.max_wall_cells,
                                      c.corridor_halfwidth, c.wall_threshold)
            self._linkers[floor] = linker
        return linker

    def _recaption_seen_regions(self, floor: int, step: int, changes: GraphChanges) -> None:
        """Frame captioners: a region seen in this step's frame may have new top frames, so a new caption."""
        for region in self.regions_on(floor):
            group = [self.objects[i] for i in region.object_ids if i in self.objects]
            if any(step in node.frame_scores for node in group):
                region_id = int(region.region_id)  # observed regions have int ids
                updated = self._region(region_id, floor, group, self.grids[floor], step, region)
                if updated.label != region.label:
                    changes.relabelled_regions.append(region_id)
                self.regions[region_id] = updated

    def _region(
        self,
        region_id: int,
        floor: int,
        group: list[ObjectNode],
        grid: GridSpec,
        step: int,
        old: RegionNode | None,
        values: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> RegionNode:
        """Geometry of a cluster, and its caption (reused when the captioner's input did not change).

        ``values``: the members' centres, extents ``(x_min, z_min, x_max, z_max)`` and mean confidences, when
        the caller has them; gathered from ``group`` otherwise.
        """
        if values is None:
            values = (
                np.array([n.center for n in group]),
                np.array([[n.extent_min[0], n.extent_min[2], n.extent_max[0], n.extent_max[2]] for n in group]),
                np.array([mean_confidence(n) for n in group]),
            )
        centers, extents, confidences = values
        labels = sorted(n.category for n in group)
        frame_steps: list[int] = []
        if getattr(self.captioner, "uses_frames", False):
            frame_steps = self.frame_store.top_frames(group, self.config.frames_per_region)
        key = (tuple(labels), tuple(frame_steps))
        if old is not None and self._caption_keys.get(region_id) == key:
            caption, updated_step = old.caption, old.updated_step
        else:
            caption = self._caption(group, labels, frame_steps)
            updated_step = step
            self._caption_keys[region_id] = key
        if old is not None and self._extents.get(region_id) is not None and np.array_equal(
            self._extents[region_id], extents
        ):
            grid_bbox = old.grid_bbox
        else:
            corners = np.concatenate([extents[:, [0, 1]], extents[:, [2, 3]], extents[:, [0, 3]], extents[:, [2, 1]]])
            cells = (corners - [grid.origin_x, grid.origin_z]) / grid.resolution
            grid_bbox = minimum_area_rectangle(cells)
            self._extents[region_id] = extents
        return RegionNode(
            region_id=region_id,
            floor=floor,
            object_ids=tuple(n.node_id for n in group),
            center=np.mean(centers, axis=0),
            grid_bbox=grid_bbox,
            caption=caption,
            confidence=float(np.mean(confidences)),
            corr_score=old.corr_score if old is not None else None,
            updated_step=updated_step,
        )

    def _frame_groups(self) -> list[list[ObjectNode]]:
        """Member lists whose top frames the frame store keeps: every region, then every lone object."""
        grouped = [[self.objects[i] for i in r.object_ids if i in self.objects] for r in self.regions.values()]
        lone = {i for r in self.regions.values() for i in r.object_ids}
        return grouped + [[node] for i, node in self.objects.items() if i not in lone]
