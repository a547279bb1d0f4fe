"""Overhead of the LLM layer per model call, beside the ~6 s a real API call takes (paper, appendix).

Targets: answer parsing <= 1 ms median on a typical answer; a cached call (replay) <= 2 ms median; the layer
plus litellm on a local round trip <= 50 ms median; the worst adversarial answer parsed or refused <= 1 s.
The round trips go to the tests' fake OpenAI server on 127.0.0.1 (no network, no cost).

Run by hand from the repository root:  python benchmarks/bench_llm_layer.py [--calls 200]
(``--quick``: a smoke run, 3 calls per row and each adversarial answer once)
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' fake server lives in tests/

from sgnav.llm import LLMClient, LLMConfig, extract_json  # noqa: E402
from sgnav.telemetry import Telemetry  # noqa: E402
from tests.conftest_llm import FakeContext  # noqa: E402
from tests.fake_openai_server import FakeOpenAIServer, Reply  # noqa: E402

TYPICAL_ANSWER = (
    "Reasoning: the unknown region lies beside a bathroom.\n# Start\n```json\n"
    "dict('regions': [dict('id': 'pred_0', 'caption': dict('bedroom': 0.7, 'bathroom': 0.3), 'reasoning': "
    "'next to the bathroom', 'center': [345, 332], 'objects': [dict('caption': 'bed', 'center': [340, 330], "
    "'confidence': 0.8, 'corr_score': 0.9)])])\n```\n# End"
)
ADVERSARIAL = ["[" * 150_000, "{'" * 90_000, "dict(" * 30_000]


def timed(fn: Callable[[int], object], n: int) -> list[float]:
    samples = []
    for i in range(n):
        start = time.perf_counter()
        fn(i)
        samples.append(time.perf_counter() - start)
    return samples


def row(name: str, samples: list[float], target_s: float) -> str:
    median = statistics.median(samples)
    p95 = sorted(samples)[int(0.95 * (len(samples) - 1))]
    verdict = "ok" if median <= target_s else "MISSED"
    return f"| {name:<34} | {median * 1e3:10.3f} | {p95 * 1e3:10.3f} | {target_s * 1e3:8.1f} | {verdict:6} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--quick", action="store_true", help="smoke run: 3 calls per row, adversarial answers once")
    args = parser.parse_args()
    adversarial_calls = 3 * len(ADVERSARIAL)
    if args.quick:
        args.calls, adversarial_calls = 3, len(ADVERSARIAL)
    rows = [row("parse typical answer", timed(lambda i: extract_json(TYPICAL_ANSWER), args.calls), 1e-3)]
    rows.append(row("parse worst adversarial answer",
                    timed(lambda i: extract_json(ADVERSARIAL[i % len(ADVERSARIAL)]), adversarial_calls), 1.0))
    with tempfile.TemporaryDirectory() as tmp, FakeOpenAIServer(default=Reply(content="ok")) as server:
        config = LLMConfig(
            model="openai/fake-model",
            api_base=server.url,
            api_key_env=None,
            cache="off",
            calls_per_episode=None,
            input_usd_per_million_tokens=0.0,
            output_usd_per_million_tokens=0.0,
        )
        client = LLMClient(config, FakeContext(Telemetry()), "bench")
        client.chat([{"role": "user", "content": "warm up litellm"}])
        rows.append(
            row(
                "uncached round trip (litellm)",
                timed(lambda i: client.chat([{"role": "user", "content": f"question {i}"}]), args.calls),
                50e-3,
            )
        )
        cached_config = LLMConfig(**{**config.__dict__, "cache": "read_write", "cache_path": f"{tmp}/c.sqlite"})
        cached = LLMClient(cached_config, FakeContext(Telemetry()), "bench")
        cached.chat([{"role": "user", "content": "the same question"}])
        rows.append(
            row(
                "cached call (replay)",
                timed(lambda i: cached.chat([{"role": "user", "content": "the same question"}]), args.calls),
                2e-3,
            )
        )
    print(f"| {'what':<34} | {'median[ms]':>10} | {'p95 [ms]':>10} | {'target':>8} | result |")
    print(f"|{'-' * 36}|{'-' * 12}|{'-' * 12}|{'-' * 10}|{'-' * 8}|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
