"""The model client every model-calling plugin uses (scene-graph predictor, LLM score, goal verifier).

One call, step by step:

1. build the request: chat messages, PNG images as data URLs in the OpenAI vision format, optional JSON format;
2. check the component's per-episode budgets: requests (``llm.calls_per_episode``), and model time
   (``llm.seconds_per_episode``) unless the cache answers;
3. look the request up in the disk cache (a hit costs nothing; a miss in replay mode is an error);
4. send it through litellm under the call's deadline (``llm.deadline_s``, cut to the episode's model time left),
   retrying timeouts, connection errors, HTTP 429 (after its ``Retry-After``) and 5xx with exponential backoff
   while the deadline allows;
5. scrub secrets from the answer as it arrives, account tokens, cost, latency and model time in ``ctx.telemetry``;
6. check the answer: empty or cut at ``max_tokens`` is a fault; :meth:`LLMClient.ask_json` also decodes it;
7. store the answer in the cache once the caller has used it; a refused answer leaves only a refusal record;
8. write the call's record to the run's ``calls.jsonl`` (``ctx.telemetry.call_log``; keys of
   :mod:`sgnav.report.calls`) once the caller is done with the answer: when ``chat``/``ask_json`` returns, or,
   for a caller that reads the answer further inside ``with client.judging():``, when that block ends, so the
   record carries the caller's verdict (a :meth:`LLMClient.record_fault` about the answer).

Faults come back as :class:`sgnav.llm.faults.Fault` values, already counted in ``ctx.telemetry`` by kind; the
caller applies its declared fallback and the run goes on. litellm is imported on the first real request, with
``LITELLM_LOCAL_MODEL_COST_MAP=True`` so that it never fetches its price table from the network.

How the deadline is enforced. httpx, under litellm and the OpenAI SDK, has no timeout for a whole request: its
timeouts bound each network operation, so a server that trickles a valid answer a few bytes at a time never trips
them (encode/httpx#1450). The ways out: (a) a worker thread abandoned at the deadline, but the thread and its
connection live on for as long as the server keeps sending, one leak per such call; (b) a streamed answer with a
deadline check between chunks, but that changes the request (``stream=True``), not every server streams, and a
stalled chunk still waits a whole read timeout; (c) asyncio cancellation: ``litellm.acompletion`` awaited under
``asyncio.timeout`` is cancelled at the deadline wherever it waits (connection pool, connect, headers, body), and
the cancellation closes its connection. We take (c), the only one that ends the work itself at the deadline. The
calls run on one long-lived event loop per process (a daemon thread), so that litellm's per-loop client cache
keeps connections alive between calls; the calling thread waits for the result no longer than the deadline plus
:data:`LOOP_GRACE_S`, so that even a loop blocked by synchronous code inside a provider cannot hold it up, and
such a loop is then left to finish on its own while later calls get a fresh one.

Work that may be called off. A caller running on a worker thread (the prediction round of
:mod:`sgnav.imagination.scheduler`) makes its calls inside ``with scope.active():`` of a :class:`CallScope`. Ending
the scope is a deadline that comes early, through the same machinery: the call in flight is cancelled on the loop
at once (its connection closed, its caller woken), a wait between retries ends, and the call, like any later one
in the scope, ends in the ``abandoned`` fault, charged and recorded like every fault. Closing the scope ends the
accounting: what the work still does is charged nowhere, so none of it lands in another episode's row, and no
record of it reaches ``calls.jsonl`` after its episode's row.
"""

from __future__ import annotations

import asyncio
import base64
import concurrent.futures
import contextvars
import email.utils
import functools
import io
import logging
import os
import threading
import time
import urllib.parse
from collections import Counter
from collections.abc import Callable, Coroutine, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sgnav.errors import one_line
from sgnav.llm.cache import ResponseCache, StoredAnswer, StoredRefusal, request_key
from sgnav.llm.config import LLMConfig
from sgnav.llm.faults import TRANSIENT_KINDS, Fault, LLMSetupError, classify_exception
from sgnav.llm.parsing import ParseFailure, extract_json
from sgnav.secrets import RedactingFilter, redact_text, remember_secrets_of
from sgnav.telemetry import CallLog, Telemetry

