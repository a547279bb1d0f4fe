"""The model client every model-calling plugin uses (scene-graph predictor, LLM score, goal verifier).

One call, step by step:

1. build the request: chat messages, PNG images as data URLs in the OpenAI vision format, optional JSON format;
2. check the component's per-episode budget (``llm.calls_per_episode``);
3. look the request up in the disk cache (a hit costs nothing; a miss in replay mode is an error);
4. send it through litellm, retrying timeouts, connection errors, HTTP 429 and 5xx with exponential backoff;
5. account tokens, cost and latency in ``ctx.telemetry`` and store the answer in the cache;
6. check the answer: empty or cut at ``max_tokens`` is a fault.

Faults come back as :class:`sgnav.llm.faults.Fault` values, already counted in ``ctx.telemetry`` by kind; the
caller applies its declared fallback and the run goes on. litellm is imported on the first real request, with
``LITELLM_LOCAL_MODEL_COST_MAP=True`` so that it never fetches its price table from the network.
"""

from __future__ import annotations

import base64
import io
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sgnav.errors import one_line
from sgnav.llm.cache import ResponseCache, StoredAnswer
from sgnav.llm.config import LLMConfig
from sgnav.llm.faults import TRANSIENT_KINDS, Fault, LLMSetupError, classify_exception
from sgnav.llm.parsing import ParseFailure, extract_json

COST_MAP_ENV = "LITELLM_LOCAL_MODEL_COST_MAP"
NO_KEY_PLACEHOLDER = "no-key"
"""Sent as the key to a self-hosted server (``api_base`` set, ``api_key_env: null``): the OpenAI SDK wants one."""

TOKENS_PER_PRICE_UNIT = 1_000_000  # configured prices are per million tokens

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_LITELLM_LOGGERS = ("LiteLLM", "LiteLLM Router", "LiteLLM Proxy")

log = logging.getLogger("sgnav.llm")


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
        if config.cache != "read_only":
            self._api_key()

    @property
    def requests_counter(self) -> str:
        """The telemetry counter of this component's requests in the episode (``n_<purpose>_llm_requests``)."""
        return f"{self.purpose}_llm_requests"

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
        telemetry = self._ctx.telemetry
        budget = self.config.calls_per_episode
        if budget is not None and telemetry.counters[self.requests_counter] >= budget:
            return self.record_fault(Fault("budget_exhausted", f"{budget} requests in this episode already"))
        telemetry.count(self.requests_counter)
        request = self._request(messages, images, json_answer)
        start = time.perf_counter()
        stored = self._cache.lookup(request) if self._cache is not None else None
        cached = stored is not None
        if stored is None:
            stored = self._ask_server(request)
            if isinstance(stored, Fault):
                telemetry.record_model_call(0, 0, 0.0, time.perf_counter() - start)
                return self.record_fault(stored)
            if self._cache is not None:
                self._cache.store(request, stored)
        answer = Answer(
            text=stored.text,
            finish_reason=stored.finish_reason,
            prompt_tokens=0 if cached else stored.prompt_tokens,
            completion_tokens=0 if cached else stored.completion_tokens,
            cost_usd=0.0 if cached else stored.cost_usd,
            latency_s=time.perf_counter() - start,
            cached=cached,
        )
        telemetry.record_model_call(
            answer.prompt_tokens, answer.completion_tokens, answer.cost_usd, answer.latency_s, cached=cached
        )
        if not answer.text.strip():
            return self.record_fault(Fault("empty", f"finish_reason={answer.finish_reason!r}"))
        if answer.finish_reason == "length":
            return self.record_fault(Fault("truncated", f"cut at max_tokens={self.config.max_tokens}"))
        return answer

    def ask_json(
        self,
        messages: Sequence[dict[str, Any]],
        schema: dict[str, Any],
        images: Sequence[Any] = (),
        prefer: dict[str, Any] | None = None,
    ) -> Any:
        """:meth:`chat` for a JSON answer, decoded and valid under the JSON ``schema``; or a (counted) fault.

        ``prefer``: a stricter schema whose first match in the answer wins over earlier matches of ``schema``
        (see :func:`sgnav.llm.parsing.extract_json`).
        """
        answer = self.chat(messages, images, json_answer=True)
        if isinstance(answer, Fault):
            return answer
        value = extract_json(answer.text, schema, prefer)
        if isinstance(value, ParseFailure):
            return self.record_fault(Fault("parse_error", value.reason))
        return value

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

    def _ask_server(self, request: dict[str, Any]) -> StoredAnswer | Fault:
        import openai

        attempt = 0
        while True:
            try:
                return self._send(request)
            except openai.OpenAIError as exc:  # litellm's exceptions all derive from the OpenAI SDK's
                kind = classify_exception(exc)
                if kind is None:
                    raise self._setup_error(exc) from None
                if kind not in TRANSIENT_KINDS or attempt == self.config.retries:
                    return Fault(kind, self._scrub(f"{type(exc).__name__}: {one_line(exc)}")[:300])
            time.sleep(min(self.config.backoff_s * 2**attempt, self.config.backoff_max_s))
            attempt += 1

    def _send(self, request: dict[str, Any]) -> StoredAnswer:
        litellm = _import_litellm()
        response = litellm.completion(
            **request,
            api_base=self.config.api_base,
            api_key=self._api_key(),
            timeout=self.config.timeout_s,
            max_retries=0,  # retries are ours, with our backoff and our accounting
            drop_params=True,  # a backend without e.g. response_format still answers
        )
        choice = response.choices[0] if response.choices else None
        usage = getattr(response, "usage", None)
        prompt_tokens = int(getattr(usage, "prompt_tokens", 0) or 0)
        completion_tokens = int(getattr(usage, "completion_tokens", 0) or 0)
        return StoredAnswer(
            text=(choice.message.content or "") if choice is not None else "",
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
        if self.config.has_prices:
            return (
                prompt_tokens * self.config.input_usd_per_million_tokens
                + completion_tokens * self.config.output_usd_per_million_tokens
            ) / TOKENS_PER_PRICE_UNIT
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

    def record_fault(self, fault: Fault) -> Fault:
        """Count ``fault`` in the episode's results (``fallback_<kind>``), log it, and hand it back."""
        self._ctx.telemetry.record_fallback(fault.kind)
        log.warning("%s: model call fault %s (%s); using the fallback", self.purpose, fault.kind, fault.detail)
        return fault

    def _setup_error(self, exc: Exception) -> LLMSetupError:
        # The provider's message is left out: a 401 message can quote part of the key.
        status = getattr(exc, "status_code", "?")
        return LLMSetupError(
            f"{self.purpose}.llm: the server refused model {self.config.model!r} with HTTP {status} "
            f"({type(exc).__name__}); check {self.purpose}.llm.model, api_base and the key in "
            f"${self.config.api_key_env or '(no key variable)'}"
        )

    def _scrub(self, text: str) -> str:
        key = os.environ.get(self.config.api_key_env or "", "")
        return text.replace(key, "***") if len(key) >= 4 else text


def _import_litellm() -> Any:
    os.environ.setdefault(COST_MAP_ENV, "True")
    import litellm

    litellm.suppress_debug_info = True
    for name in _LITELLM_LOGGERS:  # litellm's debug logs echo request headers
        logging.getLogger(name).setLevel(logging.WARNING)
    return litellm
