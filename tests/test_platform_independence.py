"""The pinned episodes step for step the same whatever CPU kernels numpy and OpenBLAS pick (see sgnav.portable).

Each setting runs ``tests/platform_trace.py`` in its own process, since numpy and OpenBLAS choose their kernels
once, at import: as built (this CPU's best kernels), numpy with every SIMD dispatch target this CPU offers above
numpy's baseline turned off (``NPY_DISABLE_CPU_FEATURES``: on an AVX-512 machine that is AVX-512 and AVX2, the
kernels other machines of the same kind pick), and OpenBLAS's SSE3 kernels (``OPENBLAS_CORETYPE=Prescott``).
A digest of the agent's maps and pose after every step must agree, so a new computation whose result depends
on the kernels fails here even before it changes an outcome, with the first step where the runs part.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RUNS = {  # the pinned episodes of tests/test_pinned_outcomes.py (the method's two longest-lived ones, for time)
    "baseline": ["env.num_houses=1", "experiment=baseline"],
    "default": ["env.num_houses=1", "episodes.limit=2"],
}


def numpy_dispatch_above_baseline() -> list[str]:
    """The SIMD targets numpy dispatches to on this CPU beyond the ones it was compiled for."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [target for target in __cpu_dispatch__ if __cpu_features__.get(target)]


SETTINGS = {
    "as built": {},
    "numpy baseline kernels": {"NPY_DISABLE_CPU_FEATURES": " ".join(numpy_dispatch_above_baseline())},
    "OpenBLAS SSE3 kernels": {"OPENBLAS_CORETYPE": "Prescott"},
}


def trace(overrides: list[str], extra_env: dict[str, str], out: Path) -> dict[str, list[str]]:
    env = {**os.environ, **extra_env}
    done = subprocess.run([sys.executable, "-m", "tests.platform_trace", str(out), *overrides], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def first_difference(reference: dict[str, list[str]], other: dict[str, list[str]]) -> str:
    for episode, steps in reference.items():
        theirs = other.get(episode, [])
        for step, (a, b) in enumerate(zip(steps, theirs)):
            if a != b:
                return f"{episode} parts at update {step}"
        if len(steps) != len(theirs):
            return f"{episode}: {len(steps)} vs {len(theirs)} updates"
    return "no difference"


def test_numpy_dispatch_can_be_restricted_here():
    """The restricted setting must change something on this CPU, else the test below proves nothing of numpy."""
    targets = numpy_dispatch_above_baseline()
    if not targets:
        pytest.skip(f"numpy {np.__version__} dispatches to no target above its baseline on this CPU")
    assert SETTINGS["numpy baseline kernels"]["NPY_DISABLE_CPU_FEATURES"]


@pytest.mark.parametrize("run", RUNS, ids=list(RUNS))
def test_pinned_episodes_do_not_depend_on_the_cpu_kernels(run, tmp_path):
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(trace, RUNS[run], env, tmp_path / name.replace(" ", "_"))
                   for name, env in SETTINGS.items()}
        traces = {name: future.result() for name, future in futures.items()}
    reference = traces["as built"]
    assert reference and all(reference.values())
    for name, other in traces.items():
        assert other == reference, f"{name} vs as built: {first_difference(reference, other)}"
