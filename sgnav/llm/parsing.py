"""Pull one JSON object out of a model's free-text answer and check it against a JSON schema.

Models wrap their answer in prose, in the paper's ``# Start ... # End`` flags, in code fences, or write it in
Python's spelling (single quotes, ``True``/``None``, ``dict(...)``, even the paper's own ``dict('k': v)``) with
trailing commas. :func:`extract_json` tries, in order:

1. locate: the text between the flags, inside each code fence, then the whole answer;
2. rewrite ``dict(...)`` calls as ``{...}`` (both ``dict(k=v)`` and ``dict('k': v)``);
3. cut out each balanced ``{...}`` / ``[...]`` span, first to last;
4. decode a span as strict JSON, then as repaired JSON (trailing commas, comments, bare keys), then as a Python
   literal; then all three again with curly quotes straightened;
5. validate against the schema: the first span that decodes and validates is the answer.

It returns the object or a :class:`ParseFailure` saying why none was found; it never raises.
"""

from __future__ import annotations

import ast
import json
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from sgnav.errors import one_line

MAX_ANSWER_CHARS = 200_000
"""Longer answers are refused unread: no honest answer to our prompts is that long."""

MAX_SPANS = 20
"""Balanced spans decoded per region: bounds the work on adversarial answers."""

_FLAGGED = re.compile(r"#+\s*start\b(.*?)(?:#+\s*end\b|\Z)", re.IGNORECASE | re.DOTALL)
_FENCED = re.compile(r"```[A-Za-z0-9_-]*[ \t]*\n?(.*?)(?:```|\Z)", re.DOTALL)
_STRING = re.compile(r""""(?:\\.|[^"\\])*"|'(?:\\.|[^'\\])*'""", re.DOTALL)
_DICT_CALL = re.compile(r"\bdict\s*\(")
_KEYWORD = re.compile(r"\s*([A-Za-z_]\w*)\s*=(?!=)")
_TRAILING_COMMA = re.compile(r",(\s*[}\]])")
_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.DOTALL)
_BARE_KEY = re.compile(r"([{,]\s*)([A-Za-z_][\w\- ]*?)(\s*:)")
_JSON_WORDS = {"true": "True", "false": "False", "null": "None"}
_CURLY_QUOTES = str.maketrans({"\u201c": '"', "\u201d": '"', "\u201e": '"', "\u2018": "'", "\u2019": "'"})
_OPENERS = {"{": "}", "[": "]", "(": ")"}


@dataclass(frozen=True)
class ParseFailure:
    """No valid object in an answer: ``reason`` says why in one line (for logs and fallback counts)."""

    reason: str

    def __str__(self) -> str:
        return self.reason


def extract_json(text: Any, schema: dict[str, Any] | None = None) -> Any:
    """The first JSON object or array in ``text`` that is valid under ``schema`` (any one when ``None``).

    Returns:
        The decoded value (dicts, lists, str, float/int, bool, None inside), or a :class:`ParseFailure`.
    """
    if not isinstance(text, str):
        return ParseFailure(f"the answer is a {type(text).__name__}, not text")
    if not text.strip():
        return ParseFailure("the answer is empty")
    if len(text) > MAX_ANSWER_CHARS:
        return ParseFailure(f"the answer is {len(text)} characters long, over the limit of {MAX_ANSWER_CHARS}")
    try:
        return _search(text, schema)
    except Exception as exc:  # noqa: BLE001 (the contract is 'never raise': a bug here must not end an episode)
        return ParseFailure(f"the parser failed on this answer: {type(exc).__name__}: {one_line(exc)[:120]}")


def validation_error(value: Any, schema: dict[str, Any]) -> str | None:
    """The most relevant schema violation of ``value`` as one line, or ``None`` when it is valid."""
    import jsonschema

    validator_class = jsonschema.validators.validator_for(schema)
    error = jsonschema.exceptions.best_match(validator_class(schema).iter_errors(value))
    if error is None:
        return None
    where = "/".join(str(p) for p in error.absolute_path) or "(top level)"
    return one_line(f"at {where}: {error.message}")[:200]


def _search(text: str, schema: dict[str, Any] | None) -> Any:
    first_schema_error = None
    decoded_any = False
    for region in _regions(text):
        for span in _spans(_rewrite_dict_calls(region)):
            value = _decode(span)
            if isinstance(value, ParseFailure):
                continue
            decoded_any = True
            error = validation_error(value, schema) if schema is not None else None
            if error is None:
                return value
            first_schema_error = first_schema_error or error
    if first_schema_error:
        return ParseFailure(f"no object in the answer matches the schema; first mismatch {first_schema_error}")
    if decoded_any:
        return ParseFailure("the answer holds no object that matches the schema")
    return ParseFailure(f"no JSON object could be decoded from the answer {_head(text)!r}")


