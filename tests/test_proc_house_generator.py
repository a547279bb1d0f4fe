"""The house generator: determinism, structure, stairs, room and object distributions."""

import numpy as np
import pytest

from sgnav.types import GOAL_CATEGORIES, REGION_TYPES
from sgnav_plugins.proc_house import tables
from sgnav_plugins.proc_house.house import generate_house, shared_edge


def test_same_seed_same_house():
    a, b = generate_house(11, 2), generate_house(11, 2)
    np.testing.assert_array_equal(a.scene.lo, b.scene.lo)
    np.testing.assert_array_equal(a.scene.face_material, b.scene.face_material)
    assert [(r.type, r.rect) for r in a.rooms] == [(r.type, r.rect) for r in b.rooms]
    assert [o.category for o in a.objects] == [o.category for o in b.objects]
    assert [r.rect for r in generate_house(12, 2).rooms] != [r.rect for r in a.rooms]


@pytest.mark.parametrize("floors", [1, 2, 3])
def test_structure(floors):
    house = generate_house(5, floors)
    assert house.num_floors == floors
    lo, hi = tables.FOOTPRINT_SIDE
    assert lo <= house.width <= hi and lo <= house.depth <= hi
    assert {r.type for r in house.rooms} <= set(REGION_TYPES)
    for floor in house.floors:
        assert 2.5 <= floor.wall_height <= 3.0
        kinds = [r.type for r in house.rooms if r.floor == floor.index]
        assert (kinds.count("stair hall") == 1) == (floors > 1)
    assert len(house.stairs) == floors - 1
    for stair in house.stairs:
        assert stair.rise <= 0.2
        assert stair.top[1] - stair.bottom[1] == pytest.approx(stair.rise * stair.num_steps)
    for openings in house.openings.values():
        doors = [o.hi - o.lo for o in openings if not o.open_plan]
        assert all(0.85 <= w <= 1.2 + 1e-9 for w in doors)
    ids = [o.object_id for o in house.objects] + [s.stair_id for s in house.stairs]
    assert len(set(ids)) == len(ids) and 0 not in ids
    assert set(np.unique(house.scene.instance)) - {0} == set(ids)


def test_tables_cover_goals_and_distractors():
    assert set(GOAL_CATEGORIES) <= set(tables.OBJECT_KINDS)
    assert len(set(tables.OBJECT_KINDS) - set(GOAL_CATEGORIES)) >= 15
    assert set(tables.ROOM_CONTENTS) == set(REGION_TYPES)


def test_room_and_object_tendencies():
    """Bedrooms are likelier upstairs; beds sit in bedrooms and toilets in bathrooms, mostly."""
    upstairs, ground = [], []
    bed_rooms, toilet_rooms = [], []
    for seed in range(24):
        house = generate_house(seed, 2)
        rooms = {r.room_id: r for r in house.rooms}
        for room in house.rooms:
            (upstairs if room.floor else ground).append(room.type == "bedroom")
        bed_rooms += [rooms[o.room_id].type for o in house.objects if o.category == "bed"]
        toilet_rooms += [rooms[o.room_id].type for o in house.objects if o.category == "toilet"]
    assert np.mean(upstairs) > 1.5 * np.mean(ground)
    assert adjacency_share("kitchen", "dining room") > 2 * adjacency_share("bedroom", "dining room")
    assert adjacency_share("bedroom", "bathroom") > 2 * adjacency_share("kitchen", "bathroom")
    assert bed_rooms.count("bedroom") / len(bed_rooms) > 0.9
    assert toilet_rooms.count("bathroom") / len(toilet_rooms) > 0.9


def adjacency_share(kind: str, neighbour: str) -> float:
    """Share of rooms of ``kind`` that touch a room of type ``neighbour`` (same floor), over 24 houses."""
    touching = []
    for seed in range(24):
        rooms = generate_house(seed, 2).rooms
        for room in (r for r in rooms if r.type == kind):
            touching.append(any(other.type == neighbour and other.floor == room.floor and shared_edge(room.rect, other.rect)
                                for other in rooms if other is not room))
    return float(np.mean(touching))


def test_bad_floor_count_is_refused():
    with pytest.raises(ValueError, match="num_floors=0"):
        generate_house(1, 0)
