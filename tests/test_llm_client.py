"""The model client against a fake OpenAI server, through litellm and real HTTP on 127.0.0.1."""

from __future__ import annotations

import base64
import io
import json
import multiprocessing
import os
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from sgnav.llm import Fault, LLMClient, LLMConfig, LLMSetupError, ReplayMissError, ResponseCache, png_data_url
from sgnav.llm.cache import StoredAnswer
from sgnav.report.calls import parse_calls
from sgnav.schema import validate_config
from sgnav.telemetry import CallLog, Telemetry
from tests.conftest import REPO
from tests.conftest_llm import FAKE_KEY, FakeContext, dead_port_url, fake_server, make_client  # noqa: F401
from tests.fake_openai_server import Reply

HELLO = [{"role": "user", "content": "Say hello as JSON."}]
SCHEMA = {"type": "object", "required": ["greeting"], "properties": {"greeting": {"type": "string"}}}


LAZY_IMPORT_PROBE = """
import os, sys
import sgnav_plugins.scores
from sgnav.llm import LLMClient, LLMConfig
from sgnav.telemetry import Telemetry
from tests.conftest_llm import FakeContext
assert "litellm" not in sys.modules and "openai" not in sys.modules, "imported too early"
config = LLMConfig(model="openai/fake-model", api_base=sys.argv[1], api_key_env=None, cache="off")
print(LLMClient(config, FakeContext(Telemetry()), "probe").chat([{"role": "user", "content": "hi"}]).text)
print("litellm" in sys.modules, os.environ["LITELLM_LOCAL_MODEL_COST_MAP"])
"""


def test_litellm_is_imported_on_the_first_call_with_the_local_price_table(fake_server):
    env = {k: v for k, v in os.environ.items() if k != "LITELLM_LOCAL_MODEL_COST_MAP"}
    fake_server.script(Reply(content="hello from the fake"))
    probe = subprocess.run(
        [sys.executable, "-c", LAZY_IMPORT_PROBE, fake_server.url],
        capture_output=True, text=True, timeout=120, env=env, cwd=REPO,
    )
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.split() == ["hello", "from", "the", "fake", "True", "True"]
    assert "remote model cost map" not in probe.stderr  # no attempt to fetch prices from the network


def test_vision_request_carries_the_image(make_client, fake_server):
    client, _ = make_client()
    image = np.zeros((6, 8, 3), np.uint8)
    image[2:4, 3:5] = (255, 0, 0)
    fake_server.script(Reply(content="a red square"))
    answer = client.chat([{"role": "user", "content": "What do you see?"}], images=[image])
    assert answer.text == "a red square"
    (request,) = fake_server.requests
    assert request.text_parts() == ["What do you see?"]
    (url,) = request.image_urls()
    assert url.startswith("data:image/png;base64,")
    from PIL import Image

    received = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))))
    np.testing.assert_array_equal(received, image)


def test_key_from_the_named_variable_goes_in_the_header(make_client, fake_server):
    client, _ = make_client()
    client.chat(HELLO)
    headers = {k.lower(): v for k, v in fake_server.requests[0].headers.items()}
    assert headers["authorization"] == f"Bearer {FAKE_KEY}"


def test_tokens_and_cost_from_configured_prices(make_client, fake_server):
    client, telemetry = make_client(input_usd_per_million_tokens=2.0, output_usd_per_million_tokens=8.0)
    fake_server.script(Reply(content="hi", prompt_tokens=1000, completion_tokens=250))
    fake_server.script(Reply(content="hi again", prompt_tokens=500, completion_tokens=50))
    client.chat(HELLO)
    client.chat([{"role": "user", "content": "again"}])
    row = telemetry.snapshot()
    assert (row["llm_calls"], row["prompt_tokens"], row["completion_tokens"]) == (2, 1500, 300)
    assert row["cost_usd"] == pytest.approx(1500 * 2e-6 + 300 * 8e-6)  # [USD per 1e6 tokens] -> USD
    assert row["n_test_llm_requests"] == 2


def test_cost_from_litellm_price_table_for_a_known_model(make_client, fake_server):
    client, telemetry = make_client(model="openai/gpt-4o-mini")
    fake_server.script(Reply(content="hi", prompt_tokens=1_000_000, completion_tokens=1_000_000))
    client.chat(HELLO)
    import litellm

    expected = sum(litellm.cost_per_token(model="gpt-4o-mini", prompt_tokens=10**6, completion_tokens=10**6))
    assert expected > 0
    assert telemetry.usage.cost_usd == pytest.approx(expected)


