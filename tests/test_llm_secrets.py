"""Secrets never leave the model layer: not through an answer that echoes the request's headers, a fault's
detail, a parse error, a log line or the response cache; and the cache keeps only answers that were used.
"""

from __future__ import annotations

import base64
import logging
import time

import pytest

from sgnav.llm import Fault, ResponseCache
from sgnav.secrets import REDACTED, redact_text, remember_secrets_of, secret_strings
from tests.conftest_llm import (  # noqa: F401
    FAKE_KEY,
    FAKE_KEY_ENV,
    dead_port_url,
    fake_server,
    make_client,
)
from tests.fake_openai_server import Reply

HELLO = [{"role": "user", "content": "Say hello as JSON."}]
SCHEMA = {"type": "object", "required": ["greeting"], "properties": {"greeting": {"type": "string"}}}
URL_SECRET = "pw-SGNAV-URL-CANARY-41d8"


def files_holding(directory, secret: str) -> list[str]:
    return [str(p) for p in directory.rglob("*") if p.is_file() and secret.encode() in p.read_bytes()]


# -- the redaction function ----------------------------------------------------------------------------------


def test_values_of_secret_looking_variables_are_removed_wherever_they_occur(monkeypatch):
    monkeypatch.setenv("SOME_SERVICE_TOKEN", "tok-0123456789")
    monkeypatch.setenv("DEEPSEEK_KEY", "sk-ds-abcdefgh")
    monkeypatch.setenv("TOKENIZERS_PARALLELISM", "false")  # not a secret word, and short
    monkeypatch.setenv("SHORT_TOKEN", "abc")  # too short to be a key: scrubbing it would mangle words
    text = "a tok-0123456789 b sk-ds-abcdefghZ false abc"
    assert redact_text(text) == f"a {REDACTED} b {REDACTED}Z false abc"


def test_a_configured_key_variable_is_removed_whatever_its_name(monkeypatch):
    monkeypatch.setenv("MY_LLM_ACCESS", "value-of-my-llm-access")
    config = {"score": {"llm": {"api_key_env": "MY_LLM_ACCESS"}}}
    assert redact_text("got value-of-my-llm-access", config) == f"got {REDACTED}"
    assert "value-of-my-llm-access" not in secret_strings()  # not by its name alone: MY_LLM_ACCESS looks harmless
    remember_secrets_of({"llm": {"api_key_env": "MY_LLM_ACCESS"}})  # what a model client does when built
    assert redact_text("got value-of-my-llm-access") == f"got {REDACTED}"


def test_url_user_info_and_its_basic_auth_form_are_removed():
    url = f"http://user:{URL_SECRET}@127.0.0.1:8000/v1"
    basic = base64.b64encode(f"user:{URL_SECRET}".encode()).decode()
    assert redact_text(f"POST {url}/chat failed") == "POST http://***@127.0.0.1:8000/v1/chat failed"
    assert redact_text("mail me at bob@example.org, see https://example.org/a@b") == (
        "mail me at bob@example.org, see https://example.org/a@b"
    )
    detail = f"401 for Basic {basic}; password {URL_SECRET}; dir score.llm.api_base=http:--user:{URL_SECRET}@h"
    redacted = redact_text(detail, {"llm": {"api_base": url}})
    assert URL_SECRET not in redacted and basic not in redacted


def test_redaction_is_linear_in_the_text():
    start = time.perf_counter()
    for text in ("a://" * 100_000, "http://" + "x" * 400_000, "@" * 400_000):
        redact_text(text)
    assert time.perf_counter() - start < 1.0


# -- the model layer -----------------------------------------------------------------------------------------


def test_an_answer_echoing_the_key_is_used_logged_and_cached_scrubbed(make_client, fake_server, tmp_path, caplog):
    client, _ = make_client()
    fake_server.script(Reply(content="Here are your headers:", echo_headers=True))
    with caplog.at_level(logging.DEBUG):
        answer = client.chat(HELLO)
        fault = client.ask_json([{"role": "user", "content": "again"}], SCHEMA)  # the default reply: no object
    assert f"Bearer {FAKE_KEY}" in str(fake_server.requests[0].headers.values())  # the key really was sent
    assert FAKE_KEY not in answer.text and f"Bearer {REDACTED}" in answer.text
    assert isinstance(fault, Fault) and FAKE_KEY not in fault.detail
    assert FAKE_KEY not in caplog.text
    assert files_holding(tmp_path, FAKE_KEY) == []
    replay, _ = make_client(cache="read_only")
    assert replay.chat(HELLO).text == answer.text  # the replay gets what the run used: scrubbed