COST_MAP_ENV = "LITELLM_LOCAL_MODEL_COST_MAP"
NO_KEY_PLACEHOLDER = "no-key"
"""Sent as the key to a self-hosted server (``api_base`` set, ``api_key_env: null``): the OpenAI SDK wants one."""

TOKENS_PER_PRICE_UNIT = 1_000_000  # configured prices are per million tokens

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_LITELLM_LOGGERS = ("LiteLLM", "LiteLLM Router", "LiteLLM Proxy")
FAULT_DETAIL_CHARS = 300

LOOP_GRACE_S = 1.0
"""[s] the caller waits past a call's deadline for the event loop to deliver the cancelled call."""

UNREADABLE_KINDS = frozenset({"parse_error", "truncated"})
"""Faults of an answer whose text came back but could not be read (a call record's ``parse`` is ``error``)."""

log = logging.getLogger("sgnav.llm")
log.addFilter(RedactingFilter())


@dataclass(frozen=True)
class Answer:
    """A model's answer: ``text`` as it came, what it cost, and whether the cache served it."""

    text: str
    finish_reason: str
    prompt_tokens: int
    completion_tokens: int
    cost_usd: float
    latency_s: float  # [s] including retries
    cached: bool


@dataclass(frozen=True)
class _Exchange:
    """One request and its answer, before the caller has decided whether the answer is usable."""

    request: dict[str, Any]
    stored: StoredAnswer
    answer: Answer


@dataclass
class _Judging:
    """A thread's open :meth:`LLMClient.judging` block: its calls' records, written when the outermost ends.

    ``last`` is the record of the request being made or just answered; faults amend it (None before a
    request is counted as a call: a budget refusal is no call)."""

    depth: int = 0
    records: list[dict[str, Any]] = field(default_factory=list)
    last: dict[str, Any] | None = None


def png_data_url(image: Any) -> str:
    """A ``data:image/png;base64,...`` URL of PNG bytes, a PIL image or an (H, W[, 3|4]) uint8 array."""
    if isinstance(image, (bytes, bytearray)):
        data = bytes(image)
        if not data.startswith(PNG_SIGNATURE):
            raise ValueError("image bytes are not a PNG file; pass PNG bytes, a PIL image or a uint8 array")
    else:
        from PIL import Image

        picture = image if isinstance(image, Image.Image) else Image.fromarray(np.asarray(image))
        buffer = io.BytesIO()
        picture.save(buffer, format="PNG")
        data = buffer.getvalue()
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def attach_images(messages: Sequence[dict[str, Any]], images: Sequence[Any]) -> list[dict[str, Any]]:
    """Copy of ``messages`` with ``images`` appended to the last user message as OpenAI vision parts."""
    messages = [dict(m) for m in messages]
    if not images:
        return messages
    users = [i for i, m in enumerate(messages) if m.get("role") == "user"]
    if not users:
        raise ValueError("images need a user message to travel with; none of the messages has role 'user'")
    last = messages[users[-1]]
    text = last["content"]
    parts = list(text) if isinstance(text, list) else [{"type": "text", "text": text}]
    parts += [{"type": "image_url", "image_url": {"url": png_data_url(image)}} for image in images]
    last["content"] = parts
    return messages


