"""The comparison table: one row per variant with 95% intervals, usage per episode and, against a baseline,
the paired differences on shared episodes; written as Markdown (the paper's x100 numbers) and CSV (fractions).

Episode columns read from each variant's rows: ``success``, ``spl``, ``soft_spl`` (the task metrics),
``llm_calls``, ``prompt_tokens``, ``completion_tokens``, ``cost_usd`` (model usage) and ``wall_time_s`` [s];
``--metric NAME`` adds a column for any other episode column (a measure's) or logged metric
(:func:`metric_source`), with its 95% interval, or a ratio of two episode columns' sums
(``--metric predicted_correct@1/predicted_judged``: the imagination's accuracy @1 over the regions judged).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from sgnav.errors import ConfigError
from sgnav.report.calls import summarize_calls
from sgnav.report.runs import Variant
from sgnav.report.stats import (
    RESAMPLES,
    McNemar,
    PairedDifference,
    bootstrap_ci,
    bootstrap_ratio_ci,
    discordant_pairs,
    mcnemar_exact,
    paired_bootstrap,
    ratio_of_sums,
)

TASK_METRICS = {"sr": "success", "spl": "spl", "soft_spl": "soft_spl"}  # report key -> episode column
TITLES = {"sr": "SR", "spl": "SPL", "soft_spl": "SoftSPL"}
PERCENT = 100.0  # the paper prints SR, SPL and SoftSPL x100


@dataclass(frozen=True)
class Estimate:
    mean: float
    low: float
    high: float


@dataclass(frozen=True)
class Paired:
    """A variant against the baseline on the episodes both ran."""

    episodes: int
    sr: float  # difference of success rates, variant - baseline
    mcnemar: McNemar
    spl: PairedDifference


@dataclass(frozen=True)
class Row:
    variant: str
    runs: int
    episodes: int
    metrics: dict[str, Estimate]  # sr, spl, soft_spl
    calls_per_episode: float
    tokens_per_episode: float
    cost_per_episode: float  # [USD]
    seconds_per_episode: float  # [s]
    paired: Paired | None = None
    extra: dict[str, Estimate] = field(default_factory=dict)  # the --metric columns, by name


def column(rows: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    """An episode column as floats (missing values count 0: a row without model calls made none)."""
    return np.array([float(r.get(key) or 0.0) for r in rows], dtype=np.float64)


def mean_or_nan(values: np.ndarray) -> float:
    return float(values.mean()) if values.size else float("nan")


def variant_row(variant: Variant, resamples: int, seed: int) -> Row:
    rows = variant.rows
    metrics = {}
    for key, source in TASK_METRICS.items():
        values = column(rows, source)
        low, high = bootstrap_ci(values, resamples=resamples, seed=seed)
        metrics[key] = Estimate(mean_or_nan(values), low, high)
    tokens = column(rows, "prompt_tokens") + column(rows, "completion_tokens")
    return Row(
        variant=variant.label,
        runs=len(variant.runs),
        episodes=len(rows),
        metrics=metrics,
        calls_per_episode=mean_or_nan(column(rows, "llm_calls")),
        tokens_per_episode=mean_or_nan(tokens),
        cost_per_episode=mean_or_nan(column(rows, "cost_usd")),
        seconds_per_episode=mean_or_nan(column(rows, "wall_time_s")),
    )


def is_number(value: Any) -> bool:
    return isinstance(value, (bool, int, float)) and not (isinstance(value, float) and math.isnan(value))


def metric_source(variants: Sequence[Variant], name: str) -> tuple[str, str]:
    """Where ``--metric name`` is read: ``("column", name)`` for an episode column of the variants' rows (a
    measure's column: ``distance_to_goal``), ``("ratio", name)`` for ``NUMERATOR/DENOMINATOR``, two episode
    columns whose sums are divided (``predicted_correct@1/predicted_judged``), else ``("logged", key)`` for a
    metric their runs logged (``name`` or ``diag/<name>``: ``mean_steps``, ``diag/failures_stuck``, ``SR``).

    Raises:
        ConfigError: no variant has such a column or metric (naming some that are there), or the column is not
            numeric.
    """
    rows = [row for variant in variants for row in variant.rows]
    if any(name in row for row in rows):
        if not any(is_number(row.get(name)) for row in rows):
            raise ConfigError(f"--metric {name!r}: the episode column holds no numbers")
        return "column", name
    logged = {key for variant in variants for run in variant.runs for key in run.metrics}
    for key in (name, f"diag/{name}"):
        if key in logged:
            return "logged", key
    if "/" in name:
        for part in name.split("/", 1):
            if not part or metric_source(variants, part)[0] != "column":
                raise ConfigError(f"--metric {name!r}: a ratio is NUMERATOR/DENOMINATOR of two episode columns; "
                                  f"{part!r} is not one")
        return "ratio", name
    columns = sorted({key for row in rows for key, value in row.items() if is_number(value)})
    raise ConfigError(
        f"--metric {name!r} is neither an episode column nor a logged metric here; episode columns: "
        f"{', '.join(columns[:12])}{', ...' if len(columns) > 12 else ''}; logged: "
        f"{', '.join(sorted(logged)[:12])}{', ...' if len(logged) > 12 else ''}"
    )


def metric_estimate(variant: Variant, source: tuple[str, str], resamples: int, seed: int) -> Estimate:
    """The mean of an episode column with its bootstrap interval over episodes (episodes without a number there
    are left out), a ratio of two columns' sums with its interval over episodes (:func:`bootstrap_ratio_ci`), or
    of a logged metric over the variant's runs (the interval over runs when it has several)."""
    kind, key = source
    if kind == "ratio":
        numerator, denominator = key.split("/", 1)
        rows = [r for r in variant.rows if is_number(r.get(numerator)) and is_number(r.get(denominator))]
        num, den = column(rows, numerator), column(rows, denominator)
        low, high = bootstrap_ratio_ci(num, den, resamples=resamples, seed=seed)
        return Estimate(ratio_of_sums(num, den), low, high)
    if kind == "column":
        values = np.array([float(r[key]) for r in variant.rows if is_number(r.get(key))], dtype=np.float64)
    else:
        values = np.array([run.metrics[key] for run in variant.runs if key in run.metrics], dtype=np.float64)
    if kind == "logged" and values.size == 1:  # one run's value: no interval
        return Estimate(float(values[0]), float("nan"), float("nan"))
    low, high = bootstrap_ci(values, resamples=resamples, seed=seed)
    return Estimate(mean_or_nan(values), low, high)


