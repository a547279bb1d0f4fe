"""Per-call model records (``calls.jsonl``) and their summary per component and model.

A run's ``calls.jsonl`` artifact (top level or under ``artifacts/``) holds one JSON object per line, one per
model request a component made::

    {"episode_id": "val_h0003_e01", "component": "score", "model": "openai/gpt-4o-mini",
     "prompt_hash": "3f1c...", "cached": false, "latency_s": 0.84, "prompt_tokens": 812,
     "completion_tokens": 64, "cost_usd": 0.000161, "parse": "ok", "fallback": ""}

- ``component``: the component kind that asked (``score``, ``predictor``, ``verifier``, ...);
- ``model``: the litellm model name; ``prompt_hash``: a hash of the request (equal prompts, equal hashes);
- ``cached``: the response cache answered (no tokens, no cost); ``latency_s`` [s] including retries;
- ``prompt_tokens``, ``completion_tokens``, ``cost_usd`` [USD]: what the call cost (0 when cached);
- ``parse``: ``ok`` (an answer matching the caller's schema was read), ``error`` (none could be read) or
  ``none`` (no text came back to parse);
- ``fallback``: the fault kind (:data:`sgnav.llm.faults.FAULT_KINDS`) that made the caller use its declared
  fallback, ``""`` when the answer was used.
Every key is required; other keys are allowed and ignored. sgnav's model client writes one record per call it
counts in ``llm_calls`` to ``<run_dir>/calls.jsonl`` (:class:`sgnav.telemetry.CallLog`), logged as a top-level
artifact when the job ends.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sgnav.errors import SgnavError

CALL_FIELDS: dict[str, type | tuple[type, ...]] = {
    "episode_id": str,
    "component": str,
    "model": str,
    "prompt_hash": str,
    "cached": bool,
    "latency_s": (int, float),
    "prompt_tokens": int,
    "completion_tokens": int,
    "cost_usd": (int, float),
    "parse": str,
    "fallback": str,
}
PARSE_OUTCOMES = ("ok", "error", "none")


def parse_calls(text: str, source: str = "calls.jsonl") -> list[dict[str, Any]]:
    """The records of a ``calls.jsonl`` text; a malformed line is an error naming the line and the key."""
    records = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            raise SgnavError(f"{source} line {number}: not JSON ({exc.msg})") from None
        for key, kind in CALL_FIELDS.items():
            value = record.get(key) if isinstance(record, dict) else None
            if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
                raise SgnavError(f"{source} line {number}: '{key}' is {value!r}; expected {_kind_name(kind)}")
        if record["parse"] not in PARSE_OUTCOMES:
            raise SgnavError(f"{source} line {number}: parse={record['parse']!r}; allowed: {', '.join(PARSE_OUTCOMES)}")
        records.append(record)
    return records


def _kind_name(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(k.__name__ for k in kinds)


@dataclass(frozen=True)
class CallSummary:
    """The calls of one (component, model): counts, cache share, latency [s], tokens, cost [USD], outcomes."""

    component: str
    model: str
    calls: int
    cached: int
    mean_latency_s: float
    p95_latency_s: float
    prompt_tokens: int
    completion_tokens: int
    cost_usd: float
    parse_errors: int
    fallbacks: dict[str, int]  # fault kind -> calls that ended in the fallback


def summarize_calls(records: Iterable[dict[str, Any]]) -> list[CallSummary]:
    """One summary per (component, model), sorted by component then model."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for record in records:
        groups.setdefault((record["component"], record["model"]), []).append(record)
    summaries = []
    for (component, model), calls in sorted(groups.items()):
        latency = np.array([float(c["latency_s"]) for c in calls])
        fallbacks: dict[str, int] = {}
        for call in calls:
            if call["fallback"]:
                fallbacks[call["fallback"]] = fallbacks.get(call["fallback"], 0) + 1
        summaries.append(CallSummary(
            component=component,
            model=model,
            calls=len(calls),
            cached=sum(bool(c["cached"]) for c in calls),
            mean_latency_s=float(latency.mean()),
            p95_latency_s=float(np.quantile(latency, 0.95)),
            prompt_tokens=sum(int(c["prompt_tokens"]) for c in calls),
            completion_tokens=sum(int(c["completion_tokens"]) for c in calls),
            cost_usd=float(sum(float(c["cost_usd"]) for c in calls)),
            parse_errors=sum(c["parse"] == "error" for c in calls),
            fallbacks=dict(sorted(fallbacks.items())),
        ))
    return summaries
