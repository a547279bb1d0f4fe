"""``env=habitat``: habitat-lab's ``habitat.Env`` (its ObjectNav task, sensors and measures) as an sgnav env.

Built from a habitat-lab config (``objectnav_hm3d`` by default) with the dataset's data path, scenes dir and
split as config values; see :class:`sgnav_plugins.habitat.config.HabitatEnvConfig`. What it maps:

- observations: ``rgb``; ``depth`` back to metres from the depth sensor's range and normalisation, pixels at
  either end of the range (habitat-lab clips to it: "no hit" and "too far" alike) read 0.0, sgnav's
  out-of-range value; ``semantic`` instance ids, named through the scene's semantic annotations, where the
  config has a semantic sensor (``semantic_sensor: true`` adds one on the depth camera); ``gps`` /
  ``compass``; the pose (``pose: agent_state``, the default: the simulator's agent state, world position with
  its height, as the authors' code; ``gps_compass``: the start frame from GPS and compass, height 0, so
  multi-floor search sees one floor). The heading is the agent state's; where it agrees within 1e-6 rad with
  the start heading plus the turns taken (always, but for rounding), the latter, free of the quaternion's
  rounding. The camera's pitch is counted from the look actions (habitat-lab's look actions tilt by the
  action's ``tilt_angle`` and are not in the agent state), held within 90 deg of level as proc_house holds it.
- the goal: ``objectgoal``'s id to its category through the dataset's ``category_to_task_category_id``.
- actions by name (``stop``, ``move_forward``, ``turn_left``, ``turn_right``, ``look_up``, ``look_down``: the
  config's task actions of those names).
- ``task_spec()`` from the habitat config: forward step, turn angle (simulator), tilt angle (the look actions),
  hfov, camera height and depth range (the depth sensor), agent radius, success distance (the success
  measure), step limit (``environment.max_episode_steps``).
- the verdict: habitat-lab's own ``success``, ``spl``, ``softspl`` and ``distance_to_goal`` are the row's
  ``success``, ``spl``, ``soft_spl`` and ``distance_to_goal``; ``geodesic_start`` is habitat-lab's distance to
  goal at the start; sgnav's own computation (:mod:`sgnav.metrics`: STOP within ``success_distance``, inclusive,
  of the nearest view point, the path walked from the agent states; on ProcHouseSim the distances are
  proc_house's own, from its goal fields, not through habitat-lab) rides beside them as the check columns
  ``sgnav_success``, ``sgnav_spl``, ``sgnav_soft_spl``, ``sgnav_distance_to_goal``, ``sgnav_geodesic_start``.

An episode is (scene, habitat episode id): ``ObjectNavDatasetV1`` renumbers episode ids per file. Its sgnav id is
the ``sgnav_episode_id`` its ``info`` carries (files written by ``sgnav episodes``), else
``<scene name>_<habitat episode id>``.
"""

from __future__ import annotations

import contextlib
import os
import posixpath
from collections.abc import Iterator
from typing import Any

import numpy as np

from sgnav.errors import ConfigError, MissingDependencyError, one_line
from sgnav.metrics import soft_spl, spl
from sgnav.types import Action, EpisodeInfo, EpisodeMetrics, Observation, TaskSpec

from .config import RESOLUTION, HabitatEnvConfig
from .mapping import (
    ACTION_NAMES,
    ObservationMapper,
    agent_config,
    semantic_table,
    sensor_layout,
    step_collided,
    task_spec_of,
    tilt_angles,
)
from .stand_ins import habitat_lab_version, habitat_sim_installed, import_habitat

HABITAT_SIM_HINT = "conda install habitat-sim -c conda-forge -c aihabitat (README: env=habitat)"
SEMANTIC_SENSOR_KEYS = ("height", "width", "position", "orientation", "hfov", "sensor_subtype", "noise_model",
                        "noise_model_kwargs")
"""What a semantic sensor added on the depth camera takes from the depth sensor's config."""


@contextlib.contextmanager
def outside_hydra_app() -> Iterator[None]:
    """habitat-lab composes its config with its own Hydra initialisation, which refuses to run inside a Hydra
    app (sgnav's CLI is one): put the app's global Hydra aside meanwhile."""
    from hydra.core.global_hydra import GlobalHydra

    instance = GlobalHydra.instance()
    saved = instance.hydra
    instance.hydra = None
    try:
        yield
    finally:
        instance.hydra = saved


