"""The exploitation gain's local subgraph and levels, the fusion rules, and the frontier policy computing each
step's gains once however often it re-chooses."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgnav.decision.exploitation import (
    ExploitationConfig,
    GraphViews,
    exploitation_gains,
    local_subgraph,
    node_scores,
    reference_exploitation_gains,
)
from sgnav.decision.frontier import FrontierConfig, FrontierPolicy
from sgnav.decision.fusion import fallback_choice, keep_pursued, weighted_utility
from sgnav.errors import ConfigError
from sgnav.frontiers import Frontier
from sgnav.interfaces import FrontierCandidate, NodeView
from sgnav.schema import validate_config
from sgnav.telemetry import Telemetry
from sgnav.testing import PictureWorld, TableScore
from sgnav_plugins.fusion import ExploitFusion, FallbackFusion, FallbackFusionConfig


def view(kind, node_id, labels, x, z, confidence=1.0, predicted=False):
    return NodeView(kind, node_id, labels, np.array([x, 0.0, z]), confidence, predicted=predicted)


def frontier_at(x, z):
    return Frontier(cell=(0, 0), position=(x, 0.0, z), size=10, distance=1.0, cells=np.zeros((10, 2), int))


# Two rooms: a bedroom region (with a bed) near x = 0 and a kitchen region (with an oven) near x = 10.
VIEWS = GraphViews.of(
    [
        view("region", 0, {"bedroom": 0.8, "hallway": 0.2}, 0.5, 0.0),
        view("object", 10, {"bed": 1.0}, 1.0, 0.0),
        view("region", 1, {"kitchen": 0.9, "dining room": 0.1}, 10.0, 0.0),
        view("object", 11, {"oven": 1.0}, 12.5, 0.0),  # far from its region's centre
        view("region", "pred_0", {"bathroom": 0.6, "bedroom": 0.4}, 20.0, 0.0, confidence=0.6, predicted=True),
    ],
    region_of=[-1, 0, -1, 2, -1],
    stair_floors=[],
)
TABLE = {"bedroom": 0.9, "hallway": 0.1, "bed": 1.0, "kitchen": 0.05, "dining room": 0.1, "oven": 0.0,
         "bathroom": 0.2}


def test_the_local_subgraph_holds_near_objects_their_regions_and_near_region_centres():
    config = ExploitationConfig()
    assert set(local_subgraph((1.2, 0.0), VIEWS, config)) == {0, 1}  # the bed and the bedroom
    assert set(local_subgraph((12.0, 0.0), VIEWS, config)) == {2, 3}  # the oven pulls in its kitchen 2.5 m away
    assert set(local_subgraph((20.5, 0.0), VIEWS, config)) == {4}  # a predicted region within 1.6 m
    assert set(local_subgraph((22.5, 0.0), VIEWS, config)) == {4}  # and within the larger predicted radius
    code = ExploitationConfig(predicted_radius=1.6, fallback_radius=2.0)  # the authors' code's radius
    assert set(local_subgraph((22.5, 0.0), VIEWS, code)) == set()
    assert set(local_subgraph((7.5, 0.0), VIEWS, config)) == {2}  # nothing within 1.6 m: nearest region in 3.2 m
    assert len(local_subgraph((30.0, 0.0), VIEWS, config)) == 0


def test_exploitation_gain_is_the_best_score_near_the_frontier_and_levels_switch():
    scores = node_scores(VIEWS, TableScore(TABLE), "bed")
    assert scores[0] == pytest.approx(0.8 * 0.9 + 0.2 * 0.1)  # caption-weighted top-2 captions
    assert scores[4] == pytest.approx(0.6 * (0.6 * 0.2 + 0.4 * 0.9))  # a prediction counts by its confidence
    frontiers = [frontier_at(1.2, 0.0), frontier_at(12.0, 0.0), frontier_at(30.0, 0.0)]
    everything = exploitation_gains(frontiers, VIEWS, scores, ExploitationConfig())
    assert everything == pytest.approx([1.0, scores[2], 0.0])
    regions = exploitation_gains(frontiers, VIEWS, scores, ExploitationConfig(levels=["region"]))
    assert regions == pytest.approx([scores[0], scores[2], 0.0])  # the bed no longer counts, its room does
    mean = exploitation_gains(frontiers, VIEWS, scores, ExploitationConfig(combine="mean"))
    assert mean[0] == pytest.approx((scores[0] + scores[1]) / 2)


def test_the_fallback_takes_the_exploitation_argmax_only_above_lambda():
    exploit = np.array([0.2, 0.25, 0.1])
    explore = np.array([0.1, 0.2, 0.9])
    distance = np.array([1.0, 2.0, 3.0])
    utility, basis = fallback_choice(exploit, explore, distance, 0.3, "global")
    assert basis == "exploration" and int(np.argmax(utility)) == 2
    exploit[1] = 0.35
    utility, basis = fallback_choice(exploit, explore, distance, 0.3, "global")
    assert basis == "exploitation" and int(np.argmax(utility)) == 1
    # per frontier: frontier 1 ranks by its S_s (0.35), the others by their S_g; frontier 2's 0.9 wins
    utility, basis = fallback_choice(exploit, explore, distance, 0.3, "per_frontier")
    assert utility.tolist() == [0.1, 0.35, 0.9] and basis == "exploration"


def test_the_fallback_fusion_counts_its_branches_and_keeps_a_pursued_frontier_within_its_margin():
    telemetry = Telemetry()
    fusion = FallbackFusion(FallbackFusionConfig(threshold=0.3, keep_margin=0.1), telemetry)
    f = frontier_at(0.0, 0.0)
    candidates = [FrontierCandidate(f, 1.0, 0.5, 0.1), FrontierCandidate(f, 2.0, 0.45, 0.1, pursued=True)]
    assert fusion.choose(candidates) == 1  # 0.45 is within 0.1 of 0.5: keep going
    candidates[1] = FrontierCandidate(f, 2.0, 0.2, 0.9, pursued=True)
    assert fusion.choose(candidates) == 0  # the exploitation branch: 0.5 beats 0.2 by more than the margin
    assert telemetry.counters["fusion_exploitation"] == 2
    assert fusion.choose([FrontierCandidate(f, 1.0, 0.1, 0.2), FrontierCandidate(f, 2.0, 0.1, 0.3)]) == 1
    assert telemetry.counters["fusion_exploration"] == 1 and fusion.choose([]) is None


def test_ties_go_to_the_nearest_and_weighted_utility_adds_closeness():
    assert keep_pursued(np.array([0.5, 0.5]), np.array([3.0, 1.0]), np.zeros(2, bool), 0.0) == 1
    utility = weighted_utility(np.array([0.0]), np.array([0.0]), np.array([5.0]), 0.5, 0.3, 0.2, 10.0)
    assert utility[0] == pytest.approx(0.2 * 0.5)


def test_bad_fusion_values_are_config_errors():
    with pytest.raises(ConfigError, match="threshold=1.5 must be in"):
        validate_config(FallbackFusionConfig, {"threshold": 1.5}, "fusion")
    with pytest.raises(ConfigError, match="mode='sometimes' is not allowed; choose one of: global, per_frontier"):
        validate_config(FallbackFusionConfig, {"mode": "sometimes"}, "fusion")


ROOMS = """
    ##############
    #A...........
    #............
    #..........b#
    ######..######
