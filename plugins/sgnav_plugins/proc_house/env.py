"""The ``proc_house`` env: procedurally generated houses with the habitat ObjectNav task rules.

Splits: house ``i`` of config ``seed`` s in ``split`` has the house seed ``2 h + p`` in val and test, with ``h``
the first 62 bits of the blake2b hash of ``proc_house/<split>/<s>/<i>`` and ``p`` the split's parity (val 0,
test 1), and ``2^63 + h`` in train. So val and test never share a house (parity), and train shares none with
either (its seeds are at least 2^63, theirs below 2^63), for any seeds (0 .. ``MAX_SEED``) and house indices
(0 .. ``MAX_HOUSES`` - 1); different seeds of one split share one only by a 62-bit hash collision. (train came
after val and test; its rule leaves their houses as they were.) Episodes are generated when the env is built
(or read from a habitat ObjectNav JSON(.gz) with ``episodes_path``); a house is regenerated from its seed
when an episode on it starts, which is deterministic and faster than keeping every house in memory.

Default resolution 160x120: at the 5 m depth limit one pixel spans about 4.3 cm at hfov 79 deg, about one
5 cm map cell, so more pixels add little to the map while the agent's per-frame work (depth projection,
detection, captioning) grows with the pixel count; habitat's 640x480 works (``env.width=640 env.height=480``).
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sgnav.errors import ConfigError
from sgnav.grid import GridSpec
from sgnav.metrics import soft_spl, spl
from sgnav.types import Action, CameraIntrinsics, EpisodeInfo, EpisodeMetrics, Observation, Pose, TaskSpec

from .config import ProcHouseConfig
from .episodes import GoalFields, GoalObject, ObjectNavEpisode, goal_objects, point3, sample_episodes
from .geodesic import distance_at, distance_field
from .house import Floor, House, ObjectInstance, Room, Stair, generate_house
from .navmesh import NavMesh, build_navmesh
from .render import Renderer
from .tables import MAX_FLOORS

SPLIT_PARITY = {"val": 0, "test": 1}
TRAIN_SEED_BASE = 2**63
"""Train house seeds are ``TRAIN_SEED_BASE + h``: above every val and test seed (``2 h + p < 2^63``)."""
SPLITS = ("train", "val", "test")
SCENE_PREFIX = "proc_house/"
SCENE_PATTERN = re.compile(r"^proc_house/(\d+)_(\d+)f(?:_t(\d+(?:\.\d+)?(?:e-?\d+)?))?$")
STORED_GEODESIC_TOLERANCE = 0.05  # [m] one cell of the 5 cm grid; files this env writes agree exactly


def scene_id_of(house_seed: int, num_floors: int, table_noise: float) -> str:
    """``proc_house/<seed>_<floors>f``, with ``_t<table noise>`` when the house's tables are perturbed: the scene
    id names everything the house is generated from, so an episodes file always gets back its houses."""
    suffix = f"_t{table_noise!r}" if table_noise else ""
    return f"{SCENE_PREFIX}{house_seed}_{num_floors}f{suffix}"


def parse_scene_id(scene_id: str) -> tuple[int, int, float]:
    """(house seed, number of floors, table noise) of a scene id written by :func:`scene_id_of`.

    Raises:
        ConfigError: the id does not have that form, or names a house the generator cannot build.
    """
    match = SCENE_PATTERN.match(scene_id)
    if match is None:
        raise ConfigError(
            f"scene_id {scene_id!r} is not a proc_house scene; expected 'proc_house/<seed>_<floors>f[_t<table noise>]'"
        )
    seed, floors, table_noise = int(match.group(1)), int(match.group(2)), float(match.group(3) or 0.0)
    if not 1 <= floors <= MAX_FLOORS:
        raise ConfigError(f"scene_id {scene_id!r}: {floors} floors; a house has 1 to {MAX_FLOORS}")
    if not 0.0 <= table_noise < 1.0:
        raise ConfigError(f"scene_id {scene_id!r}: table noise {table_noise} is not in [0, 1)")
    return seed, floors, table_noise


def house_seed_of(split: str, seed: int, index: int) -> int:
    """House seed of house ``index`` of config ``seed`` in ``split`` (see the module docstring)."""
    digest = hashlib.blake2b(f"proc_house/{split}/{seed}/{index}".encode(), digest_size=8).digest()
    h = int.from_bytes(digest, "little") >> 2
    if split == "train":
        return TRAIN_SEED_BASE + h
    return h * 2 + SPLIT_PARITY[split]


def house_plan(config: ProcHouseConfig, index: int) -> tuple[int, int]:
    """(house seed, number of floors) of house ``index`` of the configured split and seed."""
    house_seed = house_seed_of(config.split, config.seed, index)
    return house_seed, floors_of(config, house_seed)


def split_houses(split: Literal["train", "val", "test"], count: int, seed: int = 0) -> Iterator[House]:
    """The first ``count`` houses of ``split``'s env seed ``seed`` (the default generator settings), in index
    order, each generated as an episode would see it."""
    config = ProcHouseConfig(split=split, seed=seed)
    for index in range(count):
        house_seed, floors = house_plan(config, index)
        yield generate_house(house_seed, floors, config.table_noise)


def floors_of(config: ProcHouseConfig, house_seed: int) -> int:
    """The number of floors the config draws for a house seed (``multi_floor_share`` of them get 2+)."""
    rng = np.random.default_rng([house_seed, 7])
    multi = config.min_floors > 1 or (config.max_floors > 1 and rng.random() < config.multi_floor_share)
    return int(rng.integers(max(2, config.min_floors), config.max_floors + 1)) if multi else config.min_floors


class World:
    """One generated house with everything derived from it: navigation grids, goals, fields, renderer."""

    def __init__(self, scene_id: str, config: ProcHouseConfig, house: House | None = None) -> None:
        """``house`` given: that house instead of the one the scene id names (tools and tests)."""
        self.scene_id = scene_id
        if house is None:
            house = generate_house(*parse_scene_id(scene_id))
        self.house = house
        self.navmesh = build_navmesh(self.house, config.agent_radius, config.agent_height, config.max_climb,
                                     config.forward_step, config.turn_angle)
        self.goals = goal_objects(self.house, self.navmesh, config.camera_height)
        self.fields = GoalFields(self.navmesh, self.goals)
        intrinsics = CameraIntrinsics.from_hfov(config.width, config.height, config.hfov)
        self.renderer = Renderer(self.house.scene, intrinsics, config.min_depth, config.max_depth)
        self.categories = self.house.categories()
        self._source_fields: dict[tuple[int, int, int], np.ndarray] = {}

    def start_of(self, episode: ObjectNavEpisode) -> tuple[int, float]:
        """(level, geodesic distance [m] to the nearest view point of the episode's category) of its start.

        Raises:
            ConfigError: this house has no reachable goal of the category, or the start is not navigable.
        """
        if episode.object_category not in self.goals:
            raise ConfigError(f"episode {episode.episode_id!r}: no reachable {episode.object_category} in {self.scene_id}")
        located = self.navmesh.locate(episode.start_position)
        if located is None:
            shown = ", ".join(f"{v:.2f}" for v in episode.start_position)
            raise ConfigError(f"episode {episode.episode_id!r}: start ({shown}) is not navigable in {self.scene_id}")
        level = located[0]
        field_all = self.fields.combined(episode.object_category)
        return level, distance_at(self.navmesh, field_all, episode.start_position, level)

    def floor_columns(self, category: str, info: Mapping[str, Any], final_level: int) -> dict[str, int]:
        """The episode's floors as result columns: whether it is of the cross-floor kind, whether the goal
        category is on its start floor too (a success need not change floors) and on the floor it ended on (a
        failure there searched the right floor), the house's floor count, the start and the final floor."""
        start = int(info.get("start_floor", 0))
        return {
            "cross_floor": int(bool(info.get("cross_floor", False))),
            "goal_on_start_floor": int(self.fields.has_goal_on_floor(category, start)),
            "goal_on_final_floor": int(self.fields.has_goal_on_floor(category, final_level)),
            "num_floors": self.house.num_floors,
            "start_floor": start,
            "final_floor": final_level,
        }

    def geodesic_distance(self, a, b) -> float:
        """Geodesic distance [m] between two feet positions, across floors; inf when either is off the mesh."""
        start, goal = self.navmesh.locate(a), self.navmesh.locate(b)
        if start is None or goal is None:
            return math.inf
        if goal not in self._source_fields:
            if len(self._source_fields) > 16:
                self._source_fields.clear()
            self._source_fields[goal] = distance_field(self.navmesh, np.array([goal]))[0]
        x, z = self.navmesh.grid.cell_to_world(goal[1], goal[2])
        offset = math.hypot(b[0] - x, b[2] - z)
        return distance_at(self.navmesh, self._source_fields[goal], a, start[0]) + offset


@dataclass
class GroundTruth:
    """Exact scene facts, for oracle plugins and metrics only (never for the agent's own logic).

    Per-floor grids: ``navigable[k]`` / ``height[k]`` [m] on ``grid``; level ``k`` holds floor ``k`` and the
    flights that leave it upwards and arrive from below. ``goals`` are the current episode's goal objects.
    """

    house: House
    rooms: list[Room]
    objects: list[ObjectInstance]
    stairs: list[Stair]
    floors: list[Floor]
    grid: GridSpec
    navigable: np.ndarray
    height: np.ndarray
    episode: ObjectNavEpisode | None
    goals: list[GoalObject]
    world: World = field(repr=False)

    @classmethod
    def of(cls, world: World, episode: ObjectNavEpisode) -> GroundTruth:
        house, navmesh = world.house, world.navmesh
        return cls(house, house.rooms, house.objects, house.stairs, house.floors, navmesh.grid, navmesh.navigable,
                   navmesh.height, episode, world.goals.get(episode.object_category, []), world)

    @property
    def navmesh(self) -> NavMesh:
        return self.world.navmesh

    @property
    def goal_view_points(self) -> np.ndarray:
        """(K, 3) view points of every goal object of the current episode's category [m]."""
        return np.concatenate([g.view_points for g in self.goals]) if self.goals else np.zeros((0, 3))

    def floor_of(self, position) -> int:
        """The floor a feet position belongs to (:meth:`House.floor_of`)."""
        return self.house.floor_of(position)

    def room_at(self, position) -> Room | None:
        """The room holding a feet position (:meth:`House.room_at`)."""
        return self.house.room_at(position)

    def geodesic_distance(self, a, b) -> float:
        return self.world.geodesic_distance(a, b)

    def distance_to_goal(self, position, level: int | None = None) -> float:
        """Geodesic distance [m] from a feet position to the nearest view point of the episode's category."""
        if self.episode is None:
            raise RuntimeError("no episode is running; call env.reset(episode_id) first")
        if level is None:
            located = self.navmesh.locate(position)
            if located is None:
                return math.inf
            level = located[0]
        return distance_at(self.navmesh, self.world.fields.combined(self.episode.object_category), position, level)

    def try_move(self, position, level: int, yaw: float, distance: float):
        """The env's move rule: (feet position, level) after a forward move, or None when blocked."""
        return self.navmesh.try_move(position, level, yaw, distance)


class ProcHouseEnv:
    """Implements :class:`sgnav.interfaces.Env`."""

    def __init__(
        self,
        config: ProcHouseConfig,
        episodes: list[ObjectNavEpisode] | None = None,
        houses: dict[str, House] | None = None,
    ) -> None:
        """``episodes`` given: use them instead of the configured split; ``houses`` given: the house of each of
        these scene ids instead of the generated one (tools and tests)."""
        self.config = config
        self.intrinsics = CameraIntrinsics.from_hfov(config.width, config.height, config.hfov)
        self._houses = dict(houses or {})
        self._world: World | None = None
        if episodes is not None:
            self._episodes = list(episodes)
        elif config.episodes_path:
            from .habitat_json import read_episodes

            self._episodes = read_episodes(config.episodes_path)
            try:
                self.check_stored_episodes()
            except ConfigError as exc:
                raise ConfigError(f"episodes_path={config.episodes_path!r}: {exc}") from None
        else:
            self._episodes = self.generate_episodes()
        self._by_id = {e.episode_id: e for e in self._episodes}
        self.episode: ObjectNavEpisode | None = None

    # -- episodes ---------------------------------------------------------------------------------------

    def generate_episodes(self) -> list[ObjectNavEpisode]:
        config = self.config
        episodes: list[ObjectNavEpisode] = []
        for index in range(config.num_houses):
            house_seed, floors = house_plan(config, index)
            world = self.world(scene_id_of(house_seed, floors, config.table_noise))
            rng = np.random.default_rng([house_seed, 11])
            episodes += sample_episodes(
                world.house, world.navmesh, world.fields, rng, config.episodes_per_house, world.scene_id,
                f"{config.split}_{config.seed}_{index:04d}", config.min_geodesic, config.max_geodesic,
                config.cross_floor_share, config.strict_cross_floor,
            )
        return episodes

    def check_stored_episodes(self) -> None:
        """Refuse episodes (from a file) this env cannot run as they were made, house by house: a scene id that
        names no house, a category the house lacks, a start off the navigable area, a stored geodesic distance
        off this env's by more than :data:`STORED_GEODESIC_TOLERANCE` (another house than the one it was made
        in, or other agent settings)."""
        by_scene: dict[str, list[ObjectNavEpisode]] = {}
        for episode in self._episodes:
            by_scene.setdefault(episode.scene_id, []).append(episode)
        for scene_id, episodes in by_scene.items():
            world = self.world(scene_id)
            for episode in episodes:
                _, geodesic = world.start_of(episode)
                if not abs(geodesic - episode.geodesic_distance) <= STORED_GEODESIC_TOLERANCE:
                    raise ConfigError(
                        f"episode {episode.episode_id!r}: its stored geodesic distance {episode.geodesic_distance:.2f} m "
                        f"is not the {geodesic:.2f} m of {scene_id} with this env's settings (tolerance "
                        f"{STORED_GEODESIC_TOLERANCE} m): it was made in another house or with other agent settings"
                    )

    def world(self, scene_id: str) -> World:
        """The current house's world, regenerated when the scene changes."""
        if self._world is None or self._world.scene_id != scene_id:
            self._world = World(scene_id, self.config, self._houses.get(scene_id))
        return self._world

    def episodes(self) -> list[EpisodeInfo]:
        return [
            EpisodeInfo(e.episode_id, e.scene_id, e.object_category, self.config.max_steps) for e in self._episodes
        ]

    def task_spec(self) -> TaskSpec:
        """The habitat ObjectNav settings of this env's config (HM3D values by default)."""
        c = self.config
        return TaskSpec(
            forward_step=c.forward_step,
            turn_angle=c.turn_angle,
            tilt_angle=c.tilt_angle,
            agent_radius=c.agent_radius,
            camera_height=c.camera_height,
            hfov=c.hfov,
            min_depth=c.min_depth,
            max_depth=c.max_depth,
            success_distance=c.success_distance,
            max_steps=c.max_steps,
        )

    def close(self) -> None:
        """Drop the current house (its renderer and navigation fields); a later reset rebuilds it."""
        self._world = None

    def objectnav_episodes(self) -> list[ObjectNavEpisode]:
        """The full episode records (start pose, geodesic distance, ...)."""
        return list(self._episodes)

    def export_habitat(self, path) -> Path:
        """Write the episodes and their scenes' goals as a habitat ObjectNav dataset (``.json`` / ``.json.gz``)."""
        from .habitat_json import write_dataset

        goals = {scene: self.world(scene).goals for scene in dict.fromkeys(e.scene_id for e in self._episodes)}
        return write_dataset(path, self._episodes, goals)

    # -- the task -------------------------------------------------------------------------------------------

    def reset(self, episode_id: str) -> Observation:
        if episode_id not in self._by_id:
            raise ValueError(f"unknown episode {episode_id!r}; this env has {len(self._by_id)} episodes")
        episode = self._by_id[episode_id]
        self.level, self.geodesic_start = self.world(episode.scene_id).start_of(episode)
        self.episode = episode
        self.position = point3(episode.start_position)
        self.yaw = float(episode.start_yaw)
        self.pitch = 0.0
        self.steps = 0
        self.path_length = 0.0
        self.collisions = 0
        self.stopped = False
        self.collided = False
        return self.observe()

    def step(self, action: Action | int | str) -> Observation:
        action = Action.parse(action)
        if self.episode is None:
            raise RuntimeError("call reset(episode_id) before step()")
        if self.done:
            raise RuntimeError(f"episode {self.episode.episode_id} is over; call reset() to start another")
        config = self.config
        self.collided = False
        if action == Action.STOP:
            self.stopped = True
        elif action == Action.MOVE_FORWARD:
            moved = self.world(self.episode.scene_id).navmesh.try_move(self.position, self.level, self.yaw, config.forward_step)
            if moved is None:
                self.collided = True
                self.collisions += 1
            else:
                new_position, self.level = moved
                self.path_length += math.dist(self.position, new_position)
                self.position = new_position
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            turn = math.radians(config.turn_angle) * (1 if action == Action.TURN_LEFT else -1)
            self.yaw = wrap_angle(self.yaw + turn)
        else:
            tilt = math.radians(config.tilt_angle) * (1 if action == Action.LOOK_UP else -1)
            limit = math.radians(config.max_tilt)
            self.pitch = min(limit, max(-limit, self.pitch + tilt))
        self.steps += 1
        return self.observe()

    @property
    def done(self) -> bool:
        return self.stopped or self.steps >= self.config.max_steps

    def distance_to_goal(self) -> float:
        return self.ground_truth().distance_to_goal(self.position, self.level)

    def observe(self) -> Observation:
        config, episode = self.config, self.episode
        if episode is None:
            raise RuntimeError("call reset(episode_id) before observe()")
        world = self.world(episode.scene_id)
        eye = np.array([self.position[0], self.position[1] + config.camera_height, self.position[2]])
        frame = world.renderer.render(eye, self.yaw, self.pitch, self.level)
        start = episode.start_position
        start_yaw = episode.start_yaw
        dx, dz = self.position[0] - start[0], self.position[2] - start[2]
        # habitat's EpisodicGPSSensor: [forward, right] of the displacement in the start frame
        forward = -math.sin(start_yaw) * dx - math.cos(start_yaw) * dz
        right = math.cos(start_yaw) * dx - math.sin(start_yaw) * dz
        semantic, categories = None, {}
        if config.render_semantic:
            semantic = frame.semantic
            categories = {int(i): world.categories[int(i)] for i in frame.instances}
        return Observation(
            rgb=frame.rgb,
            depth=frame.depth,
            pose=Pose(self.position, self.yaw, self.pitch, config.camera_height),
            gps=np.array([forward, right], dtype=np.float32),
            compass=wrap_angle(self.yaw - start_yaw),
            goal_category=episode.object_category,
            intrinsics=self.intrinsics,
            step=self.steps,
            min_depth=config.min_depth,
            max_depth=config.max_depth,
            semantic=semantic,
            semantic_categories=categories,
            collided=self.collided,
            done=self.done,
        )

    def episode_metrics(self) -> EpisodeMetrics:
        if self.episode is None:
            raise RuntimeError("call reset(episode_id) before episode_metrics()")
        distance = self.distance_to_goal()
        success = self.stopped and distance <= self.config.success_distance
        return EpisodeMetrics(
            success=success,
            spl=spl(success, self.geodesic_start, self.path_length),
            soft_spl=soft_spl(distance, self.geodesic_start, self.path_length),
            distance_to_goal=distance,
            geodesic_start=self.geodesic_start,
            path_length=self.path_length,
            steps=self.steps,
            collisions=self.collisions,
            extra=self.world(self.episode.scene_id).floor_columns(self.episode.object_category, self.episode.info,
                                                                  self.level),
        )

    def ground_truth(self) -> GroundTruth:
        if self.episode is None:
            raise RuntimeError("call reset(episode_id) before ground_truth()")
        return GroundTruth.of(self.world(self.episode.scene_id), self.episode)


def wrap_angle(angle: float) -> float:
    """Wrap to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


