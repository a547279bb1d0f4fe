"""habitat-lab's observations and settings in sgnav's terms, for ``env=habitat`` and ``SgnavHabitatAgent`` alike
(see :mod:`sgnav_plugins.habitat.env` for what each field becomes)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sgnav.errors import ConfigError
from sgnav.types import Action, CameraIntrinsics, Observation, Pose, TaskSpec

MAX_PITCH = math.pi / 2
YAW_AGREEMENT = 1e-6  # [rad] the agent state's heading within this of the counted one is the counted one
ACTION_NAMES = {a: a.name.lower() for a in Action}


def wrap_angle(angle: float) -> float:
    """Wrap to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def rotation_yaw(rotation: Any) -> float:
    """Heading [rad] of a rotation about +y: a ``quaternion.quaternion`` or [x, y, z, w] coefficients."""
    if hasattr(rotation, "w"):
        return wrap_angle(2.0 * math.atan2(float(rotation.y), float(rotation.w)))
    return wrap_angle(2.0 * math.atan2(float(rotation[1]), float(rotation[3])))


def agent_config(simulator: Any) -> Any:
    """The habitat config of the simulator's (single) agent."""
    agents = simulator.agents
    name = simulator.agents_order[simulator.default_agent_id] if simulator.agents_order else next(iter(agents))
    return agents[name]


def find_sensor(sensors: Any, kind: str) -> tuple[str, Any] | None:
    """(uuid, config) of the first ``sim_sensors`` entry of a type naming ``kind`` (``RGB``, ``Depth``, ``Semantic``)."""
    defaults = {"RGB": "rgb", "Depth": "depth", "Semantic": "semantic"}
    for sensor in sensors.values():
        if kind in str(sensor.type):
            return str(sensor.get("uuid") or defaults[kind]), sensor
    return None


@dataclass(frozen=True)
class SensorLayout:
    """Where the agent's images are in habitat-lab's observations, and how depth is encoded."""

    rgb: str
    depth: str
    semantic: str | None
    normalize_depth: bool
    intrinsics: CameraIntrinsics


def sensor_layout(habitat_config: Any) -> SensorLayout:
    """The layout of a habitat config's sensors.

    Raises:
        ConfigError: the config lacks an RGB or a depth sensor (the sgnav agent maps from depth).
    """
    sensors = agent_config(habitat_config.habitat.simulator).sim_sensors
    rgb, depth, semantic = find_sensor(sensors, "RGB"), find_sensor(sensors, "Depth"), find_sensor(sensors, "Semantic")
    if rgb is None or depth is None:
        raise ConfigError("env=habitat: the habitat config needs an RGB and a depth sensor for the sgnav agent")
    d = depth[1]
    return SensorLayout(rgb[0], depth[0], semantic[0] if semantic else None, bool(d.normalize_depth),
                        CameraIntrinsics.from_hfov(int(d.width), int(d.height), float(d.hfov)))


def task_spec_of(habitat_config: Any) -> TaskSpec:
    """sgnav's task settings from a habitat config: forward step and turn angle (simulator), tilt angle (the look
    actions), hfov, camera height and depth range (the depth sensor), agent radius, success distance (the
    success measure), step limit (``environment.max_episode_steps``)."""
    hc = habitat_config.habitat
    agent = agent_config(hc.simulator)
    depth = find_sensor(agent.sim_sensors, "Depth")
    if depth is None:
        raise ConfigError("env=habitat: the habitat config has no depth sensor; the sgnav agent maps from depth")
    d = depth[1]
    actions = hc.task.actions
    tilt = next((float(actions[n].tilt_angle) for n in ("look_up", "look_down") if n in actions), 30.0)
    success = hc.task.measurements.get("success")
    return TaskSpec(
        forward_step=float(hc.simulator.forward_step_size),
        turn_angle=float(hc.simulator.turn_angle),
        tilt_angle=tilt,
        agent_radius=float(agent.radius),
        camera_height=float(d.position[1]),
        hfov=float(d.hfov),
        min_depth=float(d.min_depth),
        max_depth=float(d.max_depth),
        success_distance=float(success.success_distance) if success is not None else 0.1,
        max_steps=int(hc.environment.max_episode_steps),
    )


def tilt_angles(habitat_config: Any) -> dict[Action, float]:
    """[rad] per look action (positive up), from the config's look actions."""
    actions = habitat_config.habitat.task.actions
    tilts = {}
    for action, sign in ((Action.LOOK_UP, 1.0), (Action.LOOK_DOWN, -1.0)):
        name = ACTION_NAMES[action]
        if name in actions:
            tilts[action] = sign * math.radians(float(actions[name].tilt_angle))
    return tilts