class LLMClient:
    """Calls the model of one component; ``purpose`` (e.g. ``"score"``) names it in counters and messages.

    ``ctx`` is the component's :class:`sgnav.context.BuildContext` (anything with a ``telemetry`` attribute):
    the telemetry is looked up at every call, so the runner's per-episode reset is always honoured.

    Raises:
        LLMSetupError: the key variable is named but unset (checked now, before the first episode, unless
            the cache replays: a replay needs no key).
    """

    def __init__(self, config: LLMConfig, ctx: Any, purpose: str) -> None:
        self.config = config
        self.purpose = purpose
        self._ctx = ctx
        self._cache = ResponseCache(config.cache_path, config.cache) if config.cache != "off" else None
        self._unpriced_warned = False
        self._api_base, self._url_auth_headers = split_url_credentials(config.api_base)
        self._threads = threading.local()  # each thread's open judging block
        remember_secrets_of(config)  # every log line of the process is scrubbed of this key and URL's secrets
        if config.cache != "read_only":
            self._api_key()

    @property
    def requests_counter(self) -> str:
        """The telemetry counter of this component's requests in the episode (``n_<purpose>_llm_requests``)."""
        return f"{self.purpose}_llm_requests"

    @property
    def model_time_module(self) -> str:
        """The telemetry module of this component's model time in the episode (``time_<purpose>_llm_s``)."""
        return f"{self.purpose}_llm"

    def chat(
        self, messages: Sequence[dict[str, Any]], images: Sequence[Any] = (), json_answer: bool = False
    ) -> Answer | Fault:
        """Send chat ``messages`` (``{"role", "content"}``), ``images`` going with the last user message.

        Returns:
            The answer, or a fault (already counted) for the caller's fallback.

        Raises:
            LLMSetupError: the server rejects the key or does not know the model; the key variable is unset.
            ReplayMissError: replay mode and the request was never answered before.
        """
        with self.judging():
            exchange = self._exchange(messages, images, json_answer)
            if isinstance(exchange, Fault):
                return exchange
            self._keep(exchange)
            return exchange.answer

    def ask_json(
        self,
        messages: Sequence[dict[str, Any]],
        schema: dict[str, Any],
        images: Sequence[Any] = (),
        prefer: dict[str, Any] | None = None,
    ) -> Any:
        """:meth:`chat` for a JSON answer, decoded and valid under the JSON ``schema``; or a (counted) fault.

        ``prefer``: a stricter schema whose first match in the answer wins over earlier matches of ``schema``
        (see :func:`sgnav.llm.parsing.extract_json`). Only an answer that decodes is stored in the cache.
        """
        with self.judging():
            exchange = self._exchange(messages, images, json_answer=True)
            if isinstance(exchange, Fault):
                return exchange
            value = extract_json(exchange.answer.text, schema, prefer)
            if isinstance(value, ParseFailure):
                return self._refuse(exchange, Fault("parse_error", value.reason))
            self._keep(exchange)
            return value

    @contextmanager
    def judging(self) -> Iterator[None]:
        """A block in which a caller asks and reads answers: the records of its calls go to ``calls.jsonl``
        when it ends, with the faults the caller found in the answers (:meth:`record_fault` inside the block
        amends the record of the latest call). Blocks nest; the outermost of a thread writes."""
        judging = self._judging()
        judging.depth += 1
        try:
            yield
        finally:
            judging.depth -= 1
            if judging.depth == 0:
                records, judging.records, judging.last = judging.records, [], None
                scope = _SCOPE.get()
                call_log = self._ctx.telemetry.call_log
                for record in records:
                    if scope is not None:
                        scope.write(record)  # unless its close wrote it already
                    elif call_log is not None:
                        call_log.write(record)

    def record_fault(self, fault: Fault) -> Fault:
        """Count ``fault`` in the episode's results (``fallback_<kind>``), log it, and hand it back scrubbed.

        Inside :meth:`judging`, the fault is the latest call's: its record gets the fault as its ``fallback``
        (the first one found) and ``parse`` ``error`` for an unreadable answer."""
        fault = Fault(fault.kind, redact_text(fault.detail)[:FAULT_DETAIL_CHARS])
        with self._charging() as telemetry:
            if telemetry is None:  # a closed scope: its episode's row is written
                log.info("%s: model call fault %s after its episode ended (%s)", self.purpose, fault.kind, fault.detail)
                return fault
            telemetry.record_fallback(fault.kind)
            scope = _SCOPE.get()
            if scope is not None:
                scope.faults[fault.kind] += 1
            log.warning("%s: model call fault %s (%s); using the fallback", self.purpose, fault.kind, fault.detail)
            record = self._judging().last
            if record is not None:
                record["fallback"] = record["fallback"] or fault.kind
                if fault.kind in UNREADABLE_KINDS:
                    record["parse"] = "error"
                elif fault.kind == "empty":
                    record["parse"] = "none"
        return fault

    def _judging(self) -> _Judging:
        if not hasattr(self._threads, "judging"):
            self._threads.judging = _Judging()
        return self._threads.judging

    @contextmanager
    def _charging(self) -> Iterator[Telemetry | None]:
        """The telemetry to charge, or None when this thread's :class:`CallScope` no longer accepts charges; the
        scope's lock is held meanwhile, so that closing it never splits a charge."""
        telemetry = self._ctx.telemetry
        scope = _SCOPE.get()
        if scope is None:
            yield telemetry
            return
        with scope.lock:
            yield telemetry if scope.accepts(telemetry) else None

    def _count_request(self) -> None:
        with self._charging() as telemetry:
            if telemetry is not None:
                telemetry.count(self.requests_counter)

    def _count_call(
        self, request: dict[str, Any], latency_s: float, cached: bool, answer: Answer | None = None
    ) -> None:
        """Account one model call in the episode's telemetry and open its record (:meth:`judging`)."""
        with self._charging() as telemetry:
            if telemetry is not None:
                self._charge_call(telemetry, request, latency_s, cached, answer)

    def _charge_call(
        self, telemetry: Telemetry, request: dict[str, Any], latency_s: float, cached: bool, answer: Answer | None
    ) -> None:
        tokens = (answer.prompt_tokens, answer.completion_tokens) if answer is not None else (0, 0)
        cost = answer.cost_usd if answer is not None else 0.0
        telemetry.record_model_call(*tokens, cost, latency_s, cached=cached)
        record = {
            "episode_id": telemetry.episode_id,
            "component": self.purpose,
            "model": self.config.model,
            "prompt_hash": request_key(request),
            "cached": cached,
            "latency_s": round(latency_s, 6),
            "prompt_tokens": tokens[0],
            "completion_tokens": tokens[1],
            "cost_usd": cost,
            "parse": "ok" if answer is not None and answer.text.strip() else "none",
            "fallback": "",
        }
        judging = self._judging()
        judging.records.append(record)
        judging.last = record
        scope = _SCOPE.get()
        if scope is not None:
            scope.charged(record, telemetry.call_log)

    def _exchange(
        self, messages: Sequence[dict[str, Any]], images: Sequence[Any], json_answer: bool
    ) -> _Exchange | Fault:
        """The budgets, the cache, the server: an answer neither empty nor truncated, or a counted fault."""
        telemetry = self._ctx.telemetry
        self._judging().last = None  # faults from here on are this request's
        scope = _SCOPE.get()
        if scope is not None and scope.ended:  # nothing is sent for work that was called off
            return self.record_fault(Fault("abandoned", f"{scope.reason}; the request was not sent"))
        calls = self.config.calls_per_episode
        if calls is not None and telemetry.counters[self.requests_counter] >= calls:
            return self.record_fault(Fault("budget_exhausted", f"{calls} requests in this episode already"))
        request = self._request(messages, images, json_answer)
        start = time.perf_counter()
        stored = self._cache.lookup(request) if self._cache is not None else None
        if stored is None and (out_of_time := self._out_of_model_time()) is not None:
            return self._refuse_unasked(request, out_of_time)
        if isinstance(stored, StoredRefusal):  # replay of an answer the recorded run refused
            if stored.asked:
                self._count_request()
                self._count_call(request, time.perf_counter() - start, cached=True)
            return self.record_fault(Fault(stored.kind, stored.detail))
        self._count_request()
        cached = stored is not None
        if stored is None:
            importing = time.perf_counter()
            _import_litellm()  # seconds on the process's first call: not this call's latency
            start += time.perf_counter() - importing
            fresh = self._timed_ask(request)
            if isinstance(fresh, Fault):
                self._count_call(request, time.perf_counter() - start, cached=False)
                if fresh.kind == "budget_exhausted":  # cut mid-call: a replay, which takes no time, must meet it
                    self._record_refusal(request, fresh, asked=True)
                return self.record_fault(fresh)
            stored = fresh
        answer = Answer(
            text=stored.text,
            finish_reason=stored.finish_reason,
            prompt_tokens=0 if cached else stored.prompt_tokens,
            completion_tokens=0 if cached else stored.completion_tokens,
            cost_usd=0.0 if cached else stored.cost_usd,
            latency_s=time.perf_counter() - start,
            cached=cached,
        )
        self._count_call(request, answer.latency_s, cached, answer)
        exchange = _Exchange(request, stored, answer)
        if not answer.text.strip():
            return self._refuse(exchange, Fault("empty", f"finish_reason={answer.finish_reason!r}"))
        if answer.finish_reason == "length":
            return self._refuse(exchange, Fault("truncated", f"cut at max_tokens={self.config.max_tokens}"))
        return exchange

    def _request(self, messages: Sequence[dict[str, Any]], images: Sequence[Any], json_answer: bool) -> dict:
        """What the model sees; also the cache key, so transport settings stay out of it."""
        request: dict[str, Any] = {
            "model": self.config.model,
            "messages": attach_images(messages, images),
            "temperature": self.config.temperature,
            "max_tokens": self.config.max_tokens,
        }
        if json_answer and self.config.json_mode:
            request["response_format"] = {"type": "json_object"}
        return request

    def _keep(self, exchange: _Exchange) -> None:
        """The caller used the answer: store it (a cached one is there already)."""
        if self._cache is not None and not exchange.answer.cached:
            self._cache.store(exchange.request, exchange.stored)

    def _refuse(self, exchange: _Exchange, fault: Fault) -> Fault:
        """The answer is unusable: count ``fault``; record the refusal, not the answer, for a replay."""
        fault = self.record_fault(fault)
        if not exchange.answer.cached:
            self._record_refusal(exchange.request, fault, asked=True)
        return fault

    def _refuse_unasked(self, request: dict[str, Any], fault: Fault) -> Fault:
        """No request was sent (the model time is spent): count ``fault``; record it for a replay."""
        fault = self.record_fault(fault)
        self._record_refusal(request, fault, asked=False)
        return fault

    def _record_refusal(self, request: dict[str, Any], fault: Fault, asked: bool) -> None:
        if self._cache is not None:
            self._cache.store_refusal(request, StoredRefusal(fault.kind, redact_text(fault.detail), asked))

    def _model_seconds_left(self) -> float | None:
        """[s] of this episode's model time still to spend; ``None`` without a limit."""
        limit = self.config.seconds_per_episode
        if limit is None:
            return None
        return limit - self._ctx.telemetry.module_seconds.get(self.model_time_module, 0.0)

    def _out_of_model_time(self) -> Fault | None:
        left = self._model_seconds_left()
        if left is None or left > 0:
            return None
        return Fault(
            "budget_exhausted",
            f"{self.config.seconds_per_episode} s of model time spent in this episode (seconds_per_episode)",
        )

    def _timed_ask(self, request: dict[str, Any]) -> StoredAnswer | Fault:
        """:meth:`_ask_server` under the deadline or the model time left, whichever ends first; time accounted."""
        _import_litellm()  # seconds on a first call: not the model's time
        left = self._model_seconds_left()
        cut_by_budget = left is not None and left < self.config.deadline_s
        seconds = left if cut_by_budget and left is not None else self.config.deadline_s
        began = time.monotonic()
        try:
            return self._ask_server(request, seconds, cut_by_budget)
        finally:
            with self._charging() as telemetry:
                if telemetry is not None:
                    telemetry.module_seconds[self.model_time_module] += time.monotonic() - began

    def _ask_server(self, request: dict[str, Any], seconds: float, cut_by_budget: bool) -> StoredAnswer | Fault:
        """The server's answer to ``request`` within ``seconds`` [s], retries and their waits included."""
        import openai

        deadline = time.monotonic() + seconds
        scope = _SCOPE.get()
        attempt = 0
        while True:
            try:
                return self._send(request, deadline)
            except _DeadlinePassed:
                return self._past_deadline(seconds, cut_by_budget)
            except openai.OpenAIError as exc:  # litellm's exceptions all derive from the OpenAI SDK's
                kind = classify_exception(exc)
                if kind is None:
                    raise self._setup_error(exc) from None
                if time.monotonic() >= deadline or (scope is not None and scope.ended):
                    return self._past_deadline(seconds, cut_by_budget)
                fault = Fault(kind, redact_text(f"{type(exc).__name__}: {one_line(str(exc))}")[:FAULT_DETAIL_CHARS])
                if kind not in TRANSIENT_KINDS or attempt == self.config.retries:
                    return fault
                wait = min(self.config.backoff_s * 2**attempt, self.config.backoff_max_s)
                if kind == "rate_limit":
                    wait = max(wait, retry_after_s(exc) or 0.0)
                if time.monotonic() + wait >= deadline:
                    return Fault(kind, f"{fault.detail[:200]}; no retry: waiting {wait:.1f} s would pass the deadline")
            if scope is None:
                time.sleep(wait)
            else:
                scope.sleep(wait)  # ends early when the scope does
            attempt += 1

    def _past_deadline(self, seconds: float, cut_by_budget: bool) -> Fault:
        scope = _SCOPE.get()
        if scope is not None and scope.ended:
            return Fault("abandoned", f"{scope.reason}; the call was cancelled")
        if cut_by_budget:
            return Fault(
                "budget_exhausted",
                f"the episode's model time (seconds_per_episode={self.config.seconds_per_episode}) ran out "
                f"during the call, after {seconds:.1f} s",
            )
        return Fault("timeout", f"no complete answer within deadline_s={self.config.deadline_s} s")

    def _send(self, request: dict[str, Any], deadline: float) -> StoredAnswer:
        """One attempt, ended at ``deadline`` (``time.monotonic()``) [s] if it is not over by then."""
        litellm = _import_litellm()
        remaining = deadline - time.monotonic()
        scope = _SCOPE.get()
        if remaining <= 0 or (scope is not None and scope.ended):
            raise _DeadlinePassed
        call = functools.partial(
            litellm.acompletion,
            **request,
            api_base=self._api_base,
            api_key=self._api_key(),
            extra_headers=self._url_auth_headers,
            timeout=min(self.config.timeout_s, remaining),
            max_retries=0,  # retries are ours, with our backoff, deadline and accounting
            drop_params=True,  # a backend without e.g. response_format still answers
        )
        response = _CALL_LOOP.run(call, remaining, scope)
        choice = response.choices[0] if response.choices else None
        usage = getattr(response, "usage", None)
        prompt_tokens = int(getattr(usage, "prompt_tokens", 0) or 0)
        completion_tokens = int(getattr(usage, "completion_tokens", 0) or 0)
        return StoredAnswer(
            # An answer that echoes a header (the key) is scrubbed before anything uses, logs or stores it.
            text=redact_text((choice.message.content or "") if choice is not None else ""),
            finish_reason=(choice.finish_reason or "") if choice is not None else "",
            prompt_tokens=prompt_tokens,
            completion_tokens=completion_tokens,
            cost_usd=self._cost(litellm, prompt_tokens, completion_tokens),
        )
    def _api_key(self) -> str | None:
        name = self.config.api_key_env
        if name is None:
            return NO_KEY_PLACEHOLDER if self.config.api_base else None
        key = os.environ.get(name, "")
        if not key:
            raise LLMSetupError(
                f"{self.purpose}.llm.api_key_env names {name}, which is not set; export {name}=<your key>, or set "
                f"{self.purpose}.llm.api_key_env=null for a server without authentication"
            )
        return key

    def _cost(self, litellm: Any, prompt_tokens: int, completion_tokens: int) -> float:
        """[USD] from the configured prices, else litellm's table; 0 (warned once) for an unpriced model."""
        input_price, output_price = self.config.input_usd_per_million_tokens, self.config.output_usd_per_million_tokens
        if input_price is not None and output_price is not None:
            return (prompt_tokens * input_price + completion_tokens * output_price) / TOKENS_PER_PRICE_UNIT
        try:
            prompt_cost, completion_cost = litellm.cost_per_token(
                model=self.config.model, prompt_tokens=prompt_tokens, completion_tokens=completion_tokens
            )
        except Exception:  # noqa: BLE001 (litellm raises several types for an unknown model)
            if not self._unpriced_warned:
                log.warning(
                    "%s: litellm has no price for %s; its cost counts as 0; set %s.llm.input_usd_per_million_tokens "
                    "and output_usd_per_million_tokens",
                    self.purpose,
                    self.config.model,
                    self.purpose,
                )
                self._unpriced_warned = True
            return 0.0
        return float(prompt_cost) + float(completion_cost)

    def _setup_error(self, exc: Exception) -> LLMSetupError:
        # The provider's message is left out: a 401 message can quote part of the key.
        status = getattr(exc, "status_code", "?")
        return LLMSetupError(
            redact_text(
                f"{self.purpose}.llm: the server refused model {self.config.model!r} with HTTP {status} "
                f"({type(exc).__name__}); check {self.purpose}.llm.model, api_base and the key in "
                f"${self.config.api_key_env or '(no key variable)'}"
            )
        )


