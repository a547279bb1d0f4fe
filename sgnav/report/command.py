"""``sgnav report``: compare the variants of a sweep (or of an experiment) from any MLflow tracking URI.

    sgnav report --parent RUN_ID                   # a sweep: the children of its parent run
    sgnav report --experiment default --baseline fusion=nearest
    sgnav report --uri http://127.0.0.1:5000 --experiment default --mix-protocols
    sgnav report --parent RUN_ID --metric distance_to_goal --metric mean_steps   # more columns, with intervals
    sgnav report --parent RUN_ID --metric predicted_correct@1/predicted_judged  # a ratio of sums (accuracy @1)

``--parent`` without ``--uri`` reads the store the sweep recorded (:func:`sweep_store`). Prints the Markdown table, writes ``report.md``, ``report.csv`` and the figures to ``--out`` and, when the runs
are a sweep's children, logs them to the parent run under ``report/``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from sgnav.errors import ConfigError
from sgnav.report.stats import RESAMPLES

DEFAULT_URI = "sqlite:///runs/mlflow.db"
ARTIFACT_DIR = "report"  # the parent run's artifact folder
PARENT_FILE = "mlflow_parent.json"  # a sweep's record of its parent run and store (sgnav_plugins.tracking)
SWEEPS_DIR = Path("runs")  # where sweeps record their parents (runs/<name>/multirun/mlflow_parent.json)


def sweep_store(parent: str, search: Path = SWEEPS_DIR) -> tuple[str, str] | None:
    """``(run id, tracking URI)`` of the sweep ``parent`` names: a parent run id some sweep under ``search``
    recorded, or a sweep folder or its ``mlflow_parent.json``; the URI as the sweep's jobs reached it (a
    relative sqlite path made absolute). None when no sweep record matches."""
    path = Path(parent)
    candidates = [path / PARENT_FILE if path.is_dir() else path] if path.exists() else \
        sorted(search.glob(f"**/{PARENT_FILE}")) if search.is_dir() else []
    for candidate in candidates:
        try:
            info = json.loads(candidate.read_text())
        except (OSError, ValueError):
            continue
        if path.exists() or info.get("run_id") == parent:
            return str(info["run_id"]), str(info.get("store") or info["uri"])
    return None


@dataclass
class ReportFiles:
    markdown: Path
    csv: Path
    figures: list[Path]
    experiment_id: str
    logged_to: str | None  # the parent run the files were logged to


def file_key(key: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in key)


def write_report(
    uri: str,
    out_dir: Path,
    parent: str | None = None,
    experiment: str | None = None,
    baseline: str | None = None,
    mix_protocols: bool = False,
    resamples: int = RESAMPLES,
    seed: int = 0,
    log_to_parent: bool = True,
    metrics: list[str] | None = None,
) -> tuple[str, ReportFiles]:
    """Build the report's tables, write its files, log them to the parent run; returns the Markdown text."""
    from sgnav.report.plots import metric_bars, sweep_lines
    from sgnav.report.runs import (
        group_variants,
        numeric_keys,
        protocol_groups,
        select_runs,
    )
    from sgnav.report.table import baseline_variant, build_table, csv_text, markdown

    selection = select_runs(uri, parent=parent, experiment=experiment)
    variants = group_variants(selection.runs)
    groups = protocol_groups(variants, mix_protocols)
    if baseline is not None and all(baseline_variant(members, baseline) is None for _, members in groups):
        labels = ", ".join(v.label for v in variants)
        raise ConfigError(f"--baseline {baseline!r} is not a variant here; variants: {labels}")
    tables = [build_table(protocol, members, baseline, resamples, seed, metrics or [])
              for protocol, members in groups]
    out_dir.mkdir(parents=True, exist_ok=True)
    what = f"sweep {parent}" if parent else f"experiment {selection.experiment_name}"
    parts = [f"# sgnav report: {selection.experiment_name} ({what})", ""]
    if len(tables) > 1:
        parts += [(f"{len(tables)} tables: runs that differ in protocol are not compared (--mix-protocols mixes "
                  "them)."), ""]
    figures: list[Path] = []
    for number, table in enumerate(tables, start=1):
        suffix = f"_{number}" if len(tables) > 1 else ""
        if len(tables) > 1:
            parts += [f"## Table {number}", ""]
        parts.append(markdown(table))
        figures.append(metric_bars(table, out_dir / f"bars{suffix}.png"))
        for key in numeric_keys(table.variants) if len(table.variants) > 1 else []:
            figures.append(sweep_lines(table, key, out_dir / f"sr_spl_vs_{file_key(key)}{suffix}.png"))
    text = "\n".join(parts)
    files = ReportFiles(out_dir / "report.md", out_dir / "report.csv", figures, selection.experiment_id, None)
    files.markdown.write_text(text)
    files.csv.write_text(csv_text(tables))
    if parent is not None and log_to_parent:
        from mlflow.tracking import MlflowClient

        client = MlflowClient(tracking_uri=uri)
        for path in [files.markdown, files.csv, *figures]:
            client.log_artifact(parent, str(path), ARTIFACT_DIR)
        files.logged_to = parent
    return text, files