class ObservationMapper:
    """habitat-lab observations -> :class:`sgnav.types.Observation`, one episode at a time.

    The heading is the agent state's, except where it agrees within :data:`YAW_AGREEMENT` with the start heading
    plus the turns taken: then the latter (the same heading, free of the quaternion's rounding). The camera's
    pitch is counted from the look actions (habitat-lab's look actions are not in the agent state), held within
    90 deg of level as proc_house holds it. ``pose="gps_compass"``: the start frame from GPS and compass (x right,
    z back, height 0).
    """

    def __init__(self, spec: TaskSpec, layout: SensorLayout, category_of_id: dict[int, str], pose: str,
                 tilts: dict[Action, float]) -> None:
        self.spec, self.layout, self.category_of_id, self.pose, self.tilts = spec, layout, category_of_id, pose, tilts
        self.reset([0.0, 0.0, 0.0, 1.0])

    def reset(self, start_rotation: Any) -> None:
        """A new episode starting with the [x, y, z, w] ``start_rotation``."""
        self.yaw = rotation_yaw(start_rotation)
        self.pitch = 0.0
        self.steps = 0

    def record(self, action: Action) -> None:
        """The action just taken."""
        self.steps += 1
        if action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            turn = math.radians(self.spec.turn_angle)
            self.yaw = wrap_angle(self.yaw + (turn if action == Action.TURN_LEFT else -turn))
        elif action in self.tilts:
            self.pitch = min(MAX_PITCH, max(-MAX_PITCH, self.pitch + self.tilts[action]))

    def depth_metres(self, observations: dict[str, Any]) -> np.ndarray:
        """Depth [m] from the depth sensor's range and normalisation; either end of the range reads 0.0."""
        spec = self.spec
        depth = np.asarray(observations[self.layout.depth], dtype=np.float32)[:, :, 0]
        if self.layout.normalize_depth:
            inside = (depth > 0.0) & (depth < 1.0)
            metres = np.float32(spec.min_depth) + depth * np.float32(spec.max_depth - spec.min_depth)
        else:
            inside = (depth > spec.min_depth) & (depth < spec.max_depth)
            metres = depth
        return np.where(inside, metres, np.float32(0.0)).astype(np.float32)

    def goal_category(self, observations: dict[str, Any]) -> str:
        goal_id = int(np.asarray(observations["objectgoal"]).reshape(-1)[0])
        if goal_id not in self.category_of_id:
            raise ConfigError(
                f"env=habitat: objectgoal id {goal_id} is no category of the dataset's category_to_task_category_id "
                f"({', '.join(f'{k}={v}' for k, v in sorted(self.category_of_id.items()))})"
            )
        return self.category_of_id[goal_id]

    def observation(self, observations: dict[str, Any], agent_state: Any = None, semantic_table: dict[int, str] | None = None,
                    collided: bool = False, done: bool = False) -> Observation:
        """sgnav's observation; ``agent_state`` (position, rotation) is needed for ``pose="agent_state"``."""
        spec, layout = self.spec, self.layout
        gps = np.asarray(observations["gps"], dtype=np.float32).reshape(-1)[:2]
        compass = float(np.asarray(observations["compass"]).reshape(-1)[0])
        if self.pose == "agent_state":
            if agent_state is None:
                raise ConfigError("pose=agent_state needs the simulator's agent state (attach the habitat env)")
            position = tuple(float(v) for v in np.asarray(agent_state.position, dtype=np.float64))
            yaw = rotation_yaw(agent_state.rotation)
            if abs(wrap_angle(yaw - self.yaw)) <= YAW_AGREEMENT:
                yaw = self.yaw
            else:
                self.yaw = yaw
        else:
            position = (float(gps[1]), 0.0, -float(gps[0]))
            yaw = compass
        semantic, names = None, {}
        if layout.semantic is not None and layout.semantic in observations:
            semantic = np.asarray(observations[layout.semantic])[:, :, 0].astype(np.int32)
            table = semantic_table or {}
            names = {int(i): table[int(i)] for i in np.unique(semantic) if i != 0 and int(i) in table}
        return Observation(
            rgb=np.ascontiguousarray(np.asarray(observations[layout.rgb])[:, :, :3], dtype=np.uint8),
            depth=self.depth_metres(observations),
            pose=Pose((position[0], position[1], position[2]), yaw, self.pitch, spec.camera_height),
            gps=gps,
            compass=compass,
            goal_category=self.goal_category(observations),
            intrinsics=layout.intrinsics,
            step=self.steps,
            min_depth=spec.min_depth,
            max_depth=spec.max_depth,
            semantic=semantic,
            semantic_categories=names,
            collided=collided,
            done=done,
        )


GOAL_ALIASES = {
    "couch": "sofa", "tv": "tv_monitor", "television": "tv_monitor", "tv_screen": "tv_monitor",
    "potted_plant": "plant", "houseplant": "plant", "plant_pot": "plant",
}
"""Raw annotation names that HM3D / MP3D scenes give the ObjectNav goal categories (their objects keep the
annotators' words): the detector reports the goal category's name, so a ``couch`` instance is a ``sofa`` goal.
Not checked on real scenes here (no HM3D data); any other name is kept, lower case with underscores."""


def category_name(raw: str) -> str:
    """An annotation's category as sgnav's label: lower case, words joined by ``_``, goal aliases resolved."""
    name = "_".join(str(raw).lower().replace("-", " ").split())
    return GOAL_ALIASES.get(name, name)


def semantic_table(sim: Any) -> dict[int, str]:
    """Instance id -> category of the simulator's scene (its semantic annotations, habitat-sim's form)."""
    annotations = sim.semantic_annotations() if hasattr(sim, "semantic_annotations") else None
    table = {}
    for obj in getattr(annotations, "objects", None) or []:
        if obj is None or obj.category is None:
            continue
        table[int(obj.semantic_id)] = category_name(obj.category.name())
    return table


def step_collided(sim: Any) -> bool:
    """The simulator's ``previous_step_collided`` (a property on habitat-sim's HabitatSim, a method on the base)."""
    collided = getattr(sim, "previous_step_collided", False)
    return bool(collided() if callable(collided) else collided)