"""


def test_gains_are_computed_once_per_step_however_often_the_fusion_chooses_again():
    world = PictureWorld(ROOMS, {"b": "bed"}, block=0.5)
    score = TableScore({"bed": 1.0})
    policy = FrontierPolicy(FrontierConfig(), ExploitFusion(0.0, Telemetry()), 0.05, score, Telemetry())
    policy.reset(None)
    situation = world.situation()
    frontiers = policy.frontiers(situation)
    first = policy.candidates(frontiers, situation)
    policy.give_up(0, frontiers[0].cell)  # the loop gives a frontier up and asks again, same step
    policy.candidates(policy.frontiers(situation), situation)
    assert score.calls == 1 and all(c.exploitation_gain is not None and c.exploration_gain is None for c in first)
    policy.candidates(policy.frontiers(world.situation(step=2)), world.situation(step=2))
    assert score.calls == 2


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), nodes=st.integers(0, 60), combine=st.sampled_from(["max", "mean"]),
       levels=st.sampled_from([["object"], ["region", "floor"], ["object", "region", "floor"]]))
def test_the_vectorised_exploitation_gain_equals_the_plain_reference(seed, nodes, combine, levels):
    rng = np.random.default_rng(seed)
    kinds = rng.choice(["object", "region", "floor"], nodes, p=[0.6, 0.3, 0.1])
    views = [view(str(k), i, {"bed": 1.0}, *rng.uniform(0, 12, 2), predicted=bool(rng.random() < 0.3))
             for i, k in enumerate(kinds)]
    regions = [i for i, k in enumerate(kinds) if k == "region"]
    region_of = [int(rng.choice(regions)) if k == "object" and regions and rng.random() < 0.5 else -1 for k in kinds]
    stairs = [(float(rng.uniform(0, 12)), float(rng.uniform(0, 12)), i) for i, k in enumerate(kinds) if k == "floor"]
    graph = GraphViews.of(views, region_of, stairs)
    scores = rng.random(nodes)
    frontiers = [frontier_at(*rng.uniform(0, 12, 2)) for _ in range(8)]
    config = ExploitationConfig(combine=combine, levels=levels)
    fast = exploitation_gains(frontiers, graph, scores, config)
    assert fast == pytest.approx(reference_exploitation_gains(frontiers, graph, scores, config))
