"""Deadlines of model calls: the whole call (connect, every byte of the answer, retries and waits) is bounded by
``llm.deadline_s``, an episode's model time by ``llm.seconds_per_episode``, and ``Retry-After`` is honoured within
the deadline. Time bounds leave seconds of slack: they must hold on a loaded 2-core machine.
"""

from __future__ import annotations

import email.utils
import time

import pytest

from sgnav.llm import Fault, LLMClient, LLMConfig
from sgnav.llm.client import LOOP_GRACE_S, retry_after_s
from sgnav.telemetry import Telemetry
from tests.conftest_llm import FakeContext, fake_server, make_client  # noqa: F401 (fixtures)
from tests.fake_openai_server import FakeOpenAIServer, Reply, rate_limited

HELLO = [{"role": "user", "content": "Say hello as JSON."}]
SCHEMA = {"type": "object", "required": ["greeting"], "properties": {"greeting": {"type": "string"}}}
GREETING = '{"greeting": "hello"}'
SLACK_S = 2.5  # [s] past a deadline, for a loaded machine: thread wake-ups, cancellation, litellm's overhead


@pytest.fixture(scope="module", autouse=True)
def warm_litellm(tmp_path_factory):
    """One call first: litellm's lazy imports on a first call take seconds on a loaded machine, which would eat
    the short deadlines below (a real deadline, 120 s by default, does not notice)."""
    with FakeOpenAIServer() as server:
        config = LLMConfig(model="openai/fake-model", api_base=server.url, api_key_env=None, cache="off")
        LLMClient(config, FakeContext(Telemetry()), "warm-up").chat(HELLO)


def question(i: int) -> list[dict[str, str]]:
    return [{"role": "user", "content": f"Question {i}: say hello as JSON."}]


def timed(fn):
    start = time.perf_counter()
    result = fn()
    return result, time.perf_counter() - start


def test_a_trickled_answer_is_cut_at_the_deadline_not_accepted_after_it(make_client, fake_server):
    client, telemetry = make_client(timeout_s=2.0, retries=2, deadline_s=1.5)
    fake_server.script(Reply(content=GREETING, trickle_s=20.0))  # no read waits long; the whole answer would
    fault, elapsed = timed(lambda: client.ask_json(HELLO, SCHEMA))
    assert isinstance(fault, Fault) and fault.kind == "timeout" and "deadline_s=1.5" in fault.detail
    assert 1.4 <= elapsed < 1.5 + SLACK_S
    assert fake_server.hits == 1  # the deadline covers the retries too: none is left
    assert telemetry.fallbacks == {"timeout": 1}
    assert client.chat(question(1)).text == "{}"  # the next call is unaffected


def test_a_silent_server_is_cut_at_the_deadline_even_with_a_longer_read_timeout(make_client, fake_server):
    client, _ = make_client(timeout_s=30.0, deadline_s=1.0)
    fake_server.script(Reply(content=GREETING, delay_s=10.0))
    fault, elapsed = timed(lambda: client.chat(HELLO))
    assert isinstance(fault, Fault) and fault.kind == "timeout"
    assert elapsed < 1.0 + SLACK_S


def test_retries_and_their_backoff_stay_within_the_deadline(make_client, fake_server):
    client, telemetry = make_client(retries=20, backoff_s=0.4, backoff_max_s=0.4, deadline_s=1.5)
    fake_server.default = Reply(status=503)
    fault, elapsed = timed(lambda: client.chat(HELLO))
    # the deadline falls in a wait (the last fault stands) or, on a slow machine, in an attempt (a timeout)
    assert isinstance(fault, Fault) and fault.kind in ("server_error", "timeout") and "deadline" in fault.detail
    assert elapsed < 1.5 + SLACK_S
    assert 2 <= fake_server.hits <= 5  # about one attempt per 0.4 s of backoff, not 21
    assert telemetry.fallbacks == {fault.kind: 1}


def test_retry_after_is_honoured_within_the_deadline(make_client, fake_server):
    client, telemetry = make_client(retries=1, backoff_s=0.01, backoff_max_s=0.02, deadline_s=10.0)
    fake_server.script(rate_limited("1"), Reply(content="finally"))
    answer, elapsed = timed(lambda: client.chat(HELLO))
    assert answer.text == "finally"
    assert 1.0 <= elapsed < 1.0 + SLACK_S  # waited the server's 1 s, not the 0.01 s backoff
    assert fake_server.hits == 2 and not telemetry.fallbacks


