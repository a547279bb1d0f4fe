"""The table every benchmark prints: one row per timed operation, median against its target, and p95."""

from __future__ import annotations

import numpy as np


def print_timing_table(rows: dict[str, list[float]], targets: dict[str, float], first_column: str) -> None:
    """Print ``n``, median, target verdict and p95 per row; ``rows`` and ``targets`` in seconds, shown in ms."""
    width = max(len(first_column), *(len(name) for name in rows)) + 2
    print(f"{first_column:<{width}} {'n':>6} {'median [ms]':>12} {'target [ms]':>14} {'p95 [ms]':>10}")
    for name, values in rows.items():
        values_ms = np.asarray(values, dtype=float) * 1000.0
        median = float(np.median(values_ms))
        target = "-"
        if name in targets:
            limit = targets[name] * 1000.0
            target = f"<= {limit:.0f} {'ok' if median <= limit else 'MISSED'}"
        print(f"{name:<{width}} {len(values_ms):>6} {median:>12.2f} {target:>14} {np.percentile(values_ms, 95):>10.2f}")
