"""Pull one JSON object out of a model's free-text answer and check it against a JSON schema.

Models wrap their answer in prose, in the paper's ``# Start ... # End`` flags, in code fences, or write it in
Python's spelling (single quotes, ``True``/``None``, ``dict(...)``, even the paper's own ``dict('k': v)``) with
trailing commas. :func:`extract_json` tries, in order:

1. locate: the text between the flags, inside each code fence, then the whole answer;
2. rewrite ``dict(...)`` calls as ``{...}`` (both ``dict(k=v)`` and ``dict('k': v)``);
3. cut out each balanced ``{...}`` / ``[...]`` span, first to last;
4. decode a span as strict JSON, then as repaired JSON (trailing commas, comments, bare keys), then as a Python
   literal; then all three again with curly quotes straightened;
5. validate against the schema: the first span that decodes and validates is the answer (with ``prefer``, the
   first span valid under ``prefer`` wins over an earlier one valid only under ``schema``).

Refused outright: an object that gives one key twice with different values (which of them did the model mean?),
and integers written in hex, octal or binary (``0x1`` is no score). The result is the object or a
:class:`ParseFailure` saying why none was found; it never raises.

A yes/no answer is read by :func:`parse_yes_no` (or :func:`read_yes_no`, ``None`` for undecided), the one rule
for every such reader: yes or no only when the model's own answer says so unambiguously; a quoted, contradicted
or hedged answer, or one with both words, is undecided (see its docstring).

Every stage is linear in the answer's length, so that an adversarial answer costs well under a second, not minutes:
flags and fences are found with ``str.find`` and regexes whose quantifiers are possessive (no backtracking);
brackets are matched in one pass, string literals and ``dict(`` calls found in one ``finditer`` scan each, and
a string literal found unterminated once is never scanned for again (see :func:`_scanner`); the repairs run in
one pass over the code between the strings; block comments stop being searched once one is unterminated; and the number of distinct
spans decoded per answer is capped (:data:`MAX_CANDIDATES`).
"""

from __future__ import annotations

import ast
import gc
import json
import math
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from sgnav.errors import one_line

MAX_ANSWER_CHARS = 200_000
"""Longer answers are refused unread: no honest answer to our prompts is that long."""

MAX_SPANS = 20
"""Balanced spans decoded per region: bounds the work on adversarial answers."""

MAX_CANDIDATES = 64
"""Distinct spans decoded per answer, over all regions: bounds the work on answers made of many small objects."""

_START_FLAG = re.compile(r"#\s*+start\b", re.IGNORECASE)  # the last '#' of a run: one attempt per '#', no rescans
_END_FLAG = re.compile(r"#\s*+end\b", re.IGNORECASE)
_FENCE = "```"
_FENCE_INFO = re.compile(r"[A-Za-z0-9_-]*+[ \t]*+\n?")  # the language tag after an opening fence
_STRING = {
    '"': re.compile(r'"(?:[^"\\]++|\\.)*+"', re.DOTALL),
    "'": re.compile(r"'(?:[^'\\]++|\\.)*+'", re.DOTALL),
}
_DICT_CALL = re.compile(r"\bdict\s*+\(")
_TRAILING_COMMA = re.compile(r",(\s*+[}\]])")
_BARE_KEY = re.compile(r"([{,]\s*+)([A-Za-z_][\w\- ]*+)(\s*+:)")  # the key's trailing spaces go after its quote
_JSON_WORD = re.compile(r"\b(true|false|null)\b")
_NON_DECIMAL_INTEGER = re.compile(r"(?<![\w.])0[xXoObB]")
_JSON_WORDS = {"true": "True", "false": "False", "null": "None"}
_CURLY_QUOTES = str.maketrans({"\u201c": '"', "\u201d": '"', "\u201e": '"', "\u2018": "'", "\u2019": "'"})
_OPENERS = {"{": "}", "[": "]", "(": ")"}


@dataclass(frozen=True)
class ParseFailure:
    """No valid object in an answer: ``reason`` says why in one line (for logs and fallback counts)."""

    reason: str

    def __str__(self) -> str:
        return self.reason


