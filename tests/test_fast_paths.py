"""The agent's compiled fast paths agree bit for bit with the plain references kept beside them.

- :mod:`sgnav.morphology`: erosion, dilation and opening by symmetric structures (the stairwell disk, the 3x3
  square, the 4-neighbourhood) against scipy's;
- :func:`sgnav.portable.rotate` against :func:`sgnav.portable.rotate_reference`;
- :func:`sgnav.stair_discovery.between_known` against its reference (from ``gap_reach``);
- the FMM planner's distance field memo: a hit is only ever the field the same inputs computed;
- :func:`sgnav_plugins.fmm_planner.fmm_distance` against its reference (scikit-fmm, ``skfmm.distance``) on random
  grids and on the simulator's house maps;
- the prediction round's BEV image is drawn only for a predictor that reads it (and the rounds kept as artifacts);
- :func:`sgnav.association.depth_percentiles` against ``np.percentile``, :func:`sgnav.mapping.mark_view_fan` and
  :func:`sgnav.mapping.bounding_window` against their references;
- :func:`sgnav.frontiers.detect_frontiers` (one compiled pass) against its reference (scipy's labelling) on random
  and house maps.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from sgnav import fast_paths, morphology, portable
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


def _fmm_same_bits(traversable: np.ndarray, source: tuple[int, int], resolution: float) -> bool:
    from sgnav_plugins.fmm_planner import fmm_distance, fmm_distance_reference

    fast, reference = fmm_distance(traversable, source, resolution), fmm_distance_reference(traversable, source, resolution)
    return fast.dtype == reference.dtype == np.float32 and np.array_equal(fast.view(np.uint32), reference.view(np.uint32))


def test_fmm_distance_is_bitwise_scikit_fmm_on_random_grids():
    """Masks of every density (ties between equal distances everywhere on open ones), sources on traversable
    cells, on masked ones, walled in and at the window's edge, cell sizes from 2.5 cm to 1 m, grids down to one
    cell: the same bits as scikit-fmm (the march specialised to one source folds in what its level set fixes)."""
    rng = np.random.default_rng(2)
    for trial in range(800):
        shape = (int(rng.integers(1, 36)), int(rng.integers(1, 36)))
        traversable = rng.random(shape) < rng.uniform(0.3, 1.0)
        source = (int(rng.integers(shape[0])), int(rng.integers(shape[1])))
        if trial % 5 == 0:  # walled in: no traversable neighbour
            traversable[max(source[0] - 1, 0):source[0] + 2, max(source[1] - 1, 0):source[1] + 2] = False
        resolution = float(rng.choice([0.025, 0.05, 0.1, 0.3, 1.0]))
        assert _fmm_same_bits(traversable, source, resolution), trial


def test_fmm_distance_is_bitwise_scikit_fmm_on_a_large_open_grid():
    rng = np.random.default_rng(11)
    traversable = rng.random((240, 260)) < 0.85
    assert _fmm_same_bits(traversable, (120, 77), 0.05)
    assert _fmm_same_bits(np.ones((200, 230), bool), (0, 229), 0.05)  # open: ties at every distance


@pytest.fixture(scope="module")
def house_maps():
    """The simulator's navigable maps of a few houses (every floor), as seen by the planner: the ground truth,
    eroded by the agent's margin, and with random unknown cells."""
    from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv

    env = ProcHouseEnv(ProcHouseConfig(num_houses=3, episodes_per_house=1))
    rng = np.random.default_rng(0)
    maps = []
    for info in env.episodes():
        env.reset(info.episode_id)
        truth = env.ground_truth()
        for navigable in truth.navigable:
            eroded = ndimage.binary_erosion(navigable, iterations=2)
            maps += [(navigable, truth.grid.resolution), (eroded, truth.grid.resolution),
                     (eroded & (rng.random(eroded.shape) < 0.97), truth.grid.resolution)]
    return maps


def test_fmm_distance_is_bitwise_its_reference_on_house_maps(house_maps):
    from sgnav_plugins.fmm_planner import fmm_distance, fmm_distance_reference

    rng = np.random.default_rng(1)
    for traversable, resolution in house_maps:
        cells = np.argwhere(traversable)
        sources = [tuple(int(v) for v in cells[i]) for i in rng.choice(len(cells), 4, replace=False)]
        sources += [(0, 0), (int(cells[0][0]) - 1, int(cells[0][1]))]  # off the map's cells, a cell beside them
        for source in sources:
            fast = fmm_distance(traversable, source, resolution)
            reference = fmm_distance_reference(traversable, source, resolution)
            assert fast.dtype == reference.dtype == np.float32
            assert np.array_equal(fast.view(np.uint32), reference.view(np.uint32)), source
            with fast_paths.references():
                assert np.array_equal(fmm_distance(traversable, source, resolution), reference)


