"""A scripted OpenAI-compatible chat server for tests (stdlib ``http.server`` on 127.0.0.1, port 0).

It answers ``POST /v1/chat/completions`` (OpenAI, vLLM, llama.cpp) and ``POST /api/chat`` (Ollama's own API, what
litellm's ``ollama_chat/`` provider speaks), so every preset of ``conf/llm/`` can be exercised.

Each test scripts the answers it needs, in order; when the script runs out the ``default`` reply is served::

    with FakeOpenAIServer() as server:
        server.script(Reply(content='{"scores": {"bed": 0.9}}'), Reply(status=429))
        ...  # point the client at server.url (``http://127.0.0.1:PORT/v1``)
        assert server.hits == 2

A reply can also be a function of the request (``Callable[[RecordedRequest], Reply]``), for answers that depend
on the prompt. Every request is recorded (path, headers, JSON body) in ``server.requests``.

Misbehaving servers, for the fault tests: ``Reply(delay_s=5)`` answers late; ``Reply(trickle_s=20)`` sends the
headers at once and the body a few bytes at a time over 20 s (no single read waits long, the whole answer does);
``Reply(echo_headers=True)`` appends the request's headers to the answer (a careless proxy echoing the key);
``rate_limited(retry_after="2")`` is an HTTP 429 asking the client to wait 2 s.
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass
class Reply:
    """One scripted answer.

    ``content`` is the assistant message (``None`` sends a null content); ``body`` replaces the whole HTTP body
    (malformed or empty bodies); ``delay_s`` [s] is waited before answering (slow servers, timeouts);
    ``trickle_s`` [s] spreads the body over that long, in pieces at least :data:`TRICKLE_INTERVAL_S` apart;
    ``echo_headers`` appends ``name: value`` lines of the request's headers to ``content``.
    """

    content: str | None = "{}"
    status: int = 200
    body: bytes | None = None
    delay_s: float = 0.0
    trickle_s: float = 0.0
    echo_headers: bool = False
    prompt_tokens: int = 11
    completion_tokens: int = 7
    finish_reason: str = "stop"
    headers: dict[str, str] = field(default_factory=dict)


@dataclass
class RecordedRequest:
    path: str
    headers: dict[str, str]
    body: dict[str, Any]

    def text_parts(self) -> list[str]:
        """The text of every message, text parts of multimodal messages included."""
        texts = []
        for message in self.body.get("messages", []):
            content = message.get("content")
            if isinstance(content, str):
                texts.append(content)
            elif isinstance(content, list):
                texts.extend(part.get("text", "") for part in content if part.get("type") == "text")
        return texts

    def image_urls(self) -> list[str]:
        urls = []
        for message in self.body.get("messages", []):
            content = message.get("content")
            if isinstance(content, list):
                urls.extend(part["image_url"]["url"] for part in content if part.get("type") == "image_url")
        return urls


Responder = Reply | Callable[[RecordedRequest], Reply]

TRICKLE_INTERVAL_S = 0.1
"""[s] the shortest wait between two pieces of a trickled body (one byte at least): far below any read timeout."""


def rate_limited(retry_after: str) -> Reply:
    """HTTP 429 with a ``Retry-After`` header (seconds, or an HTTP date)."""
    return Reply(status=429, headers={"Retry-After": retry_after})


def with_echoed_headers(reply: Reply, request: RecordedRequest) -> Reply:
    """``reply`` whose content ends with the request's headers, one ``name: value`` per line."""
    echoed = "\n".join(f"{name}: {value}" for name, value in request.headers.items())
    return replace(reply, content=f"{reply.content or ''}\n{echoed}", echo_headers=False)


def completion_body(reply: Reply, model: str) -> bytes:
    """The JSON body of an OpenAI ``chat.completion`` answer carrying ``reply``."""
    return json.dumps(
        {
            "id": "chatcmpl-fake",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": model,
            "choices": [
                {
                    "index": 0,
                    "message": {"role": "assistant", "content": reply.content},
                    "finish_reason": reply.finish_reason,
                }
            ],
            "usage": {
                "prompt_tokens": reply.prompt_tokens,
                "completion_tokens": reply.completion_tokens,
                "total_tokens": reply.prompt_tokens + reply.completion_tokens,
            },
        }
    ).encode()


