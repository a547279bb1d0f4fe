"""Fixtures of the LLM layer's tests: a fake OpenAI server per test, and clients pointed at it.

Test modules import what they use: ``from tests.conftest_llm import fake_server, make_client  # noqa: F401``.
"""

from __future__ import annotations

import json
import re
import socket
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import pytest

from sgnav.llm import LLMClient, LLMConfig
from sgnav.telemetry import Telemetry
from tests.fake_openai_server import FakeOpenAIServer, RecordedRequest, Reply

FAKE_KEY_ENV = "SGNAV_TEST_LLM_KEY"
FAKE_KEY = "sk-test-SGNAV-FAKE-KEY-7f3a9c"  # recognisable, so a leak can be searched for


@dataclass
class FakeContext:
    """The part of a BuildContext the client uses."""

    telemetry: Telemetry


def asked_labels(request: RecordedRequest) -> list[str]:
    """The labels an ``llm`` score request asks about (from its prompt)."""
    prompt = request.text_parts()[-1]
    return json.loads(re.search(r"these objects and rooms: (\[.*?\])\.", prompt).group(1))


def relevance_of(labels: list[str]) -> dict[str, float]:
    """A deterministic stand-in for the model's commonsense."""
    return {label: round(0.1 + 0.8 * (len(label) % 5) / 4, 3) for label in labels}


def scoring_server_reply(request: RecordedRequest) -> Reply:
    """A fake-server responder that answers an ``llm`` score prompt in the paper's flagged format."""
    scores = json.dumps({"scores": relevance_of(asked_labels(request))})
    return Reply(content=f"# Start\n```json\n{scores}\n```\n# End")


def dead_port_url() -> str:
    """An ``api_base`` where nothing listens (a port just bound and released)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"


@pytest.fixture
def fake_server():
    with FakeOpenAIServer() as server:
        yield server


def fake_server_config(server: FakeOpenAIServer, **overrides: Any) -> LLMConfig:
    """A config for the fake server with tiny timeouts and backoff, so fault tests stay fast."""
    config = LLMConfig(
        model="openai/fake-model",
        api_base=server.url,
        api_key_env=FAKE_KEY_ENV,
        timeout_s=2.0,
        retries=0,
        backoff_s=0.01,
        backoff_max_s=0.02,
    )
    return replace(config, **overrides)


@pytest.fixture
def make_client(fake_server, tmp_path, monkeypatch):
    """``make_client(**config_overrides) -> (client, telemetry)``; the fake key is in the environment."""
    monkeypatch.setenv(FAKE_KEY_ENV, FAKE_KEY)

    def make(**overrides: Any) -> tuple[LLMClient, Telemetry]:
        telemetry = Telemetry()
        overrides.setdefault("cache_path", str(tmp_path / "llm_cache.sqlite"))
        config = fake_server_config(fake_server, **overrides)
        return LLMClient(config, FakeContext(telemetry), purpose="test"), telemetry

    return make


def _filled(prefix: str, unit: str, suffix: str = "") -> Callable[[int], str]:
    """An answer of exactly ``n`` characters: ``prefix``, whole ``unit``s, spaces to fill up, ``suffix``."""

    def answer(n: int) -> str:
        body = n - len(prefix) - len(suffix)
        return prefix + unit * (body // len(unit)) + " " * (body % len(unit)) + suffix

    return answer


ADVERSARIAL_ANSWERS: dict[str, Callable[[int], str]] = {
    # answer shapes that made some stage of an earlier parser quadratic (or worse), by name
    "hashes": _filled("", "#"),
    "hash_spaces": _filled("", "# "),
    "start_flags": _filled("", "# Start "),
    "flagged_blocks": _filled("", "#Start {} #End "),
    "quote_backslash": _filled("{", '"\\'),
    "apostrophe_backslash": _filled("{", "'\\"),
    "mixed_quotes": _filled("{", "'\"", "}"),
    "apostrophes": _filled("", "'"),
    "backslashes": _filled('{"', "\\", "}"),
    "open_braces": _filled("", "{"),
    "open_brackets": _filled("", "["),
    "closers": _filled("", "]"),
    "open_pairs": _filled("", "{["),
    "deep_nesting": lambda n: "[" * (n // 2) + "]" * (n - n // 2),
    "nested_keys": _filled("", '{"a":'),
    "long_fence": _filled("```json\n", "x"),
    "many_fences": _filled("", "```\n{}\n```\n"),
    "backticks": _filled("", "`"),
    "dict_calls": _filled("", "dict("),
    "dict_call_spaces": _filled("dict(", " "),
    "dict_keywords": _filled("dict(", "a=1, ", ")"),
    "long_string": _filled('{"a": "', "x", '"}'),
    "unterminated_string": _filled('{"a": "', "x"),
    "bare_key_spaces": _filled("{a", " ", "}"),
    "open_comments": _filled("{", "/* ", "}"),
    "line_comments": _filled("{", "// x\n", "}"),
    "comma_spaces": _filled("{", ", ", "}"),
    "many_objects": _filled("", '{"x": 1} '),
    "many_empty_objects": _filled("", "{}"),
    "long_list": _filled("[", "1, ", "1]"),
    "long_python_list": _filled("[", "(1, 'a'), ", "None]"),
    "json_words": _filled("{'a': [", "true, ", "null]}"),
    "big_integer": _filled('{"a": ', "1", "}"),
    "hex_numbers": _filled("{'a': [", "0x1, ", "0]}"),
    "curly_quotes": _filled("{", "\u201c", "}"),
}
