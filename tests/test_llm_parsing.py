"""Answer parsing: malformed and adversarial model answers parse to a valid object or a ParseFailure, never raise."""

from __future__ import annotations

import json
import re
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgnav.llm import ParseFailure, extract_json, parsing, validation_error
from tests.conftest_llm import ADVERSARIAL_ANSWERS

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
    ("hex number", '{"scores": {"bed": 0x1}}', SCORES, FAIL),
    ("hex number in python", "{'scores': {'bed': 0x1}}", SCORES, FAIL),
    ("octal and binary numbers", "{'scores': {'bed': 0o1, 'sofa': 0b1}}", SCORES, FAIL),
    ("hex inside a string", "{'why': 'colour 0x1F', 'scores': {'bed': 0.9}}", SCORES, {**BED, "why": "colour 0x1F"}),
    ("same label, two scores", '{"scores": {"bed": 0.1, "bed": 0.9}}', SCORES, FAIL),
    ("same label, two scores in python", "{'scores': {'bed': 0.1, 'bed': 0.9}}", SCORES, FAIL),
    ("same label, two scores in dict()", "dict(scores=dict(bed=0.1, bed=0.9))", SCORES, FAIL),
    ("same label, same score", "{'scores': {'bed': 0.9, 'bed': 0.9}}", SCORES, BED),
    ("refused object, then a valid one", '{"scores": {"bed": 0.1, "bed": 0.2}} {"scores": {"bed": 0.9}}', SCORES,
     BED),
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


def test_refusals_say_why():
    assert "twice" in extract_json('{"scores": {"bed": 0.1, "bed": 0.9}}', SCORES).reason
    assert "base 16" in extract_json("{'scores': {'bed': 0x1}}", SCORES).reason


NONEMPTY_SCORES = {**SCORES, "properties": {"scores": {**SCORES["properties"]["scores"], "minProperties": 1}}}
BED_AND_SOFA = {"properties": {"scores": {"required": ["bed", "sofa"]}}}


def test_the_first_block_valid_under_the_schema_wins_not_the_first_that_parses():
    answer = '# Start\n{"scores": {}}\n# End\nSorry, here it is:\n# Start\n{"scores": {"bed": 0.9}}\n# End'
    assert extract_json(answer, NONEMPTY_SCORES) == BED
    assert extract_json(answer, SCORES) == {"scores": {}}  # the empty block is valid under the laxer schema


def test_a_block_valid_under_prefer_wins_over_an_earlier_valid_one():
    complete = {"scores": {"bed": 0.9, "sofa": 0.2}}
    answer = f"```json\n{json.dumps(BED)}\n```\n```json\n{json.dumps(complete)}\n```"
    assert extract_json(answer, SCORES, prefer=BED_AND_SOFA) == complete
    assert extract_json(answer, SCORES) == BED
    assert extract_json(json.dumps(BED), SCORES, prefer=BED_AND_SOFA) == BED  # nothing preferred: the first valid


@pytest.mark.parametrize("shape", sorted(ADVERSARIAL_ANSWERS))
def test_200k_characters_of_each_adversarial_shape_parse_in_well_under_a_second(shape):
    answer = ADVERSARIAL_ANSWERS[shape](parsing.MAX_ANSWER_CHARS)
    assert len(answer) == parsing.MAX_ANSWER_CHARS
    start = time.perf_counter()
    result = extract_json(answer, SCORES)
    assert time.perf_counter() - start < 1.0  # a regression guard: linear stages take ~0.3 s at most here
    assert isinstance(result, ParseFailure) or validation_error(result, SCORES) is None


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


# -- the linear stages against the plain regexes they replace (which backtrack quadratically) ----------------

REFERENCE_FLAGGED = re.compile(r"#+\s*start\b(.*?)(?:#+\s*end\b|\Z)", re.IGNORECASE | re.DOTALL)
REFERENCE_FENCED = re.compile(r"```[A-Za-z0-9_-]*[ \t]*\n?(.*?)(?:```|\Z)", re.DOTALL)
REFERENCE_STRING = re.compile(r""""(?:\\.|[^"\\])*"|'(?:\\.|[^'\\])*'""", re.DOTALL)
REFERENCE_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.DOTALL)
REFERENCE_BARE_KEY = re.compile(r"([{,]\s*)([A-Za-z_][\w\- ]*?)(\s*:)")