def test_unknown_model_without_prices_costs_zero(make_client, fake_server):
    client, telemetry = make_client()
    client.chat(HELLO)
    assert telemetry.usage.calls == 1 and telemetry.usage.cost_usd == 0.0


def test_second_identical_run_is_served_from_the_cache(make_client, fake_server):
    image = np.full((4, 4, 3), 7, np.uint8)
    first, first_telemetry = make_client(input_usd_per_million_tokens=1.0, output_usd_per_million_tokens=1.0)
    fake_server.script(Reply(content='{"greeting": "hello"}'), Reply(content="second answer"))
    first_answers = [first.ask_json(HELLO, SCHEMA), first.chat(HELLO, images=[image]).text]
    assert fake_server.hits == 2 and first_telemetry.usage.cost_usd > 0

    fake_server.default = Reply(status=500)  # a replay must not reach the server at all
    for mode in ("read_write", "read_only"):
        rerun, telemetry = make_client(cache=mode, input_usd_per_million_tokens=1.0, output_usd_per_million_tokens=1.0)
        assert [rerun.ask_json(HELLO, SCHEMA), rerun.chat(HELLO, images=[image]).text] == first_answers
        assert fake_server.hits == 2
        row = telemetry.snapshot()
        assert (row["llm_calls"], row["llm_cached_calls"], row["cost_usd"], row["prompt_tokens"]) == (2, 2, 0, 0)


def test_cache_key_covers_model_images_and_parameters(make_client, fake_server):
    client, _ = make_client()
    client.chat(HELLO)
    client.chat(HELLO, images=[np.zeros((2, 2, 3), np.uint8)])
    client.chat(HELLO, images=[np.ones((2, 2, 3), np.uint8)])
    client.chat(HELLO, json_answer=True)
    make_client(temperature=0.7)[0].chat(HELLO)
    make_client(max_tokens=17)[0].chat(HELLO)
    make_client(model="openai/other-model")[0].chat(HELLO)
    assert fake_server.hits == 7
    make_client(timeout_s=9.0, retries=3)[0].chat(HELLO)  # transport settings are not part of the key
    assert fake_server.hits == 7


def test_cache_off_always_asks(make_client, fake_server):
    client, _ = make_client(cache="off")
    client.chat(HELLO)
    client.chat(HELLO)
    assert fake_server.hits == 2


def test_replay_miss_names_the_request(make_client, fake_server):
    make_client()[0].chat(HELLO)  # creates the cache file with another request
    replay, _ = make_client(cache="read_only")
    with pytest.raises(ReplayMissError) as error:
        replay.chat([{"role": "user", "content": "Where is the nearest toilet likely to be?"}])
    message = str(error.value)
    assert "read_only" in message and "openai/fake-model" in message
    assert "Where is the nearest toilet" in message and "\n" not in message
    assert fake_server.hits == 1


def test_replay_without_a_cache_file_fails_clearly(make_client, tmp_path):
    replay, _ = make_client(cache="read_only", cache_path=str(tmp_path / "missing.sqlite"))
    with pytest.raises(ReplayMissError, match="does not exist"):
        replay.chat(HELLO)


@pytest.mark.parametrize(
    ("reply", "overrides", "kind"),
    [
        (Reply(delay_s=1.0), {"timeout_s": 0.2}, "timeout"),
        (Reply(status=429), {}, "rate_limit"),
        (Reply(status=500), {}, "server_error"),
        (Reply(status=503), {}, "server_error"),
        (Reply(body=b"<html>not a completion</html>"), {}, "server_error"),
        (Reply(body=b""), {}, "server_error"),
        (Reply(status=400), {}, "bad_request"),
        (Reply(content=""), {}, "empty"),
        (Reply(content=None), {}, "empty"),
        (Reply(content='{"greeting": "hel', finish_reason="length"), {}, "truncated"),
        (Reply(content="Hello! {greeting: }"), {}, "parse_error"),
        (Reply(content='{"greeting": 42}'), {}, "parse_error"),
        (Reply(content="x" * 3_000_000), {}, "parse_error"),
    ],
    ids=lambda value: value if isinstance(value, str) else None,
)
def test_each_fault_ends_in_its_fallback_and_is_counted(make_client, fake_server, reply, overrides, kind):
    client, telemetry = make_client(**overrides)
    fake_server.script(reply, Reply(content='{"greeting": "hello"}'))
    fault = client.ask_json(HELLO, SCHEMA)
    assert isinstance(fault, Fault) and fault.kind == kind
    follow_up = [{"role": "user", "content": "Say hello as JSON, again."}]
    assert client.ask_json(follow_up, SCHEMA) == {"greeting": "hello"}  # the run goes on
    row = telemetry.snapshot()
    assert row[f"fallback_{kind}"] == 1 and row["llm_calls"] == 2


