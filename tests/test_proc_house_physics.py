"""Collisions, geodesic distances and rendered depth, each checked against an independent computation."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sgnav.types import Action
from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv


@pytest.fixture(scope="module")
def env():
    return ProcHouseEnv(ProcHouseConfig(num_houses=4, episodes_per_house=4, multi_floor_share=0.75, width=161,
                                        height=121))


def penetrating_boxes(scene, position, radius, climb, agent_height):
    """Boxes that reach into the agent's body (a disc of ``radius`` from ``y + climb`` to ``y + agent_height``)."""
    x, y, z = position
    gap_x = np.maximum(np.maximum(scene.lo[:, 0] - x, x - scene.hi[:, 0]), 0.0)
    gap_z = np.maximum(np.maximum(scene.lo[:, 2] - z, z - scene.hi[:, 2]), 0.0)
    in_body = (scene.lo[:, 1] < y + agent_height) & (scene.hi[:, 1] > y + climb + 1e-6)
    return np.flatnonzero(in_body & (np.hypot(gap_x, gap_z) < radius))


def supported(scene, position):
    """Some walkable top lies exactly at the feet."""
    x, y, z = position
    under = (scene.lo[:, 0] <= x) & (x <= scene.hi[:, 0]) & (scene.lo[:, 2] <= z) & (z <= scene.hi[:, 2])
    return bool(np.any(scene.support & under & (np.abs(scene.hi[:, 1] - y) < 1e-6)))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(episode=st.integers(0, 15), actions=st.lists(st.sampled_from([1, 1, 1, 2, 3, 4, 5]), min_size=20, max_size=80))
def test_random_walks_never_enter_walls_or_objects(env, episode, actions):
    episodes = env.episodes()
    env.reset(episodes[episode % len(episodes)].episode_id)
    scene = env.world(env.episode.scene_id).house.scene
    config = env.config
    for action in actions:
        obs = env.step(action)
        position = obs.pose.position
        assert len(penetrating_boxes(scene, position, config.agent_radius, config.max_climb, config.agent_height)) == 0
        assert supported(scene, position)


def test_collisions_block_and_are_counted(env):
    env.reset(env.episodes()[0].episode_id)
    collisions = 0
    for _ in range(200):  # walk straight until something stops us
        before = env.position
        obs = env.step(Action.MOVE_FORWARD)
        if obs.collided:
            collisions += 1
            assert obs.pose.position == before  # no sliding
            break
    assert collisions == 1 and env.episode_metrics().collisions == 1


def test_every_episode_is_solvable_and_geodesic_exceeds_euclidean(env):
    episodes = env.objectnav_episodes()
    assert any(e.info["cross_floor"] for e in episodes)
    for episode in episodes:
        config = env.config
        assert config.min_geodesic <= episode.geodesic_distance <= config.max_geodesic
        assert episode.geodesic_distance >= episode.euclidean_distance - 1e-6
        env.reset(episode.episode_id)
        truth = env.ground_truth()
        start = episode.start_position
        # a field from the start (a second, independent Dijkstra run) to every view point
        pairwise = np.array([truth.geodesic_distance(point, start) for point in truth.goal_view_points])
        reachable = np.isfinite(pairwise)
        euclidean = np.linalg.norm(truth.goal_view_points - start, axis=1)
        assert np.all(pairwise[reachable] >= euclidean[reachable] - 1e-6)
        assert pairwise.min() == pytest.approx(episode.geodesic_distance, abs=0.15)


def test_centre_depth_matches_an_independent_ray_box_intersection(env):
    rng = np.random.default_rng(0)
    checked = 0
    for episode in env.episodes()[:8]:
        obs = env.reset(episode.episode_id)
        scene = env.world(env.episode.scene_id).house.scene
        for action in rng.integers(1, 6, size=12):
            obs = env.step(int(action))
            yaw, pitch = obs.pose.yaw, obs.pose.pitch
            direction = np.array([-math.sin(yaw) * math.cos(pitch), math.sin(pitch), -math.cos(yaw) * math.cos(pitch)])
            eye = np.asarray(obs.pose.camera_position)
            with np.errstate(divide="ignore", invalid="ignore"):
                t0 = (scene.lo - eye) / direction
                t1 = (scene.hi - eye) / direction
            t_near = np.nanmax(np.minimum(t0, t1), axis=1)
            t_far = np.nanmin(np.maximum(t0, t1), axis=1)
            hits = (t_near <= t_far) & (t_far > 0)
            distance = float(np.min(np.maximum(t_near[hits], 0.0)))  # unit direction: distance = z-depth
            centre = obs.depth[obs.depth.shape[0] // 2, obs.depth.shape[1] // 2]
            if obs.min_depth <= distance <= obs.max_depth:
                assert centre == pytest.approx(distance, rel=1e-4, abs=1e-4)
                checked += 1
            else:
                assert centre == 0.0
    assert checked > 20


def test_object_tops_are_seen_from_above(env):
    """Looking straight down from just below the ceiling over an object: the centre pixel shows the highest top
    below the camera (found here by scanning the boxes), at the matching z-depth; mostly the object itself."""
    checked = 0
    for episode in env.episodes()[::4]:
        env.reset(episode.episode_id)
        world = env.world(env.episode.scene_id)
        scene = world.house.scene
        for obj in world.house.objects[:15]:
            x, _, z = obj.center
            floor = world.house.floors[obj.floor]
            eye_y = floor.base_height + floor.wall_height - 0.05
            column = (scene.lo[:, 0] <= x) & (x <= scene.hi[:, 0]) & (scene.lo[:, 2] <= z) & (z <= scene.hi[:, 2])
            below = np.flatnonzero(column & (scene.hi[:, 1] < eye_y))
            first = below[np.argmax(scene.hi[below, 1])]
            if eye_y - scene.hi[first, 1] < env.config.min_depth:
                continue
            frame = world.renderer.render(np.array([x, eye_y, z]), 0.3, -math.pi / 2, obj.floor)
            rows, cols = frame.depth.shape
            assert frame.semantic[rows // 2, cols // 2] == scene.instance[first]
            assert frame.depth[rows // 2, cols // 2] == pytest.approx(eye_y - scene.hi[first, 1], abs=1e-4)
            checked += int(scene.instance[first] == obj.object_id)
    assert checked >= 10