@dataclass(frozen=True)
class _Refusal(ParseFailure):
    """A span that decodes but is refused on principle (a key given twice, a hex number): worth reporting."""


class _RefusedValue(ValueError):
    """Raised inside a decoder for a :class:`_Refusal`; its message is the refusal's reason."""


def unusable_answer(text: Any) -> ParseFailure | None:
    """Why ``text`` cannot be an answer at all (not text, empty, over :data:`MAX_ANSWER_CHARS`), else None."""
    if not isinstance(text, str):
        return ParseFailure(f"the answer is a {type(text).__name__}, not text")
    if not text.strip():
        return ParseFailure("the answer is empty")
    if len(text) > MAX_ANSWER_CHARS:
        return ParseFailure(f"the answer is {len(text)} characters long, over the limit of {MAX_ANSWER_CHARS}")
    return None


def extract_json(text: Any, schema: dict[str, Any] | None = None, prefer: dict[str, Any] | None = None) -> Any:
    """The first JSON object or array in ``text`` that is valid under ``schema`` (any one when ``None``).

    Args:
        prefer: a stricter schema (e.g. "every asked label present"): the first span valid under it is taken
            even when an earlier span is valid under ``schema`` only; without one, the first valid under
            ``schema`` is.

    Returns:
        The decoded value (dicts, lists, str, float/int, bool, None inside), or a :class:`ParseFailure`.
    """
    if (unusable := unusable_answer(text)) is not None:
        return unusable
    try:
        with _collector_paused():
            return _search(text, _Validator(schema), _Validator(prefer) if prefer is not None else None)
    except Exception as exc:  # noqa: BLE001 (the contract is 'never raise': a bug here must not end an episode)
        return ParseFailure(f"the parser failed on this answer: {type(exc).__name__}: {one_line(str(exc))[:120]}")


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for the ``with`` body.

    Decoding a long answer builds hundreds of thousands of objects and no reference cycles; each collection they
    trigger walks the whole heap, which in a process that has loaded litellm, MLflow and a scene graph made a
    0.2 s parse take a second. (Another thread's collections wait at most that long.)
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def validation_error(value: Any, schema: dict[str, Any]) -> str | None:
    """The most relevant schema violation of ``value`` as one line, or ``None`` when it is valid."""
    return _Validator(schema).error(value)


YES, NO = "yes", "no"

_ANSWER_WORD = re.compile(r"\b(yes|no)\b", re.IGNORECASE)
_HEDGE = re.compile(
    r"\b(?:maybe|perhaps|possibly|probably|unclear|unsure|uncertain|ambiguous|undecided|(?:it\s+)?depends"
    r"|(?:might|may|could)\s+(?:be|not)"
    r"|not\s+(?:sure|certain|clear|able\s+to)"
    r"|(?:hard|difficult|impossible|not\s+possible)\s+to\s+(?:say|tell|see|determine|judge|decide)"
    r"|(?:can\s*not|can'?t|could\s*not|couldn'?t|unable\s+to|do\s+not|don'?t)\s+"
    r"(?:tell|say|determine|decide|judge|know|be\s+sure|confirm|verify|see\s+(?:it\s+)?clearly))\b",
    re.IGNORECASE,
)
"""Words of an answer that does not commit itself: any one of them outside a JSON answer makes it undecided."""
_QUOTES = "\"'`\u201c\u201d\u201e\u2018\u2019\u00ab\u00bb"
_LEADING = re.compile(rf"[\s#>*_~\-({_QUOTES}]*+(?:(?:final\s+)?answer\s*+[:=\-]+[\s*_~{_QUOTES}]*+)?", re.IGNORECASE)
_LETTER = re.compile(r"[^\W\d_]")


def read_yes_no(text: Any) -> bool | None:
    """True for yes, False for no, ``None`` when the answer is not unambiguously one of them (never raises).

    The one rule for every reader of a model's yes/no answer; :func:`parse_yes_no` is the same with the reason
    for a ``None``. ``None`` is the caller's fault to count (``parse_error``); it must never be read as yes.
    """
    answer = parse_yes_no(text)
    return None if isinstance(answer, ParseFailure) else answer


def parse_yes_no(text: Any) -> bool | ParseFailure:
    """A model's yes/no answer: True, False, or a :class:`ParseFailure` saying why it is neither.

    Code fences (```` ``` ```` with their language tag) are dropped first. An *answer word* is ``yes`` or ``no``
    as a whole word, in any case; a *hedge* is a word of doubt (:data:`_HEDGE`: maybe, possibly, not sure,
    unclear, cannot tell, ...).

    1. The text holds a JSON answer object (a balanced ``{...}`` that decodes, as :func:`extract_json` decodes,
       to an object with an ``answer`` key, in any case; of the first :data:`MAX_SPANS` balanced spans, the rest
       are prose): every such object must answer ``yes`` or ``no`` (case and a
       trailing ``.``/``!`` aside) and all the same; the prose outside the objects must hold no answer word and no
       hedge; and an object must not be quoted (a quote or backtick right before or after it) unless it is the
       whole answer. Only the ``answer`` field inside an object counts: its ``reason`` is never read.
    2. Otherwise, over the whole text (any JSON in it included): exactly one of the two answer words occurs (as often as it likes), no
       hedge occurs, and the text starts with it (after markdown marks, quotes, and an ``Answer:`` label); a
       quoted first word (``"Yes" is what ...``) must be the whole answer.

    Anything else is a failure: a quoted yes, a yes the prose contradicts, a hedge, both words, neither.
    """
    if (unusable := unusable_answer(text)) is not None:
        return unusable
    try:
        with _collector_paused():
            return _yes_no(_without_fences(text))
    except Exception as exc:  # noqa: BLE001 (the contract is 'never raise', as for extract_json)
        return ParseFailure(f"the parser failed on this answer: {type(exc).__name__}: {one_line(str(exc))[:120]}")


def _yes_no(text: str) -> bool | ParseFailure:
    answers: list[tuple[int, int, str]] = []  # (begin, end, "yes"/"no") of each JSON answer object
    for begin, end in _span_bounds(text):
        value = _decode(text[begin:end]) if text[begin] == "{" else None
        if not isinstance(value, dict):
            continue
        keys = [key for key in value if key.strip().lower() == "answer"]
        if not keys:
            continue
        said = value[keys[0]]
        word = said.strip().rstrip(".!").strip().lower() if isinstance(said, str) else None
        if len(keys) > 1 or word not in (YES, NO):
            return ParseFailure(f"the answer field is {one_line(repr(said))[:60]}, neither yes nor no")
        answers.append((begin, end, word))
    if answers:
        return _json_yes_no(text, answers)
    words = {word.lower() for word in _ANSWER_WORD.findall(text)}
    if len(words) != 1:
        return ParseFailure("the answer says both yes and no" if words else "the answer says neither yes nor no")
    if hedge := _HEDGE.search(text):
        return ParseFailure(f"the answer hedges ({hedge.group()!r})")
    start = leading.end() if (leading := _LEADING.match(text)) else 0  # (it always matches)
    first = _ANSWER_WORD.match(text, start)
    if first is None:
        return ParseFailure(f"the answer does not start with yes or no: {_head(text)!r}")
    if start and text[start - 1] in _QUOTES and _LETTER.search(text, first.end()):
        return ParseFailure("the answer quotes its yes or no inside a sentence")
    return first.group().lower() == YES


def _json_yes_no(text: str, answers: list[tuple[int, int, str]]) -> bool | ParseFailure:
    if len({word for _, _, word in answers}) > 1:
        return ParseFailure("the answer's JSON objects say both yes and no")
    pieces, last = [], 0
    for begin, end, _ in answers:
        pieces.append(text[last:begin])
        last = end
    prose = " ".join([*pieces, text[last:]])
    if word := _ANSWER_WORD.search(prose):
        return ParseFailure(f"the text around the JSON answer says {word.group()!r} itself")
    if hedge := _HEDGE.search(prose):
        return ParseFailure(f"the text around the JSON answer hedges ({hedge.group()!r})")
    if _LETTER.search(prose):
        for begin, end, _ in answers:
            before, after = text[:begin].rstrip()[-1:], text[end:].lstrip()[:1]
            if (before and before in _QUOTES) or (after and after in _QUOTES):
                return ParseFailure("the JSON answer is quoted inside a sentence")
    return answers[0][2] == YES


def _without_fences(text: str) -> str:
    """``text`` with each code fence mark (and an opening one's language tag) replaced by a line break."""
    out: list[str] = []
    position, opening = 0, True
    while (mark := text.find(_FENCE, position)) != -1:
        out += [text[position:mark], "\n"]
        position = mark + len(_FENCE)
        if opening and (info := _FENCE_INFO.match(text, position)):
            position = info.end()
        opening = not opening
    out.append(text[position:])
    return "".join(out)


class _Validator:
    """One JSON schema's validator, built once per answer (building it costs more than most validations)."""

    def __init__(self, schema: dict[str, Any] | None) -> None:
        self._validator = None
        if schema is not None:
            import jsonschema

            self._validator = jsonschema.validators.validator_for(schema)(schema)

    def error(self, value: Any) -> str | None:
        if self._validator is None:
            return None
        import jsonschema

        error = jsonschema.exceptions.best_match(self._validator.iter_errors(value))
        if error is None:
            return None
        where = "/".join(str(p) for p in error.absolute_path) or "(top level)"
        return one_line(f"at {where}: {error.message}")[:200]


def _search(text: str, schema: _Validator, prefer: _Validator | None) -> Any:
    first_valid: Any = None
    found_valid = False
    first_schema_error = None
    first_refusal: _Refusal | None = None
    decoded_any = False
    for value in _decoded_candidates(text):
        if isinstance(value, ParseFailure):
            if isinstance(value, _Refusal):
                first_refusal = first_refusal or value
            continue
        decoded_any = True
        error = schema.error(value)
        if error is not None:
            first_schema_error = first_schema_error or error
            continue
        if prefer is None or prefer.error(value) is None:
            return value
        if not found_valid:
            first_valid, found_valid = value, True
    if found_valid:
        return first_valid
    if first_schema_error:
        return ParseFailure(f"no object in the answer matches the schema; first mismatch {first_schema_error}")
    if first_refusal:
        return ParseFailure(f"the answer's object is refused: {first_refusal.reason}")
    if decoded_any:
        return ParseFailure("the answer holds no object that matches the schema")
    return ParseFailure(f"no JSON object could be decoded from the answer {_head(text)!r}")


def _decoded_candidates(text: str) -> Iterator[Any]:
    """The decoded value (or failure) of every span of every region, in order; each distinct span decoded once."""
    decoded: dict[str, Any] = {}
    for region in _regions(text):
        for span in _spans(_rewrite_dict_calls(region)):
            if span not in decoded:
                if len(decoded) == MAX_CANDIDATES:
                    return
                decoded[span] = _decode(span)
            yield decoded[span]


def _regions(text: str) -> Iterator[str]:
    """Where the answer may be, most explicit first: flagged block(s), fenced blocks, the whole text."""
    regions = _flagged_blocks(text)
    regions += [fenced for block in regions or [text] for fenced in _fenced_blocks(block)]
    regions.append(text)
    seen: set[str] = set()
    for region in regions:
        if region.strip() and region not in seen:
            seen.add(region)
            yield region


def _flagged_blocks(text: str) -> list[str]:
    """The text after each ``# Start`` flag up to the next ``# End`` flag (or the end of the answer)."""
    blocks = []
    position = 0
    while (start := _START_FLAG.search(text, position)) is not None:
        end = _END_FLAG.search(text, start.end())
        if end is None:
            blocks.append(text[start.end() :])
            break
        stop = end.start()
        while stop > start.end() and text[stop - 1] == "#":  # '## End': the whole run of '#' is the flag
            stop -= 1
        blocks.append(text[start.end() : stop])
        position = end.end()
    return blocks


def _fenced_blocks(text: str) -> list[str]:
    """The text inside each ```` ```lang ... ``` ```` fence; an unclosed fence runs to the end."""
    blocks = []
    position = 0
    while (opening := text.find(_FENCE, position)) != -1:
        info = _FENCE_INFO.match(text, opening + len(_FENCE))
        begin = info.end() if info else opening + len(_FENCE)
        closing = text.find(_FENCE, begin)
        if closing == -1:
            blocks.append(text[begin:])
            break
        blocks.append(text[begin:closing])
        position = closing + len(_FENCE)
    return blocks


def _scanner(alive: str, tokens: str) -> re.Pattern[str]:
    """A regex for ``finditer``: string literals opened by the quotes in ``alive``, ``tokens``, and (group
    ``lone``) a quote of ``alive`` whose literal never closes.

    Once a literal opened by a quote never closes, neither does any opened later by the same quote character:
    a scan from the first quote sees each later one escaped, and from the character after it both scans read the
    same tokens to the end. So a scan that meets a ``lone`` quote goes on with that quote character dropped from
    ``alive`` (it is an ordinary character from then on): each quote character costs at most one scan to the
    end, instead of one per quote (the quadratic rescans of ``{"\\"\\"\\...``).
    """
    literals = [_STRING[quote].pattern for quote in alive]
    lone = [f"(?P<lone>[{alive}])"] if alive else []
    return re.compile("|".join([*([tokens] if tokens else []), *literals, *lone]), re.DOTALL)  # tokens: most often


_QUOTE_SETS = ("\"'", '"', "'", "")
_LITERALS_OF = {alive: _scanner(alive, "") for alive in _QUOTE_SETS[:-1]}
_KEYWORD = r"(?:\s*+(?P<keyword>[A-Za-z_]\w*+)\s*+=(?!=))?"  # the name= of a dict(name=...) item, if any
_DICT_TOKENS_OF = {alive: _scanner(alive, rf"[(\[{{)\]}}]|(?:,|\bdict\s*+\(){_KEYWORD}") for alive in _QUOTE_SETS}


def _string_spans(text: str) -> list[tuple[int, int]]:
    """(begin, end) of every string literal of ``text`` read from its start; unterminated quotes are code."""
    spans: list[tuple[int, int]] = []
    alive, position = "\"'", 0
    while alive:
        for match in _LITERALS_OF[alive].finditer(text, position):
            if match.lastgroup == "lone":
                alive, position = alive.replace(match.group(), ""), match.end()
                break
            spans.append(match.span())
        else:
            break
    return spans


def _spans(text: str) -> Iterator[str]:
    """Balanced ``{...}`` and ``[...]`` spans of ``text``, outermost first to last, at most :data:`MAX_SPANS`.

    An opener that never closes (a truncated answer) is skipped, so the spans nested in it are tried.
    """
    for begin, end in _span_bounds(text):
        yield text[begin:end]


def _span_bounds(text: str) -> Iterator[tuple[int, int]]:
    """(begin, end) of each span :func:`_spans` yields."""
    ends = _closing_indices(text)
    position = 0
    yielded = 0
    for begin in sorted(ends):
        if begin < position or text[begin] == "(":
            continue
        yield begin, ends[begin]
        position = ends[begin]
        yielded += 1
        if yielded == MAX_SPANS:
            return


def _closing_indices(text: str) -> dict[int, int]:
    """Opener index -> index after its matching closer, in one pass that skips brackets in string literals.

    A mismatched closer ends every bracket still open: none of them can be balanced. Quotes outside every
    bracket open no string (they are apostrophes in prose). A quote whose literal never closes is an ordinary
    character, and so is every later quote of its kind (see :func:`_scanner`): it is never scanned for again.
    """
    ends: dict[int, int] = {}
    stack: list[tuple[int, str]] = []
    unclosable_from = dict.fromkeys(_STRING, len(text))  # per quote: where literals stopped closing
    i = 0
    while i < len(text):
        char = text[i]
        if char in _STRING:
            if stack and i < unclosable_from[char]:
                literal = _STRING[char].match(text, i)
                if literal is not None:
                    i = literal.end()
                    continue
                unclosable_from[char] = i
        elif char in _OPENERS:
            stack.append((i, _OPENERS[char]))
        elif char in ")]}":
            if stack and stack[-1][1] == char:
                ends[stack.pop()[0]] = i + 1
            else:
                stack.clear()
        i += 1
    return ends


def _rewrite_dict_calls(text: str) -> str:
    """``dict(a=1, b=dict('c': 2))`` -> ``{"a":1, "b":{'c': 2}}``, outside string literals.

    The scan starts at the first call, so that an apostrophe in the prose before it opens no string.
    """
    first = _DICT_CALL.search(text)
    if first is None:
        return text
    out: list[str] = [text[: first.start()]]
    closers: list[str] = []  # per open bracket: what closes it in the output
    alive, position = "\"'", first.start()
    scanning = True
    while scanning:
        scanning = False
        for token in _DICT_TOKENS_OF[alive].finditer(text, position):
            out.append(text[position : token.start()])
            position = token.end()
            char = token.group()[0]
            if token.lastgroup == "lone":
                out.append(char)
                alive, scanning = alive.replace(char, ""), True
                break
            if char == "d" or (char == "," and closers and closers[-1] == "}"):  # a dict( call, or its next item
                if char == "d":
                    closers.append("}")
                out.append("{" if char == "d" else ",")
                if token.group("keyword"):
                    out.append(f'"{token.group("keyword")}":')
            elif char in _OPENERS:
                out.append(char)
                closers.append(_OPENERS[char])
            elif char in ")]}":
                out.append(closers.pop() if closers else char)  # what closes the innermost open bracket
            else:  # a string literal, or a comma (with what follows it) outside a dict( call
                out.append(token.group())
    out.append(text[position:])
    return "".join(out)


def _decode(span: str) -> Any:
    # Curly quotes are straightened only when nothing else works: inside a valid string they are content.
    refusal = None
    for text in dict.fromkeys((span, span.translate(_CURLY_QUOTES))):
        code = _CodeAndStrings(text)
        for decoder in (_strict_json, _repaired_json, _python_literal):
            value = decoder(text, code)
            if not isinstance(value, ParseFailure):
                return value
            if isinstance(value, _Refusal):
                refusal = refusal or value
    return refusal or ParseFailure("undecodable span")


def _strict_json(span: str, code: _CodeAndStrings | None = None) -> Any:
    try:
        return json.loads(
            span,
            strict=False,
            parse_constant=_reject_constant,
            parse_float=_finite_float,
            object_pairs_hook=_object_with_unique_keys,
        )
    except _RefusedValue as refused:
        return _Refusal(str(refused))
    except (ValueError, RecursionError):
        return ParseFailure("not strict JSON")


def _repaired_json(span: str, code: _CodeAndStrings) -> Any:
    return _strict_json(code.with_code(_repair_code(code.code, code.placeholder)))


def _python_literal(span: str, code: _CodeAndStrings) -> Any:
    if number := _NON_DECIMAL_INTEGER.search(code.code):
        return _Refusal(f"a number is written in base {_BASES[number.group()[1].lower()]} ({number.group()}...)")
    try:
        return _json_value(ast.parse(code.with_code(_pythonise_code(code.code, code.placeholder)), mode="eval").body)
    except _RefusedValue as refused:
        return _Refusal(str(refused))
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return ParseFailure("not a Python literal")


_BASES = {"x": 16, "o": 8, "b": 2}


def _json_value(node: ast.AST) -> Any:
    """A Python literal's syntax tree as JSON data: tuples become lists, non-string keys are spelled as JSON spells
    them; sets, bytes, complex, inf/nan, names and calls raise ``ValueError``; a key given twice with different
    values raises :class:`_RefusedValue`. (``ast.literal_eval`` would silently keep the last of two keys.)
    """
    if isinstance(node, ast.Constant):
        return _json_scalar(node.value)
    if (
        isinstance(node, ast.UnaryOp)
        and isinstance(node.op, (ast.USub, ast.UAdd))
        and isinstance(node.operand, ast.Constant)
        and type(node.operand.value) in (int, float)
    ):
        value = _json_scalar(node.operand.value)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_json_value(element) for element in node.elts]
    if isinstance(node, ast.Dict):
        pairs = []
        for key, value in zip(node.keys, node.values, strict=True):
            if key is None:  # {**other}
                raise ValueError("dict unpacking is no literal")
            pairs.append((_json_key(_json_value(key)), _json_value(value)))
        return _object_with_unique_keys(pairs)
    raise ValueError(f"{type(node).__name__} is no JSON literal")


