"""What a run ran on: package versions, Python, platform, CPU and its instruction sets, BLAS, and the
environment variables that change numerics or threading. Written as ``environment.json`` in the run directory
(by every process that starts or resumes the job, so it describes the latest one) and, with ``tracking=mlflow``,
as the artifact ``environment.json`` and short tags ``sgnav.environment.<key>`` (:func:`environment_tags`).

Light to import and to call: versions come from :mod:`importlib.metadata` (torch, numba, scipy are never
imported here); numpy, already loaded by every run, reports the SIMD extensions it dispatches to; BLAS
libraries are read from what is loaded in the process (threadpoolctl when installed, else numpy's build config).
Nothing here fails a run: a part that cannot be read is recorded as ``null`` (or its error).
"""

from __future__ import annotations

import json
import os
import platform
import socket
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ENVIRONMENT_FILE = "environment.json"
TAG_PREFIX = "sgnav.environment."
TAG_VALUE_LIMIT = 500  # [chars] a tag stays short; the full record is the artifact
SCHEMA_VERSION = 1
PACKAGES = ("sgnav", "numpy", "scipy", "numba", "llvmlite", "scikit-fmm", "torch", "mlflow", "hydra-core",
            "omegaconf", "threadpoolctl")
"""Distributions whose versions are recorded (``null`` when not installed)."""
ENVIRONMENT_VARIABLES = (
    "PYTHONHASHSEED", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OPENBLAS_CORETYPE", "MKL_NUM_THREADS",
    "MKL_CBWR", "MKL_ENABLE_INSTRUCTIONS", "NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES",
    "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER", "NUMBA_OPT",
    "NUMBA_DISABLE_JIT", "CUDA_VISIBLE_DEVICES", "CUBLAS_WORKSPACE_CONFIG", "SGNAV_PLUGINS",
)
"""Variables recorded when set: they change numerics (CPU feature selection, hash seeds) or threading."""


def collect(commit: str | None = None) -> dict[str, Any]:
    """The environment record of this process; ``commit`` is sgnav's git commit when the caller knows it."""
    return {
        "schema": SCHEMA_VERSION,
        "recorded_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "packages": package_versions(),
        "sgnav": {"version": _version("sgnav"), "commit": commit},
        "python": _safe(python_info),
        "platform": _safe(platform_info),
        "cpu": _safe(cpu_info),
        "numpy_simd": _safe(numpy_simd),
        "blas": _safe(blas_info),
        "numba": _safe(numba_info),
        "environment_variables": environment_variables(),
    }


def write(run_dir: Path, record: dict[str, Any]) -> Path:
    """``<run_dir>/environment.json``; returns its path."""
    path = Path(run_dir) / ENVIRONMENT_FILE
    path.write_text(json.dumps(record, indent=1, sort_keys=True, default=str) + "\n")
    return path


def environment_tags(record: dict[str, Any]) -> dict[str, str]:
    """Short MLflow tags of a record: ``sgnav.environment.python``, ``.platform``, ``.cpu``, ``.cpu_simd`` (the
    SIMD extensions numpy found), ``.blas``, ``.commit``, ``.<package>`` (each installed one's version) and
    ``.var.<NAME>`` (each recorded environment variable)."""
    tags: dict[str, Any] = {}
    python = record.get("python") or {}
    tags["python"] = f"{python.get('implementation', '')} {python.get('version', '')}".strip()
    tags["platform"] = (record.get("platform") or {}).get("platform")
    tags["cpu"] = (record.get("cpu") or {}).get("model")
    tags["cpu_simd"] = " ".join((record.get("numpy_simd") or {}).get("found") or [])
    tags["blas"] = blas_summary(record.get("blas"))
    tags["commit"] = (record.get("sgnav") or {}).get("commit")
    for name, version in (record.get("packages") or {}).items():
        tags[name] = version
    for name, value in (record.get("environment_variables") or {}).items():
        tags[f"var.{name}"] = value
    return {TAG_PREFIX + key: str(value)[:TAG_VALUE_LIMIT] for key, value in tags.items() if value not in (None, "")}


def blas_summary(blas: Any) -> str:
    """``openblas 0.3.31 Haswell pthreads threads=2`` for each loaded BLAS, ``;``-separated."""
    if not isinstance(blas, dict):
        return ""
    libraries = blas.get("loaded") or []
    if libraries:
        parts = [" ".join(str(lib[k]) for k in ("internal_api", "version", "architecture", "threading_layer")
                          if lib.get(k)) + f" threads={lib.get('num_threads')}" for lib in libraries]
        return "; ".join(parts)
    build = blas.get("numpy_build") or {}
    return " ".join(str(build[k]) for k in ("name", "version") if build.get(k))


