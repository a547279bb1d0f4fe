"""Run-level metrics from episode rows.

SR, SPL and SoftSPL are reported as fractions in [0, 1] (not percent), as habitat-lab computes them; the paper's
tables print them multiplied by 100.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

TOTALLED_COLUMNS = ("llm_calls", "llm_cached_calls", "prompt_tokens", "completion_tokens", "cost_usd")


def summarize(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Means of the task metrics, totals of model usage, mean time per step of each module [ms].

    Keys: ``episodes``, ``sr``, ``spl``, ``soft_spl``, ``mean_distance_to_goal`` [m], ``mean_steps``,
    ``mean_path_length`` [m], ``mean_collisions``, the totals of :data:`TOTALLED_COLUMNS`,
    ``ms_per_step_<module>``, ``failures_<reason>`` counts, and the region caption quality micro averages
    (``region_r@K``, ``region_p@K``) when the rows carry scene-graph counts.
    """
    if not rows:
        return {"episodes": 0}

    def mean(key: str) -> float:
        values = [float(r[key]) for r in rows if r.get(key) is not None]
        return float(np.mean(values)) if values else float("nan")

    summary: dict[str, float] = {
        "episodes": len(rows),
        "sr": mean("success"),
        "spl": mean("spl"),
        "soft_spl": mean("soft_spl"),
        "mean_distance_to_goal": mean("distance_to_goal"),
        "mean_steps": mean("steps"),
        "mean_path_length": mean("path_length"),
        "mean_collisions": mean("collisions"),
    }
    for key in TOTALLED_COLUMNS:
        summary[key] = float(sum(float(r.get(key) or 0) for r in rows))
    total_steps = max(1, sum(int(r.get("steps") or 0) for r in rows))
    time_keys = sorted({k for r in rows for k in r if k.startswith("time_") and k.endswith("_s")})
    for key in time_keys:
        module = key[len("time_") : -len("_s")]
        summary[f"ms_per_step_{module}"] = 1000.0 * sum(float(r.get(key) or 0) for r in rows) / total_steps
    fallback_keys = sorted({k for r in rows for k in r if k.startswith("fallback_")})
    for key in fallback_keys:
        summary[key] = float(sum(int(r.get(key) or 0) for r in rows))
    if any("region_n" in r for r in rows):
        from sgnav.scene_graph.quality import aggregate_caption_quality

        summary.update(aggregate_caption_quality(r for r in rows if "region_n" in r))
    for reason, count in Counter(r.get("failure_reason") or "" for r in rows if not r.get("success")).items():
        summary[f"failures_{reason or 'unknown'}"] = float(count)
    return summary