def compose_habitat_config(config: HabitatEnvConfig) -> Any:
    """The habitat-lab config: ``config_path`` with ``overrides``, then the env's dataset and resolution values.

    Raises:
        ConfigError: an unknown config path or override, one line.
    """
    import_habitat()
    from habitat.config import read_write
    from habitat.config.default import get_config

    try:
        with outside_hydra_app():
            composed = get_config(config.config_path, overrides=list(config.overrides))
    except Exception as exc:  # Hydra's and OmegaConf's errors: a user's config mistake
        raise ConfigError(f"env.config_path={config.config_path!r} / env.overrides: {one_line(str(exc))}") from None
    with read_write(composed):
        dataset = composed.habitat.dataset
        if config.data_path:
            dataset.data_path = config.data_path
        if config.scenes_dir:
            dataset.scenes_dir = config.scenes_dir
        if config.split:
            dataset.split = config.split
        sensors = agent_config(composed.habitat.simulator).sim_sensors
        match = RESOLUTION.match(config.resolution)
        if match:
            for sensor in sensors.values():
                sensor.width, sensor.height = int(match.group(1)), int(match.group(2))
        depth = next((s for s in sensors.values() if "Depth" in str(s.type)), None)
        if config.semantic_sensor and depth is not None and not any("Semantic" in str(s.type) for s in sensors.values()):
            sensors["semantic_sensor"] = {
                "type": "HabitatSimSemanticSensor",
                **{key: depth[key] for key in SEMANTIC_SENSOR_KEYS if key in depth},
            }
    return composed


def dataset_file(habitat_config: Any) -> str:
    dataset = habitat_config.habitat.dataset
    return str(dataset.data_path).format(split=dataset.split)


def load_dataset(habitat_config: Any) -> Any:
    """The configured dataset (habitat-lab's ``make_dataset``).

    Raises:
        ConfigError: the dataset file is missing (one line naming it and the values that set it).
    """
    import habitat

    path = dataset_file(habitat_config)
    if not os.path.isfile(path):
        raise ConfigError(
            f"env=habitat: no dataset file {path} (env.data_path with env.split={habitat_config.habitat.dataset.split}); "
            "download the ObjectNav episodes (README: env=habitat), or export proc_house episodes with "
            "`sgnav episodes --out FILE` and set env.data_path=FILE"
        )
    dataset = habitat_config.habitat.dataset
    try:
        return habitat.make_dataset(id_dataset=dataset.type, config=dataset)
    except Exception as exc:
        raise ConfigError(f"env=habitat: cannot read the dataset {path}: {one_line(str(exc))}") from None


def choose_simulator(config: HabitatEnvConfig, episodes: list[Any]) -> str:
    """``proc_house`` or ``habitat_sim`` (``auto``: proc_house when every episode's scene is one)."""
    from .sim import proc_house_scene

    if config.simulator != "auto":
        return config.simulator
    return "proc_house" if episodes and all(proc_house_scene(e.scene_id) for e in episodes) else "habitat_sim"


def check_real_scenes(habitat_config: Any, episodes: list[Any]) -> None:
    """A real scene needs its file under the scenes dir, and habitat-sim.

    Raises:
        ConfigError: the scene file (and so the scenes dir) is missing.
        MissingDependencyError: habitat-sim is not installed.
    """
    scenes_dir = str(habitat_config.habitat.dataset.scenes_dir)
    first = str(episodes[0].scene_id)
    if not os.path.isfile(first):
        where = f"the scenes dir {scenes_dir} does not exist" if not os.path.isdir(scenes_dir) else f"{scenes_dir} lacks it"
        raise ConfigError(
            f"env=habitat: scene {first} not found ({where}); download the scene dataset (README: env=habitat) "
            "or set env.scenes_dir=DIR"
        )
    if not habitat_sim_installed():
        raise MissingDependencyError(
            f"env=habitat: scene {first} is a real scene and needs habitat-sim: {HABITAT_SIM_HINT}; "
            "proc_house episodes (`sgnav episodes`) run without it"
        )


def scene_name(scene_id: str, scenes_dir: str) -> str:
    """The scene as rows name it: proc_house's scene id, else the path below the scenes dir."""
    from .sim import proc_house_scene

    house = proc_house_scene(scene_id)
    if house:
        return house
    prefix = scenes_dir.rstrip("/") + "/"
    return scene_id[len(prefix):] if scenes_dir and scene_id.startswith(prefix) else scene_id


def episode_key(episode: Any, scenes_dir: str) -> str:
    """The sgnav id of a habitat episode (see the module docstring)."""
    info = getattr(episode, "info", None) or {}
    if info.get("sgnav_episode_id"):
        return str(info["sgnav_episode_id"])
    stem = posixpath.basename(scene_name(str(episode.scene_id), scenes_dir)).split(".")[0]
    return f"{stem}_{episode.episode_id}"


