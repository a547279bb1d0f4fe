"""An episodes file is checked when the env reads it, before any episode runs: its fields, categories and scene
ids, and each episode against the house it names (the category is there, the start is navigable, the stored
geodesic distance is the env's). Every refusal is one line naming the file and the episode."""

from __future__ import annotations

import copy
import json

import pytest

from sgnav.errors import ConfigError
from sgnav_plugins.proc_house.config import ProcHouseConfig
from sgnav_plugins.proc_house.env import ProcHouseEnv


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> dict:
    """Two houses, two episodes each, as written by ``sgnav episodes``."""
    path = ProcHouseEnv(ProcHouseConfig(num_houses=2, episodes_per_house=2)).export_habitat(
        tmp_path_factory.mktemp("episodes") / "val.json"
    )
    return json.loads(path.read_text())


def read(tmp_path, data) -> ProcHouseEnv:
    path = tmp_path / "episodes.json"
    path.write_text(json.dumps(data))
    return ProcHouseEnv(ProcHouseConfig(episodes_path=str(path)))


def changed(dataset: dict, index: int, **fields) -> dict:
    data = copy.deepcopy(dataset)
    episode = data["episodes"][index]
    for key, value in fields.items():
        target, _, leaf = key.rpartition("__")
        (episode[target] if target else episode)[leaf] = value
    return data


def test_a_file_written_by_the_env_passes(tmp_path, dataset):
    assert [e.episode_id for e in read(tmp_path, dataset).episodes()] == [
        "val_0_0000_00", "val_0_0000_01", "val_0_0001_00", "val_0_0001_01"
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"object_category": "unicorn"}, r"episodes\[1\] \(id 'val_0_0000_01'\): object_category 'unicorn' is not"),
        ({"start_position": [0.0, 1.0]}, r"start_position must be a list of 3 finite numbers, got \[0.0, 1.0\]"),
        ({"start_rotation": [0, 0, 0, True]}, r"start_rotation must be a list of 4 finite numbers"),
        ({"info__geodesic_distance": "far"}, r"info.geodesic_distance must be a finite number, got 'far'"),
        ({"info__geodesic_distance": -1.0}, r"info.geodesic_distance must be >= 0"),
        ({"info": None}, r"episodes\[1\]: info must be an object, got None"),
        ({"scene_id": 7}, r"scene_id must be a non-empty string, got 7"),
        ({"info__goal_floors": {"3": "ground"}}, r"info.goal_floors must map object ids to floor numbers"),
        ({"info__sgnav_episode_id": "val_0_0000_00"}, r"episode id 'val_0_0000_00' is given twice"),
    ],
)
def test_a_malformed_episode_is_refused_naming_it_and_the_field(tmp_path, dataset, fields, message):
    with pytest.raises(ConfigError, match=message) as refused:
        read(tmp_path, changed(dataset, 1, **fields))
    assert str(refused.value).startswith(f"episodes_path='{tmp_path / 'episodes.json'}': ")


@pytest.mark.parametrize(
    ("scene_id", "message"),
    [
        ("hm3d/00800-TEEsavR23oF", "is not a proc_house scene"),
        ("proc_house/12_9f", "9 floors; a house has 1 to 5"),
        ("proc_house/12_1f_t1.5", r"table noise 1.5 is not in \[0, 1\)"),
    ],
)
def test_a_scene_id_that_names_no_house_is_refused(tmp_path, dataset, scene_id, message):
    with pytest.raises(ConfigError, match=message):
        read(tmp_path, changed(dataset, 0, scene_id=scene_id))


def test_a_stored_geodesic_distance_off_the_envs_is_refused_with_the_episode_id(tmp_path, dataset):
    stored = dataset["episodes"][3]["info"]["geodesic_distance"]
    data = changed(dataset, 3, info__geodesic_distance=stored + 0.5)
    with pytest.raises(ConfigError, match=rf"episode 'val_0_0001_01': its stored geodesic distance {stored + 0.5:.2f} m "
                                          rf"is not the {stored:.2f} m of proc_house/"):
        read(tmp_path, data)
    read(tmp_path, changed(dataset, 3, info__geodesic_distance=stored + 0.01))  # within the tolerance


def test_an_episode_moved_to_another_valid_house_is_refused(tmp_path, dataset):
    """The failure the check exists for: a scene id naming another house ran silently in that house."""
    other_house = dataset["episodes"][2]["scene_id"]
    assert other_house != dataset["episodes"][0]["scene_id"]
    with pytest.raises(ConfigError, match=r"': episode 'val_0_0000_00': (its stored geodesic|start .* is not navigable|"
                                          r"no reachable)"):
        read(tmp_path, changed(dataset, 0, scene_id=other_house))


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ({"episodes": []}, "the dataset holds no episodes"),
        ([{"episode_id": "0"}], "the top level must be an object with an 'episodes' list"),
        ("{", "is not readable JSON"),
    ],
)
def test_an_empty_or_shapeless_file_is_refused(tmp_path, content, message):
    path = tmp_path / "episodes.json"
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    with pytest.raises(ConfigError, match=message):
        ProcHouseEnv(ProcHouseConfig(episodes_path=str(path)))


def test_a_folder_given_as_the_episodes_file_is_called_a_folder(tmp_path):
    with pytest.raises(ConfigError, match=r"is a folder; give a habitat ObjectNav .json or .json.gz file"):
        ProcHouseEnv(ProcHouseConfig(episodes_path=str(tmp_path)))
