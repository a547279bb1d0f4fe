"""The stair modules' compiled fast paths give the same bits as the plain references kept beside them.

- :func:`sgnav.traversability.gradient_map` and :func:`~sgnav.traversability.fill_small_gaps` against numpy and
  scipy's ``uniform_filter`` (float32 and float64 maps, NaN, signed zeros, infinities);
- :func:`sgnav.stair_discovery.connected_components` against scipy's labelling (the order of the components and
  of their cells), :func:`~sgnav.stair_discovery.near_floor` against a dilation of the whole map;
- :func:`sgnav.stair_discovery.discover_flights` and :func:`~sgnav.stair_discovery.find_stairwells` with the fast
  paths and with ``fast_paths.references()`` on the simulator's multi-floor houses (their stairs, with furniture
  and unknown cells added);
- :func:`sgnav.stairs.camera_blind_radius` (remembered) against its reference, and a
  :class:`~sgnav.stairs.StairMemory` fed the same frames both ways.
"""

from __future__ import annotations

import numpy as np
import pytest

from sgnav import fast_paths
from sgnav.stair_discovery import (
    StairDiscoveryConfig,
    connected_components,
    connected_components_reference,
    discover_flights,
    find_stairwells,
    near_floor,
    near_floor_reference,
    search_window,
)
from sgnav.traversability import fill_small_gaps, fill_small_gaps_reference, gradient_map, gradient_map_reference

SHAPES = [(1, 1), (1, 9), (9, 1), (2, 2), (7, 30), (41, 37), (241, 241)]


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a.view(np.uint8), b.view(np.uint8))


def _height_map(rng: np.random.Generator, shape: tuple[int, int], dtype: type) -> np.ndarray:
    """Heights of all magnitudes, a random share unknown, some signed zeros."""
    height = rng.standard_normal(shape) * rng.choice([0.01, 1.0, 100.0])
    height[rng.random(shape) < 0.1] = -0.0
    height[rng.random(shape) < rng.random()] = np.nan
    return height.astype(dtype)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", SHAPES)
def test_gradient_map_is_bitwise_its_reference(shape, dtype):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    for _ in range(6):
        height = _height_map(rng, shape, dtype)
        assert _same_bits(gradient_map(height), gradient_map_reference(height))
    height[rng.random(shape) < 0.05] = np.inf
    height[rng.random(shape) < 0.05] = -np.inf
    with np.errstate(invalid="ignore"):  # inf - inf
        assert _same_bits(gradient_map(height), gradient_map_reference(height))
    assert _same_bits(gradient_map(np.full(shape, np.nan, dtype)), gradient_map_reference(np.full(shape, np.nan, dtype)))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", SHAPES)
def test_fill_small_gaps_is_bitwise_its_reference(shape, dtype):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1] + 1)
    for _ in range(4):
        height = _height_map(rng, shape, dtype)
        for gap in (0, 1, 2, 3, 5, 300):  # 300: a box wider than the map
            assert _same_bits(fill_small_gaps(height, gap), fill_small_gaps_reference(height, gap)), gap
    for constant in (np.nan, 0.0, 1.7):
        height = np.full(shape, constant, dtype)
        assert _same_bits(fill_small_gaps(height, 3), fill_small_gaps_reference(height, 3))


def _assert_components_are_the_reference_s(cells: np.ndarray, min_cells: int) -> int:
    fast, reference = connected_components(cells, min_cells), connected_components_reference(cells, min_cells)
    assert len(fast) == len(reference)
    for a, b in zip(fast, reference):
        assert a.dtype == b.dtype == np.int64 and np.array_equal(a, b)
    return len(fast)


@pytest.mark.parametrize("shape", SHAPES)
def test_connected_components_are_scipy_s_in_its_order(shape):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1] + 2)
    for share in (0.0, 0.3, 0.55, 0.7, 1.0):
        cells = rng.random(shape) < share
        for min_cells in (1, 2, 5, 60):
            _assert_components_are_the_reference_s(cells, min_cells)
    _assert_components_are_the_reference_s(np.asfortranarray(rng.random(shape) < 0.6), 1)  # not C-contiguous


