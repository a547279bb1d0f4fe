"""Small hand-made worlds and fakes for testing components without the simulator (sgnav's own tests use them).

- :class:`BoxWorld` / :class:`BoxWorldEnv`: a floor and axis-aligned boxes ray-cast to depth and instance
  images with habitat's camera conventions, and a kinematic agent (0.25 m moves, 30 degree turns) blocked by
  the boxes: enough for an agent to map, detect and walk.
- :class:`PictureWorld`: a world model whose current floor is drawn as text (one character per block of
  ``block`` metres): ``#`` wall, ``.`` free, a space unknown, ``A`` the agent, letters the objects named in
  ``objects``. Its :meth:`PictureWorld.situation` is what goal policies receive, so a policy is tested on a
  map you can read in the test.
- Fakes: :class:`ScriptedVerifier` (verdicts by node id or category), :class:`TableScore` (scores from a
  label table), and :func:`assert_conforms` (the conformance check building runs, for a hand-built object).
- :data:`HABITAT_OBJECTNAV`: habitat's ObjectNav HM3D task settings, for worlds that are not an env.

A third-party component is tested the same way::

    from sgnav.testing import PictureWorld, assert_conforms
    assert_conforms("fusion", MyFusion())
    world = PictureWorld(\"\"\"
        ##########
        #A.......#
        #.........
        ##########\"\"\")
    situation = world.situation()
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sgnav.association import AssociationConfig
from sgnav.conformance import check_conformance
from sgnav.decision.situation import NavGoal, Situation
from sgnav.interfaces import NodeView, Verdict, VerdictDecision, VerificationRequest
from sgnav.mapping import MappingConfig, camera_rotation
from sgnav.nav_maps import NavMaps, NavMapsConfig
from sgnav.scene_graph.graph import HierarchicalSceneGraph
from sgnav.scoring import score_nodes
from sgnav.stair_discovery import StairDiscoveryConfig
from sgnav.stairs import StairConfig
from sgnav.telemetry import Telemetry
from sgnav.types import Action, CameraIntrinsics, EpisodeInfo, Observation, Pose, TaskSpec
from sgnav.world_model import WorldModel

HABITAT_OBJECTNAV = TaskSpec(
    forward_step=0.25,
    turn_angle=30.0,
    tilt_angle=30.0,
    agent_radius=0.18,
    camera_height=0.88,
    hfov=79.0,
    min_depth=0.5,
    max_depth=5.0,
    success_distance=0.1,
    max_steps=500,
)
"""Habitat's ObjectNav task on HM3D: 0.25 m moves, 30 degree turns and tilts, 0.18 m radius, 500 steps."""


# -- box worlds ---------------------------------------------------------------------------------------------


@dataclass
class Box:
    """An axis-aligned box from ``low`` to ``high`` (x, y, z) [m]; ``instance`` 0 is structure (walls)."""

    low: tuple[float, float, float]
    high: tuple[float, float, float]
    category: str = "wall"
    instance: int = 0


@dataclass
class BoxWorld:
    """Boxes on a floor plane at ``floor_height`` [m]."""

    boxes: list[Box]
    floor_height: float = 0.0

    def render(
        self, pose: Pose, intrinsics: CameraIntrinsics, max_depth: float = 5.0, min_depth: float = 0.5
    ) -> tuple[np.ndarray, np.ndarray]:
        """Depth [m] (0 out of range) and instance ids of the view from ``pose``."""
        v, u = np.mgrid[0 : intrinsics.height, 0 : intrinsics.width]
        rays_cam = np.stack(
            [(u - intrinsics.cx) / intrinsics.fx, -(v - intrinsics.cy) / intrinsics.fy, -np.ones_like(u, float)], -1
        ).reshape(-1, 3)
        rays = rays_cam @ camera_rotation(pose).T
        origin = pose.camera_position
        t_best = np.full(len(rays), np.inf)
        ids = np.zeros(len(rays), np.int32)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = (self.floor_height - origin[1]) / rays[:, 1]
        t_floor[(t_floor <= 0) | ~np.isfinite(t_floor)] = np.inf
        t_best = np.minimum(t_best, t_floor)
        for box in self.boxes:
            low, high = np.array(box.low), np.array(box.high)
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = (low - origin) / rays
                t2 = (high - origin) / rays
            t_near = np.nanmax(np.minimum(t1, t2), axis=1)
            t_far = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (t_near <= t_far) & (t_far > 0) & (t_near > 0)
            closer = hit & (t_near < t_best)
            t_best[closer] = t_near[closer]
            ids[closer] = box.instance
        depth = t_best  # rays have unit z in the camera frame, so t is the z-depth
        depth[(depth > max_depth) | (depth < min_depth) | ~np.isfinite(depth)] = 0.0
        ids[depth == 0] = 0
        shape = (intrinsics.height, intrinsics.width)
        return depth.reshape(shape).astype(np.float32), ids.reshape(shape)

    def blocked(self, x: float, z: float, feet: float, radius: float, climb: float = 0.2) -> bool:
        """A disc of ``radius`` [m] at (x, z) overlaps a box the agent cannot step over."""
        for box in self.boxes:
            near_x = box.low[0] - radius < x < box.high[0] + radius
            near_z = box.low[2] - radius < z < box.high[2] + radius
            if near_x and near_z and box.high[1] > feet + climb and box.low[1] < feet + 1.5:
                return True
        return False