def _json_scalar(value: Any) -> Any:
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float) and math.isfinite(value):
        return value
    raise ValueError(f"{value!r} is no JSON value")


def _json_key(key: Any) -> str:
    """A key as ``json.dumps`` writes it (``1`` -> ``"1"``, ``True`` -> ``"true"``); lists and dicts raise."""
    if isinstance(key, str):
        return key
    if key is None or isinstance(key, (bool, int, float)):
        return json.dumps(key)
    raise ValueError("a key must be a string or a number")


def _object_with_unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj: dict[str, Any] = {}
    for key, value in pairs:
        if key in obj and obj[key] != value:
            raise _RefusedValue(f"the key {one_line(key)[:40]!r} is given twice with different values")
        obj[key] = value
    return obj


def _repair_code(code: str, placeholder: str) -> str:
    code = _strip_comments(code, placeholder)
    code = _TRAILING_COMMA.sub(r"\1", code)
    return _BARE_KEY.sub(_quoted_key, code)


def _quoted_key(match: re.Match[str]) -> str:
    key = match.group(2).rstrip(" ")
    return f'{match.group(1)}"{key}"{match.group(2)[len(key) :]}{match.group(3)}'


def _pythonise_code(code: str, placeholder: str) -> str:
    return _JSON_WORD.sub(lambda m: _JSON_WORDS[m.group(1)], _repair_code(code, placeholder))


