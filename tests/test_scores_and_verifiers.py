"""Score plugins (distance, cooccurrence, text_embedding, CLIP-T, CLIP-V, llm on region nodes) and verifier plugins
(confidence; vlm against the fake OpenAI server, with malformed and failing answers)."""

from __future__ import annotations

import numpy as np
import pytest

from sgnav.interfaces import EvidenceFrame, NodeView, VerificationRequest
from sgnav.registry import default_registry
from sgnav.schema import validate_config
from sgnav_plugins.scores import LLMScore
from sgnav_plugins.verifiers import ConfidenceVerifier, ConfidenceVerifierConfig, VlmVerifier, VlmVerifierConfig
from tests.conftest_llm import FakeContext, fake_server, fake_server_config, make_client  # noqa: F401 (fixtures)
from tests.fake_openai_server import Reply
from tests.test_captioners import tiny_clip  # noqa: F401 (fixture: registers the tiny open_clip config)

BEDROOM = NodeView("region", 3, {"bedroom": 0.7, "wardrobe area": 0.2}, np.array([1.0, 0.0, 2.0]), 0.8)


def build(name: str, **values):
    spec = default_registry().get("score", name)
    return spec.factory(validate_config(spec.schema, values, "score"), None)


@pytest.mark.parametrize("name", ["cooccurrence", "text_embedding"])
def test_scores_with_semantics_rank_bed_above_toilet_for_a_bedroom(name):
    score = build(name)
    bed, toilet = score.score([BEDROOM], "bed")[0], score.score([BEDROOM], "toilet")[0]
    assert 0.0 <= toilet < bed <= 1.0
    nightstand = NodeView("object", 7, {"nightstand": 1.0}, np.zeros(3), 1.0)
    assert score.score([nightstand], "bed")[0] > score.score([nightstand], "toilet")[0]


def test_cooccurrence_scores_the_target_itself_one():
    assert build("cooccurrence").score([NodeView("object", 1, {"bed": 1.0}, np.zeros(3), 0.9)], "bed") == [1.0]


def test_the_distance_score_prefers_near_nodes_and_knows_no_semantics():
    score = build("distance", scale=10.0)
    near = NodeView("object", 1, {"toilet": 1.0}, np.zeros(3), 1.0, distance=2.0)
    far = NodeView("object", 2, {"bed": 1.0}, np.zeros(3), 1.0, distance=8.0)
    assert score.score([near, far, BEDROOM], "bed") == pytest.approx([0.8, 0.2, 0.0])


@pytest.mark.parametrize("name", ["clip_text", "clip_visual"])
def test_clip_scores_have_one_value_per_node_in_range_and_are_deterministic(name, tiny_clip):
    score = build(name, model="sgnav-tiny-clip", pretrained=None)
    rng = np.random.default_rng(0)
    crops = tuple(rng.integers(0, 255, (64, 64, 3), dtype=np.uint8) for _ in range(2))
    chair = NodeView("object", 4, {"chair": 1.0}, np.zeros(3), 1.0, crops=crops)
    nodes = [BEDROOM, chair]
    first = score.score(nodes, "bed")
    assert len(first) == 2 and all(0.0 <= v <= 1.0 for v in first)
    assert score.score(nodes, "bed") == first
    if name == "clip_visual":
        plain = NodeView("object", 4, {"chair": 1.0}, np.zeros(3), 1.0)
        assert score.score([plain], "bed")[0] == pytest.approx(build("clip_text", model="sgnav-tiny-clip",
                                                                       pretrained=None).score([plain], "bed")[0])
        assert score.uses_crops


def test_the_llm_score_rates_a_region_by_its_two_captions(make_client, fake_server):
    client, _ = make_client()
    fake_server.script(Reply(content='{"scores": {"bedroom": 0.9, "wardrobe area": 0.3}}'))
    [value] = LLMScore(client, labels_per_request=40).score([BEDROOM], "bed")
    assert value == pytest.approx((0.7 * 0.9 + 0.2 * 0.3) / 0.9)


# -- verifiers ------------------------------------------------------------------------------------------------


def request(detections=4, views=2, confidence=0.8, frames=(), region=None, nearby=()):
    node = NodeView("object", 5, {"tv_monitor": 1.0}, np.zeros(3), confidence)
    return VerificationRequest(node, "tv_monitor", detections, confidence, views, tuple(frames),
                               region or {}, tuple(nearby), step=10)


def test_the_confidence_verifier_wants_repeated_confident_detections_from_several_places():
    verifier = ConfidenceVerifier(ConfidenceVerifierConfig())
    assert verifier.verify(request()).decision == "accepted"
    assert verifier.verify(request(detections=2)).decision == "undecided"
    assert verifier.verify(request(views=1)).decision == "undecided"
    assert verifier.verify(request(detections=4, confidence=0.5)).decision == "undecided"
    assert verifier.verify(request(detections=8, confidence=0.5)).decision == "rejected"  # a look-alike


def frame() -> EvidenceFrame:
    return EvidenceFrame(step=3, rgb=np.full((60, 80, 3), 90, np.uint8), box=(10, 20, 40, 60), confidence=0.9)


def vlm(make_client, **config):
    client, telemetry = make_client()
    return VlmVerifier(VlmVerifierConfig(**config), client), telemetry


@pytest.mark.parametrize("answer, decision", [
    ('{"answer": "yes", "reason": "a screen on a stand"}', "accepted"),
    ("```json\n{'answer': 'No', 'reason': 'a dark cabinet'}\n```", "rejected"),
    ("Yes. It is a television.", "accepted"),
    ("no", "rejected"),
])
def test_the_vlm_verifier_reads_yes_and_no_in_any_spelling(answer, decision, make_client, fake_server):
    verifier, _ = vlm(make_client)
    fake_server.script(Reply(content=answer))
    verdict = verifier.verify(request(frames=[frame()], region={"tv room": 0.6, "living room": 0.3},
                                      nearby=("sofa", "tv_stand")))
    assert verdict.decision == decision
    sent = fake_server.requests[-1]
    question = sent.text_parts()[-1]
    assert "tv monitor" in question and "tv room (60%)" in question and "sofa, tv stand" in question
    assert len(sent.image_urls()) == 1 and sent.image_urls()[0].startswith("data:image/png;base64,")


def test_without_context_the_question_holds_only_the_image(make_client, fake_server):
    verifier, _ = vlm(make_client, context="none")
    fake_server.script(Reply(content='{"answer": "yes"}'))
    verifier.verify(request(frames=[frame()], region={"tv room": 0.6}, nearby=("sofa",)))
    question = fake_server.requests[-1].text_parts()[-1]
    assert "tv room" not in question and "sofa" not in question


@pytest.mark.parametrize("reply, fault", [
    (Reply(content="maybe, hard to say"), "parse_error"),
    (Reply(content=""), "empty"),
    (Reply(status=500), "server_error"),
    (Reply(body=b"not json at all"), "server_error"),
])
def test_a_malformed_or_failing_answer_is_undecided_and_counted(reply, fault, make_client, fake_server):
    verifier, telemetry = vlm(make_client)
    fake_server.script(reply)
    verdict = verifier.verify(request(frames=[frame()]))
    assert verdict.decision == "undecided"
    assert telemetry.fallbacks[fault] == 1


def test_the_vlm_is_not_asked_before_enough_evidence(make_client, fake_server):
    verifier, _ = vlm(make_client)
    assert verifier.verify(request(detections=2, frames=[frame()])).decision == "undecided"
    assert verifier.verify(request(frames=[])).decision == "undecided"
    assert fake_server.hits == 0