def room(width: float, depth: float, height: float = 2.5, thickness: float = 0.1) -> list[Box]:
    """Four walls around [0, width] x [0, depth] (x, z) [m]."""
    w, d, t = width, depth, thickness
    return [
        Box((-t, 0, -t), (w + t, height, 0)),
        Box((-t, 0, d), (w + t, height, d + t)),
        Box((-t, 0, 0), (0, height, d)),
        Box((w, 0, 0), (w + t, height, d)),
    ]


def apply_action(
    pose: Pose, action: Action, blocked: Callable[[float, float], bool], task: TaskSpec = HABITAT_OBJECTNAV
) -> tuple[Pose, bool]:
    """Habitat kinematics: a forward move unless ``blocked(x, z)`` at the new position, turns of the task's angle."""
    x, y, z = pose.position
    yaw, collided = pose.yaw, False
    turn = np.deg2rad(task.turn_angle)
    if action == Action.TURN_LEFT:
        yaw += turn
    elif action == Action.TURN_RIGHT:
        yaw -= turn
    elif action == Action.MOVE_FORWARD:
        nx, nz = x - task.forward_step * np.sin(yaw), z - task.forward_step * np.cos(yaw)
        collided = bool(blocked(nx, nz))
        if not collided:
            x, z = nx, nz
    return Pose((float(x), float(y), float(z)), float(yaw), pose.pitch, pose.camera_height), collided


@dataclass
class BoxWorldEnv:
    """A minimal env over a :class:`BoxWorld` (one episode): habitat actions, a goal category, collisions."""

    world: BoxWorld
    start: Pose
    goal_category: str = "chair"
    intrinsics: CameraIntrinsics = field(default_factory=lambda: CameraIntrinsics.from_hfov(96, 72, 79.0))
    max_steps: int = 300
    task: TaskSpec = HABITAT_OBJECTNAV

    def __post_init__(self) -> None:
        self.categories = {b.instance: b.category for b in self.world.boxes if b.instance}
        self.episode = EpisodeInfo("ep0", "boxworld", self.goal_category, self.max_steps)

    def task_spec(self) -> TaskSpec:
        return self.task

    def reset(self) -> Observation:
        self.pose, self.step_count, self.stopped = self.start, 0, False
        self.path = [np.array(self.start.position)]
        return self.observe(False)

    def observe(self, collided: bool) -> Observation:
        depth, ids = self.world.render(self.pose, self.intrinsics)
        done = self.stopped or self.step_count >= self.max_steps
        return Observation(
            rgb=np.zeros((*depth.shape, 3), np.uint8),
            depth=depth,
            pose=self.pose,
            gps=np.zeros(2, np.float32),
            compass=0.0,
            goal_category=self.goal_category,
            intrinsics=self.intrinsics,
            step=self.step_count,
            semantic=ids,
            semantic_categories=dict(self.categories),
            collided=collided,
            done=done,
        )

    def step(self, action: Action) -> Observation:
        self.step_count += 1
        self.stopped = action == Action.STOP
        radius = self.task.agent_radius
        self.pose, collided = apply_action(
            self.pose, action, lambda x, z: self.world.blocked(x, z, 0.0, radius), self.task
        )
        self.path.append(np.array(self.pose.position))
        return self.observe(collided)