class _CodeAndStrings:
    """A span split into its code and its string literals: ``code`` holds one ``placeholder`` character where
    each literal was, so that the repairs run over all the code in one regex pass each and cannot touch a string
    (no pattern matches the placeholder, so none spans one). Unterminated quotes are code.
    """

    def __init__(self, text: str) -> None:
        used = set(text)
        self.placeholder = next(c for c in map(chr, range(1, 0x110000)) if c not in used and not c.isspace())
        spans = _string_spans(text)
        self.strings = [text[begin:end] for begin, end in spans]
        code, last = [], 0
        for begin, end in spans:
            code += [text[last:begin], self.placeholder]
            last = end
        code.append(text[last:])
        self.code = "".join(code)

    def with_code(self, code: str) -> str:
        """The span again, with ``code`` (a transformed :attr:`code`, placeholders intact) around its strings."""
        pieces = code.split(self.placeholder)
        out = [pieces[0]]
        for string, piece in zip(self.strings, pieces[1:], strict=True):
            out += [string, piece]
        return "".join(out)


class _NextIndex:
    """``text.find(needle, i)`` for increasing ``i``, each character searched once."""

    def __init__(self, text: str, needle: str) -> None:
        self._text, self._needle, self._found = text, needle, -1

    def at_or_after(self, i: int) -> int:
        if self._found < i:
            found = self._text.find(self._needle, i)
            self._found = found if found != -1 else len(self._text)
        return self._found


