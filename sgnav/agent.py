"""The ``sgnav`` agent: a short loop over the world model, the navigation maps and the goal policies.

One :meth:`SgnavAgent.act`:

1. perception: the detector's detections of the frame;
2. the world model's update (mapping, association, scene graph; :mod:`sgnav.world_model`);
3. the navigation maps' step (distance-field epochs; :mod:`sgnav.nav_maps`);
4. the goal policies in priority order (:mod:`sgnav.decision`): spin -> stairs (a climb or a stairwell look
   in progress) -> target (verified goal object, approach, STOP) -> leave floor (when ``agent.stairs.strategy``
   says so) -> frontier (gains, fusion) -> floor change (no frontier left) -> escape (out of an obstacle's
   clearance zone, where every frontier looks unreachable); the first proposal wins, after a camera tilt when
   the goal wants another pitch; nothing proposed: STOP;
5. execution: a direct action as it is, else the planner's next action toward the goal cell; the owning
   policy hears back (``on_unreachable`` / ``on_progress``, with the stuck monitor's verdict).

With ``fusion=nearest``, ``verifier=none`` and ``predictor=none`` this is the paper's vanilla baseline
(ablation row a). :meth:`episode_report` gives the agent's diagnosis of a failure
(:data:`sgnav.decision.progress.FAILURE_REASONS`), its counters and its scene graph, once the episode's prediction
round still in flight, if any, has been called off.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

from sgnav.association import AssociationConfig
from sgnav.commonsense import priors_named
from sgnav.decision.escape import EscapeConfig, EscapePolicy
from sgnav.decision.floors import floor_views
from sgnav.decision.frontier import FrontierConfig, FrontierPolicy
from sgnav.decision.progress import StuckConfig, StuckMonitor, diagnose_failure
from sgnav.decision.situation import GoalPolicy, NavGoal, Situation
from sgnav.decision.spin import SpinConfig, SpinPolicy
from sgnav.decision.stairs import FloorChangePolicy, FloorLog, StairsPolicy
from sgnav.decision.target import TargetConfig, TargetPolicy
from sgnav.errors import ConfigError
from sgnav.imagination.scheduler import PredictionConfig, PredictionScheduler
from sgnav.interfaces import EpisodeReport, MappedFloor
from sgnav.mapping import MappingConfig
from sgnav.nav_maps import NavMaps, NavMapsConfig
from sgnav.scene_graph.graph import HierarchicalSceneGraph, SceneGraphConfig
from sgnav.scene_graph.ground_truth import GroundTruthSceneGraph
from sgnav.stairs import SCORED_STRATEGIES, StairConfig
from sgnav.types import Action, EpisodeInfo, Observation, TaskSpec
from sgnav.world_model import WorldModel

PITCH_TOLERANCE = 1e-3
"""[rad] the camera is at the pitch a goal wants when this close."""


@dataclass
class SgnavAgentConfig:
    """Configuration of the ``sgnav`` agent: one section per part (task settings come from the env).

    Attributes:
        build_scene_graph: keep the hierarchical scene graph (regions captioned by the configured captioner,
            floors) over the object nodes; the geometric baseline does without.
        ground_truth_graph: the scene graph's regions are the true rooms, captioned with their true type (an
            oracle reading the env's ground truth: module ablation row f).
        scene_graph: its parameters (:class:`sgnav.scene_graph.graph.SceneGraphConfig`).
        mapping: map geometry (:class:`sgnav.mapping.MappingConfig`).
        association: object association (:class:`sgnav.association.AssociationConfig`).
        nav: navigation maps (:class:`sgnav.nav_maps.NavMapsConfig`).
        spin: the look-around (:class:`sgnav.decision.spin.SpinConfig`).
        target: goal objects (:class:`sgnav.decision.target.TargetConfig`).
        frontier: exploration (:class:`sgnav.decision.frontier.FrontierConfig`).
        stairs: the stair procedure (:class:`sgnav.stairs.StairConfig`).
        stuck: stuck detection (:class:`sgnav.decision.progress.StuckConfig`).
        escape: out of an obstacle's clearance zone (:class:`sgnav.decision.escape.EscapeConfig`).
        prediction: the imagination schedule (:class:`sgnav.imagination.scheduler.PredictionConfig`).
    """

    build_scene_graph: bool = True
    ground_truth_graph: bool = False
    scene_graph: SceneGraphConfig = field(default_factory=SceneGraphConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    association: AssociationConfig = field(default_factory=AssociationConfig)
    nav: NavMapsConfig = field(default_factory=NavMapsConfig)
    spin: SpinConfig = field(default_factory=SpinConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    frontier: FrontierConfig = field(default_factory=FrontierConfig)
    stairs: StairConfig = field(default_factory=StairConfig)
    stuck: StuckConfig = field(default_factory=StuckConfig)
    escape: EscapeConfig = field(default_factory=EscapeConfig)
    prediction: PredictionConfig = field(default_factory=PredictionConfig)


def check_task_agreement(config: SgnavAgentConfig, task: TaskSpec) -> None:
    """Values that must agree with the env's task, checked before the first episode (one-line errors)."""
    steps = config.stairs.climb_pitch / task.tilt_angle
    if abs(steps - round(steps)) > 1e-6:
        raise ConfigError(
            f"agent.stairs.climb_pitch={config.stairs.climb_pitch} must be a multiple of the env's tilt step "
            f"tilt_angle={task.tilt_angle} [deg] (the camera only tilts in those steps)"
        )