FLAGGY = st.text(alphabet=st.sampled_from(list("#` \n\tstarndSTARTENDjson{}x")), max_size=80)
CODEY = st.text(alphabet=st.sampled_from(list("\"'\\/*\n {},:ab _-1")), max_size=80)


@settings(max_examples=400, deadline=None)
@given(FLAGGY)
def test_flag_and_fence_scans_equal_the_reference_regexes(text):
    assert parsing._flagged_blocks(text) == [m.group(1) for m in REFERENCE_FLAGGED.finditer(text)]
    assert parsing._fenced_blocks(text) == [m.group(1) for m in REFERENCE_FENCED.finditer(text)]


def reference_outside_strings(text, transform):
    parts, last = [], 0
    for match in REFERENCE_STRING.finditer(text):
        parts += [transform(text[last : match.start()]), match.group()]
        last = match.end()
    return "".join([*parts, transform(text[last:])])


def reference_repair(code):
    code = REFERENCE_COMMENT.sub("", code)
    code = re.sub(r",(\s*[}\]])", r"\1", code)
    return REFERENCE_BARE_KEY.sub(lambda m: f'{m.group(1)}"{m.group(2).strip()}"{m.group(3)}', code)


@settings(max_examples=400, deadline=None)
@given(CODEY)
def test_string_splitting_and_repairs_equal_the_reference_regexes(text):
    code = parsing._CodeAndStrings(text)
    assert code.strings == REFERENCE_STRING.findall(text)
    assert code.with_code(code.code) == text
    expected = reference_outside_strings(text, reference_repair)
    assert code.with_code(parsing._repair_code(code.code, code.placeholder)) == expected


def reference_closing_indices(text):
    ends, stack, i = {}, [], 0
    while i < len(text):
        char = text[i]
        if char in "\"'" and stack:
            match = REFERENCE_STRING.match(text, i)
            i = match.end() if match else i + 1
            continue
        if char in "{[(":
            stack.append((i, {"{": "}", "[": "]", "(": ")"}[char]))
        elif char in ")]}":
            if stack and stack[-1][1] == char:
                ends[stack.pop()[0]] = i + 1
            else:
                stack.clear()
        i += 1
    return ends


def reference_rewrite_dict_calls(text):
    call_at = re.compile(r"\bdict\s*\(")
    keyword = re.compile(r"\s*([A-Za-z_]\w*)\s*=(?!=)")

    def emit_keyword(i, out):
        match = keyword.match(text, i)
        if match is None:
            return i
        out.append(f'"{match.group(1)}":')
        return match.end()

    first = call_at.search(text)
    if first is None:
        return text
    out, closers, i = [text[: first.start()]], [], first.start()
    while i < len(text):
        string = REFERENCE_STRING.match(text, i) if text[i] in "\"'" else None
        previous_is_word = i > 0 and (text[i - 1].isalnum() or text[i - 1] == "_")
        call = call_at.match(text, i) if text[i] == "d" and not previous_is_word else None
        if string:
            out.append(string.group())
            i = string.end()
        elif call:
            out.append("{")
            closers.append("}")
            i = emit_keyword(call.end(), out)
        elif text[i] in "{[(":
            out.append(text[i])
            closers.append({"{": "}", "[": "]", "(": ")"}[text[i]])
            i += 1
        elif text[i] in ")]}":
            out.append(closers.pop() if closers else text[i])
            i += 1
        elif text[i] == "," and closers and closers[-1] == "}":
            out.append(",")
            i = emit_keyword(i + 1, out)
        else:
            out.append(text[i])
            i += 1
    return "".join(out)


BRACKETY = st.lists(
    st.sampled_from(["dict(", "dict (", "d", "(", ")", "{", "}", "[", "]", ",", "'", '"', "\\", "a=", "b =", "==",
                     " ", "x", "_dict("]),
    max_size=40,
).map("".join)


@settings(max_examples=400, deadline=None)
@given(BRACKETY)
def test_bracket_matching_and_dict_rewriting_equal_the_reference_scans(text):
    assert parsing._closing_indices(text) == reference_closing_indices(text)
    assert parsing._rewrite_dict_calls(text) == reference_rewrite_dict_calls(text)
