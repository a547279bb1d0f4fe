"""Episodes in the habitat ObjectNav dataset format (``*.json`` or ``*.json.gz``, as HM3D's ``objectnav_v1``).

The file holds exactly the fields habitat-lab's ObjectNav classes take, so its ``ObjectNavDatasetV1.from_json``
reads it: ``episodes`` (``ObjectGoalNavEpisode``: episode_id, scene_id, scene_dataset_config,
additional_obj_config_paths, start_position, start_rotation as an [x, y, z, w] quaternion about +y, info, goals
(empty: they are listed once per scene and category), start_room, shortest_paths, object_category) and
``goals_by_category`` keyed ``<scene basename>_<category>`` (``ObjectGoal``: position, radius, object_id,
object_name, object_category, room_id, room_name, view_points with agent_state and iou), for the scenes and
categories the episodes use.

What sgnav adds rides in each episode's ``info``, which habitat-lab keeps as it is: ``geodesic_distance`` and
``euclidean_distance`` (habitat's own keys), ``start_floor``, ``goal_floor``, ``cross_floor``, ``goal_floors``
(object id -> floor of every goal of the episode's category) and ``sgnav_episode_id`` (habitat-lab renumbers
episode ids "0", "1", ... when it reads a file). Reading takes them back from there, so sgnav -> file -> sgnav
is exact, and sgnav -> habitat-lab -> file -> sgnav is exact up to habitat-lab's float format (5 decimals).

When the env reads a file it regenerates each house from its scene id, so the goals it uses are recomputed
(identical for files written by this module); the goals in the file serve habitat-style tools.
"""

from __future__ import annotations

import gzip
import json
import math
import posixpath
from pathlib import Path
from typing import Any

import numpy as np

from sgnav.errors import ConfigError
from sgnav.types import GOAL_CATEGORIES

from .episodes import GoalObject, ObjectNavEpisode, point3

IDENTITY_ROTATION = [0.0, 0.0, 0.0, 1.0]


def yaw_to_quaternion(yaw: float) -> list[float]:
    """[x, y, z, w] of a rotation by ``yaw`` [rad] about +y."""
    return [0.0, math.sin(yaw / 2), 0.0, math.cos(yaw / 2)]


def quaternion_to_yaw(rotation: list[float]) -> float:
    return 2.0 * math.atan2(rotation[1], rotation[3])


def goals_key(scene_id: str, category: str) -> str:
    return f"{posixpath.basename(scene_id)}_{category}"


def to_dataset(episodes: list[ObjectNavEpisode], goals: dict[str, dict[str, list[GoalObject]]]) -> dict:
    """The dataset dict; ``goals[scene_id][category]`` lists the goal objects of each scene."""
    used = sorted({(e.scene_id, e.object_category) for e in episodes})
    goals_by_category = {
        goals_key(scene_id, category): [goal_to_json(g) for g in goals[scene_id][category]] for scene_id, category in used
    }
    return {
        "episodes": [episode_to_json(e, goals[e.scene_id][e.object_category]) for e in episodes],
        "goals_by_category": goals_by_category,
        "category_to_task_category_id": {c: i for i, c in enumerate(GOAL_CATEGORIES)},
        "category_to_scene_annotation_category_id": {c: i for i, c in enumerate(GOAL_CATEGORIES)},
    }


def episode_to_json(episode: ObjectNavEpisode, goals: list[GoalObject]) -> dict:
    """One habitat ``ObjectGoalNavEpisode``; ``goals`` are its category's goal objects (their floors go to info)."""
    return {
        "episode_id": episode.episode_id,
        "scene_id": episode.scene_id,
        "scene_dataset_config": "default",
        "additional_obj_config_paths": [],
        "start_position": list(episode.start_position),
        "start_rotation": yaw_to_quaternion(episode.start_yaw),
        "info": {
            "geodesic_distance": episode.geodesic_distance,
            "euclidean_distance": episode.euclidean_distance,
            **episode.info,
            "goal_floors": {str(g.object_id): g.floor for g in goals},
            "sgnav_episode_id": episode.episode_id,
        },
        "goals": [],
        "start_room": None,
        "shortest_paths": None,
        "object_category": episode.object_category,
    }


