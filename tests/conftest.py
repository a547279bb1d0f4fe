"""Shared fixtures. CLI tests run ``sgnav`` in subprocesses with the toy plugins of ``tests/plugins``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TOY = "tests.plugins.toy"
TOY_OVERRIDES = ["env=toy_line", "agent=toy_walker", "tracking=none"]
SGNAV_SCRIPT = Path(sys.executable).parent / "sgnav"  # the console script, as users run it


def sgnav_env(**extra: str) -> dict[str, str]:
    """The environment for a ``sgnav`` subprocess: the toy plugins importable and loaded."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH", "")]))
    env["SGNAV_PLUGINS"] = TOY
    env.pop("SGNAV_CONFIG_DIR", None)
    env.update(extra)
    return env


def run_sgnav(args: list[str], cwd: Path, timeout: float = 300, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(SGNAV_SCRIPT), *args],
        cwd=cwd, env=sgnav_env(**env), capture_output=True, text=True, timeout=timeout,
    )


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    """A fresh working directory: runs land in ``<workdir>/runs``."""
    return tmp_path
