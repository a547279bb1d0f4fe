"""The target policy: a goal-category object node, verified, approached to a view point, faced, then STOP.

Steps of :meth:`TargetPolicy.propose`:

1. ``candidates``: goal-category nodes on this floor, confident enough, not rejected (a node found unreachable
   or stuck at is left alone for ``retry_steps``; one the verifier rejected, until it is detected again);
2. ``accepted_target``: the one pursued last step while it qualifies (switching between two near objects on
   the way wastes steps), else the nearest, that the verifier accepts (one verdict per node and evidence);
3. ``approach``: within ``stop_distance`` of the object's box and seeing it (or within ``max_stop_distance``
   when the approach has stalled), face it and STOP; else walk to the nearest reachable view cell;
4. ``inspect``: with no accepted candidate, walk toward the nearest one the verifier left undecided (too
   little evidence yet: seen once, from one place) to see it again from nearby, without stopping there;
   reaching its view cell without a verdict lets it wait ``retry_steps``.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from sgnav import portable
from sgnav.decision.situation import NavGoal, Situation
from sgnav.interfaces import NodeView, Verdict, VerificationRequest
from sgnav.scene_graph.graph import mean_confidence
from sgnav.telemetry import Telemetry
from sgnav.types import Action, EpisodeInfo, ObjectNode, Observation, Pose
from sgnav.visibility import distance_to_box, sees, view_cell

NEARBY_RADIUS = 3.0
"""[m] objects this close count as the candidate's neighbours for the verifier when it is in no region."""

ARRIVED_CELLS = 2
"""[cells] a view cell this close to the agent counts as reached."""


