"""Response cache on disk: a rerun replays every model answer without network or cost, bit for bit.

One sqlite file (default ``runs/llm_cache.sqlite``) shared by every job and process: sqlite's write-ahead log
lets parallel workers (joblib, SLURM array jobs on one file system) read while one writes, and a busy database
is waited for rather than failed. The key is a SHA-256 over the request as the model sees it: model, messages
(images included, as their data URLs), temperature, max tokens and response format. The server address, the
key, the timeout and the retries are transport and stay out of the key, so a replay works from any host.

Only answers the caller used are stored (the client scrubs secrets from an answer as it arrives, so an answer
that echoes the key is stored scrubbed, as it was used). An answer the caller refused (empty, cut at
``max_tokens``, no object matching its schema) and a call the model-time budget stopped are recorded as a
*refusal*, the fault without the answer's text: a replay (``read_only``) meets the same fault at the same
request, so it takes the same path; ``read_write`` asks the model again (the answer may be usable this time).
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sgnav.errors import SgnavError, one_line
from sgnav.llm.config import CacheMode
from sgnav.secrets import redact_text

BUSY_TIMEOUT_S = 60.0
PROMPT_HEAD_CHARS = 80

_SCHEMA = """
CREATE TABLE IF NOT EXISTS answers (
    key TEXT PRIMARY KEY,
    model TEXT NOT NULL,
    prompt_head TEXT NOT NULL,
    text TEXT NOT NULL,
    finish_reason TEXT NOT NULL,
    prompt_tokens INTEGER NOT NULL,
    completion_tokens INTEGER NOT NULL,
    cost_usd REAL NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS refusals (
    key TEXT PRIMARY KEY,
    model TEXT NOT NULL,
    prompt_head TEXT NOT NULL,
    kind TEXT NOT NULL,
    detail TEXT NOT NULL,
    asked INTEGER NOT NULL,
    created REAL NOT NULL
);
"""
REFUSAL_DETAIL_CHARS = 300


class ReplayMissError(SgnavError):
    """``llm.cache=read_only`` and the cache holds no answer for a request."""


@dataclass(frozen=True)
class StoredAnswer:
    """A model answer as the server gave it, with what it cost when it was first asked."""

    text: str
    finish_reason: str
    prompt_tokens: int
    completion_tokens: int
    cost_usd: float


@dataclass(frozen=True)
class StoredRefusal:
    """A request whose answer was refused: the fault ``kind``, its ``detail``, and whether the request was sent
    (``False``: the model-time budget was spent before it), so that a replay counts it as the recorded run did.
    """

    kind: str
    detail: str
    asked: bool


def request_key(request: dict[str, Any]) -> str:
    """SHA-256 hex digest of the canonical JSON of ``request`` (sorted keys, no whitespace)."""
    canonical = json.dumps(request, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(canonical.encode()).hexdigest()


def prompt_head(request: dict[str, Any]) -> str:
    """The start of the last message's text (secrets removed): enough for a person to recognise the request."""
    content = request["messages"][-1]["content"]
    if isinstance(content, list):
        content = " ".join(part.get("text", "<image>") for part in content)
    return redact_text(one_line(content[: 4 * PROMPT_HEAD_CHARS]))[:PROMPT_HEAD_CHARS]


class ResponseCache:
    """The answers of past requests, in ``mode`` (``read_write``, ``read_only``; ``off`` needs no cache)."""

    def __init__(self, path: str | Path, mode: CacheMode) -> None:
        self.path = Path(path)
        self.mode = mode
        self._connection: sqlite3.Connection | None = None
        self._pid = -1
        self._lock = threading.Lock()  # an asynchronous predictor calls from its own thread

    def lookup(self, request: dict[str, Any]) -> StoredAnswer | StoredRefusal | None:
        """The stored answer of ``request``; in read-only mode its recorded refusal when it has no answer;
        ``None`` on a miss in read-write mode.

        Raises:
            ReplayMissError: read-only mode and neither an answer nor a refusal; the message names the request.
        """
        key = request_key(request)
        with self._lock:
            db = self._db()
            row = db.execute(
                "SELECT text, finish_reason, prompt_tokens, completion_tokens, cost_usd FROM answers WHERE key = ?",
                (key,),
            ).fetchone()
            refusal = self._refusal(db, key) if row is None and self.mode == "read_only" else None
        if row is not None:
            return StoredAnswer(*row)
        if refusal is not None:
            return refusal
        if self.mode == "read_only":
            raise ReplayMissError(
                f"llm.cache=read_only: {self.path} holds no answer for the {request['model']} request {key[:12]} "
                f"({prompt_head(request)!r}); rerun with llm.cache=read_write to ask the model and store it"
            )
        return None

    def store(self, request: dict[str, Any], answer: StoredAnswer) -> None:
        """Keep ``answer`` (one the caller used) for ``request``; it supersedes a refusal recorded before."""
        if self.mode != "read_write":
            return
        key = request_key(request)
        with self._lock, self._db() as db:  # one transaction; sqlite serialises writers across processes
            db.execute("DELETE FROM refusals WHERE key = ?", (key,))
            db.execute(
                "INSERT OR REPLACE INTO answers VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    key,
                    request["model"],
                    prompt_head(request),
                    answer.text,
                    answer.finish_reason,
                    answer.prompt_tokens,
                    answer.completion_tokens,
                    answer.cost_usd,
                    time.time(),
                ),
            )

    def store_refusal(self, request: dict[str, Any], refusal: StoredRefusal) -> None:
        """Record that the answer to ``request`` was refused (its text is not kept), unless it has an answer."""
        if self.mode != "read_write":
            return
        with self._lock, self._db() as db:
            db.execute(
                "INSERT OR REPLACE INTO refusals SELECT ?, ?, ?, ?, ?, ?, ? "
                "WHERE NOT EXISTS (SELECT 1 FROM answers WHERE key = ?)",
                (
                    request_key(request),
                    request["model"],
                    prompt_head(request),
                    refusal.kind,
                    refusal.detail[:REFUSAL_DETAIL_CHARS],
                    int(refusal.asked),
                    time.time(),
                    request_key(request),
                ),
            )

    def __len__(self) -> int:
        """The number of stored answers (refusals are not answers)."""
        with self._lock:
            return self._db().execute("SELECT COUNT(*) FROM answers").fetchone()[0]

    @staticmethod
    def _refusal(db: sqlite3.Connection, key: str) -> StoredRefusal | None:
        try:
            row = db.execute("SELECT kind, detail, asked FROM refusals WHERE key = ?", (key,)).fetchone()
        except sqlite3.OperationalError:  # a cache written before refusals were recorded has no such table
            return None
        return StoredRefusal(row[0], row[1], bool(row[2])) if row is not None else None

    def _db(self) -> sqlite3.Connection:
        # A connection must not cross a fork (joblib workers): open one per process, on first use.
        if self._connection is None or self._pid != os.getpid():
            self._connection = self._open()
            self._pid = os.getpid()
        return self._connection

    def _open(self) -> sqlite3.Connection:
        if self.mode == "read_only":
            if not self.path.is_file():
                raise ReplayMissError(
                    f"llm.cache=read_only but the cache file {self.path} does not exist; "
                    "point llm.cache_path at the cache of the run to replay, or use llm.cache=read_write"
                )
            return sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, check_same_thread=False)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, check_same_thread=False)
        db.execute("PRAGMA journal_mode=WAL")
        db.executescript(_SCHEMA)
        db.commit()
        return db
