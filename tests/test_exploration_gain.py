"""Exploration gain on hand-made maps (rooms, closets, walls), its discount and dedup rules, and the compiled
batch proven equal to the reference on random maps."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgnav.decision.exploration import (
    cast_rays,
    exploration_gains,
    newly_seen_counts,
    rasterise_polygon,
    reference_exploration_gain,
    reference_newly_seen_counts,
    subsample_path,
)

R = 96  # the default ray length [cells]


def straight(start: tuple[int, int], end: tuple[int, int]) -> np.ndarray:
    """8-connected cells from ``start`` to ``end`` (both included)."""
    n = max(abs(end[0] - start[0]), abs(end[1] - start[1]))
    t = np.arange(n + 1) / max(n, 1)
    return np.stack([np.round(start[0] + (end[0] - start[0]) * t), np.round(start[1] + (end[1] - start[1]) * t)],
                    axis=1).astype(np.int64)


def polyline(*corners: tuple[int, int]) -> np.ndarray:
    parts = [straight(a, b) for a, b in itertools.pairwise(corners)]
    return np.concatenate([parts[0], *(p[1:] for p in parts[1:])])


def hallway_house() -> tuple[np.ndarray, np.ndarray]:
    """A 240 x 240 map: an explored hallway (rows 100-140) with walls above and below; in the top wall, a door
    to a closet (20 x 20 cells, walls observed) at column 70 and a door to an unobserved large room at column 170.
    """
    occupied = np.zeros((240, 240), bool)
    unknown = np.ones((240, 240), bool)
    unknown[99:142, :] = False  # the hallway and its two walls are observed
    occupied[99, :] = occupied[141, :] = True
    occupied[99, 66:75] = False  # closet door
    occupied[99, 160:181] = False  # room door
    unknown[78:99, 58:83] = True
    occupied[78, 58:83] = occupied[78:99, 58] = occupied[78:99, 82] = True  # the closet's walls, seen through its door
    unknown[78, 58:83] = unknown[78:99, 58] = unknown[78:99, 82] = False
    return occupied, unknown


def test_a_frontier_facing_a_large_room_gains_more_than_one_facing_a_closet():
    occupied, unknown = hallway_house()
    agent = (120, 120)
    to_closet = polyline(agent, (120, 70), (100, 70))
    to_room = polyline(agent, (120, 170), (100, 170))
    closet, room = exploration_gains(occupied, unknown, [to_closet, to_room])
    assert room > 2 * closet > 0


def test_a_wall_cuts_the_rays():
    occupied = np.zeros((200, 200), bool)
    unknown = np.zeros((200, 200), bool)
    unknown[:50, :] = True  # unknown space beyond the wall row 50
    waypoint = np.array([[80, 100]])
    open_gain = exploration_gains(occupied, unknown, [waypoint])[0]
    occupied[50, :] = True
    assert open_gain > 0
    assert exploration_gains(occupied, unknown, [waypoint])[0] == 0.0
    occupied[50, 95:106] = False  # a door lets some rays through
    assert 0 < exploration_gains(occupied, unknown, [waypoint])[0] < open_gain


def test_cells_seen_from_an_earlier_waypoint_are_not_counted_again():
    occupied = np.zeros((200, 200), bool)
    unknown = np.ones((200, 200), bool)
    a, b = (100, 60), (100, 140)
    (counts,) = newly_seen_counts(occupied, unknown, [np.array([a, b, a])])
    seen_a = rasterise_polygon(a, cast_rays(occupied, a, 20, R), unknown.shape)
    seen_b = rasterise_polygon(b, cast_rays(occupied, b, 20, R), unknown.shape)
    assert counts[0] == seen_a.sum()
    assert counts[1] == (seen_b & ~seen_a).sum() < seen_b.sum()
    assert counts[2] == 0


def test_gamma_weights_earlier_waypoints_more():
    occupied = np.zeros((300, 600), bool)
    unknown = np.zeros((300, 600), bool)
    unknown[:, :300] = True  # a large unknown area on the left; the right is observed
    big, small = (150, 150), (150, 360)  # small sees only the unknown cells within reach across column 300
    (counts,) = newly_seen_counts(occupied, unknown, [np.array([big, small])])
    assert counts[0] > counts[1] > 0
    gamma = 0.8
    forward, backward = (
        exploration_gains(occupied, unknown, [np.array(p)], gamma=gamma)[0] for p in ([big, small], [small, big])
    )
    assert forward > backward
    assert forward == pytest.approx((counts[0] + gamma * counts[1]) / (2 * math.pi * R**2))
    undiscounted = [exploration_gains(occupied, unknown, [np.array(p)], gamma=1.0)[0] for p in ([big, small], [small, big])]
    assert undiscounted[0] == pytest.approx(undiscounted[1])


def test_the_code_form_counts_unique_cells_over_the_square():
    occupied = np.zeros((300, 300), bool)
    unknown = np.ones((300, 300), bool)
    path = straight((150, 100), (150, 200))
    counts = newly_seen_counts(occupied, unknown, [path])[0]
    gain = exploration_gains(occupied, unknown, [path], normaliser="code")[0]
    assert gain == pytest.approx(counts.sum() / ((2 * R) ** 2 * len(counts)))
    union = np.zeros_like(unknown)
    for cell in subsample_path(path):
        union |= rasterise_polygon(tuple(cell), cast_rays(occupied, tuple(cell), 20, R), unknown.shape)
    assert counts.sum() == union.sum()


def test_gains_are_clipped_to_one_for_short_rays():
    occupied = np.zeros((20, 20), bool)
    unknown = np.ones((20, 20), bool)
    gain = exploration_gains(occupied, unknown, [np.array([[10, 10]])], ray_length=1, num_rays=8)[0]
    assert gain == 1.0  # 9 cells > pi * 1^2


def test_subsample_path_spaces_waypoints_evenly_by_arc_length():
    path = straight((0, 0), (0, 110))
    waypoints = subsample_path(path, 12)
    assert waypoints[:, 1].tolist() == list(range(0, 111, 10))
    bent = polyline((0, 0), (0, 30), (30, 60))  # 30 straight steps, then 30 diagonal ones (sqrt 2 each)
    gaps = np.hypot(*np.diff(subsample_path(bent, 6), axis=0).T)
    assert len(gaps) == 5 and gaps.max() - gaps.min() < 1.5


def test_subsample_path_keeps_short_paths_and_drops_repeated_cells():
    path = np.array([[5, 5], [5, 5], [5, 6], [6, 7], [6, 7]])
    assert subsample_path(path, 12).tolist() == [[5, 5], [5, 6], [6, 7]]
    assert subsample_path(np.array([[3, 4]] * 5), 12).tolist() == [[3, 4]]
    long = straight((0, 0), (0, 500))
    waypoints = subsample_path(long, 12)
    assert len(waypoints) == 12 and waypoints[0].tolist() == [0, 0] and waypoints[-1].tolist() == [0, 500]


def test_rays_stop_at_the_first_occupied_cell_and_at_the_border():
    occupied = np.zeros((50, 50), bool)
    occupied[:, 30] = True
    vertices = cast_rays(occupied, (25, 25), 4, 20)  # 0, 90, 180, 270 deg: +col, +row, -col, -row
    assert vertices.tolist() == [[25, 30], [45, 25], [25, 5], [5, 25]]
    assert cast_rays(occupied, (2, 2), 4, 20)[3].tolist() == [0, 2]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_points": 1}, "max_points=1"),
        ({"num_rays": 2}, "num_rays=2"),
        ({"ray_length": 0}, "ray_length=0"),
        ({"ray_length": 95.99}, "ray_length=95.99 must be an integer"),
        ({"gamma": 0.0}, "gamma=0.0"),
        ({"normaliser": "area"}, "normaliser='area' must be one of paper, code"),
    ],
)
def test_bad_parameters_are_named(kwargs, message):
    maps = np.zeros((10, 10), bool)
    with pytest.raises(ValueError, match=message):
        exploration_gains(maps, maps, [np.array([[5, 5]])], **kwargs)


def test_a_path_outside_the_map_is_an_error():
    maps = np.zeros((10, 10), bool)
    with pytest.raises(ValueError, match=r"path cell \(12, 5\) lies outside"):
        exploration_gains(maps, maps, [np.array([[5, 5], [12, 5]])])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(3, 160), st.integers(3, 160)),
    obstacle_share=st.floats(0.0, 0.3),
    unknown_share=st.floats(0.0, 1.0),
    num_paths=st.integers(1, 4),
    max_points=st.integers(2, 12),
    num_rays=st.integers(3, 24),
    ray_length=st.integers(1, 100),
    gamma=st.floats(0.5, 1.0),
    normaliser=st.sampled_from(["paper", "code"]),
)
def test_the_compiled_batch_equals_the_reference(
    seed, shape, obstacle_share, unknown_share, num_paths, max_points, num_rays, ray_length, gamma, normaliser
):
    rng = np.random.default_rng(seed)
    occupied = rng.random(shape) < obstacle_share
    unknown = rng.random(shape) < unknown_share
    paths = []
    for _ in range(num_paths):
        corners = [tuple(int(v) for v in rng.integers(0, shape)) for _ in range(int(rng.integers(1, 4)))]
        paths.append(polyline(*corners) if len(corners) > 1 else np.array(corners))
    params = {"max_points": max_points, "num_rays": num_rays, "ray_length": ray_length}
    fast_counts = newly_seen_counts(occupied, unknown, paths, **params)
    gains = exploration_gains(occupied, unknown, paths, **params, gamma=gamma, normaliser=normaliser)
    for path, counts, gain in zip(paths, fast_counts, gains, strict=True):
        waypoints = subsample_path(path, max_points)
        assert counts.tolist() == reference_newly_seen_counts(occupied, unknown, waypoints, num_rays, ray_length).tolist()
        assert gain == reference_exploration_gain(occupied, unknown, path, **params, gamma=gamma, normaliser=normaliser)
        assert 0.0 <= gain <= 1.0