def _strip_comments(code: str, placeholder: str) -> str:
    """``code`` without ``// line`` and ``/* block */`` comments; an unclosed ``/*`` stays as it is.

    A comment ends where a string literal (its ``placeholder``) starts, as if each stretch of code between two
    strings were cleaned on its own.
    """
    out = []
    i = 0
    next_string, next_newline = _NextIndex(code, placeholder), _NextIndex(code, "\n")
    unclosable_until = -1  # a '/*' before this index has no '*/' ahead in its stretch, nor has any later one
    while (slash := code.find("/", i)) != -1 and slash + 1 < len(code):
        following = code[slash + 1]
        if following == "/":
            out.append(code[i:slash])
            i = min(next_newline.at_or_after(slash), next_string.at_or_after(slash))
            continue
        if following == "*" and slash >= unclosable_until:
            stretch_end = next_string.at_or_after(slash)
            closing = code.find("*/", slash + 2, stretch_end)
            if closing != -1:
                out.append(code[i:slash])
                i = closing + 2
                continue
            unclosable_until = stretch_end
        out.append(code[i : slash + 1])
        i = slash + 1
    out.append(code[i:])
    return "".join(out)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def _finite_float(literal: str) -> float:
    value = float(literal)
    if value in (float("inf"), float("-inf")):
        raise ValueError(f"{literal} overflows a float")
    return value


def _head(text: str) -> str:
    return one_line(text.lstrip()[:200])[:60]