# -- picture worlds -----------------------------------------------------------------------------------------

WALL, FREE, UNKNOWN, AGENT = "#", ".", " ", "A"
WALL_HEIGHT = 2.5  # [m]
OBJECT_HEIGHT = 0.8  # [m]


def blank_observation(pose: Pose, goal_category: str, step: int = 0, collided: bool = False) -> Observation:
    """An observation with nothing in view (empty depth) at ``pose``: what a policy needs besides the maps."""
    shape = (4, 4)
    return Observation(
        rgb=np.zeros((*shape, 3), np.uint8), depth=np.zeros(shape, np.float32), pose=pose,
        gps=np.zeros(2, np.float32), compass=0.0, goal_category=goal_category,
        intrinsics=CameraIntrinsics.from_hfov(shape[1], shape[0], 79.0), step=step, collided=collided,
    )


class PictureWorld:
    """A world model whose floor 0 is drawn as text (see the module docstring).

    Args:
        picture: rows of characters; leading indentation is removed. ``#`` wall, ``.`` free, space unknown,
            ``A`` the agent (on a free block), letters named in ``objects`` an object on a free-looking block.
        objects: character -> object category (``{"c": "chair"}``).
        block: side of one character's block [m].
        planner: the planner component (default: the registered ``fmm`` planner).
        captioner: when given, the world keeps a scene graph captioned by it.
        task: the task settings (agent radius, turn angle, ...).
    """

    def __init__(
        self,
        picture: str,
        objects: dict[str, str] | None = None,
        block: float = 0.25,
        planner: Any = None,
        captioner: Any = None,
        task: TaskSpec = HABITAT_OBJECTNAV,
        telemetry: Telemetry | None = None,
    ) -> None:
        self.rows = [line for line in textwrap.dedent(picture).strip("\n").splitlines()]
        self.objects = objects or {}
        self.block = block
        self.task = task
        self.telemetry = telemetry or Telemetry()
        mapping = MappingConfig(map_size=max(20.0, 2 * block * max(len(self.rows), max(map(len, self.rows)))))
        graph = HierarchicalSceneGraph(captioner) if captioner is not None else None
        stairs = StairConfig(discovery=StairDiscoveryConfig(every=1))  # every situation sees the whole picture
        self.world = WorldModel(mapping, AssociationConfig(), task.agent_radius, graph, self.telemetry, stairs)
        start = self.find(AGENT) or (0.5 * block, 0.5 * block)
        self.start = Pose((start[0], 0.0, start[1]), 0.0, 0.0, task.camera_height)
        self.world.reset(blank_observation(self.start, "chair"))
        self.paint()
        self.planner = planner if planner is not None else registered_planner(task)
        self.nav = NavMaps(self.world, self.planner, NavMapsConfig(), task.agent_radius)
        self.nav.reset()

    def find(self, char: str) -> tuple[float, float] | None:
        """World (x, z) [m] of the centre of the first block drawn with ``char``."""
        for r, line in enumerate(self.rows):
            c = line.find(char)
            if c >= 0:
                return (c + 0.5) * self.block, (r + 0.5) * self.block
        return None

    def blocks(self, char: str) -> list[tuple[float, float]]:
        """World (x, z) [m] of the centres of every block drawn with ``char``."""
        return [((c + 0.5) * self.block, (r + 0.5) * self.block)
                for r, line in enumerate(self.rows) for c, ch in enumerate(line) if ch == char]

    def paint(self) -> None:
        """Draw the picture into floor 0's maps and add one object node per object block."""
        floor = self.world.active_floor
        grid = floor.grid
        rows, cols = np.mgrid[0 : grid.shape[0], 0 : grid.shape[1]]
        x, z = grid.cell_to_world(rows, cols)
        r = np.floor(z / self.block).astype(int)
        c = np.floor(x / self.block).astype(int)
        width = max(map(len, self.rows))
        drawn = np.array([list(line.ljust(width)) for line in self.rows])
        inside = (r >= 0) & (r < drawn.shape[0]) & (c >= 0) & (c < width)
        chars = np.full(grid.shape, UNKNOWN)
        chars[inside] = drawn[r[inside], c[inside]]
        wall = chars == WALL
        thing = np.isin(chars, list(self.objects))
        known = chars != UNKNOWN
        height = np.where(wall, WALL_HEIGHT, np.where(thing, OBJECT_HEIGHT, 0.0)).astype(np.float32)
        floor.record_cells(known, height, wall | thing)
        for char, category in self.objects.items():
            for bx, bz in self.blocks(char):
                self.add_object(category, (bx, bz))

    def add_object(self, category: str, position: tuple[float, float], confidence: float = 1.0,
                   height: float = OBJECT_HEIGHT, detections: int = 1) -> int:
        """An object node filling the block at world (x, z) [m] up to ``height`` [m]; returns its id."""
        half = self.block / 2.0 - 0.01
        xs, ys, zs = np.meshgrid(
            np.linspace(position[0] - half, position[0] + half, 5), np.linspace(0.0, height, 5),
            np.linspace(position[1] - half, position[1] + half, 5),
        )
        points = np.stack([xs.ravel(), ys.ravel(), zs.ravel()], axis=1)
        objects = self.world.objects
        node = objects.add_node(category, points, confidence, step=0, floor=0)
        objects.version += 1
        node.num_detections = detections
        node.confidence = confidence * detections
        return node.node_id

    def situation(
        self,
        position: tuple[float, float] | None = None,
        yaw: float = 0.0,
        step: int = 1,
        target: str = "chair",
        previous_goal: NavGoal | None = None,
        pitch: float = 0.0,
        collided: bool = False,
    ) -> Situation:
        """The situation of an agent at world (x, z) ``position`` [m] (default: the ``A`` block); the world
        model's stair memory has seen the stair nodes and the height map, as after a step's update."""
        x, z = position if position is not None else (self.start.position[0], self.start.position[2])
        pose = Pose((x, 0.0, z), yaw, pitch, self.task.camera_height)
        self.nav.begin_step(pose, collided, step)
        observation = blank_observation(pose, target, step, collided)
        self.world.stairs.observe(self.world.floors, self.world.objects, observation)
        episode = EpisodeInfo("picture", "picture", target, self.task.max_steps)
        return Situation(observation, step, episode, self.world, self.nav, self.task, previous_goal)


