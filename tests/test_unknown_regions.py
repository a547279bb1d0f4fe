"""Unknown-region identification on hand-made maps: merging, the 5% window rule, walls, nearby regions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgnav.decision.exploration import ray_offsets
from sgnav.grid import GridSpec
from sgnav.imagination.unknown_regions import (
    UnknownArea,
    identify_unknown_regions,
    merge_candidates,
    nearby_regions,
    visible_unknown_areas,
)
from sgnav.scene_graph.nodes import RegionNode

RES = 0.05
GRID = GridSpec(RES, 0.0, 0.0, (240, 240))  # 12 m square


def hallway_below(door: tuple[int, int] | None) -> tuple[np.ndarray, np.ndarray]:
    """Observed hallway rows 140-200 under a wall (row 139, observed) with a door at columns ``door``; all of
    rows 0-138 unknown, with no walls known there."""
    occupied = np.zeros(GRID.shape, bool)
    unknown = np.ones(GRID.shape, bool)
    unknown[139:201, :] = False
    occupied[139, :] = True
    occupied[201, :] = True
    unknown[201, :] = False
    if door is not None:
        occupied[139, door[0] : door[1]] = False
    return occupied, unknown


def closet(side: int) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """The hallway with a closet of ``side`` x ``side`` unknown cells behind a 10-cell door at column 120; the
    closet's walls were seen through the door. Returns the maps and the frontier cell in the doorway."""
    occupied, unknown = hallway_below((115, 125))
    unknown[:, :] = False  # everything but the closet is known
    top, left = 139 - side, 120 - side // 2
    unknown[top:139, left : left + side] = True
    occupied[top - 1, left - 1 : left + side + 1] = True
    occupied[top - 1 : 139, left - 1] = occupied[top - 1 : 139, left + side] = True
    return occupied, unknown, (139, 120)


def identify(occupied, unknown, frontiers, regions=(), labels=None, **kwargs):
    return identify_unknown_regions(occupied, unknown, np.array(frontiers), GRID, list(regions), labels or {}, **kwargs)


def test_two_frontiers_facing_the_same_room_give_one_merged_region():
    occupied, unknown = hallway_below((100, 140))
    (region,) = identify(occupied, unknown, [(140, 115), (140, 125)])
    assert region.region_id == 0 and region.frontiers == (0, 1)
    singles = [identify(occupied, unknown, [f])[0] for f in [(140, 115), (140, 125)]]
    assert max(s.area for s in singles) < region.area < sum(s.area for s in singles)  # a union, not a sum
    assert singles[0].cell[1] < region.cell[1] < singles[1].cell[1]
    assert region.cell[0] < 139  # beyond the wall, in the unknown room


def test_frontiers_facing_different_rooms_stay_apart():
    occupied, unknown = hallway_below((20, 60))
    occupied[139, 180:220] = False  # a second door 8 m along the wall
    regions = identify(occupied, unknown, [(140, 200), (140, 40)])
    assert [r.frontiers for r in regions] == [(0,), (1,)]
    assert [r.region_id for r in regions] == [0, 1]
    assert regions[0].cell[1] > 150 > regions[1].cell[1]


def test_a_closet_under_five_percent_of_the_window_is_dropped():
    window = (2 * 64) ** 2  # 3.2 m rays at 5 cm
    occupied, unknown, frontier = closet(20)
    assert unknown.sum() < 0.05 * window
    assert identify(occupied, unknown, [frontier]) == []
    occupied, unknown, frontier = closet(40)
    (room,) = identify(occupied, unknown, [frontier])
    assert room.area >= 0.05 * window
    assert identify(occupied, unknown, [frontier], min_area_fraction=0.2) == []


