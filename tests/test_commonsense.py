"""The agent's commonsense: object typicality, room adjacency and floor priors, and their query functions."""

import pytest

from sgnav import commonsense as cs
from sgnav.types import REGION_TYPES, UNKNOWN_REGION


def test_tables_cover_every_room_type_with_values_in_range():
    assert set(cs.ROOM_OBJECTS) == set(cs.ROOM_PRIOR) == set(cs.UPPER_FLOOR_SHARE) == set(REGION_TYPES)
    assert sum(cs.ROOM_PRIOR.values()) == pytest.approx(1.0, abs=0.01)
    assert all(0 < v <= 1 for row in cs.ROOM_OBJECTS.values() for v in row.values())
    assert all(0 <= v <= 1 for v in cs.UPPER_FLOOR_SHARE.values())


@pytest.mark.parametrize("label, room", [("bed", "bedroom"), ("toilet", "bathroom"), ("sofa", "living room"),
                                         ("oven", "kitchen"), ("treadmill", "gym"), ("car", "garage")])
def test_typical_objects_point_to_their_room(label, room):
    posterior = cs.room_posterior([label])
    assert max(posterior, key=posterior.get) == room


def test_room_neighbours_are_symmetric_and_sensible():
    for room in REGION_TYPES:
        assert set(cs.ROOM_NEIGHBOURS[room]) == set(REGION_TYPES)
        for other in REGION_TYPES:
            value = cs.neighbour_typicality(room, other)
            assert 0 <= value <= 1 and value == cs.neighbour_typicality(other, room)
    assert cs.neighbour_typicality("kitchen", "dining room") > 4 * cs.neighbour_typicality("kitchen", "bedroom")
    assert cs.neighbour_typicality("bedroom", "bathroom") > 4 * cs.neighbour_typicality("bedroom", "garage")
    assert cs.neighbour_typicality(UNKNOWN_REGION, "kitchen") == cs.NEIGHBOUR_DEFAULT
    assert cs.neighbour_typicality("gym", "balcony") == cs.NEIGHBOUR_DEFAULT  # a pair the table does not list


def test_floor_priors_put_bedrooms_upstairs_and_kitchens_and_garages_downstairs():
    for room in REGION_TYPES:
        assert cs.floor_prior(room, True) + cs.floor_prior(room, False) == pytest.approx(1.0)
    assert cs.floor_prior("bedroom", True) > 0.6
    assert cs.floor_prior("kitchen", False) > 0.8 and cs.floor_prior("garage", False) > 0.9
    assert cs.floor_prior(UNKNOWN_REGION, True) == 0.5
    assert cs.object_upper_floor_share("bed") > 0.6 > 0.2 > cs.object_upper_floor_share("oven")
    assert cs.object_upper_floor_share("car") < 0.1
    assert cs.object_upper_floor_share("spaceship") == 0.5
    assert 0 < cs.object_upper_floor_share("chair") < 1
