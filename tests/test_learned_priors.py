"""priors: general (the hand-written tables) and learned (estimated from train houses), selectable by name."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sgnav import commonsense as cs
from sgnav.errors import ConfigError
from sgnav.imagination.unknown_regions import NearbyRegion, UnknownRegion
from sgnav.interfaces import PredictionRequest
from sgnav.scoring import cooccurrence_relevance
from sgnav.types import REGION_TYPES
from sgnav_plugins.learned_imagination import priors as learned_priors
from sgnav_plugins.predictors import CooccurrencePredictor, CooccurrencePredictorConfig
from sgnav_plugins.semantic_scores import CooccurrenceScore, CooccurrenceScoreConfig


def test_general_priors_are_the_hand_written_tables_to_the_last_bit():
    general = cs.priors_named("general")
    assert general is cs.GENERAL_PRIORS and general.room_objects is cs.ROOM_OBJECTS
    labels = [*cs.OBJECT_VOCABULARY, *REGION_TYPES, "no_such_label"]
    assert all(general.relevance(label, target) == cooccurrence_relevance(label, target)
               for label in labels for target in cs.OBJECT_VOCABULARY)
    assert all(general.floor_prior(room, upper) == cs.floor_prior(room, upper)
               for room in REGION_TYPES for upper in (True, False))
    assert all(general.neighbour_typicality(a, b) == cs.neighbour_typicality(a, b)
               for a in REGION_TYPES for b in REGION_TYPES)


def test_priors_are_chosen_by_registered_name():
    assert cs.prior_names()[:2] == ("general", "learned")
    with pytest.raises(ConfigError, match="priors='nope' is not registered; choose one of: general, learned"):
        cs.priors_named("nope")
    with pytest.raises(ValueError, match="registered already"):
        cs.register_priors("general", lambda: cs.GENERAL_PRIORS)
    with pytest.raises(ValueError, match="choose one of: general, learned"):
        CooccurrencePredictorConfig(priors="nope")
    with pytest.raises(ValueError, match="choose one of: general, learned"):
        CooccurrenceScoreConfig(priors="nope")


def test_the_shipped_learned_priors_load_and_know_the_houses():
    learned = cs.priors_named("learned")
    assert learned.name == "learned" and set(learned.room_prior) == set(REGION_TYPES)
    for table in (learned.room_prior, learned.upper_floor_share):
        assert all(0.0 < v < 1.0 for v in table.values())
    assert all(0.0 < v < 1.0 for row in learned.room_objects.values() for v in row.values())
    assert learned.upper_floor_share["bedroom"] > 0.6 > 0.2 > learned.upper_floor_share["kitchen"]
    assert learned.typicality("toilet", "bathroom") > 0.8 and learned.typicality("stairs", "stair hall") > 0.9
    assert learned.relevance("bed", "nightstand") != cs.GENERAL_PRIORS.relevance("bed", "nightstand")
    source = json.loads(learned_priors.SHIPPED_PRIORS.read_text())["source"]
    assert source["split"] == "train" and source["houses"] == learned_priors.DEFAULT_HOUSES
    assert learned_priors.SHIPPED_PRIORS.stat().st_size < 100_000


def test_estimating_priors_is_deterministic_and_round_trips(tmp_path):
    a = learned_priors.estimate_priors(houses=3, stream=open("/dev/null", "w"))
    b = learned_priors.estimate_priors(houses=3, stream=open("/dev/null", "w"))
    assert a == b and a["source"]["houses"] == 3 and a["source"]["split"] == "train"
    path = tmp_path / "priors.json"
    learned_priors.write_priors(a, path)
    loaded = learned_priors.load_priors(path)
    assert loaded.room_prior == a["room_prior"] and sum(loaded.room_prior.values()) == pytest.approx(1.0, abs=1e-4)


@pytest.mark.slow
def test_the_shipped_learned_priors_are_what_the_command_writes(tmp_path):
    out = tmp_path / "priors.json"
    assert learned_priors.run_priors_command(["--out", str(out)]) == 0
    assert out.read_text() == learned_priors.SHIPPED_PRIORS.read_text()


def test_bad_priors_files_are_refused_in_one_line_naming_the_file_and_what_to_run(tmp_path):
    good = json.loads(learned_priors.SHIPPED_PRIORS.read_text())
    truncated = tmp_path / "truncated.json"
    truncated.write_text(learned_priors.SHIPPED_PRIORS.read_text()[:500])
    foreign = tmp_path / "foreign.json"
    foreign.write_text(json.dumps({"rooms": []}))
    old = tmp_path / "old.json"
    old.write_text(json.dumps({**good, "version": 0}))
    rooms = tmp_path / "rooms.json"
    rooms.write_text(json.dumps({**good, "room_prior": {"bedroom": 1.0}}))
    cases = {tmp_path / "missing.json": "no such file", truncated: "not readable JSON",
             foreign: "not an sgnav learned-priors file", old: "learned-priors version 0",
             rooms: "tables for other room types"}
    for path, reason in cases.items():
        with pytest.raises(ConfigError) as error:
            learned_priors.load_priors(path)
        message = str(error.value)
        assert reason in message and str(path) in message and "sgnav imagination-priors" in message, message
        assert "\n" not in message


BEDROOM = NearbyRegion(6, {"bedroom": 0.9, "bathroom": 0.1}, (-1.0, 0.0, 1.0), 1.5, ("bed",))
REQUEST = PredictionRequest({"floors": []}, [UnknownRegion(0, (220, 180), (-1.0, 0.0, 1.0), 900, (0,), (BEDROOM,))],
                            None, "toilet", 1, 25)


def test_the_cooccurrence_predictor_and_score_read_the_chosen_priors():
    from sgnav.imagination.commonsense_prior import imagine_region

    general = CooccurrencePredictor(CooccurrencePredictorConfig())
    expected = imagine_region(REQUEST.unknown_regions[0], 1, "toilet", cs.ROOM_NEIGHBOURS, cs.ROOM_PRIOR,
                              cs.ROOM_OBJECTS, tuple(REGION_TYPES))
    [region] = general.predict(REQUEST)
    assert region.caption == expected.caption and region.objects[0].label == expected.objects[0].label
    assert np.array_equal(region.center, expected.center)
    [learned] = CooccurrencePredictor(CooccurrencePredictorConfig(priors="learned")).predict(REQUEST)
    assert learned.caption != region.caption and set(learned.caption) <= set(REGION_TYPES)
    assert CooccurrenceScore().relevance is cooccurrence_relevance  # the default path is untouched
    score = CooccurrenceScore(CooccurrenceScoreConfig(priors="learned"))
    assert score.relevance("bed", "toilet") == cs.priors_named("learned").relevance("bed", "toilet")


def test_priors_compose_as_config_keys():
    from sgnav_plugins.learned_imagination.dataset import compose_config

    config = compose_config(["predictor.priors=learned", "score.priors=learned"])
    assert config["predictor"]["priors"] == "learned" and config["score"]["priors"] == "learned"
    assert compose_config([])["predictor"]["priors"] == "general"


def test_floor_priors_choose_the_tables_an_unvisited_floor_is_rated_by():
    """``agent.stairs.floor_priors``: the floor nodes of unvisited floors (floor-change strategies, the
    exploitation gain's floor level) take their room types from the named tables; ``general`` is today's."""
    from sgnav.decision.floors import prior_labels
    from sgnav.decision.stairs import FloorChangePolicy, FloorLog
    from sgnav.stairs import StairConfig

    learned = cs.priors_named("learned")
    for upper in (True, False):
        assert prior_labels(upper) == prior_labels(upper, priors=cs.GENERAL_PRIORS)
        labels = prior_labels(upper, priors=learned)
        assert set(labels) <= set(REGION_TYPES) and sum(labels.values()) == pytest.approx(1.0)
    assert prior_labels(True, priors=learned) != prior_labels(True)  # shares counted in train houses
    stairs = type("Stairs", (), {"config": StairConfig(strategy="exhaust", floor_priors="learned")})()
    assert FloorChangePolicy(stairs, "explored", FloorLog()).priors is learned
    stairs.config = StairConfig(strategy="exhaust", floor_priors="nope")
    with pytest.raises(ConfigError, match="nope.*general"):
        FloorChangePolicy(stairs, "explored", FloorLog())