def test_a_retry_after_past_the_deadline_ends_the_call_at_once(make_client, fake_server):
    client, telemetry = make_client(retries=3, deadline_s=5.0)
    fake_server.script(rate_limited("60"))
    fault, elapsed = timed(lambda: client.chat(HELLO))
    assert isinstance(fault, Fault) and fault.kind == "rate_limit" and "deadline" in fault.detail
    assert elapsed < SLACK_S  # no point waiting 5 s for a retry that may not come before 60 s
    assert fake_server.hits == 1 and telemetry.fallbacks == {"rate_limit": 1}


def test_a_loop_blocked_by_synchronous_code_holds_no_caller_up(make_client, fake_server, monkeypatch):
    import litellm

    real = litellm.acompletion

    async def provider_blocking_its_loop(**kwargs):
        time.sleep(3.0)  # what a provider's synchronous request inside its async path does
        return await real(**kwargs)

    client, _ = make_client(deadline_s=0.5)
    monkeypatch.setattr(litellm, "acompletion", provider_blocking_its_loop)
    fault, elapsed = timed(lambda: client.chat(HELLO))
    assert isinstance(fault, Fault) and fault.kind == "timeout"
    assert elapsed < 0.5 + LOOP_GRACE_S + SLACK_S
    monkeypatch.setattr(litellm, "acompletion", real)
    answer, elapsed = timed(lambda: client.chat(question(1)))
    assert answer.text == "{}" and elapsed < SLACK_S  # on a fresh loop, not queued behind the blocked one


class RateLimited(Exception):
    def __init__(self, headers: dict[str, str]) -> None:
        super().__init__("429")
        self.litellm_response_headers = headers


@pytest.mark.parametrize(
    ("headers", "expected"),
    [
        (lambda: {"Retry-After": "3"}, 3.0),
        (lambda: {"retry-after": "1.5"}, 1.5),
        (lambda: {"retry-after-ms": "250", "retry-after": "9"}, 0.25),
        (lambda: {"Retry-After": email.utils.formatdate(time.time() + 30, usegmt=True)}, 30.0),
        (lambda: {"Retry-After": "soon"}, None),
        (dict, None),
    ],
)
def test_retry_after_is_read_in_seconds_milliseconds_or_as_a_date(headers, expected):
    waited = retry_after_s(RateLimited(headers()))
    if expected is None:
        assert waited is None
    else:
        assert waited == pytest.approx(expected, abs=1.5)


def test_an_episodes_model_time_is_bounded_and_renewed_by_the_next_episode(make_client, fake_server):
    client, telemetry = make_client(seconds_per_episode=3.0, deadline_s=10.0)
    fake_server.default = Reply(content="slow answer", delay_s=1.8)
    first = client.chat(question(0))
    assert first.text == "slow answer"
    cut, elapsed = timed(lambda: client.chat(question(1)))  # at most 1.2 s left: cut when they run out
    assert isinstance(cut, Fault) and cut.kind == "budget_exhausted" and "during the call" in cut.detail
    assert elapsed < 1.2 + SLACK_S
    refused, elapsed = timed(lambda: client.chat(question(2)))
    assert isinstance(refused, Fault) and refused.kind == "budget_exhausted" and elapsed < 0.5
    assert fake_server.hits == 2  # the third call sent nothing
    assert client.chat(question(0)).cached  # a cached answer costs no model time: still served
    row = telemetry.snapshot()
    assert row["fallback_budget_exhausted"] == 2 and row["time_test_llm_s"] >= 3.0
    telemetry.reset()  # the next episode
    fake_server.script(Reply(content="a fresh budget"))
    assert client.chat(question(3)).text == "a fresh budget"


def test_a_replay_meets_the_recorded_model_time_budget_without_a_miss(make_client, fake_server):
    recorder, recorded = make_client(seconds_per_episode=0.5, deadline_s=10.0)
    fake_server.default = Reply(content="slow answer", delay_s=0.6)
    outcomes = [recorder.chat(question(i)) for i in range(3)]
    assert [a.kind for a in outcomes] == ["budget_exhausted", "budget_exhausted", "budget_exhausted"]
    hits = fake_server.hits
    replay, replayed = make_client(seconds_per_episode=0.5, deadline_s=10.0, cache="read_only")
    assert [replay.chat(question(i)).kind for i in range(3)] == [a.kind for a in outcomes]
    assert fake_server.hits == hits  # no miss, no request
    for key in ("llm_calls", "n_test_llm_requests", "fallback_budget_exhausted"):
        assert replayed.snapshot().get(key) == recorded.snapshot().get(key), key


