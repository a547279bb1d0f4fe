"""Answer parsing time on adversarial answers of 10k, 100k and 200k characters (200k: the parser's length cap).

Each shape of ``tests.conftest_llm.ADVERSARIAL_ANSWERS`` once made some stage of an earlier parser quadratic;
target: every one parsed or refused in <= 1 s median at 200k characters (the paper's model calls take ~6 s).

``--baseline FILE`` also times another version of ``sgnav/llm/parsing.py`` (e.g. an older one from git) on the
same answers in the same run, once per answer, and prints the speed-up. An answer whose baseline time, estimated
quadratically from the next smaller size, exceeds ``--baseline-limit-s`` is not run (the table says so).

Run by hand from the repository root:
    git show <commit>:sgnav/llm/parsing.py > /tmp/parsing_before.py
    python benchmarks/bench_llm_parsing.py [--repeats 5] [--baseline /tmp/parsing_before.py]
    python benchmarks/bench_llm_parsing.py --quick     # smoke run: 10k characters only, once each
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from timing_table import print_timing_table

from sgnav.llm import extract_json

SIZES = (10_000, 100_000, 200_000)  # [characters]
TARGET_S = 1.0  # at the largest size
SCHEMA = {"type": "object", "required": ["scores"], "properties": {"scores": {"type": "object"}}}


def load_parser(path: Path) -> Callable[..., Any]:
    spec = importlib.util.spec_from_file_location("baseline_parsing", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"bench_llm_parsing: cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module.extract_json


def timed(parse: Callable[..., Any], answer: str, repeats: int) -> list[float]:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        parse(answer, SCHEMA)
        samples.append(time.perf_counter() - start)
    return samples


def row_name(shape: str, size: int, before: bool = False) -> str:
    return f"{shape} {size // 1000}k" + (" (before)" if before else "")


def main() -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the answer shapes live in tests/
    from tests.conftest_llm import ADVERSARIAL_ANSWERS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--baseline", type=Path, help="another parsing.py to time on the same answers")
    parser.add_argument("--baseline-limit-s", type=float, default=30.0)
    parser.add_argument("--shapes", nargs="*", default=sorted(ADVERSARIAL_ANSWERS))
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="answer lengths [characters]")
    parser.add_argument("--quick", action="store_true", help="smoke run: --repeats 1 --sizes 10000")
    args = parser.parse_args()
    if args.quick:
        args.repeats, args.sizes = 1, [SIZES[0]]
    baseline = load_parser(args.baseline) if args.baseline else None
    for parse in filter(None, (extract_json, baseline)):
        parse('{"scores": {"bed": 0.9}}', SCHEMA)  # imports jsonschema, compiles its regexes
    rows: dict[str, list[float]] = {}
    targets = {row_name(shape, SIZES[-1]): TARGET_S for shape in args.shapes}  # the target is at 200k only
    speedups: list[str] = []
    for shape in args.shapes:
        previous: tuple[int, float] | None = None  # the baseline's last (size, median)
        for size in args.sizes:
            answer = ADVERSARIAL_ANSWERS[shape](size)
            rows[row_name(shape, size)] = timed(extract_json, answer, args.repeats)
            if baseline is None:
                continue
            estimate = previous[1] * (size / previous[0]) ** 2 if previous else 0.0
            if estimate > args.baseline_limit_s:
                speedups.append(f"{row_name(shape, size):<32} not run: quadratic estimate {estimate:.0f} s")
                continue
            samples = timed(baseline, answer, 1)
            rows[row_name(shape, size, before=True)] = samples
            previous = (size, statistics.median(samples))
            ratio = previous[1] / statistics.median(rows[row_name(shape, size)])
            speedups.append(f"{row_name(shape, size):<32} {ratio:>10.1f}x")
        print(f"{shape} done", file=sys.stderr, flush=True)
    print_timing_table(rows, targets, "answer shape, length")
    if speedups:
        print(f"\n{'speed-up (median before / after)':<32} {'ratio':>11}")
        print("\n".join(speedups))


if __name__ == "__main__":
    main()