def split_url_credentials(url: str | None) -> tuple[str | None, dict[str, str] | None]:
    """``http://user:pw@host/v1`` -> (``http://host/v1``, the Basic ``Authorization`` header of ``user:pw``).

    Credentials in ``api_base`` mean HTTP Basic auth (as httpx reads such a URL); the async transport refuses
    a URL with credentials beside a key's ``Authorization`` header, so they travel as that header instead.
    """
    if not url or "@" not in url:
        return url, None
    parts = urllib.parse.urlsplit(url)
    if parts.username is None and parts.password is None:
        return url, None
    pair = f"{urllib.parse.unquote(parts.username or '')}:{urllib.parse.unquote(parts.password or '')}"
    host = parts.netloc.rpartition("@")[2]
    bare = urllib.parse.urlunsplit(parts._replace(netloc=host))
    return bare, {"Authorization": "Basic " + base64.b64encode(pair.encode()).decode()}


def retry_after_s(exc: BaseException) -> float | None:
    """[s] the server asked to wait (``Retry-After``: seconds or an HTTP date; ``retry-after-ms``), or ``None``."""
    headers = getattr(exc, "litellm_response_headers", None) or getattr(getattr(exc, "response", None), "headers", None)
    lowered = {str(k).lower(): str(v) for k, v in (headers or {}).items()}
    try:
        if "retry-after-ms" in lowered:
            return max(0.0, float(lowered["retry-after-ms"]) / 1000.0)
        if "retry-after" in lowered:
            value = lowered["retry-after"].strip()
            if value.replace(".", "", 1).isdigit():
                return float(value)
            return max(0.0, email.utils.parsedate_to_datetime(value).timestamp() - time.time())
    except (ValueError, TypeError, OverflowError):  # a malformed header is no request to wait
        return None
    return None