def registered_planner(task: TaskSpec) -> Any:
    """The registered ``fmm`` planner, built with its default config for ``task``."""
    from sgnav.registry import default_registry
    from sgnav.schema import validate_config

    spec = default_registry().get("planner", "fmm")
    return spec.factory(validate_config(spec.schema, {}, "planner"), _TaskOnly(task))


@dataclass
class _TaskOnly:
    task: TaskSpec

    def task_spec(self) -> TaskSpec:
        return self.task


# -- fakes --------------------------------------------------------------------------------------------------


class ScriptedVerifier:
    """Answers from a script: ``decisions`` maps a node id or a category to a decision, ``default`` otherwise;
    every request is kept in ``requests``."""

    uses_frames = False

    def __init__(self, decisions: dict[int | str, VerdictDecision] | None = None,
                 default: VerdictDecision = "accepted") -> None:
        self.decisions = decisions or {}
        self.default = default
        self.requests: list[VerificationRequest] = []

    def verify(self, request: VerificationRequest) -> Verdict:
        self.requests.append(request)
        node = request.node
        decision = self.decisions.get(node.node_id, self.decisions.get(node.label, self.default))
        return Verdict(decision, "scripted")


class TableScore:
    """Scores labels from a table (``default`` for labels it lacks); nodes by their top-2 labels."""

    uses_crops = False

    def __init__(self, table: dict[str, float], default: float = 0.0) -> None:
        self.table = table
        self.default = default
        self.calls = 0

    def score(self, nodes: Sequence[NodeView], target: str) -> list[float]:
        self.calls += 1
        return score_nodes(nodes, self.table, default=self.default)


def assert_conforms(kind: str, component: Any) -> None:
    """Raise :class:`sgnav.errors.ConfigError` (one line naming the method) unless ``component`` implements
    the contract of ``kind``: the check every build runs."""
    check_conformance(kind, component, f"{kind} {type(component).__name__}")
