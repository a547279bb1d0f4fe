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

import numpy as np

from sgnav.errors import ConfigError
from sgnav.types import GOAL_CATEGORIES

from .episodes import GoalObject, ObjectNavEpisode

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


def from_dataset(data: dict) -> tuple[list[ObjectNavEpisode], dict[str, list[GoalObject]]]:
    """Episodes and goals (keyed as in the file) of a dataset dict."""
    try:
        floors: dict[str, dict[str, int]] = {}
        for item in data["episodes"]:
            key = goals_key(item["scene_id"], item["object_category"])
            floors.setdefault(key, {}).update((item.get("info") or {}).get("goal_floors", {}))
        episodes = [episode_from_json(e) for e in data["episodes"]]
        goals = {
            key: [goal_from_json(g, floors.get(key, {})) for g in objects]
            for key, objects in data.get("goals_by_category", {}).items()
        }
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise ConfigError(f"not a habitat ObjectNav dataset: missing or malformed field {exc}") from None
    return episodes, goals


def episode_from_json(item: dict) -> ObjectNavEpisode:
    info = dict(item["info"])
    info.pop("goal_floors", None)  # read into the goals by from_dataset
    return ObjectNavEpisode(
        episode_id=str(info.pop("sgnav_episode_id", item["episode_id"])),
        scene_id=item["scene_id"],
        start_position=tuple(float(v) for v in item["start_position"]),
        start_yaw=quaternion_to_yaw(item["start_rotation"]),
        object_category=item["object_category"],
        geodesic_distance=float(info.pop("geodesic_distance")),
        euclidean_distance=float(info.pop("euclidean_distance", math.nan)),
        info=info,
    )


def goal_from_json(item: dict, floors: dict[str, int]) -> GoalObject:
    """A goal object; its floor from ``floors`` (object id -> floor, from the episodes' info), else 0."""
    points = [v["agent_state"]["position"] for v in item["view_points"]]
    return GoalObject(
        object_id=int(item["object_id"]),
        category=item["object_category"],
        position=tuple(float(v) for v in item["position"]),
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
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"episodes_path={str(path)!r} does not exist; give a habitat ObjectNav .json or .json.gz")
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt", encoding="utf-8") as handle:
            data = json.load(handle)
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"episodes_path={str(path)!r} is not readable JSON: {exc}") from None
    return from_dataset(data)


def read_episodes(path: str | Path) -> list[ObjectNavEpisode]:
    return read_dataset(path)[0]


def run_export_command(args: list[str]) -> int:
    """``sgnav episodes``: write the episodes of a configured split as a habitat ObjectNav dataset."""
    import argparse

    from sgnav.errors import SgnavError

    from .config import ProcHouseConfig
    from .env import ProcHouseEnv

    parser = argparse.ArgumentParser(prog="sgnav episodes", description="Export proc_house episodes (habitat format).")
    parser.add_argument("--split", default="val", help="val or test")
    parser.add_argument("--seed", type=int, default=0, help="env seed (selects the houses of the split)")
    parser.add_argument("--houses", type=int, default=10, help="number of houses")
    parser.add_argument("--per-house", type=int, default=5, help="episodes per house")
    parser.add_argument("--out", default="runs/episodes/val.json.gz", help="output .json or .json.gz")
    options = parser.parse_args(args)
    if options.split not in ("val", "test"):
        raise SgnavError(f"--split={options.split!r} is not allowed; choose one of: val, test")
    try:
        config = ProcHouseConfig(seed=options.seed, split=options.split, num_houses=options.houses,
                                 episodes_per_house=options.per_house)
    except ValueError as exc:
        raise SgnavError(str(exc)) from None
    env = ProcHouseEnv(config)
    path = env.export_habitat(options.out)
    print(f"wrote {len(env.episodes())} episodes to {path}; use them with env.episodes_path={path}")
    return 0
