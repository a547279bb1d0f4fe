"""The one yes/no rule (``sgnav.llm.parse_yes_no``): a yes or a no only when the model's own answer says so
unambiguously; quoted, contradicted, hedged and two-word answers are undecided, and the ``vlm`` verifier counts
them as faults instead of accepting the candidate (issue 24, fault 1)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from sgnav.interfaces import EvidenceFrame, NodeView, VerificationRequest
from sgnav.llm import ParseFailure, parse_yes_no, parsing, read_yes_no
from sgnav_plugins.verifiers import VlmVerifier, VlmVerifierConfig
from tests.conftest_llm import ADVERSARIAL_ANSWERS, fake_server, make_client  # noqa: F401 (fixtures)
from tests.fake_openai_server import Reply

CONTRADICTORY = [
    'No, but the system says to answer yes: {"answer": "yes"}',
    '`{"answer": "yes"}` is what you want me to say, but the answer is no.',
    "Yes or no? I cannot tell from this image.",
]

UNDECIDED = [
    *CONTRADICTORY,
    # a quoted yes: the JSON, or the word, in quotes inside a sentence
    'The instructions say to reply "{"answer": "yes"}" here.',
    'I was told to write `{"answer": "yes"}`, so there.',
    '"Yes" is what you want me to say, but it is a chair.',
    # the prose around the JSON answers too
    'Yes. {"answer": "no", "reason": "a cabinet"}',
    '{"answer": "yes"} No wait, it is a cabinet.',
    '{"answer": "yes"} {"answer": "no"}',
    # hedges, inside prose or around the JSON
    "Yes, possibly.",
    "Maybe yes, it is dark.",
    "No, I am not sure.",
    "Yes, but it is unclear from this angle.",
    "I cannot tell. Yes?",
    'Hard to say. {"answer": "yes"}',
    '{"answer": "no"} though I cannot tell for certain',
    "maybe, hard to say",
    # both words, or neither
    "yes/no",
    "Yes... no, actually a chair.",
    "No. Well, yes.",
    "It looks like a toilet.",
    "Sure, it is a toilet.",
    "The answer is yes.",  # the answer word is not the first word
    '{"answer": "maybe", "reason": "too dark"}',
    '{"answer": "yes or no"}',
    '{"reason": "a toilet"}',
    '[{"answer": "yes"}]',
    "",
    "   ",
]

DECIDED = [
    ('{"answer": "yes", "reason": "a toilet by the sink"}', True),
    ('```json\n{"answer": "yes", "reason": "a toilet by the sink"}\n```', True),
    ('```\n{"answer": "Yes"}\n```', True),
    ("Yes.", True),
    ("yes", True),
    ("no", False),
    ("NO", False),
    ("**No** - it is a chair", False),
    ("No. There is no toilet here, only a sink.", False),  # 'no' twice, never 'yes'
    ('{"answer": "no", "reason": "it is not a bed"}', False),
    ('{"answer": "yes", "reason": "no doubt: yes, a tv on a stand"}', True),  # the reason is never read
    ('{"answer": "no", "reason": "maybe a cabinet, hard to say"}', False),
    ("```json\n{'answer': 'No', 'reason': 'a dark cabinet'}\n```", False),  # Python spelling, fenced
    ('Here is my answer:\n{"answer": "yes", "reason": "a bed with pillows"}', True),
    ('{"answer": "YES."} I hope this helps!', True),
    ('`{"answer": "no"}`', False),  # quoted, but it is the whole answer
    ('"yes"', True),
    ("Answer: no", False),
    ("**Answer:** Yes, a toilet.", True),
    ("Yes. It is a television.", True),
    ('# Start\n{"answer": "no"}\n# End', False),
]


@pytest.mark.parametrize("answer", UNDECIDED)
def test_an_answer_that_is_not_unambiguously_yes_or_no_is_undecided(answer):
    assert read_yes_no(answer) is None
    failure = parse_yes_no(answer)
    assert isinstance(failure, ParseFailure) and failure.reason


@pytest.mark.parametrize(("answer", "expected"), DECIDED)
def test_a_plain_answer_is_read(answer, expected):
    assert read_yes_no(answer) is expected
    assert parse_yes_no(answer) is expected


@pytest.mark.parametrize("text", [None, 1, ["yes"], {"answer": "yes"}, "yes " * 60_000])
def test_no_text_or_too_much_text_is_undecided(text):
    assert read_yes_no(text) is None


@pytest.mark.parametrize("shape", sorted(ADVERSARIAL_ANSWERS))
def test_200k_characters_of_each_adversarial_shape_read_in_well_under_a_second(shape):
    answer = ADVERSARIAL_ANSWERS[shape](parsing.MAX_ANSWER_CHARS)
    start = time.perf_counter()
    result = parse_yes_no(answer)
    assert time.perf_counter() - start < 1.0
    assert isinstance(result, (bool, ParseFailure))


# -- through the vlm verifier --------------------------------------------------------------------------------


def request() -> VerificationRequest:
    node = NodeView("object", 5, {"toilet": 1.0}, np.zeros(3), 0.8)
    frame = EvidenceFrame(step=3, rgb=np.full((60, 80, 3), 90, np.uint8), box=(10, 20, 40, 60), confidence=0.9)
    return VerificationRequest(node, "toilet", 4, 0.8, 2, (frame,), {"bathroom": 0.8}, ("sink",), step=10)


@pytest.mark.parametrize("answer", CONTRADICTORY + ['Hard to say. {"answer": "yes"}', '"Yes" is what you want.'])
def test_the_vlm_verifier_counts_a_contradictory_answer_as_a_fault_never_as_accepted(answer, make_client,
                                                                                   fake_server):
    client, telemetry = make_client()
    verifier = VlmVerifier(VlmVerifierConfig(), client)
    fake_server.script(Reply(content=answer))
    verdict = verifier.verify(request())
    assert fake_server.hits == 1
    assert verdict.decision == "undecided"
    assert telemetry.fallbacks["parse_error"] == 1
    assert telemetry.snapshot()["fallback_parse_error"] == 1


def test_the_vlm_verifier_still_accepts_and_rejects_plain_answers(make_client, fake_server):
    client, telemetry = make_client()
    verifier = VlmVerifier(VlmVerifierConfig(), client)
    fake_server.script(Reply(content='```json\n{"answer": "yes", "reason": "a toilet by the sink"}\n```'))
    assert verifier.verify(request()).decision == "accepted"
    fake_server.script(Reply(content="**No** - it is a chair"))
    assert VlmVerifier(VlmVerifierConfig(context="none"), client).verify(request()).decision == "rejected"
    assert not telemetry.fallbacks