def runs_page(uri: str, experiment_id: str) -> str | None:
    """The UI's runs page of an experiment when the tracking URI is a server."""
    if not uri.startswith(("http://", "https://")):
        return None
    return f"{uri.rstrip('/')}/#/experiments/{experiment_id}/runs?workflowType=machine_learning"


def parse_args(args: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="sgnav report",
        description="Compare tracked runs: SR, SPL, SoftSPL with 95%% bootstrap intervals per variant, model "
        "usage and time per episode, paired tests against a baseline (exact McNemar for SR, paired bootstrap "
        "for SPL). Shards of one variant are merged; runs that differ in protocol get separate tables.",
    )
    parser.add_argument("--uri", help=f"MLflow tracking URI (default: with --parent, the store the sweep "
                        f"recorded under runs/; else {DEFAULT_URI})")
    chosen = parser.add_mutually_exclusive_group(required=True)
    chosen.add_argument("--parent", metavar="RUN_ID", help="a sweep's parent run (or its folder, "
                        "runs/<name>/multirun): compare its children")
    chosen.add_argument("--experiment", metavar="NAME", help="an experiment (the config's name): all its runs")
    parser.add_argument("--baseline", metavar="VARIANT", help=(
        "the variant the others are paired against: its name, or some of its key=value parts "
        "(experiment=baseline pairs within each table of a sweep over env.seed)"))
    parser.add_argument("--metric", metavar="NAME", action="append", default=[], help=(
        "one more column (repeatable): an episode column (a measure's, e.g. distance_to_goal) with its bootstrap "
        "interval over episodes, a logged metric (diag/ may be left out, e.g. mean_steps), or NUMERATOR/DENOMINATOR, "
        "the ratio of two episode columns' sums with its interval over episodes (e.g. "
        "predicted_correct@1/predicted_judged: the imagination's accuracy @1)"))
    parser.add_argument("--mix-protocols", action="store_true", help="one table even where protocols differ")
    parser.add_argument("--out", type=Path, help="folder for report.md, report.csv and figures "
                        "(default runs/reports/<parent or experiment>)")
    parser.add_argument("--resamples", type=int, default=RESAMPLES, help=f"bootstrap resamples ({RESAMPLES})")
    parser.add_argument("--seed", type=int, default=0, help="bootstrap seed (0)")
    parser.add_argument("--no-log", action="store_true", help="do not log the files to the parent run")
    try:
        namespace = parser.parse_args(args)
    except SystemExit as exc:  # argparse printed its usage line; keep sgnav's exit status for mistakes
        raise SystemExit(0 if exc.code == 0 else 2) from None
    if namespace.resamples < 100:
        raise ConfigError(f"--resamples={namespace.resamples} is too few; use 100 or more (default {RESAMPLES})")
    return namespace


def run_report_command(args: list[str]) -> int:
    options = parse_args(args)
    uri, parent = options.uri, options.parent
    recorded = sweep_store(parent) if parent is not None and (uri is None or Path(parent).exists()) else None
    if recorded is not None:
        parent, uri = recorded[0], uri or recorded[1]
    uri = uri or DEFAULT_URI
    out = options.out or Path("runs") / "reports" / file_key(parent or options.experiment)
    text, files = write_report(
        uri, out, parent=parent, experiment=options.experiment, baseline=options.baseline,
        mix_protocols=options.mix_protocols, resamples=options.resamples, seed=options.seed,
        log_to_parent=not options.no_log, metrics=options.metric,
    )
    print(text)
    where = f"; logged to run {files.logged_to} under {ARTIFACT_DIR}/" if files.logged_to else ""
    print(f"sgnav: report written to {files.markdown.parent}{where}", file=sys.stderr)
    page = runs_page(uri, files.experiment_id)
    if page:
        print(f"sgnav: runs in the MLflow UI: {page}", file=sys.stderr)
    return 0

