"""``import sgnav`` (and loading every plugin) stays light: no torch, open_clip, litellm or mlflow."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import sgnav_env

HEAVY = ("torch", "open_clip", "litellm", "mlflow", "sentence_transformers", "transformers")


def modules_after(code: str) -> set[str]:
    probe = f"import sys\n{code}\nprint(' '.join(sorted(m.split('.')[0] for m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], env=sgnav_env(), capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return set(out.stdout.split())


def test_import_sgnav_is_light():
    loaded = modules_after("import sgnav")
    assert not loaded & set(HEAVY)


def test_loading_every_plugin_and_the_cli_is_light():
    loaded = modules_after("import sgnav.cli, sgnav.runner\nfrom sgnav.registry import load_registry\nload_registry()")
    assert not loaded & set(HEAVY)


def test_a_run_with_tracking_none_never_imports_mlflow(tmp_path):
    code = (
        "import os, sys\n"
        f"os.chdir({str(tmp_path)!r})\n"
        "import sgnav.cli\n"
        "try:\n"
        "    sgnav.cli.main(['env=toy_line', 'agent=toy_walker', 'tracking=none'])\n"
        "except SystemExit as stop:\n"
        "    assert not stop.code, stop.code\n"
    )
    loaded = modules_after(code)
    assert "mlflow" not in loaded
    assert any(tmp_path.glob("runs/default/*/results.jsonl"))


def test_mlflow_starts_without_its_telemetry_client_once_the_plugins_are_loaded():
    probe = ("import os\nfrom sgnav.registry import load_registry\nload_registry()\nimport mlflow\n"
             "from mlflow.telemetry import get_telemetry_client\n"
             "print(os.environ['MLFLOW_DISABLE_TELEMETRY'], get_telemetry_client() is None)")
    out = subprocess.run([sys.executable, "-c", probe], env=sgnav_env(), capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["true", "True"]
    env = {**sgnav_env(), "MLFLOW_DISABLE_TELEMETRY": "false"}  # the user's choice wins
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split()[0] == "false", out.stderr