def ollama_chat_body(reply: Reply, model: str) -> bytes:
    """The JSON body of an Ollama ``/api/chat`` answer (no streaming) carrying ``reply``."""
    return json.dumps(
        {
            "model": model,
            "created_at": "2026-01-01T00:00:00Z",
            "message": {"role": "assistant", "content": reply.content or ""},
            "done": True,
            "done_reason": reply.finish_reason,
            "prompt_eval_count": reply.prompt_tokens,
            "eval_count": reply.completion_tokens,
        }
    ).encode()


OLLAMA_SHOW_BODY = json.dumps({"details": {}, "model_info": {}, "capabilities": ["completion", "vision"]}).encode()
"""What ``/api/show`` (model info, which litellm asks Ollama for once) answers: not taken from the script."""


def error_body(status: int) -> bytes:
    return json.dumps({"error": {"message": f"fake server error {status}", "type": "fake", "code": status}}).encode()


class FakeOpenAIServer:
    """Serves chat requests from a script; start/stop it, or use it as a context manager."""

    def __init__(self, default: Responder | None = None) -> None:
        self.default: Responder = default or Reply()
        self.requests: list[RecordedRequest] = []
        self._script: deque[Responder] = deque()
        self._lock = threading.Lock()
        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), self._handler_class())
        self._httpd.daemon_threads = True  # a slow reply must not hold up stop()
        self._thread = threading.Thread(target=self._httpd.serve_forever, args=(0.05,), daemon=True)

    @property
    def port(self) -> int:
        return self._httpd.server_address[1]

    @property
    def url(self) -> str:
        """The ``api_base`` to configure: ``http://127.0.0.1:PORT/v1``."""
        return f"http://127.0.0.1:{self.port}/v1"

    @property
    def ollama_url(self) -> str:
        """The ``api_base`` of an Ollama server: ``http://127.0.0.1:PORT``."""
        return f"http://127.0.0.1:{self.port}"

    @property
    def hits(self) -> int:
        return len(self.requests)

    def script(self, *responders: Responder) -> None:
        """Queue answers, served in order before the default."""
        with self._lock:
            self._script.extend(responders)

    def start(self) -> FakeOpenAIServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()

    def __enter__(self) -> FakeOpenAIServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _next_reply(self, request: RecordedRequest) -> Reply:
        with self._lock:
            responder = self._script.popleft() if self._script else self.default
        return responder(request) if callable(responder) else responder

    def _handler_class(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802 (http.server's naming)
                raw = self.rfile.read(int(self.headers.get("Content-Length", 0)))
                body = json.loads(raw or b"{}")
                request = RecordedRequest(self.path, dict(self.headers), body)
                with server._lock:
                    server.requests.append(request)
                reply = Reply(body=OLLAMA_SHOW_BODY) if self.path == "/api/show" else server._next_reply(request)
                if reply.echo_headers:
                    reply = with_echoed_headers(reply, request)
                time.sleep(reply.delay_s)
                if reply.body is not None:
                    payload = reply.body
                elif reply.status == 200:
                    answer_body = ollama_chat_body if self.path == "/api/chat" else completion_body
                    payload = answer_body(reply, body.get("model", "fake-model"))
                else:
                    payload = error_body(reply.status)
                try:
                    self.send_response(reply.status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(payload)))
                    for key, value in reply.headers.items():
                        self.send_header(key, value)
                    self.end_headers()
                    self._write_body(payload, reply.trickle_s)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up (timeout test)
                    pass

            def _write_body(self, payload: bytes, trickle_s: float) -> None:
                pieces = max(1, min(len(payload), round(trickle_s / TRICKLE_INTERVAL_S)))
                size = -(-len(payload) // pieces)  # ceil: every byte goes
                for start in range(0, len(payload), size):
                    if start:
                        time.sleep(trickle_s / pieces)
                    self.wfile.write(payload[start : start + size])
                    self.wfile.flush()

            def log_message(self, format: str, *args: Any) -> None:  # keep test output clean
                pass

        return Handler
