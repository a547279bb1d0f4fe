"""Reading tracked runs from any MLflow tracking URI and grouping them into variants.

A variant is one configuration: runs whose params are equal except ``episodes.shard`` (and ``tracking.*``) are
shards of one variant and are merged (episodes de-duplicated by id). A variant is named after the overrides
that differ between the variants of its table (:func:`sgnav.variants.variant_name`), so the report's names
match the sweep's run names, without the shard.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sgnav.errors import SgnavError
from sgnav.offline_env import keep_mlflow_offline
from sgnav.schema import NAME_KEY
from sgnav.variants import override_values, variant_name

EPISODES_ARTIFACT = "episodes.json"  # written by the mlflow tracker (mlflow.log_table's columns/data form)
CALLS_ARTIFACTS = ("calls.jsonl", "artifacts/calls.jsonl")  # the first one a run has is read
PROTOCOL_PREFIX = "sgnav.protocol."
SHARD_KEY = "episodes.shard"
PARENT_TAG = "mlflow.parentRunId"
ROLE_TAG = "sgnav.role"
OVERRIDES_TAG = "sgnav.overrides"
SEARCH_PAGE = 1000


def is_label_key(key: str) -> bool:
    """Overrides that name a variant: not the shard, launcher (``hydra``) or tracking settings."""
    return key != SHARD_KEY and not key.startswith(("hydra", "tracking"))


@dataclass
class TrackedRun:
    run_id: str
    name: str
    status: str
    params: dict[str, str]
    tags: dict[str, str]
    rows: list[dict[str, Any]]
    calls: list[dict[str, Any]]
    metrics: dict[str, float] = field(default_factory=dict)  # the run's logged metrics (latest values)

    @property
    def overrides(self) -> dict[str, str]:
        """The job's overrides from the tracker's space-joined tag (a value with a space would be cut there)."""
        return override_values(self.tags.get(OVERRIDES_TAG, "").split())

    @property
    def protocol(self) -> dict[str, str]:
        return {k[len(PROTOCOL_PREFIX) :]: v for k, v in self.tags.items() if k.startswith(PROTOCOL_PREFIX)}

    def identity(self) -> tuple[tuple[str, str], ...]:
        return tuple(sorted((k, v) for k, v in self.params.items() if k != SHARD_KEY and not k.startswith("tracking.")))


@dataclass
class Variant:
    label: str
    runs: list[TrackedRun]
    rows: list[dict[str, Any]] = field(default_factory=list)  # merged over shards, one per episode id
    calls: list[dict[str, Any]] = field(default_factory=list)

    @property
    def overrides(self) -> dict[str, str]:
        return {k: v for k, v in self.runs[0].overrides.items() if is_label_key(k)}

    @property
    def protocol(self) -> dict[str, str]:
        return self.runs[0].protocol

    def value(self, key: str) -> str:
        """The variant's value of an override key: as overridden, else the config's (``fusion`` -> its name)."""
        params = self.runs[0].params
        return self.overrides.get(key) or params.get(key) or params.get(f"{key}.{NAME_KEY}") or "-"


@dataclass
class Selection:
    """The runs ``sgnav report`` compares: a sweep's children (``parent_id`` set) or an experiment's runs."""

    experiment_name: str
    experiment_id: str
    parent_id: str | None
    runs: list[TrackedRun]


def _table_rows(path: Path) -> list[dict[str, Any]]:
    table = json.loads(path.read_text())
    return [dict(zip(table["columns"], row)) for row in table["data"]]


def _read_calls(path: Path) -> list[dict[str, Any]]:
    from sgnav.report.calls import parse_calls

    return parse_calls(path.read_text(), source=path.name)


def fetch_run(client: Any, run: Any, download_dir: Path) -> TrackedRun | None:
    """A run with its episode table and model-call records; None when it has no episode table yet."""
    run_id = run.info.run_id
    top = {f.path for f in client.list_artifacts(run_id)}
    if EPISODES_ARTIFACT not in top:
        return None
    target = download_dir / run_id
    target.mkdir(parents=True, exist_ok=True)
    rows = _table_rows(Path(client.download_artifacts(run_id, EPISODES_ARTIFACT, str(target))))
    calls: list[dict[str, Any]] = []
    nested = {f.path for f in client.list_artifacts(run_id, "artifacts")} if "artifacts" in top else set()
    for path in CALLS_ARTIFACTS:
        if path in top | nested:
            calls = _read_calls(Path(client.download_artifacts(run_id, path, str(target))))
            break
    return TrackedRun(
        run_id=run_id, name=run.info.run_name or run_id, status=run.info.status, params=dict(run.data.params),
        tags=dict(run.data.tags), rows=rows, calls=calls, metrics=dict(run.data.metrics),
    )


def _search_all(client: Any, experiment_id: str, filter_string: str) -> list[Any]:
    runs: list[Any] = []
    token = None
    while True:
        page = client.search_runs([experiment_id], filter_string, max_results=SEARCH_PAGE, page_token=token)
        runs.extend(page)
        token = page.token
        if not token:
            return runs


def check_store(uri: str) -> None:
    """A sqlite URI must name an existing file (MLflow would silently create an empty store)."""
    prefix = "sqlite:///"
    if uri.startswith(prefix) and not Path(uri[len(prefix) :]).is_file():
        raise SgnavError(f"no MLflow store at {uri[len(prefix):]}; pass --uri (e.g. sqlite:///runs/mlflow.db)")


def select_runs(uri: str, parent: str | None = None, experiment: str | None = None) -> Selection:
    """The children of run ``parent``, or the runs of experiment ``experiment`` without sweep parents."""
    keep_mlflow_offline()
    from mlflow.exceptions import MlflowException
    from mlflow.tracking import MlflowClient

    if (parent is None) == (experiment is None):
        raise SgnavError("give either --parent RUN_ID (a sweep's parent run) or --experiment NAME")
    check_store(uri)
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # no bars in the printed report
    client = MlflowClient(tracking_uri=uri)
    if parent is not None:
        try:
            parent_run = client.get_run(parent)
        except MlflowException:
            raise SgnavError(
                f"no run {parent!r} in {uri}; the sweep's parent is the run named '<name> sweep'"
            ) from None
        experiment_id = parent_run.info.experiment_id
        found = _search_all(client, experiment_id, f"tags.`{PARENT_TAG}` = '{parent}'")
        name = client.get_experiment(experiment_id).name
    else:
        assert experiment is not None
        record = client.get_experiment_by_name(experiment)
        if record is None:
            names = ", ".join(sorted(e.name for e in client.search_experiments()))
            raise SgnavError(f"no experiment {experiment!r} in {uri}; experiments: {names or '(none)'}")
        experiment_id, name = record.experiment_id, record.name
        found = [r for r in _search_all(client, experiment_id, "") if r.data.tags.get(ROLE_TAG) != "sweep"]
    with tempfile.TemporaryDirectory() as tmp:
        runs = [r for r in (fetch_run(client, run, Path(tmp)) for run in found) if r is not None]
    if not runs:
        raise SgnavError(f"no run with an {EPISODES_ARTIFACT} table under {'run ' + parent if parent else name!r}")
    return Selection(experiment_name=name, experiment_id=experiment_id, parent_id=parent, runs=runs)


def merge_rows(runs: Iterable[TrackedRun]) -> list[dict[str, Any]]:
    """Episode rows of all shards, each episode id once (the first run that has it wins)."""
    merged: dict[str, dict[str, Any]] = {}
    for run in runs:
        for row in run.rows:
            merged.setdefault(str(row["episode_id"]), row)
    return list(merged.values())


def group_variants(runs: list[TrackedRun]) -> list[Variant]:
    """Shards of one configuration merged into one variant; variants sorted by their varying values (numbers
    as numbers, so a threshold sweep reads 0.1, 0.2, ..., 1.0)."""
    groups: dict[tuple[tuple[str, str], ...], list[TrackedRun]] = {}
    for run in runs:
        groups.setdefault(run.identity(), []).append(run)
    variants = [
        Variant(label="", runs=members, rows=merge_rows(members), calls=[c for r in members for c in r.calls])
        for members in groups.values()
    ]
    name_variants(variants)
    keys = varying_keys([v.overrides for v in variants])
    return sorted(variants, key=lambda v: [sort_key(v.value(k)) for k in keys] + [sort_key(v.label)])


def sort_key(text: str) -> tuple[int, float, str]:
    try:
        return (0, float(text), "")
    except ValueError:
        return (1, 0.0, text)


def varying_keys(overrides: list[dict[str, str]]) -> list[str]:
    """Keys whose values differ between the override sets (a key missing from one set differs)."""
    keys = {k for values in overrides for k in values}
    return sorted(k for k in keys if len({values.get(k) for values in overrides}) > 1)


def name_variants(variants: list[Variant]) -> None:
    """Label each variant by the overrides that differ between them (its own overrides when it is alone);
    equal labels (configs that differ in no override) get ``#2``, ``#3``."""
    overrides = [v.overrides for v in variants]
    keys = varying_keys(overrides) if len(variants) > 1 else sorted(overrides[0]) if variants else []
    seen: dict[str, int] = {}
    for variant in variants:
        label = variant_name({k: variant.value(k) for k in keys}, keys)
        seen[label] = seen.get(label, 0) + 1
        variant.label = label if seen[label] == 1 else f"{label}#{seen[label]}"


def numeric_keys(variants: list[Variant]) -> list[str]:
    """Varying override keys whose every value is a number (e.g. ``fusion.threshold``): plotted on an axis."""
    def is_number(text: str | None) -> bool:
        try:
            float(text or "")
        except ValueError:
            return False
        return True

    keys = varying_keys([v.overrides for v in variants])
    return [k for k in keys if all(is_number(v.value(k)) for v in variants)]


def protocol_groups(variants: list[Variant], mix: bool) -> list[tuple[dict[str, str], list[Variant]]]:
    """Variants split by protocol (their ``sgnav.protocol.*`` tags), or all together when ``mix``."""
    if mix:
        return [({}, variants)]
    groups: dict[tuple[tuple[str, str], ...], list[Variant]] = {}
    for variant in variants:
        groups.setdefault(tuple(sorted(variant.protocol.items())), []).append(variant)
    return [(dict(key), members) for key, members in groups.items()]

