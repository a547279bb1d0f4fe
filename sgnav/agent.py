"""The ``sgnav`` agent: frontier exploration until a goal object is accepted, then approach and STOP.

One :meth:`SgnavAgent.act` runs the steps below, each a method a subclass (or a configured component) can
change, each timed under its module name in ``ctx.telemetry``:

1. ``perceive`` (perception): the detector's detections of the frame.
2. ``update_maps`` (mapping): depth fused into the current floor's maps; a collision marks the cell ahead
   as blocked.
3. ``update_objects`` (association): detections lifted to 3D and associated into object nodes.
4. ``update_graph`` (scene_graph): regions and floors of the hierarchical scene graph over the object
   nodes (``build_scene_graph``; the baseline preset turns it off, its choices use objects only).
5. ``choose_goal`` (frontiers, planning): a stair climb in progress (with its arrival test), else an
   accepted goal object, else a frontier chosen by the fusion component, else a stair to another floor
   (appendix procedure), else stop. A camera tilt comes first when the goal wants another pitch.
6. ``plan`` (planning): the planner's next action toward the goal, or STOP / facing turns at a target.

With ``fusion=nearest``, ``verifier=none`` and ``predictor=none`` this is the paper's vanilla baseline
(ablation row a). The per-episode ``episode_summary`` gives the agent's best guess of why the episode would
fail (``failure_reason``, one of :data:`FAILURE_REASONS`; the runner keeps it only when the env judges the
episode a failure) plus counters:

- ``false_positive_stop``: it stopped at an accepted goal object (so, if that failed, the object was not
  one, or the stop was off its view points);
- ``target_never_seen``: no goal-category node was ever accepted;
- ``explored_all``: it saw candidates, but nothing reachable was left to explore on any floor;
- ``stair_failure``: the budget ran out on the stairs, or a stair attempt failed;
- ``stuck``: little displacement at the end, or repeated stuck spells;
- ``step_budget``: the budget ran out while it was still exploring or approaching.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sgnav.association import AssociationConfig, ObjectMap
from sgnav.frontiers import Frontier, detect_frontiers
from sgnav.grid import GridSpec
from sgnav.mapping import (
    FloorMap,
    FloorMaps,
    MappingConfig,
    MappingResult,
    bounding_window,
    footprint_cells,
    grid_around,
    segment_clear,
)
from sgnav.scene_graph.graph import HierarchicalSceneGraph, SceneGraphConfig
from sgnav.stairs import StairClimber, StairConfig, arrived_on_new_floor, climbing_goal
from sgnav.traversability import traversable_map
from sgnav.types import Action, Detection, EpisodeInfo, ObjectNode, Observation, Pose

FAILURE_REASONS = (
    "target_never_seen",
    "false_positive_stop",
    "stuck",
    "stair_failure",
    "step_budget",
    "explored_all",
)


@dataclass
class SgnavAgentConfig:
    """Configuration of the ``sgnav`` agent.

    Attributes:
        build_scene_graph: keep the hierarchical scene graph (regions captioned by the configured captioner,
            floors) over the object nodes; the geometric baseline does without.
        scene_graph: its parameters (:class:`sgnav.scene_graph.graph.SceneGraphConfig`).
        mapping: map geometry (:class:`sgnav.mapping.MappingConfig`).
        association: object association (:class:`sgnav.association.AssociationConfig`).
        stairs: the stair procedure (:class:`sgnav.stairs.StairConfig`).
        traversable_gradient: 2.5D threshold on the height gradient [m].
        gap_cells: 2.5D map: unobserved gaps up to this width are filled from their neighbours [cells].
        frontier_min_size: smallest frontier cluster [cells].
        frontier_reached: a frontier waypoint this close that is still a frontier is given up [m].
        frontier_patience: steps spent on one frontier before giving it up [steps].
        blacklist_radius: frontiers whose waypoint lies this close to a given-up one are skipped [m].
        initial_spin: turn a full circle at the start and on arrival at a new floor.
        turn_angle: the env's turn step, for the spin and for facing a target [deg].
        target_min_confidence: accumulated confidence a goal-category node needs to be a candidate.
        stop_distance: STOP when this close to the goal object's box, seeing it and facing it [m].
        max_stop_distance: STOP this far from the box too when the approach has stalled (tight rooms) [m].
        approach_patience: steps without getting closer to the target that count as a stalled approach.
        target_retry_steps: a goal object found unreachable is pursued again after this many steps [steps].
        stuck_window: steps over which too little displacement counts as stuck [steps].
        stuck_distance: displacement below which the agent is stuck over ``stuck_window`` [m].
    """

    build_scene_graph: bool = True
    scene_graph: SceneGraphConfig = field(default_factory=SceneGraphConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    association: AssociationConfig = field(default_factory=AssociationConfig)
    stairs: StairConfig = field(default_factory=StairConfig)
    traversable_gradient: float = 0.3
    gap_cells: int = 3
    frontier_min_size: int = 5
    frontier_reached: float = 0.5
    frontier_patience: int = 80
    blacklist_radius: float = 0.5
    initial_spin: bool = True
    turn_angle: float = 30.0
    target_min_confidence: float = 0.0
    stop_distance: float = 0.6
    max_stop_distance: float = 0.9
    approach_patience: int = 10
    target_retry_steps: int = 40
    stuck_window: int = 40
    stuck_distance: float = 0.3

    def __post_init__(self) -> None:
        if self.traversable_gradient <= 0:
            raise ValueError(f"agent.traversable_gradient={self.traversable_gradient} must be > 0 [m]")
        if self.gap_cells < 0:
            raise ValueError(f"agent.gap_cells={self.gap_cells} must be >= 0 [cells]")
        if self.frontier_min_size < 1:
            raise ValueError(f"agent.frontier_min_size={self.frontier_min_size} must be >= 1 [cells]")
        if not 0 < self.turn_angle < 180:
            raise ValueError(f"agent.turn_angle={self.turn_angle} must be in (0, 180) [deg]")
        if not 0 < self.stop_distance <= self.max_stop_distance <= 1.0:
            raise ValueError(
                f"agent.stop_distance={self.stop_distance} and max_stop_distance={self.max_stop_distance} must "
                "satisfy 0 < stop_distance <= max_stop_distance <= 1.0 [m] (view points lie within 1 m)"
            )
        for name in ("frontier_patience", "stuck_window", "target_retry_steps", "approach_patience"):
            if getattr(self, name) < 1:
                raise ValueError(f"agent.{name}={getattr(self, name)} must be >= 1 [steps]")


GoalKind = Literal["spin", "tilt", "target", "frontier", "stair", "stop"]


@dataclass
class NavGoal:
    """Where the agent is heading this step.

    Attributes:
        kind: ``spin`` (look around), ``tilt`` (camera up or down, see ``action``), ``target`` (an accepted
            goal object), ``frontier``, ``stair`` (approaching or climbing), ``stop``.
        cell: goal cell on the current floor's grid, when there is one.
        traversable: the map to plan on (2D navigable, or 2.5D while climbing).
        layers: which of the two ``traversable`` is (``"2d"`` or ``"2.5d"``).
        node_id: the target or stair node.
        frontier: the chosen frontier.
        reason: why the agent stops (``kind == "stop"``).
    """

    kind: GoalKind
    cell: tuple[int, int] | None = None
    traversable: np.ndarray | None = None
    layers: Literal["2d", "2.5d"] = "2d"
    node_id: int | None = None
    frontier: Frontier | None = None
    reason: str = ""
    action: Action | None = None


def distance_to_box(x: np.ndarray, z: np.ndarray, node: ObjectNode) -> np.ndarray:
    """Top-down distance of points (x, z) to the node's axis-aligned box [m]; 0 inside."""
    dx = np.maximum(np.maximum(node.extent_min[0] - x, x - node.extent_max[0]), 0.0)
    dz = np.maximum(np.maximum(node.extent_min[2] - z, z - node.extent_max[2]), 0.0)
    return np.hypot(dx, dz)