def paired_with(baseline: Variant, variant: Variant, resamples: int, seed: int) -> Paired:
    """Differences on the episode ids both variants ran, in the baseline's order."""
    theirs = {str(r["episode_id"]): r for r in variant.rows}
    shared = [r for r in baseline.rows if str(r["episode_id"]) in theirs]
    mine = [theirs[str(r["episode_id"])] for r in shared]
    base_success, other_success = column(shared, "success"), column(mine, "success")
    b, c = discordant_pairs(base_success, other_success)
    return Paired(
        episodes=len(shared),
        sr=mean_or_nan(other_success - base_success),
        mcnemar=mcnemar_exact(b, c),
        spl=paired_bootstrap(column(shared, "spl"), column(mine, "spl"), resamples=resamples, seed=seed),
    )


@dataclass
class Table:
    protocol: dict[str, str]
    rows: list[Row]
    baseline: str | None
    variants: list[Variant]
    metrics: list[str] = field(default_factory=list)  # the --metric columns


def build_table(
    protocol: dict[str, str], variants: list[Variant], baseline: str | None, resamples: int = RESAMPLES,
    seed: int = 0, metrics: Sequence[str] = (),
) -> Table:
    """Rows of ``variants``; paired columns when the baseline names one of them (:func:`baseline_variant`);
    a column per ``metrics`` name (:func:`metric_source`)."""
    sources = {name: metric_source(variants, name) for name in metrics}
    rows = [
        replace(variant_row(v, resamples, seed),
                extra={name: metric_estimate(v, source, resamples, seed) for name, source in sources.items()})
        for v in variants
    ]
    base = baseline_variant(variants, baseline)
    if base is not None:
        rows = [
            row if variant is base else replace(row, paired=paired_with(base, variant, resamples, seed))
            for row, variant in zip(rows, variants)
        ]
    return Table(protocol, rows, base.label if base is not None else None, variants, list(metrics))