CROPS_FOR_SCORES = 3
"""Crops per object node kept for a score that looks at images (CLIP-V)."""

FRAMES_FOR_VERIFIERS = 2
"""Evidence frames per goal-category node kept for a verifier that looks at them."""


def images_kept(association: AssociationConfig, score: Any, verifier: Any) -> AssociationConfig:
    """The association config with the image crops and evidence frames the score and the verifier need."""
    crops = max(association.crops_per_node, CROPS_FOR_SCORES if getattr(score, "uses_crops", False) else 0)
    frames = max(association.evidence_frames, FRAMES_FOR_VERIFIERS if verifier.uses_frames else 0)
    return replace(association, crops_per_node=crops, evidence_frames=frames)


def scene_graph(config: SgnavAgentConfig, ctx: Any) -> HierarchicalSceneGraph | None:
    """The agent's scene graph: captioned by the configured captioner; the ground truth's (an oracle: module
    ablation row f) with ``ground_truth_graph``; none with ``build_scene_graph: false``."""
    if not config.build_scene_graph:
        return None
    if config.ground_truth_graph:
        if ctx.env is None or not hasattr(ctx.env, "ground_truth"):
            raise ConfigError("agent.ground_truth_graph=true needs an env with ground truth rooms, e.g. env=proc_house")
        return GroundTruthSceneGraph(ctx.env.ground_truth, config.scene_graph)
    return HierarchicalSceneGraph(ctx.build("captioner"), config.scene_graph)