def nearest_cell(mask: np.ndarray, cell: tuple[int, int], radius: int) -> tuple[int, int] | None:
    """The True cell of ``mask`` nearest (straight line) to ``cell`` within ``radius`` cells, or None."""
    r0, c0 = max(cell[0] - radius, 0), max(cell[1] - radius, 0)
    rows, cols = np.nonzero(mask[r0 : cell[0] + radius + 1, c0 : cell[1] + radius + 1])
    if rows.size == 0:
        return None
    best = np.argmin((rows + r0 - cell[0]) ** 2 + (cols + c0 - cell[1]) ** 2)
    return int(rows[best]) + r0, int(cols[best]) + c0


def nearest_box_cell(grid: GridSpec, node: ObjectNode, cell: tuple[int, int]) -> tuple[int, int]:
    """The cell of the node's box point nearest to ``cell`` (top-down): where a line of sight must reach.

    Aiming at the nearest face rather than the centre lets an object against a wall (a wall-mounted tv,
    whose box touches the wall's cells) be seen from its own room, and still not through the wall.
    """
    x, z = grid.cell_to_world(*cell)
    nx = float(np.clip(x, node.extent_min[0], node.extent_max[0]))
    nz = float(np.clip(z, node.extent_min[2], node.extent_max[2]))
    row, col = grid.world_to_cell(nx, nz)
    return int(row), int(col)


