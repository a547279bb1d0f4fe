"""The proc_house env: config validation, actions, observations, determinism, ground truth."""

import math

import numpy as np
import pytest

from sgnav.errors import ConfigError
from sgnav.interfaces import Env
from sgnav.schema import validate_config
from sgnav.types import Action
from sgnav_plugins.proc_house.config import MAX_HOUSES, MAX_SEED
from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv, house_plan, house_seed_of, parse_scene_id

SMALL = dict(num_houses=3, episodes_per_house=3, min_floors=2, max_floors=2)


@pytest.fixture(scope="module")
def env():
    return ProcHouseEnv(ProcHouseConfig(**SMALL))


def test_is_an_env(env):
    assert isinstance(env, Env)
    assert len(env.episodes()) == 9


@pytest.mark.parametrize(
    "values, bad",
    [({"min_floors": 0}, "min_floors=0"), ({"max_floors": 9}, "max_floors=9"), ({"width": 4}, "width=4"),
     ({"min_depth": 6.0}, "min_depth=6.0"), ({"multi_floor_share": 1.5}, "multi_floor_share=1.5"),
     ({"split": "holdout"}, "split"), ({"seed": -1}, "seed=-1: must be 0 to 2147483647"),
     ({"seed": MAX_SEED + 1}, "seed=2147483648: must be 0 to 2147483647"),
     ({"table_noise": 1.0}, "table_noise=1.0: must be in")],
)
def test_bad_config_values_give_one_line_errors(values, bad):
    with pytest.raises(ConfigError, match=bad) as info:
        validate_config(ProcHouseConfig, values, "env")
    assert "\n" not in str(info.value)


def test_bad_action_names_the_valid_ones(env):
    env.reset(env.episodes()[0].episode_id)
    with pytest.raises(ValueError, match="move_forward"):
        env.step("jump")
    with pytest.raises(ValueError, match="turn_left"):
        env.step(17)