class _DeadlinePassed(Exception):
    """A model call was still running at its deadline (and has been cancelled)."""


async def _within(call: Callable[[], Coroutine[Any, Any, Any]], seconds: float) -> Any:
    try:
        async with asyncio.timeout(seconds):
            return await call()  # made here: a task cancelled before it starts leaves no coroutine unawaited
    except TimeoutError:
        raise _DeadlinePassed from None


class CallScope:
    """The model calls of one piece of work that may be called off before it ends: a prediction round on a
    worker thread whose episode ends while it runs (see the module docstring).

    The work runs inside ``with scope.active():``; the calls it makes there belong to the scope. :meth:`end`
    calls the work off (from any thread): its call in flight is cancelled, its waits end, each call ends in
    the ``abandoned`` fault and nothing more is sent. :meth:`close` ends the accounting: the records of the
    calls charged so far are written now, and nothing the work does later is charged or recorded. A scope
    accepts charges only while the telemetry accounts ``episode_id``, the episode that started the work.
    """

    def __init__(self, episode_id: str, reason: str = "the work that made the call was called off") -> None:
        self.episode_id = episode_id
        self.reason = reason
        self.lock = threading.RLock()  # held by every charge, and by close
        self._ended = threading.Event()
        self._closed = False
        self._in_flight: set[concurrent.futures.Future[Any]] = set()
        self._unwritten: list[tuple[dict[str, Any], CallLog | None]] = []  # charged calls' records, in order
        self.faults: Counter[str] = Counter()  # the faults charged, by kind

    @contextmanager
    def active(self) -> Iterator[CallScope]:
        """The calls of this thread (this context) inside the block belong to the scope."""
        token = _SCOPE.set(self)
        try:
            yield self
        finally:
            _SCOPE.reset(token)

    @property
    def ended(self) -> bool:
        return self._ended.is_set()

    def end(self) -> None:
        """Call the work off: the call in flight is cancelled now, later calls are refused."""
        with self.lock:
            self._ended.set()
            in_flight = list(self._in_flight)
        for future in in_flight:
            future.cancel()

    def close(self) -> None:
        """End the work (:meth:`end`) and its accounting: records of charged calls not yet written are written
        now (as far as their caller judged them); whatever the work does from now on is charged nowhere."""
        self.end()
        with self.lock:
            self._closed = True
            unwritten, self._unwritten = self._unwritten, []
            for record, call_log in unwritten:
                if call_log is not None:
                    call_log.write(record)

    def accepts(self, telemetry: Telemetry) -> bool:
        """Whether a charge to ``telemetry`` is the work's episode's (call it holding :attr:`lock`)."""
        return not self._closed and telemetry.episode_id == self.episode_id

    def charged(self, record: dict[str, Any], call_log: CallLog | None) -> None:
        with self.lock:
            self._unwritten.append((record, call_log))

    def write(self, record: dict[str, Any]) -> None:
        """Write a charged call's record, unless :meth:`close` did already."""
        with self.lock:
            for index, (pending, call_log) in enumerate(self._unwritten):
                if pending is record:
                    del self._unwritten[index]
                    if call_log is not None:
                        call_log.write(record)
                    return

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` [s], less when the scope ends meanwhile."""
        self._ended.wait(seconds)

    def track(self, future: concurrent.futures.Future[Any]) -> None:
        """``future`` (a call on the loop) is cancelled when the scope ends, or now if it has."""
        with self.lock:
            if not self.ended:
                self._in_flight.add(future)
                return
        future.cancel()

    def untrack(self, future: concurrent.futures.Future[Any]) -> None:
        with self.lock:
            self._in_flight.discard(future)


_SCOPE: contextvars.ContextVar[CallScope | None] = contextvars.ContextVar("sgnav_llm_call_scope", default=None)
"""The :class:`CallScope` the current thread's calls belong to (None: they are no work that can be called off)."""


class _CallLoop:
    """The event loop (on a daemon thread) that runs every model call of the process under its deadline."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._pid = -1

    def run(self, call: Callable[[], Coroutine[Any, Any, Any]], seconds: float, scope: CallScope | None = None) -> Any:
        """The result of ``call()``, or :class:`_DeadlinePassed` once ``seconds`` [s] passed or ``scope`` ended
        (``call`` cancelled)."""
        loop = self._running_loop()
        future = asyncio.run_coroutine_threadsafe(_within(call, seconds), loop)
        if scope is not None:
            scope.track(future)
        try:
            return future.result(seconds + LOOP_GRACE_S)
        except concurrent.futures.CancelledError:  # the scope ended: the loop cancels the call's task
            raise _DeadlinePassed from None
        except TimeoutError:  # the loop did not even deliver the cancellation: something blocks it
            future.cancel()
            self._abandon(loop)
            raise _DeadlinePassed from None
        finally:
            if scope is not None:
                scope.untrack(future)

    def _running_loop(self) -> asyncio.AbstractEventLoop:
        with self._lock:
            if self._loop is None or self._pid != os.getpid():  # none yet, or a forked child's copy
                self._loop = asyncio.new_event_loop()
                self._pid = os.getpid()
                threading.Thread(target=self._loop.run_forever, name="sgnav-llm-calls", daemon=True).start()
            return self._loop

    def _abandon(self, loop: asyncio.AbstractEventLoop) -> None:
        """Later calls get a fresh loop; the blocked one stops once it is free again."""
        with self._lock:
            if self._loop is loop:
                self._loop = None
        loop.call_soon_threadsafe(loop.stop)


_CALL_LOOP = _CallLoop()


def _import_litellm() -> Any:
    os.environ.setdefault(COST_MAP_ENV, "True")
    import litellm

    litellm.suppress_debug_info = True
    for name in _LITELLM_LOGGERS:  # litellm's debug logs echo request headers
        logger = logging.getLogger(name)
        logger.setLevel(logging.WARNING)
        if not any(isinstance(f, RedactingFilter) for f in logger.filters):
            logger.addFilter(RedactingFilter())
    return litellm
