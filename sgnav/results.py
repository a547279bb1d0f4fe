"""The per-episode result table of a job: one JSON line per finished episode in ``<run_dir>/results.jsonl``.

Each row is appended, flushed and fsync'ed as its episode ends, so a crash or ``kill -9`` loses at most the
episode in flight. A torn last line (the process died mid-write) is cut off when the file is opened again.
``run_signature.json`` beside it records the config the rows came from, so a resumed job never mixes the
rows of two different configs.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from sgnav.errors import SgnavError

RESULTS_FILE = "results.jsonl"
SIGNATURE_FILE = "run_signature.json"

SIGNATURE_IGNORED_PREFIXES: tuple[str, ...] = (
    "tracking.", "episodes.limit", "episodes.ids", "artifact_episodes", "measures.pictures", "hydra."
)
"""Config keys that do not change an episode's result: changing them between runs keeps the rows valid."""


class ResultsStore:
    """Append-only episode rows of one job."""

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / RESULTS_FILE
        self.signature_path = Path(run_dir) / SIGNATURE_FILE

    def load(self) -> list[dict[str, Any]]:
        """Rows written so far (first row wins for a repeated episode id); repairs a torn last line."""
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        good_end = data.rfind(b"\n") + 1
        if good_end < len(data):  # the last write was cut short: drop the partial row
            with self.path.open("r+b") as f:
                f.truncate(good_end)
        rows: dict[str, dict[str, Any]] = {}
        for line in data[:good_end].splitlines():
            if not line.strip():
                continue
            row = json.loads(line)
            rows.setdefault(row["episode_id"], row)
        return list(rows.values())

    def append(self, row: dict[str, Any]) -> None:
        line = json.dumps(json_safe(row), sort_keys=False) + "\n"
        with self.path.open("a", encoding="utf-8") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())

    def check_signature(self, flat_config: dict[str, Any], have_rows: bool) -> None:
        """Write the job's config signature, or refuse to resume rows made by a different config."""
        signature = {k: v for k, v in flat_config.items() if not k.startswith(SIGNATURE_IGNORED_PREFIXES)}
        signature = json.loads(json.dumps(json_safe(signature)))
        if have_rows and self.signature_path.exists():
            previous = json.loads(self.signature_path.read_text())
            changed = sorted(k for k in set(previous) | set(signature) if previous.get(k) != signature.get(k))
            if changed:
                shown = ", ".join(changed[:5]) + (" ..." if len(changed) > 5 else "")
                raise SgnavError(
                    f"{self.path.parent} holds episodes of a different config (changed: {shown}); "
                    f"resume with the same config, or pick another run dir (e.g. name=<new>) or delete it"
                )
        self.signature_path.write_text(json.dumps(signature, indent=1, sort_keys=True))


def json_safe(value: Any) -> Any:
    """Plain JSON values: numpy scalars to Python, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