def test_observation_contents(env):
    obs = env.reset(env.episodes()[0].episode_id)
    config = env.config
    assert obs.rgb.shape == (config.height, config.width, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (config.height, config.width) and obs.depth.dtype == np.float32
    valid = obs.depth[obs.depth > 0]
    assert valid.min() >= config.min_depth and valid.max() <= config.max_depth
    assert obs.semantic.dtype == np.int32
    assert set(obs.semantic_categories) == set(np.unique(obs.semantic)) - {0}
    assert obs.intrinsics.fx == pytest.approx((config.width / 2) / math.tan(math.radians(config.hfov) / 2))
    assert obs.gps.tolist() == [0.0, 0.0] and obs.compass == pytest.approx(0.0)
    assert obs.pose.camera_height == config.camera_height


def test_turns_and_moves_follow_habitat_conventions(env):
    obs = env.reset(env.episodes()[1].episode_id)
    start_yaw = obs.pose.yaw
    obs = env.step(Action.TURN_LEFT)
    assert obs.compass == pytest.approx(math.radians(30))
    assert obs.pose.yaw == pytest.approx(math.remainder(start_yaw + math.radians(30), 2 * math.pi))
    obs = env.step("look_down")
    assert obs.pose.pitch == pytest.approx(-math.radians(30))
    for _ in range(11):
        obs = env.step(Action.TURN_LEFT)  # back to the start heading
    for _ in range(20):
        obs = env.step(Action.MOVE_FORWARD)
        if not obs.collided:
            break
    if not obs.collided:  # moved straight ahead from the start: gps = (forward, right) = (0.25, 0)
        np.testing.assert_allclose(obs.gps, [0.25, 0.0], atol=1e-5)


def test_same_seed_same_episodes_and_frames():
    a, b = ProcHouseEnv(ProcHouseConfig(**SMALL)), ProcHouseEnv(ProcHouseConfig(**SMALL))
    assert a.objectnav_episodes() == b.objectnav_episodes()
    rng = np.random.default_rng(3)
    actions = rng.integers(1, 6, size=25)
    episode_id = a.episodes()[2].episode_id
    obs_a, obs_b = a.reset(episode_id), b.reset(episode_id)
    for action in actions:
        obs_a, obs_b = a.step(int(action)), b.step(int(action))
    np.testing.assert_array_equal(obs_a.rgb, obs_b.rgb)
    np.testing.assert_array_equal(obs_a.depth, obs_b.depth)
    np.testing.assert_array_equal(obs_a.semantic, obs_b.semantic)
    assert obs_a.pose == obs_b.pose


def test_splits_are_disjoint():
    val = ProcHouseEnv(ProcHouseConfig(num_houses=2, episodes_per_house=1))
    test = ProcHouseEnv(ProcHouseConfig(num_houses=2, episodes_per_house=1, split="test"))
    assert not {e.scene_id for e in val.episodes()} & {e.scene_id for e in test.episodes()}


def test_val_and_test_house_seeds_never_coincide():
    """Config seeds sampled in 0..10^6 (plus the ends of the range and the pairs that collided when house seeds
    were ``split base + seed * 10^4 + index``), house indices in 0..MAX_HOUSES - 1: no house seed is in both
    splits, and none repeats within a split."""
    rng = np.random.default_rng(0)
    pairs = set(zip(rng.integers(0, 10**6 + 1, 20_000).tolist(), rng.integers(0, MAX_HOUSES, 20_000).tolist()))
    pairs |= {(seed, index) for seed in (0, 1, 100_000, 10**6, MAX_SEED) for index in (0, 1, MAX_HOUSES - 1)}
    val = {house_seed_of("val", seed, index) for seed, index in pairs}
    test = {house_seed_of("test", seed, index) for seed, index in pairs}
    assert len(val) == len(test) == len(pairs)
    assert not val & test


def test_house_seeds_are_a_stable_hash_of_split_seed_and_index():
    """blake2b, not Python's per-process ``hash``: the same houses in every process and on every machine."""
    assert house_seed_of("val", 0, 0) == 308495031835817426
    assert house_seed_of("test", 0, 0) == 6101135821983221365
    assert house_plan(ProcHouseConfig(seed=0, split="val", max_floors=1), 1) == (682534598774978558, 1)


def test_the_multi_floor_split_has_only_cross_floor_episodes_in_multi_floor_houses():
    env = ProcHouseEnv(ProcHouseConfig(num_houses=10, episodes_per_house=4, min_floors=2, multi_floor_share=1.0,
                                       cross_floor_share=1.0))
    episodes = env.objectnav_episodes()
    assert len(episodes) >= 30  # (with the fallback of a share below 1, one of these 10 houses had a same-floor one)
    assert all(e.info["cross_floor"] and e.info["goal_floor"] != e.info["start_floor"] for e in episodes)
    assert all(parse_scene_id(e.scene_id)[1] >= 2 for e in episodes)


def test_strict_cross_floor_episodes_have_no_goal_on_their_start_floor():
    """The nearest goal elsewhere is not enough: with ``strict_cross_floor`` the category is absent from the start
    floor (some nearest-kind episodes of the same houses have it there too), and the row says which kind."""
    houses = dict(num_houses=10, episodes_per_house=4, min_floors=2, multi_floor_share=1.0, cross_floor_share=1.0)
    nearest = ProcHouseEnv(ProcHouseConfig(**houses)).objectnav_episodes()
    assert any(e.info["goal_on_start_floor"] for e in nearest)
    env = ProcHouseEnv(ProcHouseConfig(**houses, strict_cross_floor=True, max_steps=1))
    strict = env.objectnav_episodes()
    assert len(strict) >= 30 and all(e.info["cross_floor"] and not e.info["goal_on_start_floor"] for e in strict)
    for episode in strict:
        world = env.world(episode.scene_id)
        assert all(g.floor != episode.info["start_floor"] for g in world.fields.goals[episode.object_category])
    env.reset(strict[0].episode_id)
    env.step(Action.TURN_LEFT)
    assert env.episode_metrics().extra["goal_on_start_floor"] == 0


def test_episode_ends_on_stop_and_budget(env):
    env.reset(env.episodes()[0].episode_id)
    assert env.step(Action.STOP).done
    with pytest.raises(RuntimeError, match="over"):
        env.step(Action.TURN_LEFT)
    short = ProcHouseEnv(ProcHouseConfig(**SMALL, max_steps=3), episodes=env.objectnav_episodes()[:1])
    short.reset(short.episodes()[0].episode_id)
    observations = [short.step(Action.TURN_LEFT) for _ in range(3)]
    assert [o.done for o in observations] == [False, False, True]
    metrics = short.episode_metrics()
    assert not metrics.success and metrics.steps == 3 and metrics.spl == 0.0


def test_ground_truth(env):
    obs = env.reset(env.episodes()[0].episode_id)
    truth = env.ground_truth()
    room = truth.room_at(obs.pose.position)
    assert room is not None and room.floor == env.episode.info["start_floor"]
    for obj in truth.objects[:10]:
        probe = (float(obj.center[0]), truth.floors[obj.floor].base_height, float(obj.center[2]))
        assert truth.room_at(probe).room_id == obj.room_id
    assert truth.navigable.shape[0] == len(truth.floors) == 2
    assert truth.grid.resolution == pytest.approx(0.05)
    assert len(truth.goal_view_points) > 0
    assert truth.distance_to_goal(obs.pose.position) == pytest.approx(env.episode.geodesic_distance)
    assert {s.stair_id for s in truth.stairs} <= set(truth.house.categories())
    assert all(truth.house.categories()[s.stair_id] == "stairs" for s in truth.stairs)


def test_stairs_are_seen_as_semantic_instances(env):
    env.reset(env.episodes()[0].episode_id)
    truth = env.ground_truth()
    stair = truth.stairs[0]
    world = env.world(env.episode.scene_id)
    eye = stair.bottom + [0.0, env.config.camera_height, 0.0]
    toward = stair.top - stair.bottom
    yaw = math.atan2(-toward[0], -toward[2])
    frame = world.renderer.render(eye, yaw, 0.0, stair.from_floor)
    assert stair.stair_id in set(np.unique(frame.semantic))
