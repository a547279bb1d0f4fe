"""The report's figures (matplotlib, drawn off-screen): bars of SR / SPL / SoftSPL per variant, and SR and SPL
against each swept numeric value (e.g. ``fusion.threshold``), one line per combination of the other swept
values. Error bars are the 95% bootstrap intervals; numbers x100 as in the paper."""

from __future__ import annotations

from pathlib import Path

from sgnav.report.runs import varying_keys
from sgnav.report.table import PERCENT, TASK_METRICS, TITLES, Row, Table
from sgnav.variants import short_keys, variant_name


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def metric_bars(table: Table, path: Path) -> Path:
    """Grouped bars: one group per variant, one bar per metric, 95% intervals as error bars."""
    plt = _pyplot()
    count = len(table.rows)
    width = 0.8 / len(TASK_METRICS)
    figure, axes = plt.subplots(figsize=(max(5.0, 1.2 * count + 2.0), 4.0))
    for offset, key in enumerate(TASK_METRICS):
        means = [row.metrics[key].mean * PERCENT for row in table.rows]
        errors = [
            [(row.metrics[key].mean - row.metrics[key].low) * PERCENT for row in table.rows],
            [(row.metrics[key].high - row.metrics[key].mean) * PERCENT for row in table.rows],
        ]
        positions = [i + (offset - (len(TASK_METRICS) - 1) / 2) * width for i in range(count)]
        axes.bar(positions, means, width, yerr=errors, capsize=3, label=TITLES[key])
    axes.set_xticks(range(count), [row.variant for row in table.rows], rotation=20 if count > 3 else 0,
                    ha="right" if count > 3 else "center")
    axes.set_ylabel("x100")
    axes.set_ylim(0, 100)
    axes.legend()
    axes.set_title("SR / SPL / SoftSPL (95% bootstrap intervals)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def sweep_lines(table: Table, key: str, path: Path) -> Path:
    """SR and SPL against the numeric override ``key``; the other varying keys split the lines."""
    plt = _pyplot()
    variants = {v.label: v for v in table.variants}
    others = [k for k in varying_keys([v.overrides for v in table.variants]) if k != key]
    lines: dict[str, list[tuple[float, Row]]] = {}
    for row in table.rows:
        variant = variants[row.variant]
        line = variant_name({k: variant.value(k) for k in others}, others) if others else ""
        lines.setdefault(line, []).append((float(variant.value(key)), row))
    figure, axes = plt.subplots(1, 2, figsize=(10.0, 4.0))
    for panel, metric in zip(axes, ("sr", "spl")):
        for line, points in sorted(lines.items()):
            points.sort(key=lambda point: point[0])
            xs = [x for x, _ in points]
            estimates = [row.metrics[metric] for _, row in points]
            means = [e.mean * PERCENT for e in estimates]
            errors = [[(e.mean - e.low) * PERCENT for e in estimates], [(e.high - e.mean) * PERCENT for e in estimates]]
            panel.errorbar(xs, means, yerr=errors, marker="o", capsize=3, label=line or None)
        panel.set_xlabel(short_keys([key, *others])[key])
        panel.set_ylabel(f"{TITLES[metric]} x100")
        panel.set_ylim(0, 100)
        if others:
            panel.legend(fontsize="small")
    figure.suptitle(f"SR and SPL against {key} (95% bootstrap intervals)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