@dataclass
class TargetConfig:
    """``agent.target``: accepting and approaching a goal object.

    Attributes:
        min_confidence: accumulated detection confidence a goal-category node needs to be a candidate.
        stop_distance: STOP when this close to the object's box, seeing it and facing it [m].
        max_stop_distance: STOP this far from the box too when the approach has stalled (tight rooms) [m].
        approach_patience: steps without getting closer to the target that count as a stalled approach.
        retry_steps: a goal object found unreachable is pursued again after this many steps [steps].
        inspect_undecided: walk toward candidates the verifier left undecided, to gather evidence.
    """

    min_confidence: float = 0.0
    stop_distance: float = 0.6
    max_stop_distance: float = 0.9
    approach_patience: int = 10
    retry_steps: int = 40
    inspect_undecided: bool = True

    def __post_init__(self) -> None:
        if not 0 < self.stop_distance <= self.max_stop_distance <= 1.0:
            raise ValueError(
                f"target.stop_distance={self.stop_distance} and max_stop_distance={self.max_stop_distance} must "
                "satisfy 0 < stop_distance <= max_stop_distance <= 1.0 [m] (view points lie within 1 m)"
            )
        for name in ("approach_patience", "retry_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"target.{name}={getattr(self, name)} must be >= 1 [steps]")


def object_view(node: ObjectNode) -> NodeView:
    """An object node as a score or verifier sees it."""
    return NodeView(
        kind="object",
        node_id=node.node_id,
        labels={node.category: 1.0},
        position=node.center,
        confidence=mean_confidence(node),
        floor=node.floor,
    )


def turn_toward(pose: Pose, x: float, z: float, turn_angle: float) -> Action | None:
    """The turn that brings the world point (x, z) [m] within half a turn of the heading, None when it is there
    (``turn_angle`` [deg])."""
    dx, dz = x - pose.position[0], z - pose.position[2]
    error = (portable.arctan2(-dx, -dz) - pose.yaw + np.pi) % (2 * np.pi) - np.pi
    half_turn = np.deg2rad(turn_angle) / 2.0
    if error > half_turn:
        return Action.TURN_LEFT
    if error < -half_turn:
        return Action.TURN_RIGHT
    return None


def face_target(observation: Observation, node: ObjectNode, turn_angle: float) -> Action:
    """Turn until the object's centre is within half a turn of the heading, then STOP (``turn_angle`` [deg])."""
    turn = turn_toward(observation.pose, float(node.center[0]), float(node.center[2]), turn_angle)
    return Action.STOP if turn is None else turn


class TargetPolicy:
    """Goal objects: verify, approach, STOP (see the module docstring).

    Args:
        config: its parameters.
        verifier: the ``verifier`` component.
        telemetry: verifier calls are timed under ``verifier``.
    """

    name: str = "target"
    timing_module: str | None = "planning"

    def __init__(self, config: TargetConfig, verifier: Any, telemetry: Telemetry) -> None:
        self.config = config
        self.verifier = verifier
        self.telemetry = telemetry

    def reset(self, episode: EpisodeInfo) -> None:
        self.retry_at: dict[int, int] = {}  # node id -> step from which it may be pursued again
        self.verdicts: dict[tuple[int, int], Verdict] = {}  # (node id, detections) -> the verifier's answer
        self.approach: tuple[int, float, int] | None = None  # (node, best gap [m], step it was reached)
        self.target_seen = False
        self.verdict_counts: Counter[str] = Counter()
        self.verdict_log: list[dict[str, Any]] = []
        self.undecided: list[ObjectNode] = []  # this step's candidates the verifier left undecided, nearest first
        self.inspections = 0

    # -- steps --------------------------------------------------------------------------------------------

    def candidates(self, situation: Situation) -> list[ObjectNode]:
        """Goal-category nodes of this floor that may be pursued now."""
        floor = situation.world.floors.current
        return [
            node
            for node in situation.world.nodes_of(situation.target, floor)
            if self.retry_at.get(node.node_id, -1) < situation.step and node.confidence >= self.config.min_confidence
        ]

    def accepted_target(self, situation: Situation) -> ObjectNode | None:
        """The candidate to go to: the one pursued last step while it qualifies, else the nearest, that the
        verifier accepts."""
        candidates = self.candidates(situation)
        self.target_seen = self.target_seen or bool(candidates)
        previous = situation.previous_goal
        pursued = previous.node_id if previous is not None and previous.policy == self.name else None
        x, _, z = situation.observation.pose.position
        ranked = sorted(
            candidates, key=lambda n: (n.node_id != pursued, float(portable.hypot(n.center[0] - x, n.center[2] - z)))
        )
        self.undecided = []
        for node in ranked:
            verdict = self.verdict(node, situation)
            if verdict.accepted:
                return node
            if verdict.decision == "undecided":
                self.undecided.append(node)
        return None

    def verdict(self, node: ObjectNode, situation: Situation) -> Verdict:
        """The verifier's answer for this node and its evidence so far (asked once per new detection)."""
        key = (node.node_id, node.num_detections)
        if key not in self.verdicts:
            with self.telemetry.time("verifier"):
                verdict = self.verifier.verify(self.request(node, situation))
            self.verdicts[key] = verdict
            self.verdict_counts[verdict.decision] += 1
            self.verdict_log.append({
                "step": situation.step, "node_id": node.node_id, "category": node.category,
                "position": [float(v) for v in node.center], "decision": verdict.decision, "reason": verdict.reason,
            })
        return self.verdicts[key]

    def request(self, node: ObjectNode, situation: Situation) -> VerificationRequest:
        """What the verifier is asked about ``node``: its evidence, its region's caption, its neighbours."""
        world = situation.world
        graph = world.scene_graph
        region = graph.region_of(node.node_id) if graph is not None else None
        if region is not None:
            neighbours = [world.objects.nodes[i] for i in region.object_ids if i != node.node_id]
        else:
            neighbours = [
                other for other in world.objects.nodes.values()
                if other.node_id != node.node_id and other.floor == node.floor
                and float(portable.norm(other.center - node.center)) <= NEARBY_RADIUS
            ]
        neighbours.sort(key=lambda other: float(portable.norm(other.center - node.center)))
        return VerificationRequest(
            node=object_view(node),
            target=situation.target,
            num_detections=node.num_detections,
            mean_confidence=mean_confidence(node),
            views=len(node.viewpoints),
            frames=world.objects.evidence_of(node.node_id),
            region_caption=dict(region.caption) if region is not None else {},
            nearby_objects=tuple(other.category for other in neighbours),
            step=situation.step,
        )

    def propose(self, situation: Situation) -> NavGoal | None:
        node = self.accepted_target(situation)
        if node is None:
            return self.inspect(situation) if self.config.inspect_undecided else None
        world, nav = situation.world, situation.nav
        floor = world.active_floor
        x, _, z = situation.observation.pose.position
        gap = float(distance_to_box(np.array(x), np.array(z), node))
        stalled = self.approach_stalled(node.node_id, gap, situation.step)
        if gap <= self.config.max_stop_distance and sees(floor, node, nav.agent_cell()):
            if gap <= self.config.stop_distance or stalled:
                action = face_target(situation.observation, node, situation.task.turn_angle)
                return NavGoal(self.name, action=action, node_id=node.node_id, reason="target")
        cell = view_cell(node, floor, nav.distance("2d"), self.config.stop_distance)
        agent = nav.agent_cell()
        arrived = cell is not None and portable.hypot(cell[0] - agent[0], cell[1] - agent[1]) <= ARRIVED_CELLS
        if cell is None or arrived:
            self.retry_later(node.node_id, situation.step)
            return None
        return NavGoal(self.name, cell=cell, node_id=node.node_id)

    def inspect(self, situation: Situation) -> NavGoal | None:
        """Step 4: toward the nearest undecided candidate's view cell, to see it again from nearby."""
        if not self.undecided:
            return None
        node = self.undecided[0]
        nav = situation.nav
        cell = view_cell(node, situation.world.active_floor, nav.distance("2d"), self.config.stop_distance)
        agent = nav.agent_cell()
        if cell is None or portable.hypot(cell[0] - agent[0], cell[1] - agent[1]) <= ARRIVED_CELLS:
            self.retry_later(node.node_id, situation.step)
            return None
        self.inspections += 1
        return NavGoal(self.name, cell=cell, node_id=node.node_id, reason="inspect")

    def approach_stalled(self, node_id: int, gap: float, step: int) -> bool:
        """The distance to the target's box [m] has not shrunk for ``approach_patience`` steps."""
        if self.approach is None or self.approach[0] != node_id or gap < self.approach[1] - 0.05:
            self.approach = (node_id, gap, step)
        return step - self.approach[2] >= self.config.approach_patience

    def retry_later(self, node_id: int, step: int) -> None:
        """Stop pursuing a goal node for ``retry_steps``: exploring meanwhile may open a way to it."""
        self.retry_at[node_id] = step + self.config.retry_steps

    # -- feedback -----------------------------------------------------------------------------------------

    def on_unreachable(self, goal: NavGoal, situation: Situation) -> None:
        assert goal.node_id is not None
        self.retry_later(goal.node_id, situation.step)

    def on_progress(self, goal: NavGoal, situation: Situation) -> None:
        if situation.stuck and goal.node_id is not None:
            self.retry_later(goal.node_id, situation.step)

    def columns(self) -> dict[str, Any]:
        return {
            "target_seen": self.target_seen,
            "inspection_steps": self.inspections,
            **{f"verifier_{d}": self.verdict_counts[d] for d in ("accepted", "rejected", "undecided")},
        }