def test_an_isolated_source_is_reached_alone_as_with_scikit_fmm():
    from sgnav_plugins.fmm_planner import fmm_distance, fmm_distance_reference

    traversable = np.zeros((12, 12), bool)
    traversable[2:5, 2:5] = True
    for source in ((8, 8), (3, 3), (2, 7)):
        fast, reference = fmm_distance(traversable, source, 0.05), fmm_distance_reference(traversable, source, 0.05)
        assert np.array_equal(fast, reference)


class _Predictor:
    imagines, slow = True, False


@pytest.mark.parametrize("uses", [True, False, None])
def test_the_bev_image_is_drawn_only_for_a_predictor_that_reads_it(uses):
    """``uses_bev_image`` (True when a predictor does not say): the image goes into the request; else only
    the first ``saved_rounds`` rounds get one (they are kept with their images as the episode's artifacts)."""
    from sgnav.imagination.scheduler import PredictionConfig, PredictionScheduler

    predictor = _Predictor()
    if uses is not None:
        predictor.uses_bev_image = uses
    scheduler = PredictionScheduler.__new__(PredictionScheduler)
    scheduler.config, scheduler.predictor, scheduler.saved = PredictionConfig(saved_rounds=2), predictor, []
    assert scheduler.wants_image()
    scheduler.saved = [object(), object()]
    assert scheduler.wants_image() == (uses is not False)
    with fast_paths.references():
        assert scheduler.wants_image()


def test_the_offline_predictors_say_they_read_no_bev_image():
    from sgnav_plugins.predictors import CooccurrencePredictor, NoPrediction, OraclePredictor, VlmPredictor

    assert not CooccurrencePredictor.uses_bev_image and not OraclePredictor.uses_bev_image
    assert not NoPrediction.uses_bev_image
    assert getattr(VlmPredictor, "uses_bev_image", True)


def test_depth_percentiles_are_numpy_s_bit_for_bit():
    from sgnav.association import depth_percentiles, depth_percentiles_reference

    rng = np.random.default_rng(2)
    for trial in range(3000):
        depth = rng.uniform(0.05, 6.0, int(rng.integers(1, 900))).astype(np.float32)
        if trial % 3 == 0:
            depth = depth.round(1)  # ties
        fast, reference = depth_percentiles(depth), depth_percentiles_reference(depth)
        assert all(type(v) is np.float64 for v in (*fast, *reference))  # numpy scalars: float64 comparisons
        assert np.array_equal(np.array(fast).view(np.uint64), np.array(reference).view(np.uint64)), trial
        assert np.array_equal(np.array(reference), np.percentile(depth, [10, 90]))


def test_view_fan_marking_is_its_reference():
    from sgnav.mapping import mark_view_fan

    rng = np.random.default_rng(3)
    for trial in range(400):
        apex = rng.uniform(-20.0, 320.0, 2)
        bearings = np.sort(rng.uniform(-1.2, 1.2, int(rng.integers(1, 200))))
        ranges = rng.uniform(0.0, 80.0, bearings.size)
        edge = list(zip((apex[0] + ranges * np.cos(bearings)).tolist(), (apex[1] + ranges * np.sin(bearings)).tolist()))
        polygon = [(float(apex[0]), float(apex[1])), *edge, (float(apex[0]), float(apex[1]))]
        fast = rng.random((300, 310)) < 0.1
        reference = fast.copy()
        mark_view_fan(fast, polygon)
        with fast_paths.references():
            mark_view_fan(reference, polygon)
        assert np.array_equal(fast, reference), trial


def test_bounding_window_is_its_reference():
    from sgnav.mapping import bounding_window, bounding_window_reference

    rng = np.random.default_rng(4)
    for shape in ((1, 1), (5, 80), (120, 90)):
        for share in (0.0, 0.001, 0.05, 1.0):
            mask = rng.random(shape) < share
            for margin in (0, 1, 9):
                assert bounding_window(mask, margin) == bounding_window_reference(mask, margin)