class HabitatEnv:
    """Implements :class:`sgnav.interfaces.Env` on habitat-lab's ``habitat.Env`` (see the module docstring)."""

    def __init__(self, config: HabitatEnvConfig) -> None:
        habitat = import_habitat()
        from habitat.config import read_write

        self.config = config
        self.habitat_config = compose_habitat_config(config)
        dataset = load_dataset(self.habitat_config)
        self.dataset = dataset
        self.scenes_dir = str(self.habitat_config.habitat.dataset.scenes_dir)
        categories = dict(dataset.category_to_task_category_id)
        self.category_of_id = {int(v): str(k) for k, v in categories.items()}
        unknown = [c for c in config.categories if c not in categories]
        if unknown:
            raise ConfigError(
                f"env.categories: {unknown[0]!r} is not a goal category of {dataset_file(self.habitat_config)}; "
                f"its categories: {', '.join(sorted(categories))}"
            )
        for episode in dataset.episodes:
            if episode.object_category not in categories:
                raise ConfigError(
                    f"env=habitat: episode {episode.episode_id} of {episode.scene_id} asks for {episode.object_category!r}, "
                    f"which the dataset's category_to_task_category_id lacks ({', '.join(sorted(categories))})"
                )
        if config.categories:
            dataset.episodes = [e for e in dataset.episodes if e.object_category in set(config.categories)]
        if not dataset.episodes:
            raise ConfigError(f"env=habitat: no episodes in {dataset_file(self.habitat_config)} with these settings")
        self.simulator = choose_simulator(config, dataset.episodes)
        with read_write(self.habitat_config):
            hc = self.habitat_config.habitat
            if self.simulator == "proc_house":
                from .sim import LOOK_DOWN_ACTION, LOOK_UP_ACTION, SIMULATOR_NAME

                hc.simulator.type = SIMULATOR_NAME
                for name, action_type in (("look_up", LOOK_UP_ACTION), ("look_down", LOOK_DOWN_ACTION)):
                    if name in hc.task.actions:
                        hc.task.actions[name].type = action_type
            else:
                check_real_scenes(self.habitat_config, dataset.episodes)
        self._episodes: dict[str, Any] = {}
        for episode in dataset.episodes:
            key = episode_key(episode, self.scenes_dir)
            if key in self._episodes:
                key = f"{key}@{posixpath.basename(str(episode.scene_id))}_{episode.episode_id}"
            self._episodes[key] = episode
        self._spec = task_spec_of(self.habitat_config)
        self.layout = sensor_layout(self.habitat_config)
        self.mapper = ObservationMapper(self._spec, self.layout, self.category_of_id, config.pose,
                                        tilt_angles(self.habitat_config))
        self.env = habitat.Env(config=self.habitat_config, dataset=dataset)
        self._semantic: tuple[str, dict[int, str]] = ("", {})
        self.episode: Any = None
        self.info: EpisodeInfo | None = None

    # -- episodes and task -----------------------------------------------------------------------------------

    def episodes(self) -> list[EpisodeInfo]:
        steps = self._spec.max_steps
        return [EpisodeInfo(key, scene_name(str(e.scene_id), self.scenes_dir), str(e.object_category), steps)
                for key, e in self._episodes.items()]

    def habitat_episode(self, episode_id: str) -> Any:
        """The habitat-lab episode of an sgnav episode id."""
        return self._episodes[episode_id]

    def task_spec(self) -> TaskSpec:
        """The habitat config's task settings (:func:`sgnav_plugins.habitat.mapping.task_spec_of`)."""
        return self._spec

    def protocol_tags(self) -> dict[str, str]:
        """What a run on this env must share with another to be compared: habitat-lab's version, the dataset,
        the habitat config, the simulator, where the pose comes from, and the task's settings."""
        import habitat

        dataset = self.habitat_config.habitat.dataset
        first = next(iter(agent_config(self.habitat_config.habitat.simulator).sim_sensors.values()))
        return {
            "sgnav.protocol.habitat_lab": f"{habitat.__version__} ({habitat_lab_version()})",
            "sgnav.protocol.habitat_dataset": f"{dataset.type}:{dataset_file(self.habitat_config)}",
            "sgnav.protocol.habitat_config": self.config.config_path,
            "sgnav.protocol.simulator": str(self.habitat_config.habitat.simulator.type),
            "sgnav.protocol.pose": self.config.pose,
            "sgnav.protocol.success_distance": str(self._spec.success_distance),
            "sgnav.protocol.max_steps": str(self._spec.max_steps),
            "sgnav.protocol.resolution": f"{int(first.width)}x{int(first.height)}",
        }

    def close(self) -> None:
        self.env.close()

    # -- the episode -----------------------------------------------------------------------------------------

    def reset(self, episode_id: str) -> Observation:
        if episode_id not in self._episodes:
            raise ValueError(f"unknown episode {episode_id!r}; this env has {len(self._episodes)} episodes")
        episode = self._episodes[episode_id]
        self.env.current_episode = episode
        observations = self.env.reset()
        self.episode = episode
        self.info = next(e for e in self.episodes() if e.episode_id == episode_id)
        self.mapper.reset(episode.start_rotation)
        self.stopped = False
        self.collisions = 0
        self.path_length = 0.0
        self._position = np.asarray(self.env.sim.get_agent_state().position, dtype=np.float64)
        self.habitat_start = float(self.env.get_metrics()["distance_to_goal"])
        self.sgnav_start = self._sgnav_distance()
        return self._observation(observations, collided=False)

    def step(self, action: Action | int | str) -> Observation:
        action = Action.parse(action)
        if self.episode is None:
            raise RuntimeError("call reset(episode_id) before step()")
        if self.env.episode_over:
            raise RuntimeError(f"episode {self.info.episode_id if self.info else ''} is over; call reset() to start another")
        name = ACTION_NAMES[action]
        if name not in self.env.task.actions:
            raise ConfigError(f"env=habitat: the habitat config has no {name!r} action; its actions: {', '.join(self.env.task.actions)}")
        observations = self.env.step({"action": name})
        self.mapper.record(action)
        self.stopped = self.stopped or action == Action.STOP
        position = np.asarray(self.env.sim.get_agent_state().position, dtype=np.float64)
        self.path_length += float(np.linalg.norm(position - self._position))
        self._position = position
        collided = action == Action.MOVE_FORWARD and step_collided(self.env.sim)
        self.collisions += int(collided)
        return self._observation(observations, collided)

    @property
    def steps(self) -> int:
        return self.mapper.steps

    def _observation(self, observations: dict[str, Any], collided: bool) -> Observation:
        table: dict[int, str] = {}
        if self.layout.semantic is not None:
            scene = str(self.episode.scene_id)
            if self._semantic[0] != scene:
                self._semantic = (scene, semantic_table(self.env.sim))
            table = self._semantic[1]
        return self.mapper.observation(observations, self.env.sim.get_agent_state(), table, collided,
                                       bool(self.env.episode_over))

    # -- the verdict -----------------------------------------------------------------------------------------

    def _ground_truth_sim(self) -> bool:
        return hasattr(self.env.sim, "ground_truth")

    def _sgnav_distance(self) -> float:
        """sgnav's own distance to the goal: proc_house's goal fields on ProcHouseSim, habitat-lab's otherwise."""
        if self._ground_truth_sim():
            sim = self.env.sim
            return float(sim.ground_truth().distance_to_goal(sim.env.position, sim.level))
        return float(self.env.get_metrics()["distance_to_goal"])

    def episode_metrics(self) -> EpisodeMetrics:
        if self.episode is None:
            raise RuntimeError("call reset(episode_id) before episode_metrics()")
        metrics = self.env.get_metrics()
        distance = self._sgnav_distance()
        sgnav_success = self.stopped and distance <= self._spec.success_distance
        extra: dict[str, Any] = {
            "sgnav_success": int(sgnav_success),
            "sgnav_spl": spl(sgnav_success, self.sgnav_start, self.path_length),
            "sgnav_soft_spl": soft_spl(distance, self.sgnav_start, self.path_length),
            "sgnav_distance_to_goal": distance,
            "sgnav_geodesic_start": self.sgnav_start,
        }
        if self._ground_truth_sim():
            info = getattr(self.episode, "info", None) or {}
            extra |= self.env.sim.world().floor_columns(self.episode.object_category, info, self.env.sim.level)
        return EpisodeMetrics(
            success=bool(metrics["success"] >= 1.0),
            spl=float(metrics["spl"]),
            soft_spl=float(metrics["soft_spl"]),
            distance_to_goal=float(metrics["distance_to_goal"]),
            geodesic_start=self.habitat_start,
            path_length=self.path_length,
            steps=self.steps,
            collisions=self.collisions,
            extra=extra,
        )

    def ground_truth(self) -> Any:
        """proc_house's ground truth on ProcHouseSim (oracles and measures only).

        Raises:
            ConfigError: a real scene (habitat-sim) has none here.
        """
        if not self._ground_truth_sim():
            raise ConfigError("env=habitat: ground truth (oracle agents, caption measures) exists on ProcHouseSim scenes only")
        return self.env.sim.ground_truth()
