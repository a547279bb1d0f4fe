"""How close the agent's commonsense is to the tables a house was drawn from.

Pearson correlation over the (room type, object category) pairs the generator's room contents list (103): the
house's presence probability of the category in that room type against the agent's typicality
(:func:`sgnav.commonsense.object_room_likelihood`, ``ABSENT_WEIGHT`` where the agent's row does not list it).
1 would mean the agent knows the generator; a good but imperfect prior sits well below.
"""

from __future__ import annotations

import numpy as np

from sgnav.commonsense import object_room_likelihood

from .tables import HouseTables


def prior_correlation(tables: HouseTables) -> float:
    """Pearson r between ``tables.room_contents`` and the agent's commonsense (see the module docstring)."""
    pairs = [(room, category, p) for room, rows in tables.room_contents.items() for category, p, _ in rows]
    house = np.array([p for _, _, p in pairs])
    agent = np.array([object_room_likelihood(category, room) for room, category, _ in pairs])
    return float(np.corrcoef(house, agent)[0, 1])