def goal_to_json(goal: GoalObject) -> dict:
    return {
        "position": list(goal.position),
        "radius": None,
        "object_id": goal.object_id,
        "object_name": f"{goal.category}_{goal.object_id}",
        "object_category": goal.category,
        "room_id": goal.room_id,
        "room_name": goal.room_name,
        "view_points": [
            {"agent_state": {"position": [float(v) for v in point], "rotation": IDENTITY_ROTATION}, "iou": float(score)}
            for point, score in zip(goal.view_points, goal.view_scores)
        ],
    }


def from_dataset(data: Any) -> tuple[list[ObjectNavEpisode], dict[str, list[GoalObject]]]:
    """Episodes and goals (keyed as in the file) of a dataset dict, every episode field checked.

    Raises:
        ConfigError: one line naming the first bad episode (its index and id), the field and what it must be;
            also for a dataset without episodes and for an episode id given twice.
    """
    if not isinstance(data, dict) or not isinstance(data.get("episodes"), list):
        raise ConfigError("not a habitat ObjectNav dataset: the top level must be an object with an 'episodes' list")
    if not data["episodes"]:
        raise ConfigError("the dataset holds no episodes")
    parsed = [episode_from_json(item, index) for index, item in enumerate(data["episodes"])]
    seen: set[str] = set()
    for episode, _ in parsed:
        if episode.episode_id in seen:
            raise ConfigError(f"episode id {episode.episode_id!r} is given twice; episode ids must be unique")
        seen.add(episode.episode_id)
    floors: dict[str, dict[str, int]] = {}
    for episode, goal_floors in parsed:
        floors.setdefault(goals_key(episode.scene_id, episode.object_category), {}).update(goal_floors)
    try:
        goals = {
            key: [goal_from_json(g, floors.get(key, {})) for g in objects]
            for key, objects in data.get("goals_by_category", {}).items()
        }
    except (AttributeError, KeyError, TypeError, IndexError, ValueError) as exc:
        raise ConfigError(f"goals_by_category: missing or malformed field {exc}") from None
    return [episode for episode, _ in parsed], goals


def episode_from_json(item: Any, index: int = 0) -> tuple[ObjectNavEpisode, dict[str, int]]:
    """Episode ``index`` of the file and its goals' floors (object id -> floor), every field checked."""
    where = f"episodes[{index}]"
    if not isinstance(item, dict):
        raise ConfigError(f"{where} must be an object, got {_shown(item)}")
    info = item.get("info")
    if not isinstance(info, dict):
        raise ConfigError(f"{where}: info must be an object, got {_shown(info)}")
    info = dict(info)
    episode_id = info.pop("sgnav_episode_id", item.get("episode_id"))
    if not isinstance(episode_id, (str, int)) or isinstance(episode_id, bool):
        raise ConfigError(f"{where}: episode_id must be a string or an integer, got {_shown(episode_id)}")
    where = f"{where} (id {str(episode_id)!r})"
    scene_id = item.get("scene_id")
    if not isinstance(scene_id, str) or not scene_id:
        raise ConfigError(f"{where}: scene_id must be a non-empty string, got {_shown(scene_id)}")
    category = item.get("object_category")
    if category not in GOAL_CATEGORIES:
        raise ConfigError(f"{where}: object_category {_shown(category)} is not a goal category; allowed: "
                          f"{', '.join(GOAL_CATEGORIES)}")
    x, y, z = _numbers(item.get("start_position"), 3, where, "start_position")
    rotation = _numbers(item.get("start_rotation"), 4, where, "start_rotation")
    geodesic = _number(info.pop("geodesic_distance", None), where, "info.geodesic_distance")
    if geodesic < 0:
        raise ConfigError(f"{where}: info.geodesic_distance must be >= 0 [m], got {geodesic}")
    euclidean = info.pop("euclidean_distance", None)  # informative only: NaN and null read as unknown
    if euclidean is not None and (not isinstance(euclidean, (int, float)) or isinstance(euclidean, bool)):
        raise ConfigError(f"{where}: info.euclidean_distance must be a number, got {_shown(euclidean)}")
    goal_floors = info.pop("goal_floors", {})  # read into the goals by from_dataset
    if not isinstance(goal_floors, dict) or not all(_is_integer(v) for v in goal_floors.values()):
        raise ConfigError(f"{where}: info.goal_floors must map object ids to floor numbers, got {_shown(goal_floors)}")
    episode = ObjectNavEpisode(
        episode_id=str(episode_id),
        scene_id=scene_id,
        start_position=(x, y, z),
        start_yaw=quaternion_to_yaw(list(rotation)),
        object_category=str(category),
        geodesic_distance=geodesic,
        euclidean_distance=math.nan if euclidean is None else float(euclidean),
        info=info,
    )
    return episode, {str(k): int(v) for k, v in goal_floors.items()}


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _is_integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _number(value: Any, where: str, key: str) -> float:
    if not _is_number(value):
        raise ConfigError(f"{where}: {key} must be a finite number, got {_shown(value)}")
    return float(value)


