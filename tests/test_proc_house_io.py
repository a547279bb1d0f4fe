"""Habitat ObjectNav JSON export/import and the ``sgnav house`` picture."""

import dataclasses
import json
import math

import numpy as np
import pytest
from PIL import Image

from sgnav.errors import ConfigError
from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv
from sgnav_plugins.proc_house.episodes import GoalObject
from sgnav_plugins.proc_house.habitat_json import goals_key, read_dataset
from sgnav_plugins.proc_house.house import generate_house
from sgnav_plugins.proc_house.priors import prior_correlation
from sgnav_plugins.proc_house.tables import GENERATOR_TABLES
from sgnav_plugins.proc_house.viz import run_house_command


def assert_same_goal(read: GoalObject, made: GoalObject) -> None:
    """Every field equal: id, category, position, room id and name, floor, view points and their scores."""
    for field in dataclasses.fields(GoalObject):
        value, expected = getattr(read, field.name), getattr(made, field.name)
        if isinstance(expected, np.ndarray):
            np.testing.assert_array_equal(value, expected, err_msg=field.name)
        else:
            assert value == expected and type(value) is type(expected), field.name


@pytest.mark.parametrize("suffix", [".json", ".json.gz"])
def test_habitat_json_reads_back_identically(tmp_path, suffix):
    config = ProcHouseConfig(num_houses=2, episodes_per_house=3, min_floors=2, max_floors=2)
    env = ProcHouseEnv(config)
    path = env.export_habitat(tmp_path / f"val{suffix}")
    episodes, goals = read_dataset(path)
    original = env.objectnav_episodes()
    assert len(episodes) == len(original)
    for read, made in zip(episodes, original):
        assert math.isclose(read.start_yaw, made.start_yaw, abs_tol=1e-12)
        read.start_yaw = made.start_yaw
        assert read == made
    made_goals = {
        goals_key(scene, category): env.world(scene).goals[category]
        for scene, category in {(e.scene_id, e.object_category) for e in original}
    }
    assert goals.keys() == made_goals.keys()
    for key, made in made_goals.items():
        assert len(goals[key]) == len(made)
        for read, goal in zip(goals[key], made):
            assert_same_goal(read, goal)
    reloaded = ProcHouseEnv(ProcHouseConfig(episodes_path=str(path)))
    assert [e.episode_id for e in reloaded.episodes()] == [e.episode_id for e in env.episodes()]
    obs = reloaded.reset(reloaded.episodes()[0].episode_id)
    assert obs.pose.position == original[0].start_position


HABITAT_EPISODE_FIELDS = {"episode_id", "scene_id", "scene_dataset_config", "additional_obj_config_paths",
                          "start_position", "start_rotation", "info", "goals", "start_room", "shortest_paths",
                          "object_category"}
HABITAT_GOAL_FIELDS = {"position", "radius", "object_id", "object_name", "object_category", "room_id", "room_name",
                       "view_points"}


def test_the_export_writes_only_fields_habitat_lab_objectnav_classes_take(tmp_path):
    """Goal floors, cross-floor flags and sgnav's episode ids ride in the episodes' info (read back above)."""
    env = ProcHouseEnv(ProcHouseConfig(num_houses=1, episodes_per_house=3, min_floors=2, max_floors=2))
    data = json.loads(env.export_habitat(tmp_path / "val.json").read_text())
    assert set(data) == {"episodes", "goals_by_category", "category_to_task_category_id",
                         "category_to_scene_annotation_category_id"}
    for episode in data["episodes"]:
        assert set(episode) == HABITAT_EPISODE_FIELDS
        assert {"start_floor", "goal_floor", "cross_floor", "goal_floors", "sgnav_episode_id"} <= set(episode["info"])
        assert goals_key(episode["scene_id"], episode["object_category"]) in data["goals_by_category"]
    for goals in data["goals_by_category"].values():
        for goal in goals:
            assert set(goal) == HABITAT_GOAL_FIELDS
            assert all(set(view) == {"agent_state", "iou"} for view in goal["view_points"])


def test_missing_episodes_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        ProcHouseEnv(ProcHouseConfig(episodes_path=str(tmp_path / "nope.json.gz")))


def test_house_command_writes_a_png_and_prints_the_prior_correlation(tmp_path, capsys):
    out = tmp_path / "house.png"
    assert run_house_command(["--seed", "4", "--floors", "2", "--episode", "0", "--width", "96", "--height", "72",
                              "--out", str(out)]) == 0
    image = Image.open(out)
    assert image.width > 300 and image.height > 300
    printed = capsys.readouterr().out
    house = generate_house(4, 2, ProcHouseConfig.table_noise)
    assert f"vs the agent's commonsense, Pearson r over 103 room-object pairs): {prior_correlation(house.tables):.3f}" in printed
    assert f"the generator's unperturbed tables: {prior_correlation(GENERATOR_TABLES):.3f}" in printed


def test_episodes_command_exports_a_readable_dataset(tmp_path):
    from sgnav_plugins.proc_house.habitat_json import run_export_command

    out = tmp_path / "val.json.gz"
    assert run_export_command(["--houses", "1", "--per-house", "2", "--out", str(out)]) == 0
    episodes, goals = read_dataset(out)
    assert len(episodes) == 2 and goals