def baseline_variant(variants: Sequence[Variant], baseline: str | None) -> Variant | None:
    """The variant ``baseline`` names: its whole label, or some of the label's ``key=value`` parts, so that
    ``experiment=baseline`` picks ``seed=0,experiment=baseline`` in the seed-0 table and
    ``seed=1,experiment=baseline`` in the seed-1 one. None when no variant matches.

    Raises:
        ConfigError: several variants match.
    """
    if baseline is None:
        return None
    exact = [v for v in variants if v.label == baseline]
    wanted = set(baseline.split(","))
    matches = exact or [v for v in variants if wanted <= set(v.label.split(","))]
    if len(matches) > 1:
        names = ", ".join(v.label for v in matches)
        raise ConfigError(f"--baseline {baseline!r} names several variants of one table ({names}); name one")
    return matches[0] if matches else None


# -- text -------------------------------------------------------------------------------------------------------


def _number(value: float, digits: int) -> str:
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def _interval(estimate: Estimate) -> str:
    if math.isnan(estimate.mean):
        return "-"
    return f"{estimate.mean * PERCENT:.1f} [{estimate.low * PERCENT:.1f}, {estimate.high * PERCENT:.1f}]"


def _extra(estimate: Estimate) -> str:
    """A --metric cell: the mean and its interval, 4 significant digits (the column's own unit)."""
    if math.isnan(estimate.mean):
        return "-"
    if math.isnan(estimate.low):
        return f"{estimate.mean:.4g}"
    return f"{estimate.mean:.4g} [{estimate.low:.4g}, {estimate.high:.4g}]"


def _p(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.3f}" if value >= 0.001 else f"{value:.1e}"


def protocol_line(protocol: dict[str, str]) -> str:
    if not protocol:
        return "all runs (protocols not compared)"
    return ", ".join(f"{key}={value}" for key, value in sorted(protocol.items()))


