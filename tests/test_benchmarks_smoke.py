"""Every ``benchmarks/bench_*.py`` runs on main: each script, at its tiny sizes, exits 0 and prints its table.

The benchmarks are run by hand for their figures; this smoke run only keeps them working as the code they time
changes (a new script is picked up by the glob). A script's tiny sizes come from its ``--quick`` flag, or from
:data:`TINY_ARGS` for a script without one; a script that needs an optional package which is not installed is
skipped (:data:`REQUIRES`).
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
BENCHMARKS = sorted((REPO / "benchmarks").glob("bench_*.py"))
QUICK_FLAG = "--quick"
TINY_ARGS = {"bench_habitat.py": ["--houses", "1", "--steps", "5"]}
"""Size arguments of the scripts without a ``--quick`` flag."""
REQUIRES = {"bench_habitat.py": ["habitat"]}
"""Optional packages a script needs (import names)."""
TIMEOUT_S = 240
TABLE_HEADER = re.compile(r"median ?\[ms\]|median +p95", re.IGNORECASE)
"""A table's header line: ``median [ms]`` (timing_table), ``median[ms]`` or ``median  p95`` columns."""


def tiny_args(script: Path) -> list[str]:
    if script.name in TINY_ARGS:
        return TINY_ARGS[script.name]
    assert f'"{QUICK_FLAG}"' in script.read_text(), (
        f"benchmarks/{script.name} has no {QUICK_FLAG} flag (tiny sizes for this smoke test): add one, "
        f"or its size arguments to TINY_ARGS in {Path(__file__).name}"
    )
    return [QUICK_FLAG]


def test_the_benchmarks_are_found():
    assert len(BENCHMARKS) >= 7, [p.name for p in BENCHMARKS]


@pytest.mark.parametrize("script", BENCHMARKS, ids=lambda p: p.stem)
def test_benchmark_runs_at_tiny_sizes(script: Path):
    missing = [name for name in REQUIRES.get(script.name, []) if importlib.util.find_spec(name) is None]
    if missing:
        pytest.skip(f"benchmarks/{script.name} needs {', '.join(missing)}, not installed")
    args = tiny_args(script)
    env = {k: v for k, v in os.environ.items() if k not in {"SGNAV_CONFIG_DIR", "SGNAV_PLUGINS"}}
    env["LITELLM_LOCAL_MODEL_COST_MAP"] = "True"  # litellm never fetches its price table
    start = time.perf_counter()
    result = subprocess.run(
        [sys.executable, str(script), *args], cwd=REPO, env=env, capture_output=True, text=True, timeout=TIMEOUT_S,
    )
    elapsed = time.perf_counter() - start
    command = f"python benchmarks/{script.name} {' '.join(args)}"
    assert result.returncode == 0, (
        f"{command} exited {result.returncode} after {elapsed:.0f} s:\n{result.stdout[-3000:]}\n{result.stderr[-5000:]}"
    )
    lines = result.stdout.splitlines()
    headers = [i for i, line in enumerate(lines) if TABLE_HEADER.search(line)]
    assert headers, f"{command} printed no table (no header line with median columns):\n{result.stdout[-3000:]}"
    assert any(line.strip() for line in lines[headers[0] + 1 :]), f"{command}: a table header without rows"