# -- parts ------------------------------------------------------------------------------------------------


def package_versions() -> dict[str, str | None]:
    return {name: _version(name) for name in PACKAGES}


def python_info() -> dict[str, Any]:
    return {
        "version": platform.python_version(),
        "implementation": platform.python_implementation(),
        "compiler": platform.python_compiler(),
        "executable": sys.executable,
        "hash_randomization": bool(sys.flags.hash_randomization),
    }


def platform_info() -> dict[str, Any]:
    libc = platform.libc_ver()
    return {
        "platform": platform.platform(),
        "system": platform.system(),
        "release": platform.release(),
        "machine": platform.machine(),
        "libc": " ".join(part for part in libc if part) or None,
        "host": socket.gethostname(),
    }


def cpu_info(cpuinfo: Path = Path("/proc/cpuinfo")) -> dict[str, Any]:
    """Model and instruction-set flags (one space-separated string) from ``/proc/cpuinfo`` (x86 ``flags``, ARM
    ``Features``) on Linux; elsewhere the model from :func:`platform.processor` and no flags."""
    model, flags = None, None
    try:
        text = cpuinfo.read_text(errors="replace")
    except OSError:
        text = ""
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key, value = key.strip().lower(), value.strip()
        if model is None and key in ("model name", "hardware", "cpu model", "processor") and value \
                and not value.isdigit():
            model = value
        if flags is None and key in ("flags", "features"):
            flags = " ".join(value.split())
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = None
    return {"model": model or platform.processor() or None, "count": os.cpu_count(), "usable": usable,
            "flags": flags}


def numpy_simd() -> dict[str, Any]:
    """The SIMD extensions numpy was built for (baseline), found on this CPU and dispatches to, and not found,
    as ``np.show_runtime()`` prints them."""
    try:
        from numpy._core._multiarray_umath import (  # numpy 2
            __cpu_baseline__,
            __cpu_dispatch__,
            __cpu_features__,
        )
    except ImportError:  # numpy 1.26
        from numpy.core._multiarray_umath import (  # type: ignore[no-redef]
            __cpu_baseline__,
            __cpu_dispatch__,
            __cpu_features__,
        )
    return {
        "baseline": list(__cpu_baseline__),
        "found": [f for f in __cpu_dispatch__ if __cpu_features__.get(f)],
        "not_found": [f for f in __cpu_dispatch__ if not __cpu_features__.get(f)],
    }


def blas_info() -> dict[str, Any]:
    """The BLAS/LAPACK/OpenMP libraries loaded in this process (threadpoolctl: name, version, CPU core type,
    threads) and numpy's build-time BLAS."""
    import numpy as np

    info: dict[str, Any] = {"loaded": None, "numpy_build": None}
    try:
        from threadpoolctl import threadpool_info

        keep = ("user_api", "internal_api", "version", "architecture", "threading_layer", "num_threads", "prefix",
                "filepath")
        info["loaded"] = [{k: lib.get(k) for k in keep if k in lib} for lib in threadpool_info()]
    except ImportError:
        pass
    try:
        config = np.show_config(mode="dicts") or {}
        blas = (config.get("Build Dependencies") or {}).get("blas") or {}
        info["numpy_build"] = {k: blas.get(k) for k in ("name", "version", "openblas configuration") if k in blas}
    except Exception as exc:  # an older numpy without mode="dicts"
        info["numpy_build"] = {"error": f"{type(exc).__name__}: {exc}"}
    return info


def numba_info() -> dict[str, Any] | None:
    """The CPU numba compiles for, when this process already imported numba (never imported here)."""
    if "numba" not in sys.modules:
        return None
    import llvmlite.binding as llvm

    config = sys.modules["numba"].config
    return {"cpu_name": getattr(config, "CPU_NAME", None) or llvm.get_host_cpu_name(),
            "cpu_features": getattr(config, "CPU_FEATURES", None) or None}


def environment_variables() -> dict[str, str]:
    from sgnav.secrets import redact_text

    return {name: redact_text(os.environ[name]) for name in ENVIRONMENT_VARIABLES if name in os.environ}


def _version(distribution: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(distribution)
    except PackageNotFoundError:
        return None


def _safe(part: Callable[[], Any]) -> Any:
    try:
        return part()
    except Exception as exc:  # a record is best effort: it never fails the run
        return {"error": f"{type(exc).__name__}: {exc}"}
