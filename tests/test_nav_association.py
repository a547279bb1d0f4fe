"""Object association (one node per object across poses) and the ``sim_semantic`` detector's noise model."""

import numpy as np
import pytest

from sgnav.association import AssociationConfig, ObjectMap
from sgnav.errors import ConfigError
from sgnav.schema import validate_config
from sgnav.testing import Box, BoxWorld, BoxWorldEnv, room
from sgnav.types import CameraIntrinsics, EpisodeInfo, Pose
from sgnav_plugins.sim_semantic import SimSemanticConfig, SimSemanticDetector, lookalike_category, miss_probability

CHAIR = Box((2.0, 0.0, 2.0), (2.5, 0.9, 2.5), "chair", 7)
OTHER_CHAIR = Box((4.5, 0.0, 2.0), (5.0, 0.9, 2.5), "chair", 8)
SOFA = Box((0.5, 0.0, 0.3), (2.0, 0.8, 1.0), "sofa", 9)


def world_env(pose, boxes=(CHAIR,)):
    env = BoxWorldEnv(
        BoxWorld(room(6.0, 6.0) + list(boxes)), pose, intrinsics=CameraIntrinsics.from_hfov(128, 96, 79.0)
    )
    return env


def observe(env, pose, step):
    env.pose, env.step_count, env.stopped = pose, step, False
    return env.observe(False)


def ground_truth_detector():
    detector = SimSemanticDetector(SimSemanticConfig(noise="off"), seed=0)
    detector.reset(EpisodeInfo("e", "s", "chair"))
    return detector


def look_at(x, z, target=(2.25, 2.25)):
    return Pose((x, 0.0, z), float(np.arctan2(-(target[0] - x), -(target[1] - z))))


def test_one_chair_seen_from_several_poses_stays_one_node():
    poses = [look_at(2.25, 4.5), look_at(4.3, 3.8), look_at(0.6, 4.0), look_at(4.0, 0.6)]
    env = world_env(poses[0])
    detector, objects = ground_truth_detector(), ObjectMap()
    for step, pose in enumerate(poses):
        obs = observe(env, pose, step)
        objects.update(detector.detect(obs), obs, floor=0)
    chairs = objects.nodes_of("chair")
    assert len(chairs) == 1
    chair = chairs[0]
    assert chair.num_detections == 4 and chair.frames == [0, 1, 2, 3]
    np.testing.assert_allclose(chair.center[[0, 2]], [2.25, 2.25], atol=0.12)
    assert chair.extent_min[1] >= -0.05 and chair.extent_max[1] == pytest.approx(0.9, abs=0.06)
    assert chair.confidence == pytest.approx(4.0)
    assert objects.version == 4


def test_two_chairs_stay_two_nodes_and_version_only_moves_on_change():
    pose = Pose((3.5, 0.0, 5.2), 0.0)
    env = world_env(pose, boxes=(CHAIR, OTHER_CHAIR))
    detector, objects = ground_truth_detector(), ObjectMap()
    obs = observe(env, pose, 0)
    objects.update(detector.detect(obs), obs, floor=0)
    assert len(objects.nodes_of("chair")) == 2
    version = objects.version
    assert objects.update([], obs, floor=0) == []
    assert objects.version == version
    # the same chair on another floor is another node
    objects.update(detector.detect(obs), obs, floor=1)
    assert len(objects.nodes_of("chair", floor=1)) == 2 and len(objects.nodes) == 4


def test_ground_truth_detector_reports_every_visible_instance():
    pose = Pose((3.0, 0.0, 5.0), 0.0)
    env = world_env(pose, boxes=(CHAIR, OTHER_CHAIR, SOFA))
    detections = ground_truth_detector().detect(observe(env, pose, 0))
    assert sorted(d.category for d in detections) == ["chair", "chair", "sofa"]
    assert all(d.confidence == 1.0 for d in detections)
    for d in detections:
        assert d.mask.sum() >= 30 and (env.observe(False).semantic[d.mask] == d.instance_hint).all()


def test_noise_misses_far_and_small_instances_more_often():
    config = SimSemanticConfig()
    assert miss_probability(5000, 1.0, config) < miss_probability(5000, 4.5, config)
    assert miss_probability(5000, 1.0, config) < miss_probability(40, 1.0, config)
    assert miss_probability(10, 20.0, config) == 0.95


def test_noisy_detector_is_reproducible_and_produces_false_positives():
    pose = Pose((3.0, 0.0, 5.0), 0.0)
    env = world_env(pose, boxes=(CHAIR, OTHER_CHAIR, SOFA))
    obs = observe(env, pose, 0)
    config = SimSemanticConfig(confusion_rate=0.5, spurious_rate=0.5)
    runs = []
    for _ in range(2):
        detector = SimSemanticDetector(config, seed=3)
        detector.reset(EpisodeInfo("e", "s", "chair"))
        runs.append([[(d.category, round(d.confidence, 6)) for d in detector.detect(obs)] for _ in range(40)])
    assert runs[0] == runs[1]
    flat = [c for frame in runs[0] for c in frame]
    assert any(category == "bed" for category, _ in flat)  # a sofa confused for a bed
    assert len(flat) > 40 * 3 * 0.5  # spurious detections on top of the (mostly detected) objects
    assert all(0.05 <= confidence <= 1.0 for _, confidence in flat)


def test_lookalikes_are_fixed_per_scene_and_instance():
    config = SimSemanticConfig(lookalike_rate=0.5)
    labels = [lookalike_category(0, "scene", i, config) for i in range(200)]
    assert labels == [lookalike_category(0, "scene", i, config) for i in range(200)]
    assert 60 < sum(label is not None for label in labels) < 140
    assert {label for label in labels if label} <= set(config.goal_categories)


def test_noise_switch_accepts_yaml_off_and_rejects_other_values():
    assert validate_config(SimSemanticConfig, {"noise": False}, "detector").noise == "off"
    assert validate_config(SimSemanticConfig, {"noise": "off"}, "detector").noise == "off"
    with pytest.raises(ConfigError, match="noise"):
        validate_config(SimSemanticConfig, {"noise": "loud"}, "detector")
    with pytest.raises(ConfigError, match="spurious_rate"):
        validate_config(SimSemanticConfig, {"spurious_rate": 1.5}, "detector")
    with pytest.raises(ConfigError, match="match_distance"):
        validate_config(AssociationConfig, {"match_distance": -1.0}, "agent.association")
