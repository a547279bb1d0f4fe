"""Answer parsing: malformed and adversarial model answers parse to a valid object or a ParseFailure, never raise."""

from __future__ import annotations

import json
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgnav.llm import ParseFailure, extract_json, validation_error

FAIL = ParseFailure  # expected: a parse failure, not an exception

SCORES = {
    "type": "object",
    "required": ["scores"],
    "properties": {
        "scores": {"type": "object", "additionalProperties": {"type": "number", "minimum": 0, "maximum": 1}}
    },
}
REGIONS = {
    "type": "object",
    "required": ["regions"],
    "properties": {
        "regions": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["id", "caption"],
                "properties": {"caption": {"type": "object", "additionalProperties": {"type": "number"}}},
            },
        }
    },
}

# The scene-graph prediction prompt's own example notation (paper appendix), verbatim.
PAPER_EXAMPLE = (
    "dict('regions': [dict('id': pred_#RegionID, 'caption': dict(#RegionType1: #ConfScore1, #RegionType2: "
    "#ConfScore2), 'reasoning': #Reasoning, 'center': [x, y], 'objects': [dict('caption': #ObjectType, "
    "'center': [x, y], 'confidence': #ConfScore, 'corr_score': #CorrelationWithTarget)])])])"
)
# A model that follows the example's notation with real values (and copies its unbalanced tail).
PAPER_STYLE_ANSWER = (
    "Reasoning: beds are near bathrooms.\n# Start\n```json\ndict('regions': [dict('id': 'pred_0', 'caption': "
    "dict('bedroom': 0.7, 'bathroom': 0.3), 'reasoning': 'next to the bathroom', 'center': [345, 332], "
    "'objects': [dict('caption': 'bed', 'center': [340, 330], 'confidence': 0.8, 'corr_score': 0.9)])])])\n```\n# End"
)
PAPER_STYLE_VALUE = {
    "regions": [
        {
            "id": "pred_0",
            "caption": {"bedroom": 0.7, "bathroom": 0.3},
            "reasoning": "next to the bathroom",
            "center": [345, 332],
            "objects": [{"caption": "bed", "center": [340, 330], "confidence": 0.8, "corr_score": 0.9}],
        }
    ]
}
BED = {"scores": {"bed": 0.9}}

OK_NONE = {**BED, "ok": True, "why": None}