def sight_blockers(floor: FloorMap, node: ObjectNode) -> np.ndarray:
    """Obstacle cells that hide ``node``: those reaching above its bottom (a tv stand under a tv does not),
    except the object's own box."""
    bottom = node.extent_min[1] - floor.base_height
    with np.errstate(invalid="ignore"):
        blockers = floor.occupancy & (floor.height > bottom + 0.05)
    r0, c0 = floor.grid.world_to_cell(node.extent_min[0], node.extent_min[2])
    r1, c1 = floor.grid.world_to_cell(node.extent_max[0], node.extent_max[2])
    blockers[max(int(r0), 0) : max(int(r1) + 1, 0), max(int(c0), 0) : max(int(c1) + 1, 0)] = False
    return blockers


class SgnavAgent:
    """The ``sgnav`` agent (see the module docstring). Components come from ``ctx.build(kind)``."""

    def __init__(self, config: SgnavAgentConfig, ctx: Any):
        self.config = config
        self.ctx = ctx
        self.telemetry = ctx.telemetry
        self.detector = ctx.build("detector")
        self.planner = ctx.build("planner")
        self.fusion = ctx.build("fusion")
        self.verifier = ctx.build("verifier")
        self.predictor = ctx.build("predictor")
        self.scene_graph = None
        if config.build_scene_graph:
            self.scene_graph = HierarchicalSceneGraph(ctx.build("captioner"), config.scene_graph)

    # -- episode ---------------------------------------------------------------------------------------

    def reset(self, episode: EpisodeInfo, observation: Observation) -> None:
        x, y, z = observation.pose.position
        self.episode = episode
        self.floors = FloorMaps(grid_around(x, z, self.config.mapping), self.config.mapping, y)
        self.objects = ObjectMap(self.config.association)
        self.climber = StairClimber(self.config.stairs)
        self.detector.reset(episode)
        self.planner.reset()
        self.predictor.reset(episode)
        if self.scene_graph is not None:
            self.scene_graph.reset()
        self.last_graph_changes = None
        self.spin_left = self.spin_steps()
        self.blacklist: list[tuple[int, int, int]] = []  # (floor, row, col) of given-up goals
        self.rejected: dict[int, int] = {}  # goal node id -> step until which it is not pursued again
        self.verdicts: dict[tuple[int, int], bool] = {}  # (node id, detections) -> verifier's answer
        self.frontier_goal: tuple[int, int, int, int] | None = None  # (floor, row, col, step chosen)
        self.positions: deque[tuple[float, float, float]] = deque(maxlen=self.config.stuck_window)
        self.steps = 0
        self.stop_reason = ""
        self.counters = {"collisions": 0, "frontiers_given_up": 0, "stuck_events": 0, "stair_attempts": 0}
        self.target_seen = False
        self.last_goal: NavGoal | None = None
        self.last_mapping: MappingResult | None = None
        self.field_epoch = 0  # planners reuse their distance field while this stays (see ``map_key``)
        self.field_epoch_step = 0
        self.field_place: tuple[int, int, int] | None = None
        self.approach: tuple[int, float, int] | None = None  # (target node, best gap [m], step it was reached)

    def spin_steps(self) -> int:
        return int(round(360.0 / self.config.turn_angle)) if self.config.initial_spin else 0

    def act(self, observation: Observation) -> Action:
        self.steps += 1
        self.positions.append(observation.pose.position)
        with self.telemetry.time("perception"):
            detections = self.perceive(observation)
        with self.telemetry.time("mapping"):
            self.last_mapping = self.update_maps(observation)
        place = (self.floors.current, *self.agent_cell(observation.pose))
        if place != self.field_place or observation.collided:
            self.new_field_epoch()
        self.field_place = place
        with self.telemetry.time("association"):
            self.update_objects(observation, detections)
        with self.telemetry.time("scene_graph"):
            self.update_graph(observation)
        goal = self.choose_goal(observation)
        with self.telemetry.time("planning"):
            action = self.plan(observation, goal)
        self.last_goal = goal
        if action == Action.STOP and not self.stop_reason:
            self.stop_reason = goal.reason or "target"
        return action

    # -- steps -----------------------------------------------------------------------------------------

    def perceive(self, obs: Observation) -> list[Detection]:
        return self.detector.detect(obs)

    def update_maps(self, obs: Observation) -> MappingResult:
        floor = self.floors.active
        if obs.collided:
            self.counters["collisions"] += 1
            self.mark_blocked_ahead(floor, obs.pose)
        return self.floors.update(obs)

    def mark_blocked_ahead(self, floor: FloorMap, pose: Pose) -> None:
        """A blocked forward move: the cell just ahead of the agent's body is impassable (one cell: with the
        clearance around it, more would close doorways after a graze)."""
        reach = self.config.mapping.agent_radius + floor.grid.resolution
        ahead_x = pose.position[0] - reach * np.sin(pose.yaw)
        ahead_z = pose.position[2] - reach * np.cos(pose.yaw)
        row, col = floor.grid.world_to_cell(ahead_x, ahead_z)
        if floor.grid.contains(row, col):
            floor.blocked[row, col] = True
        floor.version += 1

    def update_objects(self, obs: Observation, detections: list[Detection]) -> list[int]:
        return self.objects.update(detections, obs, self.floors.current)

    def update_graph(self, obs: Observation) -> None:
        """Regions and floors over the object nodes (:mod:`sgnav.scene_graph`), when ``build_scene_graph``;
        the graph regroups only when the object map changed. ``last_graph_changes`` keeps the step's
        changes (the predictor's region-event trigger)."""
        if self.scene_graph is None:
            return
        floor = self.floors.active
        self.last_graph_changes = self.scene_graph.update(
            list(self.objects.nodes.values()), floor.height, floor.grid, floor.index, obs.step, rgb=obs.rgb
        )

    def choose_goal(self, obs: Observation) -> NavGoal:
        """The navigation goal, preceded by a camera tilt when the goal wants another pitch: looking down
        while climbing (the next treads are below a level camera's view), level otherwise."""
        goal = self.navigation_goal(obs)
        climbing = goal.kind == "stair" and goal.layers == "2.5d"
        pitch = np.deg2rad(self.config.stairs.climb_pitch) if climbing else 0.0
        if abs(obs.pose.pitch - pitch) > 1e-3:
            return NavGoal("tilt", action=Action.LOOK_DOWN if obs.pose.pitch > pitch else Action.LOOK_UP)
        return goal

    def navigation_goal(self, obs: Observation) -> NavGoal:
        if self.spin_left > 0:
            return NavGoal("spin")
        with self.telemetry.time("planning"):
            goal = self.stair_goal(obs) if self.climber.attempt is not None else None
            if goal is None:
                goal = self.target_goal(obs)
        if goal is not None:
            return goal
        with self.telemetry.time("frontiers"):
            goal = self.frontier_goal_step(obs)
        if goal is not None:
            return goal
        with self.telemetry.time("planning"):
            goal = self.start_stair_attempt(obs)
        if goal is not None:
            return goal
        return NavGoal("stop", reason="explored_all")

    def plan(self, obs: Observation, goal: NavGoal) -> Action:
        if goal.kind == "spin":
            self.spin_left -= 1
            return Action.TURN_LEFT
        if goal.kind == "stop":
            return Action.STOP
        if goal.kind == "tilt":
            return goal.action
        if goal.kind == "target" and goal.cell is None:
            return self.face_target(obs, self.objects.nodes[goal.node_id])
        action = self.planner.act(
            goal.traversable, self.floors.grid, obs.pose, goal.cell, obs.collided, self.map_key(goal.layers)
        )
        if action is None:
            return self.give_up(obs, goal)
        self.watch_progress(goal)
        return action

    # -- maps for planning -----------------------------------------------------------------------------

    def agent_cell(self, pose: Pose) -> tuple[int, int]:
        row, col = self.floors.grid.world_to_cell(pose.position[0], pose.position[2])
        return int(row), int(col)

    def map_key(self, layers: Literal["2d", "2.5d"]) -> tuple:
        """The key under which planners may reuse their distance field.

        It changes when the agent moves to another cell or floor, or bumps into something, but not while it
        turns in place: the map grows at its edges then, which changes no distance between known cells, so
        the field is recomputed only about every other step. (Frontiers seen during the turn get their
        distances at the next move; when no frontier is reachable on a reused field, ``frontiers`` starts a
        fresh epoch before concluding anything.)
        """
        return (self.floors.current, self.field_epoch, layers)

    def new_field_epoch(self) -> None:
        self.field_epoch += 1
        self.field_epoch_step = self.steps

    def navigable_map(self, pose: Pose) -> np.ndarray:
        """The 2D navigable map; when the agent stands within the clearance of an obstacle (after a graze,
        or an obstacle seen late), the straight line to the nearest navigable cell is added, so that the
        plan leads out of the clearance zone first instead of along the obstacle."""
        floor = self.floors.active
        navigable = floor.navigable()
        agent = self.agent_cell(pose)
        if navigable[agent]:
            return navigable
        exit_cell = nearest_cell(navigable, agent, int(np.ceil(1.0 / floor.grid.resolution)))
        if exit_cell is None:
            return navigable
        n = max(abs(exit_cell[0] - agent[0]), abs(exit_cell[1] - agent[1])) + 1
        rows = np.rint(np.linspace(agent[0], exit_cell[0], n)).astype(np.int64)
        cols = np.rint(np.linspace(agent[1], exit_cell[1], n)).astype(np.int64)
        line = np.zeros_like(navigable)
        line[rows, cols] = True
        # widened to 4-connectivity: the fast marching front does not pass diagonal-only links
        line |= np.roll(line, 1, axis=0) | np.roll(line, 1, axis=1)
        return navigable | (line & ~floor.obstacles())

    def climbing_map(self, pose: Pose) -> np.ndarray:
        """The 2.5D traversable map of the current floor (stairs included).

        Its clearance from steep edges is the bare agent radius: a flight is only about a metre wide, and
        its side edges are measured from the treads themselves, not from a wall cell's centre.
        """
        floor = self.floors.active
        radius_cells = self.config.mapping.agent_radius / floor.grid.resolution
        traversable = traversable_map(
            floor.height, floor.blocked, self.config.traversable_gradient, radius_cells, self.config.gap_cells
        )
        rows, cols = footprint_cells(floor.grid, pose.position[0], pose.position[2], floor.clearance)
        traversable[rows, cols] = True
        return traversable

    def distance_from_agent(
        self, traversable: np.ndarray, pose: Pose, layers: Literal["2d", "2.5d"] = "2d"
    ) -> np.ndarray:
        return self.planner.distance_field(
            traversable, self.agent_cell(pose), self.floors.grid.resolution, self.map_key(layers)
        )

    # -- targets ---------------------------------------------------------------------------------------

    def accepted_target(self, obs: Observation) -> ObjectNode | None:
        """The goal-category node on this floor to go to: confident enough, passing the verifier; the one
        already pursued while it qualifies (switching between two near objects on the way wastes steps),
        else the nearest."""
        x, _, z = obs.pose.position
        candidates = [
            node
            for node in self.objects.nodes_of(obs.goal_category, self.floors.current)
            if self.rejected.get(node.node_id, -1) < self.steps and node.confidence >= self.config.target_min_confidence
        ]
        self.target_seen = self.target_seen or bool(candidates)
        pursued = self.last_goal.node_id if self.last_goal is not None and self.last_goal.kind == "target" else None
        ranked = sorted(
            candidates, key=lambda n: (n.node_id != pursued, float(np.hypot(n.center[0] - x, n.center[2] - z)))
        )
        for node in ranked:
            key = (node.node_id, node.num_detections)
            if key not in self.verdicts:
                self.verdicts[key] = bool(self.verifier.verify(node, self.objects, obs))
            if self.verdicts[key]:
                return node
        return None

    def target_goal(self, obs: Observation) -> NavGoal | None:
        node = self.accepted_target(obs)
        if node is None:
            return None
        floor = self.floors.active
        x, _, z = obs.pose.position
        gap = float(distance_to_box(np.array(x), np.array(z), node))
        stalled = self.approach_stalled(node.node_id, gap)
        if gap <= self.config.max_stop_distance and self.sees(floor, node, self.agent_cell(obs.pose)):
            if gap <= self.config.stop_distance or stalled:
                return NavGoal("target", node_id=node.node_id)
        traversable = self.navigable_map(obs.pose)
        cell = self.view_cell(node, floor, self.distance_from_agent(traversable, obs.pose))
        arrived = cell is not None and np.hypot(*np.subtract(cell, self.agent_cell(obs.pose))) <= 2
        if cell is None or arrived:
            self.reject(node.node_id)
            return None
        return NavGoal("target", cell=cell, traversable=traversable, node_id=node.node_id)

    def approach_stalled(self, node_id: int, gap: float) -> bool:
        """The distance to the target's box [m] has not shrunk for ``approach_patience`` steps."""
        if self.approach is None or self.approach[0] != node_id or gap < self.approach[1] - 0.05:
            self.approach = (node_id, gap, self.steps)
        return self.steps - self.approach[2] >= self.config.approach_patience

    def reject(self, node_id: int) -> None:
        """Stop pursuing a goal node for ``target_retry_steps``: exploring meanwhile may open a way to it."""
        self.rejected[node_id] = self.steps + self.config.target_retry_steps

    def sees(self, floor: FloorMap, node: ObjectNode, cell: tuple[int, int], blockers: np.ndarray | None = None) -> bool:
        """A straight top-down line from ``cell`` reaches the node's box without crossing a view blocker."""
        if blockers is None:
            blockers = sight_blockers(floor, node)
        end = nearest_box_cell(floor.grid, node, cell)
        return segment_clear(~blockers, cell[0], cell[1], end[0], end[1])

    def view_cell(self, node: ObjectNode, floor: FloorMap, distance: np.ndarray) -> tuple[int, int] | None:
        """The nearest reachable cell within ``stop_distance`` of the object that sees it.

        When none is known yet (an object seen from afar, its surroundings unexplored), the reachable cell
        nearest to the object: walking there reveals more. None when nothing is reachable.
        """
        grid = floor.grid
        reach = self.config.stop_distance + 0.5
        r0, c0 = grid.world_to_cell(node.extent_min[0] - reach, node.extent_min[2] - reach)
        r1, c1 = grid.world_to_cell(node.extent_max[0] + reach, node.extent_max[2] + reach)
        r0, c0 = max(int(r0), 0), max(int(c0), 0)
        r1, c1 = min(int(r1) + 1, grid.shape[0]), min(int(c1) + 1, grid.shape[1])
        rows, cols = np.mgrid[r0:r1, c0:c1]
        x, z = grid.cell_to_world(rows, cols)
        near = np.isfinite(distance[r0:r1, c0:c1]) & (distance_to_box(x, z, node) <= self.config.stop_distance - grid.resolution)
        blockers = sight_blockers(floor, node)
        geodesic = np.where(near, distance[r0:r1, c0:c1], np.inf)
        for index in np.argsort(geodesic, axis=None)[: int(near.sum())]:
            cell = (int(rows.flat[index]), int(cols.flat[index]))
            if self.sees(floor, node, cell, blockers):
                return cell
        return self.reachable_cell_nearest_to(node, floor, distance)

    def reachable_cell_nearest_to(self, node: ObjectNode, floor: FloorMap, distance: np.ndarray):
        """The reachable cell with the smallest top-down distance to the node's box, or None."""
        window = bounding_window(np.isfinite(distance), 0)
        rows, cols = np.nonzero(np.isfinite(distance[window]))
        if rows.size == 0:
            return None
        rows, cols = rows + window[0].start, cols + window[1].start
        x, z = floor.grid.cell_to_world(rows, cols)
        best = int(np.argmin(distance_to_box(x, z, node)))
        return int(rows[best]), int(cols[best])

    def face_target(self, obs: Observation, node: ObjectNode) -> Action:
        """At a view point: turn until the object's centre is within half a turn of the heading, then STOP."""
        dx, dz = node.center[0] - obs.pose.position[0], node.center[2] - obs.pose.position[2]
        error = (np.arctan2(-dx, -dz) - obs.pose.yaw + np.pi) % (2 * np.pi) - np.pi
        half_turn = np.deg2rad(self.config.turn_angle) / 2.0
        if error > half_turn:
            return Action.TURN_LEFT
        if error < -half_turn:
            return Action.TURN_RIGHT
        return Action.STOP

    # -- frontiers -------------------------------------------------------------------------------------

    def frontiers(self, obs: Observation) -> list[Frontier]:
        """Reachable frontiers of the current floor, except those near given-up waypoints."""
        floor = self.floors.active
        traversable = self.navigable_map(obs.pose)
        distance = self.distance_from_agent(traversable, obs.pose)
        found = detect_frontiers(
            traversable,
            floor.explored,
            distance,
            floor.grid,
            floor.base_height,
            self.config.frontier_min_size,
            floor.index,
        )
        found = [f for f in found if not self.blacklisted(f.cell)]
        if not found and self.field_epoch_step != self.steps:
            self.new_field_epoch()
            return self.frontiers(obs)
        return found

    def blacklisted(self, cell: tuple[int, int]) -> bool:
        radius_cells = self.config.blacklist_radius / self.floors.grid.resolution
        return any(
            f == self.floors.current and (r - cell[0]) ** 2 + (c - cell[1]) ** 2 <= radius_cells**2
            for f, r, c in self.blacklist
        )

    def frontier_goal_step(self, obs: Observation) -> NavGoal | None:
        traversable = self.navigable_map(obs.pose)
        reached_cells = self.config.frontier_reached / self.floors.grid.resolution
        agent = np.array(self.agent_cell(obs.pose))
        while True:
            frontier = self.fusion.choose(self.frontiers(obs))
            if frontier is None:
                return None
            if np.hypot(*(np.array(frontier.cell) - agent)) > reached_cells:
                return NavGoal("frontier", cell=frontier.cell, traversable=traversable, frontier=frontier)
            self.give_up_cell(frontier.cell)

    def give_up_cell(self, cell: tuple[int, int]) -> None:
        self.blacklist.append((self.floors.current, cell[0], cell[1]))
        self.counters["frontiers_given_up"] += 1
        self.frontier_goal = None

    def watch_progress(self, goal: NavGoal) -> None:
        """Give up a frontier pursued too long, and count stuck spells (little displacement in a window)."""
        if goal.kind == "frontier":
            floor, (row, col) = self.floors.current, goal.cell
            same = self.frontier_goal is not None and self.frontier_goal[0] == floor and (
                (self.frontier_goal[1] - row) ** 2 + (self.frontier_goal[2] - col) ** 2
                <= (self.config.blacklist_radius / self.floors.grid.resolution) ** 2
            )
            if not same:
                self.frontier_goal = (floor, row, col, self.steps)
            elif self.steps - self.frontier_goal[3] > self.config.frontier_patience:
                self.give_up_cell(goal.cell)
        if self.is_stuck():
            self.counters["stuck_events"] += 1
            self.positions.clear()
            if goal.kind == "frontier":
                self.give_up_cell(goal.cell)
            elif goal.kind == "target":
                self.reject(goal.node_id)

    def is_stuck(self) -> bool:
        if len(self.positions) < self.config.stuck_window:
            return False
        first, last = np.array(self.positions[0]), np.array(self.positions[-1])
        return float(np.linalg.norm(last - first)) < self.config.stuck_distance

    def give_up(self, obs: Observation, goal: NavGoal) -> Action:
        """The planner cannot reach the goal: drop it and turn, the next step chooses again."""
        if goal.kind == "frontier":
            self.give_up_cell(goal.cell)
        elif goal.kind == "target":
            self.reject(goal.node_id)
        elif goal.kind == "stair":
            self.climber.fail()
        return Action.TURN_LEFT

    # -- stairs ----------------------------------------------------------------------------------------

    def allowed_stair_directions(self) -> set[str]:
        """Directions that may lead to a floor not yet visited."""
        base = self.floors.active.base_height
        separation = self.config.stairs.min_floor_separation
        allowed = set()
        if not any(f.base_height > base + separation / 2 for f in self.floors.floors.values()):
            allowed.add("up")
        if not any(f.base_height < base - separation / 2 for f in self.floors.floors.values()):
            allowed.add("down")
        return allowed

    def start_stair_attempt(self, obs: Observation) -> NavGoal | None:
        floor = self.floors.active
        attempt = self.climber.choose_stair(
            self.objects, floor.index, floor.base_height, self.allowed_stair_directions()
        )
        if attempt is None:
            return None
        self.counters["stair_attempts"] += 1
        return self.stair_goal(obs)

    def stair_goal(self, obs: Observation) -> NavGoal | None:
        """Stages 1 and 2 of the stair procedure; None (attempt failed) when the stair cannot be used."""
        attempt = self.climber.attempt
        attempt.steps += 1
        if attempt.steps > self.config.stairs.max_climb_steps:
            self.climber.fail()
            return None
        floor = self.floors.active
        grid = floor.grid
        if attempt.phase == "approach":
            traversable = self.navigable_map(obs.pose)
            distance = self.distance_from_agent(traversable, obs.pose)
            entrance = grid.world_to_cell(attempt.entrance[0], attempt.entrance[2])
            cell = self.nearest_reachable(distance, (int(entrance[0]), int(entrance[1])))
            agent = self.agent_cell(obs.pose)
            if cell is not None and np.hypot(cell[0] - agent[0], cell[1] - agent[1]) * grid.resolution > 0.3:
                return NavGoal("stair", cell=cell, traversable=traversable, node_id=attempt.node_id)
            attempt.phase = "climb"
        traversable = self.climbing_map(obs.pose)
        distance = self.distance_from_agent(traversable, obs.pose, "2.5d")
        window_cells = int(round(self.config.stairs.window / grid.resolution))
        cell = climbing_goal(floor.height, distance, self.agent_cell(obs.pose), window_cells, attempt.direction)
        if self.arrived(obs, cell):
            return NavGoal("spin")
        if cell is None or cell == self.agent_cell(obs.pose):
            cell = self.stair_far_end(attempt, distance)
        if cell is None:
            self.climber.fail()
            return None
        return NavGoal("stair", cell=cell, traversable=traversable, layers="2.5d", node_id=attempt.node_id)

    def arrived(self, obs: Observation, climbing_cell: tuple[int, int] | None) -> bool:
        """Stage 3: enough floor points at the feet, far from the old floor, and nothing higher (lower, when
        descending) left to climb in the window, since the camera looks down at the treads while climbing
        and sees many points at the feet height on every tread. On arrival the new floor's maps start."""
        attempt = self.climber.attempt
        floor = self.floors.active
        feet = obs.pose.position[1]
        if not arrived_on_new_floor(self.last_mapping.floor_points, feet, attempt.start_base, self.config.stairs):
            return False
        if climbing_cell is not None:
            ahead = (floor.height[climbing_cell] + floor.base_height - feet) * (1 if attempt.direction == "up" else -1)
            if ahead > self.config.mapping.floor_band:
                return False
        self.floors.enter_floor(feet)
        self.climber.finish()
        self.spin_left = self.spin_steps()
        self.last_mapping = self.floors.update(obs)
        return True

    def stair_far_end(self, attempt, distance: np.ndarray) -> tuple[int, int] | None:
        """The reachable cell nearest to the stair's other end (highest point going up, lowest going down)."""
        points = self.objects.points[attempt.node_id]
        end = points[np.argmax(points[:, 1])] if attempt.direction == "up" else points[np.argmin(points[:, 1])]
        row, col = self.floors.grid.world_to_cell(end[0], end[2])
        return self.nearest_reachable(distance, (int(row), int(col)))

    def nearest_reachable(self, distance: np.ndarray, cell: tuple[int, int], radius: float = 1.5):
        """The reachable cell nearest (straight line) to ``cell`` within ``radius`` [m], or None."""
        return nearest_cell(np.isfinite(distance), cell, int(np.ceil(radius / self.floors.grid.resolution)))

    # -- summary ---------------------------------------------------------------------------------------

    def failure_reason(self) -> str:
        """The agent's best guess of why the episode fails, should the env judge it a failure."""
        if self.stop_reason == "target":
            return "false_positive_stop"
        if self.stop_reason == "explored_all":
            if not self.target_seen:
                return "stair_failure" if self.climber.failures else "target_never_seen"
            return "explored_all"
        if self.climber.failures or (self.climber.attempt is not None and self.climber.attempt.phase == "climb"):
            return "stair_failure"
        if self.is_stuck() or self.counters["stuck_events"] > 3:
            return "stuck"
        return "step_budget" if self.target_seen else "target_never_seen"

    def save_episode_artifacts(self, directory: Path) -> None:
        """The runner calls this for a job's first episodes: the scene graph in the paper's JSON form and the
        BEV image of each floor it covers (the image the VLM predictor receives), under ``directory``."""
        if self.scene_graph is None:
            return
        from sgnav.scene_graph.bev import explored_window, save_bev
        from sgnav.scene_graph.serialize import graph_to_json

        directory.mkdir(parents=True, exist_ok=True)
        (directory / "scene_graph.json").write_text(graph_to_json(self.scene_graph))
        for index in sorted(self.scene_graph.grids):
            floor = self.floors.floors[index]
            window = explored_window(floor.explored)
            save_bev(directory / f"bev_floor{index}.png", self.scene_graph, index, floor.explored, floor.occupancy,
                     window=window)

    def episode_summary(self) -> dict[str, Any]:
        return {
            "failure_reason": self.failure_reason(),
            "stop_reason": self.stop_reason or "step_budget",
            "target_seen": self.target_seen,
            "floors_visited": len(self.floors.floors),
            "object_nodes": len(self.objects.nodes),
            "stair_failures": self.climber.failures,
            **self.counters,
        }