def test_connected_components_order_by_first_cell_and_keep_row_major_cells():
    """A U whose arms meet below (one component, first seen at its left arm's top), a comb whose teeth join late,
    a spiral; components touching the borders; a diagonal, which is not 4-connected."""
    cells = np.zeros((40, 40), bool)
    cells[2:20, 3] = cells[2:20, 9] = cells[19, 3:10] = True  # U
    cells[0, 15:40] = True  # comb's back on the top border, teeth down
    cells[0:12, 15:40:3] = True
    cells[25:40, 0] = cells[39, 0:40] = True  # an L along the left and bottom borders
    for k in range(10):
        cells[22 + k, 12 + k] = True  # a diagonal: ten components of one cell
    spiral = np.zeros((15, 15), bool)
    spiral[0, :] = spiral[:, 14] = spiral[14, :] = spiral[2:, 0] = spiral[2, 0:12] = spiral[2:12, 12] = True
    cells[23:38, 24:39] |= spiral
    assert _assert_components_are_the_reference_s(cells, 1) == 14
    assert _assert_components_are_the_reference_s(cells, 2) == 4
    assert _assert_components_are_the_reference_s(np.zeros((5, 5), bool), 1) == 0


@pytest.mark.parametrize("shape", SHAPES)
def test_near_floor_is_the_dilated_map_s_answer(shape):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1] + 3)
    every_cell = np.argwhere(np.ones(shape, bool))
    for share in (0.0, 0.002, 0.02, 0.3, 1.0):
        floor = rng.random(shape) < share
        for count in (0, 1, 3, 30):
            cells = every_cell[rng.integers(len(every_cell), size=count)]
            assert near_floor(floor, cells) == near_floor_reference(floor, cells)
        for cell in every_cell[:: max(len(every_cell) // 200, 1)]:
            assert near_floor(floor, cell[None]) == near_floor_reference(floor, cell[None])


def test_near_floor_reaches_two_four_connected_steps_and_no_farther():
    floor = np.zeros((9, 9), bool)
    floor[4, 4] = True
    for row in range(9):
        for col in range(9):
            cell = np.array([[row, col]])
            assert near_floor(floor, cell) == (abs(row - 4) + abs(col - 4) <= 2) == near_floor_reference(floor, cell)


@pytest.fixture(scope="module")
def stair_houses():
    """The simulator's two-floor houses: per floor its height map above the floor's base (navigable cells; the
    rest unknown), with random furniture (boxes 0.3 to 1.1 m high) and unknown cells added, its grid and base, and
    the (x, z) [m] of its stairs' middles."""
    from sgnav_plugins.proc_house.config import ProcHouseConfig
    from sgnav_plugins.proc_house.env import ProcHouseEnv

    env = ProcHouseEnv(ProcHouseConfig(num_houses=3, episodes_per_house=1, min_floors=2, max_floors=3))
    rng = np.random.default_rng(11)
    floors = []
    for info in env.episodes():
        env.reset(info.episode_id)
        truth = env.ground_truth()
        middles = [((s.bottom[0] + s.top[0]) / 2, (s.bottom[2] + s.top[2]) / 2) for s in truth.stairs]
        for k, floor in enumerate(truth.floors):
            height = np.where(truth.navigable[k], truth.height[k] - floor.base_height, np.nan)
            rows, cols = height.shape
            for _ in range(12):
                r, c = int(rng.integers(rows - 30)), int(rng.integers(cols - 30))
                height[r : r + int(rng.integers(8, 30)), c : c + int(rng.integers(8, 30))] = rng.uniform(0.3, 1.1)
            height[rng.random(height.shape) < 0.04] = np.nan
            floors.append((height, truth.grid, floor.base_height, middles))
    return floors


def _flight_tuples(flights) -> list[tuple]:
    return [(f.direction, f.bottom.tobytes(), f.top.tobytes(), f.box, f.cells, f.reaches_floor) for f in flights]


def _well_tuples(wells) -> list[tuple]:
    return [(w.cells.dtype, w.cells.tobytes(), w.center, w.box, w.area) for w in wells]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_discover_flights_is_its_reference_on_house_maps(stair_houses, dtype):
    """Windows around each stair (the flights up and down are found), at the map's corners, and around random
    points."""
    config = StairDiscoveryConfig()
    rng = np.random.default_rng(12)
    found = set()
    for height, grid, base, middles in stair_houses:
        height = height.astype(dtype)
        corners = [grid.cell_to_world(r, c) for r in (0, grid.shape[0] - 1) for c in (0, grid.shape[1] - 1)]
        points = [*middles, *corners, *(grid.cell_to_world(*(rng.random(2) * grid.shape)) for _ in range(4))]
        for x, z in points:
            for side in (4.0, 8.0, 12.0):
                window = search_window(grid, float(x), float(z), side)
                fast = discover_flights(height, grid, base, window, 1.8, config)
                with fast_paths.references():
                    reference = discover_flights(height, grid, base, window, 1.8, config)
                assert _flight_tuples(fast) == _flight_tuples(reference)
                found |= {f.direction for f in fast}
    assert found == {"up", "down"}


def test_find_stairwells_is_its_reference_on_house_maps(stair_houses):
    """The floors above the ground, their stairwells unknown, explored around what is known, the blind zones a
    few random discs."""
    from scipy import ndimage

    config = StairDiscoveryConfig()
    rng = np.random.default_rng(13)
    wells = 0
    for height, grid, _, _ in stair_houses:
        explored = ndimage.binary_dilation(~np.isnan(height), iterations=3)
        rr, cc = np.ogrid[: grid.shape[0], : grid.shape[1]]
        blind = np.zeros(grid.shape, bool)
        for _ in range(3):
            r, c = rng.integers(grid.shape[0]), rng.integers(grid.shape[1])
            blind |= (rr - r) ** 2 + (cc - c) ** 2 <= 15**2
        fast = find_stairwells(explored, height, blind, grid, config)
        with fast_paths.references():
            reference = find_stairwells(explored, height, blind, grid, config)
        assert _well_tuples(fast) == _well_tuples(reference)
        wells += len(fast)
    assert wells > 0


def test_the_remembered_blind_radius_is_the_computed_one():
    from sgnav.stairs import camera_blind_radius, camera_blind_radius_reference

    for pitch in (0.0, -0.0, -0.5236, -1.0472, -np.pi / 2, 0.3):
        for camera_height in (0.88, 1.31):
            for cy, fy in ((239.5, 320.0), (59.5, 80.0), (119.5, 60.0)):
                for _ in range(2):  # the second answer is the remembered one
                    assert camera_blind_radius(camera_height, pitch, cy, fy) == \
                        camera_blind_radius_reference(camera_height, pitch, cy, fy)


def test_a_stair_memory_sees_the_same_blind_zones_and_stairs_both_ways(stair_houses):
    """A walk over a house floor (the map revealed around the walk, the camera pitched now and then): the blind
    zones, the stairs found and the stairwells listed are the same with the fast paths and the references."""
    from sgnav.association import ObjectMap
    from sgnav.mapping import FloorMap, FloorMaps, MappingConfig
    from sgnav.stairs import StairConfig, StairMemory
    from sgnav.types import CameraIntrinsics, Observation, Pose

    height, grid, base, middles = stair_houses[0]
    intrinsics = CameraIntrinsics.from_hfov(160, 120, 79.0)
    rng = np.random.default_rng(14)
    x0, z0 = middles[0]
    walk = [(float(x0 + 1.5 * np.cos(t)), float(z0 + 1.5 * np.sin(t))) for t in np.linspace(0.0, 2 * np.pi, 40)]
    pitches = rng.choice([0.0, -0.5236, -0.5236, -1.0472], len(walk))

    def run() -> tuple:
        floors = FloorMaps(grid, MappingConfig(), base, 0.2)
        floor: FloorMap = floors.active
        memory = StairMemory(StairConfig())
        objects = ObjectMap()  # no stair detections: the stairs come from the height map
        rr, cc = np.ogrid[: grid.shape[0], : grid.shape[1]]
        for step, ((x, z), pitch) in enumerate(zip(walk, pitches)):
            row, col = (int(v) for v in grid.world_to_cell(x, z))
            seen = (rr - row) ** 2 + (cc - col) ** 2 <= 50**2
            floor.explored |= seen
            floor.height[seen] = height[seen]
            floor.version += 1
            pose = Pose(position=(x, base, z), yaw=0.0, pitch=float(pitch), camera_height=0.88)
            observation = Observation(rgb=np.zeros((120, 160, 3), np.uint8), depth=np.zeros((120, 160), np.float32),
                                      pose=pose, gps=np.zeros(2, np.float32), compass=0.0, goal_category="bed",
                                      intrinsics=intrinsics, step=step)
            memory.observe(floors, objects, observation)
        return (memory._blind[0].tobytes(), [(s.direction, s.bottom.tobytes(), s.top.tobytes(), s.box)
                                             for s in memory.stairs], _well_tuples(memory.stairwells(floor)))

    fast = run()
    with fast_paths.references():
        reference = run()
    assert fast == reference
    assert np.frombuffer(fast[0], bool).any() and fast[1], "the walk should have blind zones and find the stair"
