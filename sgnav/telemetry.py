"""Per-episode accounting: time per module, model calls, tokens, cost, fallbacks; and the run's call log.

The runner owns one :class:`Telemetry`, resets it when an episode starts (with the episode's id) and reads
:meth:`Telemetry.snapshot` into the episode's result row when it ends. Components reach it through
``ctx.telemetry``. Its :class:`CallLog` (``<run_dir>/calls.jsonl``, set by the build context) receives one
record per model call, in the format of :mod:`sgnav.report.calls`.
"""

from __future__ import annotations

import json
import threading
import time
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CALLS_FILE = "calls.jsonl"
"""The run's per-call model records, beside ``results.jsonl`` (:mod:`sgnav.report.calls` reads them)."""


class CallLog:
    """Model-call records of a run: one JSON line each, appended to ``path`` and flushed as each call ends.

    Safe from several threads (the VLM predictor calls from a worker thread) and from forked workers (each
    record is one ``write`` to a file opened for appending); the file is created with the first record.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._lock = threading.Lock()

    def write(self, record: dict[str, Any]) -> None:
        line = json.dumps(record, sort_keys=False) + "\n"
        with self._lock:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a", encoding="utf-8") as f:
                f.write(line)


@dataclass
class ModelUsage:
    """Language-model usage of one episode, summed over calls."""

    calls: int = 0
    cached_calls: int = 0  # answered from the response cache, no network, no cost
    prompt_tokens: int = 0
    completion_tokens: int = 0
    cost_usd: float = 0.0
    latency_s: float = 0.0


@dataclass
class _Timer:
    module: str
    start: float
    nested: float = 0.0  # [s] spent in module timers inside this one


@dataclass
class Telemetry:
    """Per-episode accounting.

    Module times are exclusive: a module timed inside another (the verifier inside target planning) counts
    for itself only, so the ``time_<module>_s`` columns add up. Totals (``agent``, ``env``) are inclusive.
    ``episode_id`` is the episode being accounted (``""`` outside a run); ``call_log`` where model-call records
    go (None: nowhere).
    """

    module_seconds: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    usage: ModelUsage = field(default_factory=ModelUsage)
    fallbacks: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    counters: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    episode_id: str = ""
    call_log: CallLog | None = None
    _threads: threading.local = field(default_factory=threading.local, repr=False)  # open timers, per thread

    @property
    def _open(self) -> list[_Timer]:
        if not hasattr(self._threads, "timers"):
            self._threads.timers = []
        return self._threads.timers

    def reset(self, episode_id: str = "") -> None:
        """Start accounting the episode ``episode_id``."""
        self.episode_id = episode_id
        self.module_seconds.clear()
        self.usage = ModelUsage()
        self.fallbacks.clear()
        self.counters.clear()

    @contextmanager
    def time(self, module: str) -> Iterator[None]:
        """Add the wall time of the ``with`` body to ``module`` [s], less the time of modules timed inside it."""
        timer = _Timer(module, time.perf_counter())
        self._open.append(timer)
        try:
            yield
        finally:
            elapsed = time.perf_counter() - timer.start
            self._open.pop()
            self.module_seconds[module] += elapsed - timer.nested
            if self._open:
                self._open[-1].nested += elapsed

    @contextmanager
    def total(self, name: str) -> Iterator[None]:
        """Add the whole wall time of the ``with`` body to ``name`` [s], modules timed inside included."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.module_seconds[name] += time.perf_counter() - start

    def record_model_call(
        self,
        prompt_tokens: int,
        completion_tokens: int,
        cost_usd: float,
        latency_s: float,
        cached: bool = False,
    ) -> None:
        self.usage.calls += 1
        self.usage.cached_calls += int(cached)
        self.usage.prompt_tokens += int(prompt_tokens)
        self.usage.completion_tokens += int(completion_tokens)
        self.usage.cost_usd += float(cost_usd)
        self.usage.latency_s += float(latency_s)

    def record_fallback(self, kind: str) -> None:
        """Count a fault that ended in a component's declared fallback (``timeout``, ``rate_limit``, ...)."""
        self.fallbacks[kind] += 1

    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] += n

    def snapshot(self) -> dict[str, float | int]:
        """Flat columns for the result row: ``time_<module>_s``, ``llm_*``, ``fallback_<kind>``, ``n_<name>``."""
        row: dict[str, float | int] = {f"time_{m}_s": round(s, 6) for m, s in sorted(self.module_seconds.items())}
        row.update(
            llm_calls=self.usage.calls,
            llm_cached_calls=self.usage.cached_calls,
            prompt_tokens=self.usage.prompt_tokens,
            completion_tokens=self.usage.completion_tokens,
            cost_usd=round(self.usage.cost_usd, 8),
            llm_latency_s=round(self.usage.latency_s, 6),
        )
        row.update({f"fallback_{k}": v for k, v in sorted(self.fallbacks.items())})
        row.update({f"n_{k}": v for k, v in sorted(self.counters.items())})
        return row
