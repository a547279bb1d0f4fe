"""The typed config of one language-model backend (the ``llm`` config group, nested in model-calling components).

A component that calls a model has an ``llm: LLMConfig`` field; its YAML picks a preset from ``conf/llm/``
through its defaults list (``- /llm@llm: gpt4o_mini``), so each component can use its own backend.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

CacheMode = Literal["read_write", "read_only", "off"]

_ENV_VAR_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class LLMConfig:
    """One model endpoint, how to call it, and what it may cost.

    Attributes:
        model: litellm model string, ``<provider>/<model>``: ``openai/gpt-4o-mini``, ``ollama_chat/qwen2.5vl:7b``,
            ``openai/<served-name>`` for any OpenAI-compatible server (vLLM, llama.cpp) together with ``api_base``.
        api_base: the server's base URL (``http://localhost:8000/v1``); ``None`` for the provider's default.
        api_key_env: the NAME of the environment variable holding the key, read at call time; the key itself
            never enters a config. ``None`` for servers without authentication.
        temperature: sampling temperature [0, 2].
        max_tokens: completion length limit [tokens]; an answer cut at this limit is the ``truncated`` fault.
        timeout_s: the longest wait for one network operation (connecting, or the next bytes of the answer) [s];
            it bounds a silent server, not a slow one: ``deadline_s`` bounds the call.
        deadline_s: the longest a call may take, from its first connection attempt to the last byte of the
            answer, retries and the waits between them included [s]; a call past it ends in the ``timeout``
            fault. A server's ``Retry-After`` is honoured when the retry still fits in the deadline.
        retries: extra attempts after a timeout, connection error, HTTP 429 or 5xx, within ``deadline_s``.
        backoff_s: wait before the first retry [s]; doubles on every further retry, capped at ``backoff_max_s``.
        backoff_max_s: longest wait between two attempts [s] (a longer ``Retry-After`` is waited in full).
        calls_per_episode: the most requests this component may make in one episode (cached answers count, so
            a replay takes the same path); ``None`` for no limit.
        seconds_per_episode: the model time this component may spend in one episode [s]: the sum of its calls'
            durations (cache hits take none); a call is cut when the rest runs out, and a call after that ends
            in the ``budget_exhausted`` fault. ``None`` for no limit.
        input_usd_per_million_tokens: price of prompt tokens [USD per 1e6 tokens], as providers publish it;
            with ``output_usd_per_million_tokens`` it overrides litellm's price table (needed for models litellm
            does not know). ``None``: litellm's price, or 0 for a model it does not know.
        output_usd_per_million_tokens: price of completion tokens [USD per 1e6 tokens].
        json_mode: ask the server for a JSON answer (``response_format``) when the caller wants JSON; turn off
            for servers that reject that parameter.
        cache: ``read_write`` (answer from the disk cache, store new answers once the caller used them; a refused
            answer is asked again), ``read_only`` (replay: a refused answer meets the recorded fault again, a
            request never answered is an error), ``off``.
        cache_path: the sqlite file of the response cache, relative to the working directory.
    """

    model: str = "openai/gpt-4o-mini"
    api_base: str | None = None
    api_key_env: str | None = "OPENAI_API_KEY"
    temperature: float = 0.0
    max_tokens: int = 1024
    timeout_s: float = 60.0
    deadline_s: float = 120.0
    retries: int = 2
    backoff_s: float = 1.0
    backoff_max_s: float = 20.0
    calls_per_episode: int | None = 100
    seconds_per_episode: float | None = 600.0
    input_usd_per_million_tokens: float | None = None
    output_usd_per_million_tokens: float | None = None
    json_mode: bool = True
    cache: CacheMode = "read_write"
    cache_path: str = "runs/llm_cache.sqlite"

    def __post_init__(self) -> None:
        if not self.model.strip():
            raise ValueError("model is empty; write a litellm model string such as 'openai/gpt-4o-mini'")
        if self.api_key_env is not None and not _ENV_VAR_NAME.match(self.api_key_env):
            # The value is not echoed: a user who pasted the key itself here must not see it in logs.
            raise ValueError(
                "api_key_env must be the NAME of an environment variable (letters, digits, '_'), e.g. "
                "OPENAI_API_KEY, never the key itself; export the key and name its variable here"
            )
        if not 0.0 <= self.temperature <= 2.0:
            raise ValueError(f"temperature={self.temperature} is out of range; allowed: 0 <= temperature <= 2")
        _require_at_least("max_tokens", self.max_tokens, 1)
        _require_at_least("retries", self.retries, 0)
        _require_at_least("backoff_s", self.backoff_s, 0.0)
        _require_at_least("backoff_max_s", self.backoff_max_s, self.backoff_s)
        if self.timeout_s <= 0:
            raise ValueError(f"timeout_s={self.timeout_s} must be > 0 [s]")
        if self.deadline_s <= 0:
            raise ValueError(f"deadline_s={self.deadline_s} must be > 0 [s]")
        if self.calls_per_episode is not None:
            _require_at_least("calls_per_episode", self.calls_per_episode, 0)
        if self.seconds_per_episode is not None:
            _require_at_least("seconds_per_episode", self.seconds_per_episode, 0.0)
        if (self.input_usd_per_million_tokens is None) != (self.output_usd_per_million_tokens is None):
            raise ValueError("set both input_usd_per_million_tokens and output_usd_per_million_tokens, or neither")
        for price in ("input_usd_per_million_tokens", "output_usd_per_million_tokens"):
            if getattr(self, price) is not None:
                _require_at_least(price, getattr(self, price), 0.0)
        if not self.cache_path.strip():
            raise ValueError("cache_path is empty; give a file path such as runs/llm_cache.sqlite, or cache=off")


def _require_at_least(name: str, value: float, minimum: float) -> None:
    if value < minimum:
        raise ValueError(f"{name}={value} is out of range; allowed: {name} >= {minimum}")