def test_a_parse_error_quoting_an_echoed_key_is_scrubbed(make_client, fake_server, caplog):
    client, telemetry = make_client()
    fake_server.script(Reply(content="no JSON here, only", echo_headers=True))
    with caplog.at_level(logging.WARNING):
        fault = client.ask_json(HELLO, SCHEMA)
    assert isinstance(fault, Fault) and fault.kind == "parse_error"
    assert FAKE_KEY not in fault.detail and FAKE_KEY not in caplog.text
    assert telemetry.fallbacks == {"parse_error": 1}


def test_credentials_in_api_base_stay_out_of_faults_logs_and_answers(make_client, fake_server, tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        dead, _ = make_client(api_base=dead_port_url().replace("http://", f"http://user:{URL_SECRET}@"))
        fault = dead.chat(HELLO)
        live, _ = make_client(api_base=fake_server.url.replace("http://", f"http://user:{URL_SECRET}@"))
        fake_server.script(Reply(content="headers:", echo_headers=True))
        answer = live.chat(HELLO)
    assert fault.kind == "connection" and URL_SECRET not in fault.detail
    basic = base64.b64encode(f"user:{URL_SECRET}".encode()).decode()
    (request,) = fake_server.requests
    assert {k.lower(): v for k, v in request.headers.items()}["authorization"] == f"Basic {basic}"  # it travelled
    assert basic not in answer.text and URL_SECRET not in answer.text
    assert URL_SECRET not in caplog.text and basic not in caplog.text
    assert files_holding(tmp_path, URL_SECRET) == [] and files_holding(tmp_path, basic) == []


# -- what the cache keeps ------------------------------------------------------------------------------------


def test_a_refused_answer_is_not_cached_but_its_replay_meets_the_same_fault(make_client, fake_server, tmp_path):
    cache_path = tmp_path / "llm_cache.sqlite"
    client, _ = make_client()
    fake_server.script(Reply(content="x" * 5_000_000))  # refused unread: over the parser's length cap
    assert client.ask_json(HELLO, SCHEMA).kind == "parse_error"
    assert cache_path.stat().st_size < 200_000 and len(ResponseCache(cache_path, "read_only")) == 0
    replay, telemetry = make_client(cache="read_only")
    fault = replay.ask_json(HELLO, SCHEMA)
    assert fault.kind == "parse_error" and "over the limit" in fault.detail
    assert fake_server.hits == 1
    assert (telemetry.usage.calls, telemetry.usage.cached_calls, telemetry.fallbacks) == (1, 1, {"parse_error": 1})
    rerun, _ = make_client()  # read_write asks again: this time the answer may be usable
    fake_server.script(Reply(content='{"greeting": "hello"}'))
    assert rerun.ask_json(HELLO, SCHEMA) == {"greeting": "hello"} and fake_server.hits == 2
    assert make_client(cache="read_only")[0].ask_json(HELLO, SCHEMA) == {"greeting": "hello"}  # it superseded


@pytest.mark.parametrize(
    ("reply", "kind"),
    [(Reply(content=""), "empty"), (Reply(content='{"greeting": "hel', finish_reason="length"), "truncated")],
)
def test_empty_and_truncated_answers_are_not_cached(make_client, fake_server, tmp_path, reply, kind):
    client, _ = make_client()
    fake_server.script(reply)
    assert client.ask_json(HELLO, SCHEMA).kind == kind
    assert len(ResponseCache(tmp_path / "llm_cache.sqlite", "read_only")) == 0
    assert make_client(cache="read_only")[0].ask_json(HELLO, SCHEMA).kind == kind
    assert fake_server.hits == 1
