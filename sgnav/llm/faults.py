"""What can go wrong with a model call, as values: every fault ends in the calling component's fallback.

A fault is counted in the episode's results as ``fallback_<kind>``; the run goes on. Mistakes the user must fix
(a rejected key, an unknown model, a replay miss) are not faults: they raise :class:`sgnav.errors.SgnavError`.
"""

from __future__ import annotations

from dataclasses import dataclass

from sgnav.errors import SgnavError

FAULT_KINDS: tuple[str, ...] = (
    "timeout",  # no complete answer within llm.deadline_s (or the server fell silent for llm.timeout_s)
    "connection",  # the server cannot be reached
    "rate_limit",  # HTTP 429 (retried after its Retry-After when that fits in llm.deadline_s)
    "server_error",  # HTTP 5xx, or a body that is not a chat completion
    "bad_request",  # other HTTP 4xx (e.g. the prompt is longer than the model's context)
    "empty",  # the answer has no text
    "truncated",  # the answer was cut at llm.max_tokens
    "budget_exhausted",  # llm.calls_per_episode requests or llm.seconds_per_episode model time spent already
    "parse_error",  # the text holds no object that matches the caller's schema
    "abandoned",  # the work that made the call was called off before its answer came (the episode ended)
)

SETUP_STATUSES = frozenset({401, 403, 404})
"""HTTP statuses that no retry or fallback can fix: a rejected key, a forbidden or unknown model."""

TRANSIENT_KINDS = frozenset({"timeout", "connection", "rate_limit", "server_error"})
"""Faults worth another attempt (with backoff)."""


@dataclass(frozen=True)
class Fault:
    """A failed model call: ``kind`` is one of :data:`FAULT_KINDS`, ``detail`` one line for the log."""

    kind: str
    detail: str = ""

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind {self.kind!r}; valid kinds: {', '.join(FAULT_KINDS)}")


class LLMSetupError(SgnavError):
    """The backend refuses every call (bad key, unknown model, missing key variable): fix the config."""


def classify_exception(exc: BaseException) -> str | None:
    """The fault kind of an exception raised by ``litellm.completion``, or ``None`` when it is a setup error.

    Dead local ports reach us as ``InternalServerError`` (HTTP 500) whose cause chain holds the connection
    error, so the chain decides before the HTTP status does.
    """
    import openai

    chain = _chain(exc)
    if any(isinstance(e, openai.APITimeoutError) for e in chain):  # litellm.Timeout derives from it
        return "timeout"
    if any(isinstance(e, (ConnectionError, openai.APIConnectionError)) for e in chain):
        return "connection"
    status = getattr(exc, "status_code", None)
    if status in SETUP_STATUSES:
        return None
    if status == 429:
        return "rate_limit"
    if isinstance(status, int) and 400 <= status < 500:
        return "bad_request"
    return "server_error"


def _chain(exc: BaseException) -> list[BaseException]:
    seen: list[BaseException] = []
    current: BaseException | None = exc
    while current is not None and current not in seen:
        seen.append(current)
        current = current.__cause__ or current.__context__
    return seen