def markdown(table: Table) -> str:
    """The table in Markdown: SR, SPL, SoftSPL x100 with 95% bootstrap intervals; with a baseline, the paired
    difference (x100) on shared episodes, McNemar's exact p for SR and the paired-bootstrap p for SPL."""
    header = ["variant", "runs", "episodes", "SR", "SPL", "SoftSPL", "calls/ep", "tokens/ep", "cost/ep [USD]",
              "time/ep [s]", *table.metrics]
    if table.baseline is not None:
        header += ["paired eps", "ΔSR", "p (McNemar)", "ΔSPL [95% CI]", "p (bootstrap)"]
    lines = [f"Protocol: {protocol_line(table.protocol)}", "", "| " + " | ".join(header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    for row in table.rows:
        cells = [
            row.variant, str(row.runs), str(row.episodes), *(_interval(row.metrics[k]) for k in TASK_METRICS),
            _number(row.calls_per_episode, 1), _number(row.tokens_per_episode, 0),
            _number(row.cost_per_episode, 4), _number(row.seconds_per_episode, 2),
            *(_extra(row.extra[name]) for name in table.metrics),
        ]
        if table.baseline is not None:
            if row.paired is None:
                cells += ["(baseline)", "", "", "", ""]
            else:
                spl = row.paired.spl
                cells += [
                    str(row.paired.episodes), _number(row.paired.sr * PERCENT, 1), _p(row.paired.mcnemar.p_value),
                    (f"{_number(spl.difference * PERCENT, 1)} [{_number(spl.low * PERCENT, 1)}, "
                    f"{_number(spl.high * PERCENT, 1)}]"),
                    _p(spl.p_value),
                ]
        lines.append("| " + " | ".join(cells) + " |")
    calls = calls_markdown(table.variants)
    return "\n".join(lines + ([""] + calls if calls else [])) + "\n"


def calls_markdown(variants: list[Variant]) -> list[str]:
    """Model calls per variant, component and model (only variants with ``calls.jsonl`` records)."""
    header = ["variant", "component", "model", "calls", "cached", "latency mean/p95 [s]", "prompt tokens",
              "completion tokens", "cost [USD]", "parse errors", "fallbacks"]
    lines = []
    for variant in variants:
        for summary in summarize_calls(variant.calls):
            fallbacks = ", ".join(f"{kind} {count}" for kind, count in summary.fallbacks.items()) or "0"
            lines.append("| " + " | ".join([
                variant.label, summary.component, summary.model, str(summary.calls), str(summary.cached),
                f"{summary.mean_latency_s:.2f} / {summary.p95_latency_s:.2f}", str(summary.prompt_tokens),
                str(summary.completion_tokens), f"{summary.cost_usd:.4f}", str(summary.parse_errors), fallbacks,
            ]) + " |")
    if not lines:
        return []
    return ["Model calls:", "", "| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|",
            *lines]


CSV_COLUMNS = [
    "protocol", "variant", "runs", "episodes",
    *(f"{k}{suffix}" for k in TASK_METRICS for suffix in ("", "_low", "_high")),
    "calls_per_episode", "tokens_per_episode", "cost_per_episode_usd", "time_per_episode_s",
    "baseline", "paired_episodes", "delta_sr", "mcnemar_b", "mcnemar_c", "mcnemar_p",
    "delta_spl", "delta_spl_low", "delta_spl_high", "delta_spl_p",
]


def csv_text(tables: Sequence[Table]) -> str:
    """All tables as one CSV (fractions, not x100), one line per variant."""
    out = io.StringIO()
    extra = list(dict.fromkeys(name for table in tables for name in table.metrics))
    fields = [*CSV_COLUMNS, *(f"metric:{name}{suffix}" for name in extra for suffix in ("", "_low", "_high"))]
    writer = csv.DictWriter(out, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for table in tables:
        for row in table.rows:
            record: dict[str, Any] = {
                "protocol": protocol_line(table.protocol), "variant": row.variant, "runs": row.runs,
                "episodes": row.episodes, "calls_per_episode": row.calls_per_episode,
                "tokens_per_episode": row.tokens_per_episode, "cost_per_episode_usd": row.cost_per_episode,
                "time_per_episode_s": row.seconds_per_episode, "baseline": table.baseline or "",
            }
            for key, estimate in row.metrics.items():
                record |= {key: estimate.mean, f"{key}_low": estimate.low, f"{key}_high": estimate.high}
            for name, estimate in row.extra.items():
                record |= {f"metric:{name}": estimate.mean, f"metric:{name}_low": estimate.low,
                           f"metric:{name}_high": estimate.high}
            if row.paired is not None:
                p = row.paired
                record |= {
                    "paired_episodes": p.episodes, "delta_sr": p.sr, "mcnemar_b": p.mcnemar.b,
                    "mcnemar_c": p.mcnemar.c, "mcnemar_p": p.mcnemar.p_value, "delta_spl": p.spl.difference,
                    "delta_spl_low": p.spl.low, "delta_spl_high": p.spl.high, "delta_spl_p": p.spl.p_value,
                }
            writer.writerow(record)
    return out.getvalue()