def test_connection_error_is_a_fault(make_client):
    client, telemetry = make_client(api_base=dead_port_url(), retries=1)
    fault = client.chat(HELLO)
    assert isinstance(fault, Fault) and fault.kind == "connection"
    assert telemetry.fallbacks == {"connection": 1}


def test_budget_exhausted_ends_in_the_fallback_without_a_request(make_client, fake_server):
    client, telemetry = make_client(calls_per_episode=2)
    prompts = [[{"role": "user", "content": f"question {i}"}] for i in range(4)]
    answers = [client.chat(p) for p in prompts]
    assert [isinstance(a, Fault) and a.kind for a in answers] == [False, False, "budget_exhausted", "budget_exhausted"]
    assert fake_server.hits == 2 and telemetry.fallbacks["budget_exhausted"] == 2
    telemetry.reset()  # the next episode has a fresh budget
    assert not isinstance(client.chat(prompts[3]), Fault)


def test_transient_faults_are_retried_with_backoff(make_client, fake_server):
    client, telemetry = make_client(retries=2, backoff_s=0.1, backoff_max_s=0.15)
    fake_server.script(Reply(status=429), Reply(status=502), Reply(content="finally"))
    start = time.perf_counter()
    assert client.chat(HELLO).text == "finally"
    assert time.perf_counter() - start >= 0.1 + 0.15  # waits 0.1 s, then 0.2 s capped at 0.15 s
    assert fake_server.hits == 3 and not telemetry.fallbacks and telemetry.usage.calls == 1


def test_non_transient_faults_are_not_retried(make_client, fake_server):
    client, _ = make_client(retries=3)
    fake_server.script(Reply(status=400))
    assert client.chat(HELLO).kind == "bad_request"
    assert fake_server.hits == 1


@pytest.mark.parametrize("status", [401, 403, 404])
def test_rejected_setup_raises_without_quoting_the_key(make_client, fake_server, status):
    client, _ = make_client()
    fake_server.script(Reply(status=status))
    with pytest.raises(LLMSetupError) as error:
        client.chat(HELLO)
    assert str(status) in str(error.value) and FAKE_KEY not in str(error.value)


def test_unset_key_variable_fails_when_the_client_is_built(make_client, monkeypatch, fake_server, tmp_path):
    monkeypatch.delenv("SGNAV_TEST_UNSET_KEY", raising=False)
    with pytest.raises(LLMSetupError, match="SGNAV_TEST_UNSET_KEY.*not set"):
        make_client(api_key_env="SGNAV_TEST_UNSET_KEY")
    make_client()[0].chat(HELLO)
    replay, _ = make_client(api_key_env="SGNAV_TEST_UNSET_KEY", cache="read_only")  # a replay needs no key
    assert replay.chat(HELLO).cached
    assert fake_server.hits == 1


def test_keyless_server_gets_a_placeholder_key(make_client, fake_server):
    client, _ = make_client(api_key_env=None)
    assert client.chat(HELLO).text == "{}"


def test_json_mode_asks_for_a_json_response_format(make_client, fake_server):
    make_client()[0].ask_json(HELLO, SCHEMA)
    make_client(json_mode=False)[0].ask_json([{"role": "user", "content": "plain"}], SCHEMA)
    first, second = (r.body for r in fake_server.requests)
    assert first["response_format"] == {"type": "json_object"}
    assert "response_format" not in second


def _store_answers(path: str, worker: int, count: int) -> None:
    cache = ResponseCache(path, "read_write")
    for i in range(count):
        request = {"model": "m", "messages": [{"role": "user", "content": f"worker {worker} question {i}"}]}
        cache.store(request, StoredAnswer(f"answer {worker}.{i}", "stop", 1, 1, 0.0))
        assert cache.lookup(request).text == f"answer {worker}.{i}"


def test_cache_is_shared_safely_by_concurrent_processes(tmp_path):
    path = str(tmp_path / "shared.sqlite")
    context = multiprocessing.get_context("fork")
    workers = [context.Process(target=_store_answers, args=(path, w, 25)) for w in range(4)]
    for process in workers:
        process.start()
    for process in workers:
        process.join(timeout=60)
    assert [p.exitcode for p in workers] == [0, 0, 0, 0]
    assert len(ResponseCache(path, "read_only")) == 100