def test_the_outcome_comparison_runs_and_finds_no_difference():
    """``benchmarks/compare_outcomes.py`` (references vs fast paths, episode by episode) at its tiny size."""
    import subprocess
    import sys
    from pathlib import Path

    repo = Path(__file__).resolve().parents[1]
    result = subprocess.run([sys.executable, "benchmarks/compare_outcomes.py", "--quick", "--rows", "a,e"], cwd=repo,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.count("0 differ") == 2, result.stdout


def _frontier_tuples(frontiers) -> list[tuple]:
    """Everything a frontier holds, with the types (the cells' dtype, Python ints and floats)."""
    return [(f.cell, tuple(type(v) for v in f.cell), f.position, tuple(type(v) for v in f.position), f.size,
             type(f.size), f.distance, f.floor, f.cells.dtype, f.cells.shape, f.cells.tolist()) for f in frontiers]


def _assert_frontiers_are_the_reference_s(navigable, explored, distance, grid, min_size, floor=0) -> int:
    from sgnav.frontiers import detect_frontiers, detect_frontiers_reference

    fast = detect_frontiers(navigable, explored, distance, grid, 0.25, min_size, floor)
    reference = detect_frontiers_reference(navigable, explored, distance, grid, 0.25, min_size, floor)
    assert _frontier_tuples(fast) == _frontier_tuples(reference)
    with fast_paths.references():
        assert _frontier_tuples(detect_frontiers(navigable, explored, distance, grid, 0.25, min_size, floor)) == \
            _frontier_tuples(reference)
    return len(fast)


def test_frontier_detection_is_its_reference_on_random_maps():
    """Blobs of explored cells (a single one, none, the whole grid, on the border), navigable cells among them
    and a few beyond, unreachable cells, every cluster size limit: the same frontiers, in the same order."""
    from sgnav.grid import GridSpec

    rng = np.random.default_rng(6)
    found = 0
    for trial in range(400):
        shape = (int(rng.integers(1, 70)), int(rng.integers(1, 70)))
        grid = GridSpec(float(rng.choice([0.05, 0.1])), float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), shape)
        kind = trial % 5
        if kind == 0:
            explored = ndimage.binary_dilation(rng.random(shape) < 0.02, iterations=int(rng.integers(1, 6)))
        elif kind == 1:
            explored = rng.random(shape) < rng.uniform(0.0, 1.0)
        elif kind == 2:
            explored = np.zeros(shape, bool)
            explored[rng.integers(shape[0]), rng.integers(shape[1])] = rng.random() < 0.8
        elif kind == 3:
            explored = np.ones(shape, bool)
            explored[rng.random(shape) < 0.01] = False
        else:
            explored = np.zeros(shape, bool)
            explored[: int(rng.integers(1, shape[0] + 1)), int(rng.integers(0, shape[1])) :] = True
        navigable = explored & (rng.random(shape) < rng.uniform(0.3, 1.0))
        if trial % 7 == 0:
            navigable |= rng.random(shape) < 0.01  # a few navigable cells outside the explored ones
        distance = rng.uniform(0.0, 20.0, shape).astype(np.float32 if trial % 2 else np.float64)
        distance[rng.random(shape) < rng.uniform(0.0, 1.0)] = np.inf
        if trial % 11 == 0:
            distance[rng.random(shape) < 0.1] = np.nan
        min_size = int(rng.choice([1, 2, 5, 9]))
        found += _assert_frontiers_are_the_reference_s(navigable, explored, distance, grid, min_size, trial % 3)
    assert found > 200


def test_frontier_waypoint_ties_go_to_the_first_cell_as_in_the_reference():
    """Clusters whose centroid lies halfway between cells (two and four equally near cells)."""
    from sgnav.grid import GridSpec

    grid = GridSpec(0.05, 0.0, 0.0, (30, 30))
    explored = np.zeros(grid.shape, bool)
    explored[5:25, 5:25] = True
    navigable = explored.copy()
    distance = np.full(grid.shape, 1.0, np.float32)
    assert _assert_frontiers_are_the_reference_s(navigable, explored, distance, grid, 5) == 1
    distance[5, 5:25] = np.inf  # the cluster's near cells unreachable
    assert _assert_frontiers_are_the_reference_s(navigable, explored, distance, grid, 5) == 1
    distance[:] = np.inf
    assert _assert_frontiers_are_the_reference_s(navigable, explored, distance, grid, 5) == 0


def test_frontier_detection_is_its_reference_on_house_maps(house_maps):
    """The houses' navigable maps seen through growing explored regions (disks around random cells, the
    whole floor), with the planner's distance field from a cell inside."""
    from sgnav.grid import GridSpec
    from sgnav_plugins.fmm_planner import fmm_distance

    rng = np.random.default_rng(7)
    found = 0
    for truth, resolution in house_maps:
        grid = GridSpec(resolution, -10.0, -10.0, truth.shape)
        cells = np.argwhere(truth)
        rr, cc = np.ogrid[: truth.shape[0], : truth.shape[1]]
        for radius in (15, 60, 150, 10_000):
            centre = cells[rng.integers(len(cells))]
            explored = (rr - centre[0]) ** 2 + (cc - centre[1]) ** 2 <= radius**2
            explored &= rng.random(truth.shape) < 0.995
            navigable = truth & explored
            distance = fmm_distance(navigable, (int(centre[0]), int(centre[1])), resolution)
            for min_size in (1, 5):
                found += _assert_frontiers_are_the_reference_s(navigable, explored, distance, grid, min_size)
    assert found > 50


def test_frontier_detection_refuses_maps_of_different_grids():
    from sgnav.frontiers import detect_frontiers
    from sgnav.grid import GridSpec

    grid = GridSpec(0.05, 0.0, 0.0, (10, 10))
    with pytest.raises(ValueError, match="one grid"):
        detect_frontiers(np.zeros((10, 10), bool), np.zeros((10, 11), bool), np.zeros((10, 10)), grid, 0.0, 5)
