"""Habitat ObjectNav JSON export/import and the ``sgnav house`` picture."""

import math

import pytest
from PIL import Image

from sgnav.errors import ConfigError
from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv
from sgnav_plugins.proc_house.habitat_json import read_dataset
from sgnav_plugins.proc_house.viz import run_house_command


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
    for episode in original:
        key = f"{episode.scene_id.split('/')[-1]}_{episode.object_category}"
        made = env.world(episode.scene_id).goals[episode.object_category]
        assert [g.object_id for g in goals[key]] == [g.object_id for g in made]
        assert all((a.view_points == b.view_points).all() for a, b in zip(goals[key], made))
    reloaded = ProcHouseEnv(ProcHouseConfig(episodes_path=str(path)))
    assert [e.episode_id for e in reloaded.episodes()] == [e.episode_id for e in env.episodes()]
    obs = reloaded.reset(reloaded.episodes()[0].episode_id)
    assert obs.pose.position == original[0].start_position


def test_missing_episodes_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        ProcHouseEnv(ProcHouseConfig(episodes_path=str(tmp_path / "nope.json.gz")))


def test_house_command_writes_a_png(tmp_path):
    out = tmp_path / "house.png"
    assert run_house_command(["--seed", "4", "--floors", "2", "--episode", "0", "--width", "96", "--height", "72",
                              "--out", str(out)]) == 0
    image = Image.open(out)
    assert image.width > 300 and image.height > 300


def test_episodes_command_exports_a_readable_dataset(tmp_path):
    from sgnav_plugins.proc_house.habitat_json import run_export_command

    out = tmp_path / "val.json.gz"
    assert run_export_command(["--houses", "1", "--per-house", "2", "--out", str(out)]) == 0
    episodes, goals = read_dataset(out)
    assert len(episodes) == 2 and goals