CASES = [
    # (id, answer, schema, expected value or FAIL)
    ("plain json", '{"scores": {"bed": 0.9}}', SCORES, BED),
    ("prose around", 'Sure! Here you go: {"scores": {"bed": 0.9}} Hope this helps.', SCORES, BED),
    ("json fence", '```json\n{"scores": {"bed": 0.9}}\n```', SCORES, BED),
    ("bare fence", '```\n{"scores": {"bed": 0.9}}\n```', SCORES, BED),
    ("start/end flags", '# Start\n{"scores": {"bed": 0.9}}\n# End', SCORES, BED),
    ("flags with fence", '# Start\n```json\n{"scores": {"bed": 0.9}}\n```\n# End', SCORES, BED),
    ("flags on one line", '#Start {"scores": {"bed": 0.9}} #End', SCORES, BED),
    ("flag without end", '# Start\n{"scores": {"bed": 0.9}}', SCORES, BED),
    ("flags win over echo", '{"scores": {"bed": 0.1}}\n# Start\n{"scores": {"bed": 0.9}}\n# End', SCORES, BED),
    ("single quotes", "{'scores': {'bed': 0.9}}", SCORES, BED),
    ("python constants", "{'scores': {'bed': 0.9}, 'ok': True, 'why': None}", None, OK_NONE),
    ("json words in python", "{'scores': {'bed': 0.9}, 'ok': true, 'why': null}", None, OK_NONE),
    ("trailing commas", '{"scores": {"bed": 0.9,},}', SCORES, BED),
    ("trailing comma in list", '{"a": [1, 2, 3,]}', None, {"a": [1, 2, 3]}),
    ("dict keywords", "dict(scores=dict(bed=0.9))", SCORES, BED),
    ("dict after prose apostrophe", "Here's my answer: dict(scores=dict(bed=0.9)). That's all.", SCORES, BED),
    ("not a dict call", "my_dict(x) and {'scores': {'bed': 0.9}}", SCORES, BED),
    ("paper dict colon notation", "dict('scores': dict('bed': 0.9))", SCORES, BED),
    ("paper style answer", PAPER_STYLE_ANSWER, REGIONS, PAPER_STYLE_VALUE),
    ("paper example placeholders", PAPER_EXAMPLE, REGIONS, FAIL),
    ("bare keys", "{scores: {bed: 0.9}}", SCORES, BED),
    ("bare keys with spaces", "{scores: {living room: 0.4}}", SCORES, {"scores": {"living room": 0.4}}),
    ("comments", '{"scores": {"bed": 0.9 // very likely\n}} /* done */', SCORES, BED),
    ("curly quotes", "{\u201cscores\u201d: {\u201cbed\u201d: 0.9}}", SCORES, BED),
    ("curly quotes as content", '{"why": "the \u201cmain\u201d bedroom", "scores": {"bed": 0.9}}', SCORES,
     {**BED, "why": "the \u201cmain\u201d bedroom"}),
    ("newline inside string", '{"why": "two\nlines"}', None, {"why": "two\nlines"}),
    ("brace inside string", '{"why": "a } b", "scores": {"bed": 0.9}}', SCORES, {**BED, "why": "a } b"}),
    ("apostrophe in prose", "Here's what I think: {'scores': {'bed': 0.9}}", SCORES, BED),
    ("escaped quote", "{'why': 'it\\'s a bedroom', 'scores': {'bed': 0.9}}", SCORES, {**BED, "why": "it's a bedroom"}),
    ("two objects, second valid", '{"note": "draft"} then {"scores": {"bed": 0.9}}', SCORES, BED),
    ("echoed schema then answer", '{"scores": {"<item>": "<number>"}}\n{"scores": {"bed": 0.9}}', SCORES, BED),
    ("tuple becomes list", "{'center': (3, 4)}", None, {"center": [3, 4]}),
    ("top-level list", "[1, 2, 3]", {"type": "array"}, [1, 2, 3]),
    ("unicode", '{"caption": "Küche ✓"}', None, {"caption": "Küche ✓"}),
    # failures
    ("empty", "", SCORES, FAIL),
    ("whitespace", "   \n\t ", SCORES, FAIL),
    ("no json at all", "I cannot help with that.", SCORES, FAIL),
    ("truncated", '{"scores": {"bed": 0.9, "sofa": 0.', SCORES, FAIL),
    ("wrong schema: missing key", '{"score": {"bed": 0.9}}', SCORES, FAIL),
    ("wrong schema: out of range", '{"scores": {"bed": 9}}', SCORES, FAIL),
    ("wrong schema: string number", '{"scores": {"bed": "high"}}', SCORES, FAIL),
    ("wrong type: list", '[{"scores": {"bed": 0.9}}]', SCORES, FAIL),
    ("NaN", '{"scores": {"bed": NaN}}', SCORES, FAIL),
    ("Infinity", '{"scores": {"bed": Infinity}}', SCORES, FAIL),
    ("overflowing float", '{"scores": {"bed": 1e999}}', SCORES, FAIL),
    ("python overflow", "{'scores': {'bed': 1e999}}", SCORES, FAIL),
    ("python set", "{'scores': {0.9, 0.1}}", SCORES, FAIL),
    ("python call", "{'scores': __import__('os').system('echo hi')}", SCORES, FAIL),
    ("bytes literal", "{'scores': b'bed'}", SCORES, FAIL),
    ("mismatched brackets", '{"scores": {"bed": 0.9]}', SCORES, FAIL),
    ("unterminated string", '{"scores": {"bed: 0.9}}', SCORES, FAIL),
    ("deep nesting", "[" * 50_000 + "]" * 50_000, SCORES, FAIL),
    ("unclosed nesting", "{" * 100_000, SCORES, FAIL),
    ("huge body", '{"scores": {"bed": 0.9}, "pad": "' + "x" * 300_000 + '"}', SCORES, FAIL),
    ("many apostrophes", "'" * 50_001 + '{"scores": {"bed": 0.9}}', SCORES, BED),
    ("not text", None, SCORES, FAIL),
    ("bytes answer", b'{"scores": {"bed": 0.9}}', SCORES, FAIL),
]


@pytest.mark.parametrize(("answer", "schema", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_answer_table(answer, schema, expected):
    result = extract_json(answer, schema)
    if expected is FAIL:
        assert isinstance(result, ParseFailure)
        assert result.reason and "\n" not in result.reason
    else:
        assert json.dumps(result, sort_keys=True) == json.dumps(expected, sort_keys=True)  # True is not 1
    if schema is not None and not isinstance(result, ParseFailure):
        assert validation_error(result, schema) is None


def test_table_is_large_enough():
    assert sum(1 for c in CASES if c[0] != "plain json") >= 30


def test_schema_failure_says_where_and_why():
    failure = extract_json('{"scores": {"bed": 9}}', SCORES)
    assert isinstance(failure, ParseFailure)
    assert "scores/bed" in failure.reason and "9" in failure.reason


def test_adversarial_answers_are_bounded_in_time():
    worst = ["[" * 150_000, "{'" * 90_000, "dict(" * 30_000, '{"a":' * 30_000]
    start = time.perf_counter()
    for answer in worst:
        assert isinstance(extract_json(answer, SCORES), ParseFailure)
    assert time.perf_counter() - start < 3.0  # linear scans: ~0.2 s on one idle core


JSONISH = st.text(alphabet=st.sampled_from(list("{}[]()'\":,#`=\\ \nabdict0.9-eEnulTrueNoFs")), max_size=200)


@settings(max_examples=300, deadline=None)
@given(JSONISH)
def test_random_jsonish_text_never_raises(text):
    result = extract_json(text, SCORES)
    assert isinstance(result, ParseFailure) or validation_error(result, SCORES) is None


@settings(max_examples=100, deadline=None)
@given(
    st.dictionaries(
        st.text(st.characters(blacklist_characters="#`"), min_size=1, max_size=12),  # no flags or fences in keys
        st.floats(0, 1),
        min_size=1,
        max_size=6,
    )
)
def test_any_valid_answer_survives_python_spelling(scores):
    spelled = "Answer:\n# Start\n" + repr({"scores": scores}) + "\n# End"
    assert extract_json(spelled, SCORES) == {"scores": scores}