def _answer_in_child(url: str, answers) -> None:
    config = LLMConfig(model="openai/fake-model", api_base=url, api_key_env=None, cache="off")
    answers.put(LLMClient(config, FakeContext(Telemetry()), "child").chat(HELLO).text)


def test_the_call_loop_serves_concurrent_threads_and_forked_children(make_client, fake_server):
    import multiprocessing
    import threading

    client, telemetry = make_client(calls_per_episode=None)
    fake_server.default = Reply(content="ok", delay_s=0.5)
    answers: list[str] = []
    threads = [threading.Thread(target=lambda i=i: answers.append(client.chat(question(i)).text)) for i in range(4)]
    _, elapsed = timed(lambda: [[t.start() for t in threads], [t.join() for t in threads]])
    assert answers == ["ok"] * 4 and elapsed < 4 * 0.5  # the calls overlap on the loop
    fork = multiprocessing.get_context("fork")  # as joblib's workers may be: the child needs its own loop
    child_answers = fork.Queue()
    child = fork.Process(target=_answer_in_child, args=(fake_server.url, child_answers))
    child.start()
    child.join(timeout=60)
    assert child.exitcode == 0 and child_answers.get(timeout=5) == "ok"


def _in_scope(scope, work):
    """Run ``work`` inside ``scope`` on a thread of its own (as a prediction round runs); its outcome list."""
    import threading

    outcome: list = []

    def run():
        with scope.active():
            outcome.append(timed(work))

    thread = threading.Thread(target=run)
    thread.start()
    return thread, outcome


def _wait_for_hits(server: FakeOpenAIServer, hits: int) -> None:
    limit = time.monotonic() + 30.0
    while server.hits < hits and time.monotonic() < limit:
        time.sleep(0.02)
    assert server.hits >= hits


def test_ending_a_call_scope_cancels_its_call_in_flight_and_sends_nothing_more(make_client, fake_server):
    from sgnav.llm.client import CallScope

    client, telemetry = make_client(timeout_s=30.0, deadline_s=30.0)
    fake_server.default = Reply(content=GREETING, delay_s=10.0)
    scope = CallScope(telemetry.episode_id, "called off by the test")
    thread, outcome = _in_scope(scope, lambda: (client.chat(HELLO), client.chat(question(1))))
    _wait_for_hits(fake_server, 1)
    ended = time.perf_counter()
    scope.end()
    thread.join(10.0)
    assert time.perf_counter() - ended < SLACK_S  # not the server's 10 s, nor the 30 s deadline
    ((cancelled, refused), _), = outcome
    assert cancelled.kind == "abandoned" and "called off by the test" in cancelled.detail
    assert refused.kind == "abandoned" and fake_server.hits == 1  # the second request was never sent
    assert telemetry.fallbacks == {"abandoned": 2} and telemetry.usage.calls == 1  # charged like any fault
    scope.close()  # from now on nothing of the scope's work is charged
    with scope.active():
        assert client.chat(question(2)).kind == "abandoned"
    assert telemetry.fallbacks == {"abandoned": 2} and fake_server.hits == 1


def test_an_ended_call_scope_cuts_the_wait_between_retries(make_client, fake_server):
    from sgnav.llm.client import CallScope

    client, telemetry = make_client(retries=3, backoff_s=8.0, backoff_max_s=8.0, deadline_s=30.0)
    fake_server.default = Reply(status=503)
    scope = CallScope(telemetry.episode_id)
    thread, outcome = _in_scope(scope, lambda: client.chat(HELLO))
    _wait_for_hits(fake_server, 1)
    time.sleep(0.2)  # the client waits out its backoff now
    scope.end()
    thread.join(10.0)
    ((fault, elapsed),) = outcome
    assert fault.kind == "abandoned" and elapsed < 8.0 and fake_server.hits == 1
    assert telemetry.fallbacks == {"abandoned": 1}


def test_a_call_scope_charges_only_the_episode_that_started_it(make_client, fake_server):
    from sgnav.llm.client import CallScope

    client, telemetry = make_client()
    telemetry.reset("ep0")
    scope = CallScope("ep0")
    telemetry.reset("ep1")  # the work outlived its episode: its calls are nobody's
    thread, outcome = _in_scope(scope, lambda: client.chat(HELLO))
    thread.join(10.0)
    assert outcome[0][0].text == "{}" and fake_server.hits == 1
    assert telemetry.usage.calls == 0 and not any(telemetry.counters.values()) and not telemetry.module_seconds