class SgnavAgent:
    """The ``sgnav`` agent (see the module docstring). Components come from ``ctx.build(kind)``."""

    def __init__(self, config: SgnavAgentConfig, ctx: Any):
        self.config = config
        self.task: TaskSpec = ctx.task_spec()
        check_task_agreement(config, self.task)
        self.telemetry = ctx.telemetry
        self.detector = ctx.build("detector")
        self.predictor = ctx.build("predictor")
        fusion, verifier = ctx.build("fusion"), ctx.build("verifier")
        scores_floors = config.stairs.strategy in SCORED_STRATEGIES
        # the baseline scores nothing, unless its floors are weighed
        score = ctx.build("score") if "exploitation" in fusion.uses_gains or scores_floors else None
        graph = scene_graph(config, ctx)
        association = images_kept(config.association, score, verifier)
        self.world = WorldModel(config.mapping, association, self.task.agent_radius, graph, self.telemetry,
                                config.stairs)
        self.prediction = PredictionScheduler(config.prediction, self.predictor, self.world, self.telemetry)
        self.nav = NavMaps(self.world, ctx.build("planner"), config.nav, self.task.agent_radius)
        self.spin = SpinPolicy(config.spin, self.task.turns_per_circle)
        self.stairs = StairsPolicy(config.stairs, self.world, self.spin, config.mapping.floor_band,
                                   config.stuck.window)
        self.target = TargetPolicy(config.target, verifier, self.telemetry)
        levels = config.frontier.exploitation.levels
        try:
            floor_priors = priors_named(config.stairs.floor_priors)
        except ConfigError as error:
            raise ConfigError(f"agent.stairs.floor_priors: {error}") from None
        floor_level = (partial(floor_views, separation=config.stairs.min_floor_separation, priors=floor_priors)
                       if "floor" in levels else None)
        self.frontier = FrontierPolicy(config.frontier, fusion, config.mapping.resolution, score, self.telemetry,
                                       floor_level)
        floors = FloorLog()
        leave_floor = FloorChangePolicy(self.stairs, "early", floors, self.frontier, score,
                                        config.frontier.exploitation)
        self.policies: list[GoalPolicy] = [
            self.spin, self.stairs, self.target, leave_floor, self.frontier,
            FloorChangePolicy(self.stairs, "explored", floors, score=score), EscapePolicy(config.escape),
        ]
        self.owners = {policy.name: policy for policy in self.policies}
        self.monitor = StuckMonitor(config.stuck)

    def reset(self, episode: EpisodeInfo, observation: Observation) -> None:
        self.episode = episode
        self.world.reset(observation)
        self.nav.reset()
        self.detector.reset(episode)
        self.nav.planner.reset()
        self.predictor.reset(episode)
        self.prediction.reset(episode)
        for policy in self.policies:
            policy.reset(episode)
        self.monitor.reset()
        self.steps = 0
        self.stop_reason = ""
        self.last_goal: NavGoal | None = None

    def act(self, observation: Observation) -> Action:
        self.steps += 1
        self.monitor.record(observation.pose.position)
        with self.telemetry.time("perception"):
            detections = self.detector.detect(observation)
        update = self.world.update(observation, detections)
        self.nav.begin_step(observation.pose, observation.collided, self.steps)
        situation = Situation(observation, self.steps, self.episode, self.world, self.nav, self.task, self.last_goal)
        if self.predictor.imagines:
            self.prediction.tick(situation, update)
        goal = self.choose_goal(situation)
        with self.telemetry.time("planning"):
            action = self.execute(goal, situation)
        self.last_goal = goal
        if action == Action.STOP and not self.stop_reason:
            self.stop_reason = goal.reason or "target"
        return action

    def choose_goal(self, situation: Situation) -> NavGoal:
        """The first policy's proposal (STOP when none proposes), preceded by a camera tilt when the goal
        wants another pitch (looking down while climbing: a level camera does not see the next treads)."""
        goal = None
        for policy in self.policies:
            if policy.timing_module is None:
                goal = policy.propose(situation)
            else:
                with self.telemetry.time(policy.timing_module):
                    goal = policy.propose(situation)
            if goal is not None:
                break
        if goal is None:
            goal = NavGoal("agent", action=Action.STOP, reason="explored_all")
        pitch = situation.observation.pose.pitch
        if abs(pitch - goal.pitch) > PITCH_TOLERANCE:
            return NavGoal("camera", action=Action.LOOK_DOWN if pitch > goal.pitch else Action.LOOK_UP)
        return goal

    def execute(self, goal: NavGoal, situation: Situation) -> Action:
        """The goal's action, or the planner's next move toward its cell; the owning policy hears back."""
        owner = self.owners.get(goal.policy)
        if goal.action is not None:
            if owner is not None:
                owner.on_progress(goal, situation)
            return goal.action
        assert goal.cell is not None and owner is not None
        nav = self.nav
        action = nav.planner.act(
            nav.traversable(goal.layers), self.world.floors.grid, situation.observation.pose, goal.cell,
            situation.observation.collided, map_key=nav.map_key(goal.layers),
        )
        if action is None:  # unreachable: drop it and turn, the next step chooses again
            owner.on_unreachable(goal, situation)
            return Action.TURN_LEFT
        situation.stuck = self.monitor.check()
        owner.on_progress(goal, situation)
        return action

    # -- report ---------------------------------------------------------------------------------------------

    def episode_report(self) -> EpisodeReport:
        """The episode's report; the runner calls it when the episode ends, before it writes the row: a
        prediction round still in flight is called off first, so that its calls and faults are this episode's
        (:mod:`sgnav.imagination.scheduler`)."""
        self.prediction.end_episode()
        failure = diagnose_failure(
            self.stop_reason,
            self.target.target_seen,
            self.stairs.climber.failures,
            self.stairs.climbing,
            self.monitor.is_stuck(),
        )
        columns: dict[str, Any] = {
            "stop_reason": self.stop_reason or "step_budget",
            "floors_visited": len(self.world.floors.floors),
            "object_nodes": len(self.world.objects.nodes),
            "stuck_events": self.monitor.spells,
        }
        for policy in self.policies:
            columns.update(policy.columns())
        if self.predictor.imagines:
            columns.update(self.prediction.columns())
        return EpisodeReport(failure, columns, scene_graph=self.world.scene_graph, decisions=self.frontier.decisions,
                             verdicts=self.target.verdict_log, retired_predictions=self.world.retired_predictions,
                             floors=self.mapped_floors())

    def close(self) -> None:
        """The job ends (the runner calls it): no prediction round outlives it."""
        self.prediction.close()

    def mapped_floors(self) -> list[MappedFloor]:
        steps = self.world.explored_steps()
        return [MappedFloor(floor.index, floor.base_height, floor.grid, floor.explored, floor.occupancy, steps[index])
                for index, floor in sorted(self.world.floors.floors.items())]

    def save_episode_artifacts(self, directory: Path) -> None:
        """The runner calls this for a job's first episodes: the frontier decisions, the scene graph in the
        paper's JSON form and the BEV image of each floor it covers (the image the VLM predictor receives)."""
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "decisions.json").write_text(json.dumps(self.frontier.decisions))
        self.prediction.save_rounds(directory)
        graph = self.world.scene_graph
        if graph is None:
            return
        from sgnav.scene_graph.bev import explored_window, save_bev
        from sgnav.scene_graph.serialize import graph_to_json

        (directory / "scene_graph.json").write_text(graph_to_json(graph))
        for index in sorted(graph.grids):
            floor = self.world.floors.floors[index]
            save_bev(directory / f"bev_floor{index}.png", graph, index, floor.explored, floor.occupancy,
                     window=explored_window(floor.explored))