def _regions(text: str) -> Iterator[str]:
    """Where the answer may be, most explicit first: flagged block(s), fenced blocks, the whole text."""
    regions = [m.group(1) for m in _FLAGGED.finditer(text)]
    regions += [m.group(1) for block in regions or [text] for m in _FENCED.finditer(block)]
    regions.append(text)
    seen: set[str] = set()
    for region in regions:
        if region.strip() and region not in seen:
            seen.add(region)
            yield region


def _spans(text: str) -> Iterator[str]:
    """Balanced ``{...}`` and ``[...]`` spans of ``text``, outermost first to last, at most :data:`MAX_SPANS`.

    An opener that never closes (a truncated answer) is skipped, so the spans nested in it are tried.
    """
    ends = _closing_indices(text)
    position = 0
    yielded = 0
    for begin in sorted(ends):
        if begin < position or text[begin] == "(":
            continue
        yield text[begin : ends[begin]]
        position = ends[begin]
        yielded += 1
        if yielded == MAX_SPANS:
            return


def _closing_indices(text: str) -> dict[int, int]:
    """Opener index -> index after its matching closer, in one pass that skips brackets in string literals.

    A mismatched closer ends every bracket still open: none of them can be balanced.
    """
    ends: dict[int, int] = {}
    stack: list[tuple[int, str]] = []
    i = 0
    while i < len(text):
        char = text[i]
        if char in "\"'" and stack:
            match = _STRING.match(text, i)
            i = match.end() if match else i + 1  # no match: an apostrophe in prose, or an unterminated string
            continue
        if char in _OPENERS:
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
    i = first.start()
    while i < len(text):
        string = _STRING.match(text, i) if text[i] in "\"'" else None
        call = _DICT_CALL.match(text, i) if text[i] == "d" and not _is_word_char(text, i - 1) else None
        if string:
            out.append(string.group())
            i = string.end()
        elif call:
            out.append("{")
            closers.append("}")
            i = _emit_keyword(text, call.end(), out)
        elif text[i] in _OPENERS:
            out.append(text[i])
            closers.append(_OPENERS[text[i]])
            i += 1
        elif text[i] in ")]}":
            out.append(closers.pop() if closers else text[i])  # what closes the innermost open bracket
            i += 1
        elif text[i] == "," and closers and closers[-1] == "}":
            out.append(",")
            i = _emit_keyword(text, i + 1, out)
        else:
            out.append(text[i])
            i += 1
    return "".join(out)


def _is_word_char(text: str, i: int) -> bool:
    return i >= 0 and (text[i].isalnum() or text[i] == "_")


def _emit_keyword(text: str, i: int, out: list[str]) -> int:
    """At the start of a ``dict(...)`` item: turn a ``name=`` keyword into ``"name":``; return the next index."""
    keyword = _KEYWORD.match(text, i)
    if keyword is None:
        return i
    out.append(f'"{keyword.group(1)}":')
    return keyword.end()


def _decode(span: str) -> Any:
    # Curly quotes are straightened only when nothing else works: inside a valid string they are content.
    for text in dict.fromkeys((span, span.translate(_CURLY_QUOTES))):
        for decoder in (_strict_json, _repaired_json, _python_literal):
            value = decoder(text)
            if not isinstance(value, ParseFailure):
                return value
    return ParseFailure("undecodable span")


def _strict_json(span: str) -> Any:
    try:
        return json.loads(span, strict=False, parse_constant=_reject_constant, parse_float=_finite_float)
    except (ValueError, RecursionError):
        return ParseFailure("not strict JSON")


def _repaired_json(span: str) -> Any:
    repaired = _outside_strings(span, _repair_code)
    return _strict_json(repaired)


def _python_literal(span: str) -> Any:
    code = _outside_strings(span, _pythonise_code)
    try:
        value = ast.literal_eval(code)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return ParseFailure("not a Python literal")
    return _as_json_value(value)


def _repair_code(code: str) -> str:
    code = _COMMENT.sub("", code)
    code = _TRAILING_COMMA.sub(r"\1", code)
    return _BARE_KEY.sub(lambda m: f'{m.group(1)}"{m.group(2).strip()}"{m.group(3)}', code)


def _pythonise_code(code: str) -> str:
    code = _repair_code(code)
    return re.sub(r"\b(true|false|null)\b", lambda m: _JSON_WORDS[m.group(1)], code)


def _outside_strings(text: str, transform: Callable[[str], str]) -> str:
    """Apply ``transform`` to the parts of ``text`` that are not string literals."""
    parts, last = [], 0
    for match in _STRING.finditer(text):
        parts.append(transform(text[last : match.start()]))
        parts.append(match.group())
        last = match.end()
    parts.append(transform(text[last:]))
    return "".join(parts)


def _as_json_value(value: Any) -> Any:
    """A Python literal as JSON data (tuples become lists); sets, bytes, complex or inf/nan fail."""
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError, RecursionError):
        return ParseFailure("the literal is not JSON data")


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number")


def _finite_float(literal: str) -> float:
    value = float(literal)
    if value in (float("inf"), float("-inf")):
        raise ValueError(f"{literal} overflows a float")
    return value


def _head(text: str) -> str:
    return one_line(text)[:60]
