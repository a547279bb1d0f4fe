"""Per-house perturbation of the generator's tables, and how far the agent's commonsense is from them."""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sgnav.errors import ConfigError
from sgnav_plugins.proc_house import tables
from sgnav_plugins.proc_house.env import ProcHouseConfig, World, parse_scene_id, scene_id_of
from sgnav_plugins.proc_house.house import generate_house
from sgnav_plugins.proc_house.priors import prior_correlation
from sgnav_plugins.proc_house.tables import GENERATOR_TABLES, perturbed_tables

COMMONSENSE = Path(__file__).resolve().parents[1] / "sgnav" / "commonsense.py"


def test_zero_noise_keeps_the_generator_tables():
    assert perturbed_tables(np.random.default_rng(0), 0.0) is GENERATOR_TABLES
    assert generate_house(5, 2, 0.0).tables is GENERATOR_TABLES


def test_the_perturbation_is_drawn_from_the_house_seed():
    a, b = generate_house(5, 2, 0.3), generate_house(5, 2, 0.3)
    assert a.tables == b.tables != GENERATOR_TABLES
    assert generate_house(6, 2, 0.3).tables != a.tables
    assert [o.category for o in generate_house(5, 2, 0.6).objects] != [o.category for o in generate_house(5, 2).objects]


def test_presence_probabilities_keep_their_mean_and_get_the_documented_spread():
    noise, draws = 0.3, 400
    rng = np.random.default_rng(1)
    samples = [perturbed_tables(rng, noise) for _ in range(draws)]
    for room, rows in tables.ROOM_CONTENTS.items():
        for k, (category, p, _) in enumerate(rows):
            values = np.array([s.room_contents[room][k][1] for s in samples])
            assert values.mean() == pytest.approx(p, abs=0.03), (room, category)
            assert values.std() == pytest.approx(noise * np.sqrt(p * (1 - p)), rel=0.2, abs=0.005), (room, category)
    factors = np.array([s.upper_floor_weights["bedroom"] for s in samples]) / tables.UPPER_FLOOR_WEIGHTS["bedroom"]
    assert factors.mean() == pytest.approx(1.0, abs=0.05) and factors.std() == pytest.approx(noise, rel=0.15)
    assert all(s.upper_floor_weights["garage"] == 0.0 for s in samples[:20])


def test_scene_ids_name_the_table_noise():
    assert scene_id_of(12, 2, 0.3) == "proc_house/12_2f_t0.3"
    assert parse_scene_id("proc_house/12_2f_t0.3") == (12, 2, 0.3)
    assert parse_scene_id(scene_id_of(12, 2, 1e-05)) == (12, 2, 1e-05)
    assert parse_scene_id("proc_house/12_2f") == (12, 2, 0.0)  # files written before the perturbation
    world = World("proc_house/12_2f_t0.3", ProcHouseConfig(table_noise=0.0, width=32, height=24))
    assert world.house.tables == generate_house(12, 2, 0.3).tables
    with pytest.raises(ConfigError, match="not a proc_house scene"):
        parse_scene_id("proc_house/12_2f_tx")


def test_commonsense_imports_nothing_from_the_simulator():
    imported = set()
    for node in ast.walk(ast.parse(COMMONSENSE.read_text())):
        if isinstance(node, ast.Import):
            imported |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported |= {f"{node.module}.{alias.name}" if node.module == "sgnav" else node.module or ""
                         for alias in node.names}
    assert imported <= {"__future__", "collections.abc", "dataclasses", "numpy", "sgnav.errors", "sgnav.portable", "sgnav.types"}
    loaded = subprocess.run(
        [sys.executable, "-c", "import sys, sgnav.commonsense; print(sorted(m for m in sys.modules if 'sgnav_plugins' in m))"],
        capture_output=True, text=True, check=True,
    ).stdout.strip()
    assert loaded == "[]"


def test_the_commonsense_is_a_good_but_imperfect_prior_of_the_generator():
    """Correlated (it is sensible) but far from a copy: r below 0.9 on the generator's own tables, few values
    identical, and lower again on the houses' perturbed tables."""
    from sgnav.commonsense import object_room_likelihood

    r = prior_correlation(GENERATOR_TABLES)
    assert 0.6 < r < 0.9
    identical = sum(object_room_likelihood(c, room) == p for room, rows in tables.ROOM_CONTENTS.items() for c, p, _ in rows)
    assert identical < 25
    houses = [prior_correlation(perturbed_tables(np.random.default_rng([seed, 13]), 0.3)) for seed in range(40)]
    assert np.median(houses) < r - 0.04
