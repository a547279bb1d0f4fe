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
        """Rows written so far. Repairs what a crash or an older sgnav left: a torn last line is cut off, and
        rows repeating an episode (two processes on one run directory, before the lock) are dropped from the
        file, the first row of each episode kept.

        Raises:
            SgnavError: a complete line that is not a row (the file was edited or damaged).
        """
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        good_end = data.rfind(b"\n") + 1
        if good_end < len(data):  # the last write was cut short: drop the partial row
            with self.path.open("r+b") as f:
                f.truncate(good_end)
        rows: dict[str, dict[str, Any]] = {}
        repeated = 0
        for number, line in enumerate(data[:good_end].splitlines(), start=1):
            if not line.strip():
                continue
            row = self._parse_row(line, number)
            repeated += row["episode_id"] in rows
            rows.setdefault(row["episode_id"], row)
        if repeated:
            self._rewrite(list(rows.values()))
        return list(rows.values())

    def _parse_row(self, line: bytes, number: int) -> dict[str, Any]:
        try:
            row = json.loads(line)
        except ValueError:
            row = None
        if not isinstance(row, dict) or not isinstance(row.get("episode_id"), str):
            raise SgnavError(
                f"{self.path} line {number} is not an episode row (the file was edited or damaged); delete that "
                "line to rerun its episode, or delete the file to rerun all"
            )
        return row

    def _rewrite(self, rows: list[dict[str, Any]]) -> None:
        """Replace the file by ``rows`` atomically: a crash leaves the old file or the new one, whole."""
        partial = self.path.with_name(self.path.name + ".partial")
        with partial.open("w", encoding="utf-8") as f:
            f.writelines(json.dumps(json_safe(row), sort_keys=False) + "\n" for row in rows)
            f.flush()
            os.fsync(f.fileno())
        os.replace(partial, self.path)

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
