"""Shared fixtures. CLI tests run ``sgnav`` in subprocesses with the toy plugins of ``tests/plugins``."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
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


def run_sgnav(
    args: list[str], cwd: Path, timeout: float = 300, prefix: Sequence[str] = (), **env: str
) -> subprocess.CompletedProcess:
    """``sgnav <args>`` in ``cwd``; ``prefix`` goes before it (e.g. :func:`bound_by_permissions`)."""
    return subprocess.run(
        [*prefix, str(SGNAV_SCRIPT), *args],
        cwd=cwd, env=sgnav_env(**env), capture_output=True, text=True, timeout=timeout,
    )


def bound_by_permissions() -> list[str]:
    """A command prefix under which file permissions bind: root ignores a read-only folder's mode unless it
    drops CAP_DAC_OVERRIDE (``setpriv`` does, for the command it starts)."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: a read-only folder cannot be made to bind")
    return [setpriv, "--bounding-set=-dac_override,-dac_read_search", "--"]


def assert_one_line_error(result: subprocess.CompletedProcess, *fragments: str) -> None:
    """``sgnav: error: ...`` alone on stderr, exit status 2, no traceback; every fragment in that line."""
    assert "Traceback" not in result.stderr + result.stdout
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("sgnav: error: "), lines[0]
    assert result.returncode == 2, result.stderr
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.fixture
def workdir(tmp_path: Path) -> Path:
    """A fresh working directory: runs land in ``<workdir>/runs``."""
    return tmp_path