def _numbers(value: Any, count: int, where: str, key: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != count or not all(_is_number(v) for v in value):
        raise ConfigError(f"{where}: {key} must be a list of {count} finite numbers, got {_shown(value)}")
    return tuple(float(v) for v in value)


def _shown(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def goal_from_json(item: dict, floors: dict[str, int]) -> GoalObject:
    """A goal object; its floor from ``floors`` (object id -> floor, from the episodes' info), else 0."""
    points = [v["agent_state"]["position"] for v in item["view_points"]]
    return GoalObject(
        object_id=int(item["object_id"]),
        category=item["object_category"],
        position=point3(item["position"]),
        room_id=int(item["room_id"]),
        room_name=item["room_name"],
        floor=int(floors.get(str(item["object_id"]), 0)),
        view_points=np.array(points, dtype=np.float64).reshape(-1, 3),
        view_scores=np.array([v.get("iou", 1.0) for v in item["view_points"]], dtype=np.float64),
    )


def write_dataset(path: str | Path, episodes: list[ObjectNavEpisode], goals: dict[str, dict[str, list[GoalObject]]]) -> Path:
    """Write ``.json`` or, for a ``.gz`` suffix, gzipped JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(to_dataset(episodes, goals))
    if path.suffix == ".gz":
        with gzip.open(path, "wt", encoding="utf-8") as handle:
            handle.write(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def read_dataset(path: str | Path) -> tuple[list[ObjectNavEpisode], dict[str, list[GoalObject]]]:
    """The episodes and goals of a ``.json`` or ``.json.gz`` file (see :func:`from_dataset`).

    Raises:
        ConfigError: naming ``episodes_path``: the file is missing, a folder, unreadable, cut short (a
            truncated ``.gz``), not JSON, or not a valid dataset.
    """
    path = Path(path)
    shown = f"episodes_path={str(path)!r}"
    if path.is_dir():
        raise ConfigError(f"{shown} is a folder; give a habitat ObjectNav .json or .json.gz file")
    if not path.is_file():
        raise ConfigError(f"{shown} does not exist; give a habitat ObjectNav .json or .json.gz")
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rt", encoding="utf-8") as handle:
                data = json.load(handle)
        else:
            data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, EOFError, ValueError) as exc:  # EOFError: a .gz cut short; ValueError: JSON, UTF-8
        raise ConfigError(f"{shown} is not readable JSON: {exc}") from None
    try:
        return from_dataset(data)
    except ConfigError as exc:
        raise ConfigError(f"{shown}: {exc}") from None


def read_episodes(path: str | Path) -> list[ObjectNavEpisode]:
    return read_dataset(path)[0]


def run_export_command(args: list[str]) -> int:
    """``sgnav episodes``: write the episodes of a configured split as a habitat ObjectNav dataset."""
    import argparse

    from sgnav.errors import SgnavError

    from .config import ProcHouseConfig
    from .env import ProcHouseEnv

    parser = argparse.ArgumentParser(prog="sgnav episodes", description="Export proc_house episodes (habitat format).")
    parser.add_argument("--split", default="val", help="train, val or test")
    parser.add_argument("--seed", type=int, default=0, help="env seed (selects the houses of the split)")
    parser.add_argument("--houses", type=int, default=10, help="number of houses")
    parser.add_argument("--per-house", type=int, default=5, help="episodes per house")
    parser.add_argument("--out", default="runs/episodes/val.json.gz", help="output .json or .json.gz")
    options = parser.parse_args(args)
    if options.split not in ("train", "val", "test"):
        raise SgnavError(f"--split={options.split!r} is not allowed; choose one of: train, val, test")
    try:
        config = ProcHouseConfig(seed=options.seed, split=options.split, num_houses=options.houses,
                                 episodes_per_house=options.per_house)
    except ValueError as exc:
        raise SgnavError(str(exc)) from None
    env = ProcHouseEnv(config)
    path = env.export_habitat(options.out)
    print(f"wrote {len(env.episodes())} episodes to {path}; use them with env.episodes_path={path}")
    return 0