def test_a_wall_stops_the_rays():
    occupied, unknown = hallway_below(door=None)
    occupied[201, :] = False
    unknown[201:, :] = True  # open unknown space below the hallway instead
    frontier = np.array([[200, 120]])
    (visible,) = visible_unknown_areas(occupied, unknown, frontier, 600, 64)
    rows = visible.cells // GRID.shape[1]
    assert visible.area > 0 and rows.min() > 139
    occupied[139, :] = False
    (through,) = visible_unknown_areas(occupied, unknown, frontier, 600, 64)
    assert (through.cells // GRID.shape[1]).min() < 139


def test_the_centre_is_in_the_world_and_on_the_grid():
    occupied, unknown = hallway_below((100, 140))
    (region,) = identify(occupied, unknown, [(140, 120)], base_height=3.0)
    x, z = GRID.cell_to_world(*region.cell)
    assert region.center[1] == 3.0
    assert abs(region.center[0] - x) <= RES / 2 and abs(region.center[2] - z) <= RES / 2


def region(region_id, x, z, objects=(), predicted=False, caption=None):
    return RegionNode(region_id=region_id, floor=0, object_ids=tuple(objects), center=np.array([x, 0.0, z]),
                      grid_bbox=np.zeros((4, 2)), caption=caption or {"bedroom": 0.7, "bathroom": 0.3},
                      confidence=0.8, predicted=predicted)


def test_nearby_regions_within_four_metres_at_most_three_nearest_first():
    center = (5.0, 0.0, 5.0)
    regions = [
        region(10, 5.0, 8.5),  # 3.5 m
        region(11, 5.0, 10.0),  # 5 m: too far
        region(12, 6.0, 5.0, objects=(1, 2, 99), caption={"kitchen": 0.9, "dining room": 0.1}),  # 1 m
        region(13, 5.0, 3.0),  # 2 m
        region(14, 2.0, 5.0),  # 3 m
        region("pred_0", 5.2, 5.0, predicted=True),  # imagined regions are not context
    ]
    nearby = nearby_regions(center, regions, {1: "fridge", 2: "sink"}, radius=4.0, max_count=3)
    assert [n.region_id for n in nearby] == [12, 13, 14]
    assert [n.distance for n in nearby] == pytest.approx([1.0, 2.0, 3.0])
    assert nearby[0].caption == {"kitchen": 0.9, "dining room": 0.1}
    assert nearby[0].contained_objects == ("fridge", "sink")
    assert nearby[0].center == (6.0, 0.0, 5.0)
    assert [n.region_id for n in nearby_regions(center, regions, {}, radius=4.0, max_count=5)] == [12, 13, 14, 10]


def test_unknown_regions_carry_their_nearby_regions():
    occupied, unknown = hallway_below((100, 140))
    (found,) = identify(occupied, unknown, [(140, 120)])
    near = region(1, found.center[0] + 1.0, found.center[2])
    far = region(2, found.center[0] + 4.5, found.center[2])
    (found,) = identify(occupied, unknown, [(140, 120)], regions=[far, near])
    assert [n.region_id for n in found.nearby] == [1]


def area(frontier, row, col, size, cells):
    return UnknownArea((frontier,), (row, col), size, np.array(cells))


def test_merging_links_chains_and_weights_centres_by_area():
    a = area(0, 0.0, 0.0, 100, [1, 2, 3])
    b = area(1, 0.0, 15.0, 300, [3, 4])
    c = area(2, 0.0, 30.0, 100, [5])
    d = area(3, 0.0, 100.0, 100, [9])
    merged = merge_candidates([d, c, a, b], eps=20.0)  # a-c are 30 apart, but linked through b
    assert [m.frontiers for m in merged] == [(0, 1, 2), (3,)]
    assert merged[0].centroid == pytest.approx((0.0, 15.0))  # (0 * 100 + 15 * 300 + 30 * 100) / 500
    assert merged[0].cells.tolist() == [1, 2, 3, 4, 5] and merged[0].area == 5
    assert merged[1] is d


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"num_rays": 0}, "num_rays=0"),
        ({"ray_length": 0.0}, "ray_length=0.0"),
        ({"min_area_fraction": 1.5}, "min_area_fraction=1.5"),
        ({"merge_distance": -1.0}, "merge_distance=-1.0"),
        ({"max_nearby": -1}, "max_nearby=-1"),
    ],
)
def test_bad_parameters_are_named(kwargs, message):
    occupied, unknown = hallway_below((100, 140))
    with pytest.raises(ValueError, match=message):
        identify(occupied, unknown, [(140, 120)], **kwargs)


def test_no_frontiers_no_regions():
    occupied, unknown = hallway_below((100, 140))
    assert identify_unknown_regions(occupied, unknown, np.zeros((0, 2), int), GRID, [], {}) == []


def per_ray_visible_cells(occupied, unknown, cell, num_rays, ray_length) -> set[int]:
    """The plain walk: each ray on its own, up to its first occupied cell or the border."""
    offsets, lengths = ray_offsets(num_rays, ray_length)
    rows, cols = occupied.shape
    seen = {cell[0] * cols + cell[1]} if unknown[cell] and not occupied[cell] else set()
    for k in range(num_rays):
        for d_row, d_col in offsets[k, : lengths[k]]:
            r, c = cell[0] + d_row, cell[1] + d_col
            if not (0 <= r < rows and 0 <= c < cols) or occupied[r, c]:
                break
            if unknown[r, c]:
                seen.add(int(r * cols + c))
    return seen


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 90), st.integers(1, 90)),
    obstacle_share=st.floats(0.0, 0.4),
    num_rays=st.integers(1, 700),
    ray_length=st.integers(1, 40),
)
def test_the_ray_tree_walk_visits_what_the_rays_visit(seed, shape, obstacle_share, num_rays, ray_length):
    rng = np.random.default_rng(seed)
    occupied = rng.random(shape) < obstacle_share
    unknown = rng.random(shape) < 0.6
    frontiers = np.stack([rng.integers(0, shape[0], 3), rng.integers(0, shape[1], 3)], axis=1)
    for frontier, area in zip(frontiers, visible_unknown_areas(occupied, unknown, frontiers, num_rays, ray_length),
                              strict=True):
        expected = per_ray_visible_cells(occupied, unknown, tuple(frontier), num_rays, ray_length)
        assert sorted(area.cells.tolist()) == sorted(expected) and area.area == len(expected)
        if expected:
            rows, cols = np.divmod(np.array(sorted(expected)), shape[1])
            assert area.centroid == pytest.approx((rows.mean(), cols.mean()))