def test_cached_answers_replay_bit_for_bit(tmp_path):
    text = 'Ünïcode ✓ "quotes" \\ backslash \x00 nul\n' + json.dumps({"a": [1.0000000000000002]})
    cache = ResponseCache(tmp_path / "c.sqlite", "read_write")
    request = {"model": "m", "messages": [{"role": "user", "content": "q"}]}
    cache.store(request, StoredAnswer(text, "stop", 3, 4, 0.5))
    assert ResponseCache(tmp_path / "c.sqlite", "read_only").lookup(request) == StoredAnswer(text, "stop", 3, 4, 0.5)


@pytest.mark.parametrize("preset", ["ollama_qwen", "openai_compatible"])
def test_local_server_presets_work_through_litellm(fake_server, tmp_path, preset):
    """The presets as shipped, only the address pointed at the fake server: vision, JSON mode, tokens, no key."""
    values = yaml.safe_load((REPO / "conf" / "llm" / f"{preset}.yaml").read_text())
    values.update(api_base=fake_server.ollama_url if preset == "ollama_qwen" else fake_server.url)
    values.update(cache_path=str(tmp_path / "cache.sqlite"))
    telemetry = Telemetry()
    client = LLMClient(validate_config(LLMConfig, values, "llm"), FakeContext(telemetry), purpose="predictor")
    fake_server.script(Reply(content='{"greeting": "hello"}', prompt_tokens=40, completion_tokens=9))
    image = np.full((4, 4, 3), 200, np.uint8)
    assert client.ask_json(HELLO, SCHEMA, images=[image]) == {"greeting": "hello"}
    (request,) = [r for r in fake_server.requests if r.path != "/api/show"]  # litellm asks Ollama for model info
    if preset == "ollama_qwen":
        assert request.path == "/api/chat" and request.body["format"] == "json"
        assert request.body["messages"][-1]["images"] == [png_data_url(image).split(",", 1)[1]]
    else:
        assert request.path == "/v1/chat/completions" and request.body["model"] == "Qwen/Qwen2.5-VL-7B-Instruct"
        assert request.image_urls() == [png_data_url(image)]
    assert (telemetry.usage.prompt_tokens, telemetry.usage.completion_tokens, telemetry.usage.cost_usd) == (40, 9, 0)


def test_call_records_carry_the_outcome_and_the_callers_verdict(make_client, fake_server, tmp_path):
    client, telemetry = make_client(calls_per_episode=3)
    telemetry.call_log = CallLog(tmp_path / "calls.jsonl")
    telemetry.reset("ep_a")
    fake_server.script(Reply(content='{"greeting": "hello"}'), Reply(content="no JSON here"), Reply(status=500),
                       Reply(content="yes"))
    assert client.ask_json(HELLO, SCHEMA) == {"greeting": "hello"}
    assert client.ask_json([{"role": "user", "content": "again"}], SCHEMA).kind == "parse_error"
    telemetry.reset("ep_b")
    assert client.chat([{"role": "user", "content": "third"}]).kind == "server_error"
    with client.judging():  # the caller finds the answer unusable after the call returned
        assert client.chat([{"role": "user", "content": "fourth"}]).text == "yes"
        assert not (tmp_path / "calls.jsonl").read_text().count("fourth")
        client.record_fault(Fault("parse_error", "not what was asked"))
    assert client.ask_json(HELLO, SCHEMA) == {"greeting": "hello"}  # from the cache
    for _ in range(3):  # over the budget: no call, no record
        assert client.chat([{"role": "user", "content": "more"}]).kind == "budget_exhausted"
    records = parse_calls((tmp_path / "calls.jsonl").read_text())
    outcomes = [(r["episode_id"], r["cached"], r["parse"], r["fallback"]) for r in records]
    assert outcomes == [("ep_a", False, "ok", ""), ("ep_a", False, "error", "parse_error"),
                        ("ep_b", False, "none", "server_error"), ("ep_b", False, "error", "parse_error"),
                        ("ep_b", True, "ok", "")]
    assert records[0]["prompt_hash"] == records[4]["prompt_hash"] != records[1]["prompt_hash"]
    assert records[0]["prompt_tokens"] > 0 and records[4]["prompt_tokens"] == 0 and records[4]["cost_usd"] == 0
    assert len(records) == telemetry.usage.calls + 2  # the calls of both episodes


def test_call_records_from_several_threads_are_whole_lines(make_client, tmp_path):
    import threading

    client, telemetry = make_client(cache="off")
    telemetry.call_log = CallLog(tmp_path / "calls.jsonl")
    threads = [threading.Thread(target=lambda i=i: [client.chat([{"role": "user", "content": f"q{i} {j}"}])
                                                   for j in range(5)]) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    records = parse_calls((tmp_path / "calls.jsonl").read_text())
    assert len(records) == 20 and len({r["prompt_hash"] for r in records}) == 20
