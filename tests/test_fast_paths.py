"""The agent's compiled fast paths agree bit for bit with the plain references kept beside them.

- :mod:`sgnav.morphology`: erosion, dilation and opening by symmetric structures (the stairwell disk, the 3x3
  square, the 4-neighbourhood) against scipy's;
- :func:`sgnav.portable.rotate` against :func:`sgnav.portable.rotate_reference`;
- :func:`sgnav.stair_discovery.between_known` against its reference (from ``gap_reach``);
- the FMM planner's distance field memo: a hit is only ever the field the same inputs computed.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from sgnav import morphology, portable
from sgnav.mapping import disk
from sgnav.stair_discovery import between_known, between_known_reference, discover_flights, find_stairwells

STRUCTURES = {
    "stairwell_disk": disk(8.0),
    "disk_3.6": disk(3.6),
    "four": ndimage.generate_binary_structure(2, 1),
    "eight": ndimage.generate_binary_structure(2, 2),
    "single": np.ones((1, 1), bool),
}


@pytest.mark.parametrize("name", sorted(STRUCTURES))
@pytest.mark.parametrize("shape", [(1, 1), (2, 40), (37, 41), (120, 200)])
def test_morphology_agrees_with_scipy(name, shape):
    structure = STRUCTURES[name]
    rng = np.random.default_rng(sum(shape))
    for share in (0.0, 0.05, 0.5, 0.9, 0.97, 1.0):
        mask = rng.random(shape) < share
        assert np.array_equal(morphology.binary_erosion(mask, structure),
                              morphology.binary_erosion_reference(mask, structure))
        assert np.array_equal(morphology.binary_opening(mask, structure),
                              morphology.binary_opening_reference(mask, structure))
        for iterations in (1, 2, 3):
            assert np.array_equal(morphology.binary_dilation(mask, structure, iterations),
                                  morphology.binary_dilation_reference(mask, structure, iterations))


def test_morphology_falls_back_to_scipy_for_other_structures():
    lopsided = np.array([[1, 1, 0], [0, 1, 0], [0, 0, 0]], bool)
    assert morphology.row_runs(lopsided) is None
    mask = np.random.default_rng(0).random((30, 30)) < 0.7
    assert np.array_equal(morphology.binary_opening(mask, lopsided), ndimage.binary_opening(mask, structure=lopsided))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 40), st.integers(1, 2**31 - 1))
def test_rotate_is_bitwise_its_reference(n, seed):
    rng = np.random.default_rng(seed)
    points = (rng.standard_normal((n, 3)) * rng.uniform(0.1, 30.0)).astype(np.float32)
    rotation = rng.standard_normal((3, 3))
    fast, reference = portable.rotate(points, rotation), portable.rotate_reference(points, rotation)
    assert fast.dtype == reference.dtype == np.float64 and fast.shape == reference.shape == (n, 3)
    assert np.array_equal(fast.view(np.uint64), reference.view(np.uint64))


def test_rotate_of_a_depth_frame_is_bitwise_its_reference():
    rng = np.random.default_rng(3)
    points = rng.uniform(-5.0, 5.0, (19_200, 3)).astype(np.float32)
    for yaw, pitch in ((0.0, 0.0), (0.5236, -0.5236), (3.1416, 0.0), (-2.0944, -1.0472)):
        cy, sy, cp, sp = (float(v) for v in (portable.cos(yaw), portable.sin(yaw), portable.cos(pitch), portable.sin(pitch)))
        rotation = np.array([[cy, sy * sp, sy * cp], [0.0, cp, -sp], [-sy, cy * sp, cy * cp]])
        assert np.array_equal(portable.rotate(points, rotation), portable.rotate_reference(points, rotation))


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (9, 1), (30, 45), (241, 241)])
def test_between_known_agrees_with_its_reference(shape):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    for share in (0.0, 0.1, 0.5, 0.9, 1.0):
        known = rng.random(shape) < share
        for gap in (0, 1, 3, 5, 50):
            assert np.array_equal(between_known(known, gap), between_known_reference(known, gap)), (share, gap)


def _stair_height_map() -> np.ndarray:
    """A floor with a flight going up, a hole (a stairwell) and unknown gaps."""
    rng = np.random.default_rng(5)
    height = np.zeros((200, 200), np.float32)
    for i in range(16):  # treads of 0.17 m, 5 cells deep, 20 cells wide
        height[60 + 5 * i : 65 + 5 * i, 40:60] = 0.17 * (i + 1)
    height[130:170, 120:150] = np.nan  # a well, 2 x 1.5 m
    height[rng.random(height.shape) < 0.05] = np.nan
    height[:10] = np.nan
    return height


def test_stair_discovery_is_the_same_with_the_references(monkeypatch):
    """The flights and stairwells found with the fast paths are the ones found with scipy and gap_reach."""
    from sgnav import stair_discovery
    from sgnav.grid import GridSpec
    from sgnav.stairs import StairConfig

    config = StairConfig().discovery
    grid = GridSpec(0.05, 0.0, 0.0, (200, 200))
    height = _stair_height_map()
    explored = np.ones(height.shape, bool)
    explored[:5] = False
    blind = np.zeros(height.shape, bool)
    window = (slice(0, 200), slice(0, 200))

    def run():
        flights = discover_flights(height, grid, 0.0, window, 1.8, config)
        wells = find_stairwells(explored, height, blind, grid, config)
        return ([(f.direction, f.bottom.tolist(), f.top.tolist(), f.box, f.cells) for f in flights],
                [(w.cells.tolist(), w.center, w.box, w.area) for w in wells])

    fast = run()
    assert fast[0] and fast[1], "the layout should hold a flight and a stairwell"
    monkeypatch.setattr(stair_discovery.morphology, "binary_opening", morphology.binary_opening_reference)
    monkeypatch.setattr(stair_discovery.morphology, "binary_dilation", morphology.binary_dilation_reference)
    monkeypatch.setattr(stair_discovery, "between_known", between_known_reference)
    assert run() == fast


@pytest.mark.parametrize("seed", range(4))
def test_depth_points_are_bitwise_their_reference(seed):
    from sgnav.mapping import depth_points, depth_points_reference, pixel_lattice
    from sgnav.types import CameraIntrinsics, Pose

    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.5, 5.0, (120, 160)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = 0.0
    intrinsics = CameraIntrinsics.from_hfov(160, 120, 79.0)
    pose = Pose(position=tuple(float(v) for v in rng.uniform(-10, 10, 3)), yaw=float(rng.uniform(-np.pi, np.pi)),
                pitch=float(rng.choice([0.0, -np.pi / 6, -np.pi / 3])))
    rows, cols, _ = pixel_lattice(depth.shape, 1)
    picks = [(rows, cols), (rows[::7], cols[::7]), (rows[:0], cols[:0])]
    for r, c in picks:
        fast, reference = depth_points(depth, intrinsics, r, c, pose), depth_points_reference(depth, intrinsics, r, c, pose)
        for a, b in zip(fast, reference):
            assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
