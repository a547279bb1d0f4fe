"""``ProcHouseSim-v0``: a habitat-lab simulator backed by ``proc_house``, so habitat-lab's own ObjectNav task,
sensors and measures run on our houses (episodes exported by ``sgnav episodes``) on any machine.

The simulator is a thin adapter over :class:`sgnav_plugins.proc_house.env.ProcHouseEnv`: the same navigation mesh,
move rule, renderer and camera, so a step here is a step there. What habitat-lab asks of it:

- ``sensor_suite``: the agent's ``sim_sensors`` of types ``HabitatSimRGBSensor`` (``rgb``: (H, W, 3) uint8),
  ``HabitatSimDepthSensor`` (``depth``: (H, W, 1) float32, clipped to the sensor's range and normalised to [0, 1]
  where ``normalize_depth``, as habitat-lab's depth sensor; pixels proc_house leaves out of range read the
  range's near end, as habitat-sim's "no hit" does) and ``HabitatSimSemanticSensor`` (``semantic``: (H, W, 1)
  int32 instance ids; :meth:`ProcHouseSim.semantic_annotations` names their categories). All of them share one
  camera (resolution, hfov and position must agree).
- ``reconfigure(config, episode)``: the scene (``proc_house/<seed>_<floors>f[_t<noise>]``, any folder before it,
  e.g. the dataset's ``scenes_dir``, is ignored) and the start state the task writes into the agent's config.
- ``reset()``, ``step(action)`` (``HabitatSimActions`` ids; ``None`` observes again: the task's ``stop``),
  ``step_physics(dt)`` (nothing to simulate).
- ``get_agent_state()``: feet position as a float64 array, yaw as a ``quaternion.quaternion`` about +y, and the
  cameras' states (``sensor_states``: rotation with the camera's pitch), as habitat-sim's.
- ``geodesic_distance(a, targets, episode)``: the shortest path from ``a`` to the nearest of ``targets`` (e.g. the
  episode's goal view points) over the same mesh proc_house judges with (multi-source Dijkstra from the targets'
  cells, then the 4-cell interpolation proc_house uses for positions).
- ``look_up`` / ``look_down``: habitat-lab's own look actions turn habitat-sim's camera nodes directly, so this
  module registers ``ProcHouseLookUpAction`` / ``ProcHouseLookDownAction`` (the action's ``tilt_angle``, the camera
  held within proc_house's ``max_tilt`` of level), and ``env=habitat`` points the config's look actions at them.

Settings come from the habitat config (forward step, turn angle, agent radius and max climb, the cameras);
proc_house's own defaults the rest (body height 1.5 m for the mesh's clearance: habitat's ObjectNav configs set
the agent's ``height`` to the camera's 0.88 m, which is no body height).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sgnav.errors import ConfigError

from .stand_ins import import_habitat

import_habitat()

import attr  # noqa: E402  (habitat-lab's own dependency)
import quaternion  # noqa: E402  (numpy-quaternion; habitat-lab's own dependency)
from gym import spaces  # noqa: E402
from habitat.core.registry import registry  # noqa: E402
from habitat.core.simulator import (  # noqa: E402
    AgentState,
    DepthSensor,
    Observations,
    RGBSensor,
    SemanticSensor,
    Sensor,
    SensorSuite,
    Simulator,
)
from habitat.sims.habitat_simulator.actions import HabitatSimActions  # noqa: E402
from habitat.tasks.nav.nav import SimulatorTaskAction  # noqa: E402

from sgnav_plugins.proc_house.config import ProcHouseConfig  # noqa: E402
from sgnav_plugins.proc_house.env import SCENE_PREFIX, GroundTruth, ProcHouseEnv, parse_scene_id  # noqa: E402
from sgnav_plugins.proc_house.episodes import ObjectNavEpisode, point3  # noqa: E402
from sgnav_plugins.proc_house.geodesic import distance_at, distance_field  # noqa: E402
from sgnav_plugins.proc_house.habitat_json import quaternion_to_yaw  # noqa: E402

SIMULATOR_NAME = "ProcHouseSim-v0"
LOOK_UP_ACTION = "ProcHouseLookUpAction"
LOOK_DOWN_ACTION = "ProcHouseLookDownAction"
SENSOR_TYPES = {"HabitatSimRGBSensor": "rgb", "HabitatSimDepthSensor": "depth", "HabitatSimSemanticSensor": "semantic"}
UNBOUNDED_STEPS = 10**9  # habitat-lab's Env ends episodes; the proc_house env under the simulator never does
FIELD_CACHE = 8  # distance fields kept per scene (one per target set: an episode's goal view points)


def proc_house_scene(scene: str) -> str:
    """``proc_house/<seed>_<floors>f[_t<noise>]`` from a scene path that may carry a folder before it (the
    dataset's ``scenes_dir``), or ``""`` when the path names no proc_house scene."""
    text = str(scene).replace("\\", "/")
    index = text.rfind(SCENE_PREFIX)
    if index < 0:
        return ""
    candidate = text[index:]
    try:
        parse_scene_id(candidate)
    except ConfigError:
        return ""
    return candidate


def main_agent_config(config: Any) -> Any:
    """The habitat config of the simulator's (single) agent."""
    agents = config.agents
    name = config.agents_order[config.default_agent_id] if config.agents_order else next(iter(agents))
    return agents[name]


@dataclass(frozen=True)
class CameraSettings:
    """The camera all of the agent's visual sensors share."""

    width: int
    height: int
    hfov: float
    camera_height: float
    min_depth: float
    max_depth: float
    normalize_depth: bool
    semantic: bool
    sensors: dict[str, tuple[str, Any]] = field(default_factory=dict)  # uuid -> (kind, sensor config)


def camera_settings(agent_config: Any) -> CameraSettings:
    """The shared camera of the agent's ``sim_sensors``.

    Raises:
        ConfigError: a sensor type ProcHouseSim cannot render, or sensors that disagree on resolution, hfov or
            position (one camera renders them all).
    """
    sensors: dict[str, tuple[str, Any]] = {}
    shapes = set()
    depth = None
    for key, sensor in agent_config.sim_sensors.items():
        kind = SENSOR_TYPES.get(str(sensor.type))
        if kind is None:
            raise ConfigError(
                f"{SIMULATOR_NAME} renders sensors of types {', '.join(SENSOR_TYPES)}; sim_sensors.{key} is {sensor.type!r}"
            )
        uuid = str(sensor.get("uuid") or kind)
        sensors[uuid] = (kind, sensor)
        shapes.add((int(sensor.width), int(sensor.height), float(sensor.hfov), tuple(float(v) for v in sensor.position)))
        if kind == "depth":
            depth = sensor
    if not sensors:
        raise ConfigError(f"{SIMULATOR_NAME}: the agent has no sim_sensors (need rgb and depth)")
    if len(shapes) > 1:
        raise ConfigError(
            f"{SIMULATOR_NAME} renders one camera: its sensors must agree on width, height, hfov and position; got {sorted(shapes)}"
        )
    width, height, hfov, position = shapes.pop()
    defaults = ProcHouseConfig()
    return CameraSettings(
        width=width,
        height=height,
        hfov=hfov,
        camera_height=position[1],
        min_depth=float(depth.min_depth) if depth is not None else defaults.min_depth,
        max_depth=float(depth.max_depth) if depth is not None else defaults.max_depth,
        normalize_depth=bool(depth.normalize_depth) if depth is not None else True,
        semantic=any(kind == "semantic" for kind, _ in sensors.values()),
        sensors=sensors,
    )


def proc_house_config(config: Any) -> ProcHouseConfig:
    """proc_house's settings from a habitat simulator config (see the module docstring).

    Raises:
        ConfigError: a value proc_house cannot take, named.
    """
    agent = main_agent_config(config)
    camera = camera_settings(agent)
    try:
        return ProcHouseConfig(
            width=camera.width,
            height=camera.height,
            hfov=camera.hfov,
            camera_height=camera.camera_height,
            min_depth=camera.min_depth,
            max_depth=camera.max_depth,
            agent_radius=float(agent.radius),
            max_climb=float(agent.max_climb),
            forward_step=float(config.forward_step_size),
            turn_angle=float(config.turn_angle),
            max_steps=UNBOUNDED_STEPS,
            render_semantic=camera.semantic,
        )
    except ValueError as exc:
        raise ConfigError(f"{SIMULATOR_NAME}: {exc}") from None


def yaw_quaternion(yaw: float) -> quaternion.quaternion:
    """Rotation by ``yaw`` [rad] about +y (w first, as ``quaternion.quaternion`` takes it)."""
    return quaternion.quaternion(math.cos(yaw / 2), 0.0, math.sin(yaw / 2), 0.0)


def pitch_quaternion(pitch: float) -> quaternion.quaternion:
    """Rotation by ``pitch`` [rad] about +x (positive looks up)."""
    return quaternion.quaternion(math.cos(pitch / 2), math.sin(pitch / 2), 0.0, 0.0)


@attr.s(auto_attribs=True)
class ProcHouseAgentState(AgentState):
    """habitat's ``AgentState`` with the cameras' states, as habitat-sim's agent state has them."""

    sensor_states: dict[str, AgentState] = attr.Factory(dict)


class ProcHouseCamera(Sensor):
    """One of the simulator's sensors: it reads its image from the simulator's last frame."""

    def __init__(self, uuid: str, kind: str, config: Any, camera: CameraSettings) -> None:
        self._uuid, self._kind, self._camera = uuid, kind, camera
        super().__init__(config=config)

    def _get_uuid(self, *args: Any, **kwargs: Any) -> str:
        return self._uuid

    def get_observation(self, frame: dict[str, np.ndarray]) -> np.ndarray:
        return frame[self._kind]


class ProcHouseRGBSensor(ProcHouseCamera, RGBSensor):
    def _get_observation_space(self, *args: Any, **kwargs: Any) -> spaces.Box:
        c = self._camera
        return spaces.Box(low=0, high=255, shape=(c.height, c.width, 3), dtype=np.uint8)


class ProcHouseDepthSensor(ProcHouseCamera, DepthSensor):
    def _get_observation_space(self, *args: Any, **kwargs: Any) -> spaces.Box:
        c = self._camera
        low, high = (0.0, 1.0) if c.normalize_depth else (c.min_depth, c.max_depth)
        return spaces.Box(low=low, high=high, shape=(c.height, c.width, 1), dtype=np.float32)


class ProcHouseSemanticSensor(ProcHouseCamera, SemanticSensor):
    def _get_observation_space(self, *args: Any, **kwargs: Any) -> spaces.Box:
        c = self._camera
        info = np.iinfo(np.int32)
        return spaces.Box(low=info.min, high=info.max, shape=(c.height, c.width, 1), dtype=np.int32)


SENSOR_CLASSES: dict[str, type[ProcHouseCamera]] = {
    "rgb": ProcHouseRGBSensor, "depth": ProcHouseDepthSensor, "semantic": ProcHouseSemanticSensor,
}


class SemanticCategory:
    """habitat-sim's ``SemanticCategory``: ``name()`` and ``index()``."""

    def __init__(self, name: str, index: int) -> None:
        self._name, self._index = name, index

    def name(self, mapping: str = "") -> str:
        return self._name

    def index(self, mapping: str = "") -> int:
        return self._index


@dataclass
class SemanticObject:
    """habitat-sim's ``SemanticObject``: ``id``, ``semantic_id`` and ``category``."""

    id: str
    semantic_id: int
    category: SemanticCategory


@dataclass
class SemanticScene:
    """habitat-sim's ``SemanticScene``: ``objects`` and ``categories``."""

    objects: list[SemanticObject]
    categories: list[SemanticCategory]


def depth_observation(depth: np.ndarray, camera: CameraSettings) -> np.ndarray:
    """habitat-lab's depth sensor output of a proc_house depth image [m] (0.0 out of range): clipped to the
    range (0.0 reads the near end, as habitat-sim's "no hit"), normalised to [0, 1] where configured."""
    lo, hi = np.float32(camera.min_depth), np.float32(camera.max_depth)
    metres = np.clip(depth, lo, hi)[:, :, None]
    if camera.normalize_depth:
        return (metres - lo) / (hi - lo)
    return metres


@registry.register_simulator(name=SIMULATOR_NAME)
class ProcHouseSim(Simulator):
    """A habitat-lab ``Simulator`` on proc_house houses (see the module docstring)."""

    def __init__(self, config: Any) -> None:
        self.habitat_config = config
        self.settings = proc_house_config(config)
        self.camera = camera_settings(main_agent_config(config))
        self._sensor_suite = SensorSuite(
            [SENSOR_CLASSES[kind](uuid, kind, sensor, self.camera) for uuid, (kind, sensor) in self.camera.sensors.items()]
        )
        self.env = ProcHouseEnv(self.settings, episodes=[])
        self._episode: ObjectNavEpisode | None = None
        self._fields: dict[tuple[str, bytes], np.ndarray] = {}
        self._frame: dict[str, np.ndarray] = {}
        self._scene = ""
        self.reconfigure(config)

    # -- habitat-lab's Simulator API ------------------------------------------------------------------------

    @property
    def sensor_suite(self) -> SensorSuite:
        return self._sensor_suite

    @property
    def action_space(self) -> spaces.Discrete:
        return spaces.Discrete(len(HabitatSimActions))

    def reconfigure(self, config: Any, episode: Any = None) -> None:
        """Take the config's scene and the start state the task wrote into the agent's config."""
        if not config.scene or not proc_house_scene(config.scene):
            if episode is None and self._episode is None:
                return  # built before the first episode with the config's placeholder scene
            raise ConfigError(
                f"{SIMULATOR_NAME} runs proc_house scenes ('proc_house/<seed>_<floors>f[_t<noise>]', from `sgnav episodes`); "
                f"scene {config.scene!r} is none: a real scene needs habitat-sim (env.simulator=habitat_sim)"
            )
        self.habitat_config = config
        scene = proc_house_scene(config.scene)
        agent = main_agent_config(config)
        if agent.is_set_start_state:
            position, rotation = list(agent.start_position), list(agent.start_rotation)
        elif episode is not None:
            position, rotation = list(episode.start_position), list(episode.start_rotation)
        else:  # built before the first episode: the scene only; the task sets a start state per episode
            self._set_scene(scene)
            return
        category = getattr(episode, "object_category", None) or ""
        episode_id = str(getattr(episode, "episode_id", "0"))
        self._episode = ObjectNavEpisode(
            episode_id=episode_id, scene_id=scene, start_position=point3(position),
            start_yaw=quaternion_to_yaw(rotation), object_category=category, geodesic_distance=0.0,
            euclidean_distance=0.0, info=dict(getattr(episode, "info", None) or {}),
        )
        self._set_scene(scene)

    def _set_scene(self, scene: str) -> None:
        if scene != self._scene:
            self._fields.clear()
            self._scene = scene

    def reset(self) -> Observations:
        if self._episode is None:
            raise RuntimeError(f"{SIMULATOR_NAME}: reconfigure(config, episode) before reset()")
        env = self.env
        env._episodes = [self._episode]
        env._by_id = {self._episode.episode_id: self._episode}
        if self._episode.object_category:
            self._observe(env.reset(self._episode.episode_id))
        else:  # no goal category (not an ObjectNav episode): place the agent without proc_house's goal checks
            self._place_without_goal()
        return self._observations()

    def step(self, action: Any, *args: Any, **kwargs: Any) -> Observations:
        """One ``HabitatSimActions`` action (``move_forward``, ``turn_left``, ``turn_right``, ``look_up``,
        ``look_down``); ``None`` (the task's ``stop``, which moves nothing) observes again."""
        env = self.env
        if action is not None and not isinstance(action, str):
            action = int(action)
        names = {HabitatSimActions.move_forward: "move_forward", HabitatSimActions.turn_left: "turn_left",
                 HabitatSimActions.turn_right: "turn_right", HabitatSimActions.look_up: "look_up",
                 HabitatSimActions.look_down: "look_down", HabitatSimActions.stop: None}
        name = names.get(action, action) if not isinstance(action, str) else action
        if name is None:
            env.collided = False
            self._observe(env.observe())
        elif name in ("move_forward", "turn_left", "turn_right", "look_up", "look_down"):
            self._observe(env.step(name))
        else:
            raise ValueError(f"{SIMULATOR_NAME}: unknown action {action!r}")
        return self._observations()

    def step_physics(self, dt: float) -> None:
        """Nothing to simulate: moves are kinematic on the navigation mesh."""

    def look(self, degrees: float) -> Observations:
        """Tilt the camera by ``degrees`` (positive up), held within proc_house's ``max_tilt`` of level."""
        env = self.env
        limit = math.radians(self.settings.max_tilt)
        env.pitch = min(limit, max(-limit, env.pitch + math.radians(degrees)))
        env.collided = False
        env.steps += 1
        self._observe(env.observe())
        return self._observations()

    def get_agent_state(self, agent_id: int = 0) -> ProcHouseAgentState:
        env = self.env
        rotation = yaw_quaternion(env.yaw)
        camera = np.array([env.position[0], env.position[1] + self.camera.camera_height, env.position[2]])
        sensor_rotation = rotation * pitch_quaternion(env.pitch)
        # the fields are AgentState's: mypy sees them only where habitat-lab is installed (else its types are Any)
        return ProcHouseAgentState(  # type: ignore[call-arg, unused-ignore]
            position=np.array(env.position, dtype=np.float64),
            rotation=rotation,
            sensor_states={uuid: AgentState(camera.copy(), sensor_rotation) for uuid in self.camera.sensors},
        )

    def geodesic_distance(self, position_a: Any, position_b: Any, episode: Any = None) -> float:
        """Geodesic distance [m] from ``position_a`` to the nearest of ``position_b`` (one point or a list);
        inf when none is reachable or ``position_a`` is off the mesh."""
        targets = np.asarray(position_b, dtype=np.float64).reshape(-1, 3)
        world = self.world()
        navmesh = world.navmesh
        start = self._level_of(position_a)
        if start is None or len(targets) == 0:
            return math.inf
        key = (world.scene_id, np.round(targets, 6).tobytes())
        if key not in self._fields:
            cells = [c for c in (navmesh.locate(t) for t in targets) if c is not None]
            if not cells:
                return math.inf
            if len(self._fields) >= FIELD_CACHE:
                self._fields.clear()
            self._fields[key] = distance_field(navmesh, np.array(cells))[0]
        return distance_at(navmesh, self._fields[key], point3(position_a), start)

    @property
    def previous_step_collided(self) -> bool:  # type: ignore[override, unused-ignore]  # a property, as habitat-sim's HabitatSim has it
        return bool(self.env.collided)

    def seed(self, seed: int) -> None:
        """Nothing random: proc_house houses and moves are deterministic."""

    def render(self, mode: str = "rgb") -> Any:
        return self._frame.get(mode)

    def close(self, destroy: bool = True) -> None:
        self.env.close()

    def is_navigable(self, point: Any) -> bool:
        return self.world().navmesh.locate(point3(point)) is not None

    def semantic_annotations(self) -> SemanticScene:
        """The scene's instances and their categories (habitat-sim's ``SemanticScene`` form)."""
        categories = self.world().categories
        names = sorted(set(categories.values()))
        index = {name: i for i, name in enumerate(names)}
        by_name = {name: SemanticCategory(name, i) for name, i in index.items()}
        objects = [SemanticObject(f"_{i}", int(i), by_name[name]) for i, name in sorted(categories.items())]
        return SemanticScene(objects, list(by_name.values()))

    # -- sgnav's side ---------------------------------------------------------------------------------------

    def world(self):
        if not self._scene:
            raise RuntimeError(f"{SIMULATOR_NAME}: no scene yet (reconfigure with an episode first)")
        return self.env.world(self._scene)

    @property
    def level(self) -> int:
        """The mesh level the agent stands on."""
        return int(self.env.level)

    def ground_truth(self) -> GroundTruth:
        """proc_house's exact scene facts for the current episode (oracles and measures only)."""
        return self.env.ground_truth()

    def _level_of(self, position: Any) -> int | None:
        env = self.env
        if getattr(env, "position", None) is not None and np.allclose(position, env.position, atol=1e-9, rtol=0):
            return int(env.level)
        located = self.world().navmesh.locate(point3(position))
        return None if located is None else located[0]

    def _place_without_goal(self) -> None:
        env, episode = self.env, self._episode
        assert episode is not None
        located = self.world().navmesh.locate(episode.start_position)
        if located is None:
            raise ConfigError(f"episode {episode.episode_id!r}: start {episode.start_position} is not navigable in {self._scene}")
        env.episode, env.level, env.geodesic_start = episode, located[0], math.inf
        env.position, env.yaw, env.pitch = episode.start_position, float(episode.start_yaw), 0.0
        env.steps, env.path_length, env.collisions, env.stopped, env.collided = 0, 0.0, 0, False, False
        self._observe(env.observe())

    def _observe(self, observation: Any) -> None:
        frame = {"rgb": observation.rgb, "depth": depth_observation(observation.depth, self.camera)}
        if self.camera.semantic:
            frame["semantic"] = observation.semantic[:, :, None].astype(np.int32)
        self._frame = frame

    def _observations(self) -> Observations:
        return self._sensor_suite.get_observations(self._frame)


class ProcHouseLookAction(SimulatorTaskAction):
    """Tilts ProcHouseSim's camera by the action's ``tilt_angle`` [deg] (habitat-lab's own look actions turn
    habitat-sim's camera nodes, which this simulator has not)."""

    direction = 1.0

    def step(self, *args: Any, **kwargs: Any) -> Observations:
        sim: Any = self._sim
        return sim.look(self.direction * float(self._config.tilt_angle))


@registry.register_task_action(name=LOOK_UP_ACTION)
class ProcHouseLookUpAction(ProcHouseLookAction):
    direction = 1.0


@registry.register_task_action(name=LOOK_DOWN_ACTION)
class ProcHouseLookDownAction(ProcHouseLookAction):
    direction = -1.0
