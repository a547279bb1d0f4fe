"""Experiment tracking: ``tracking=mlflow`` (default, ``sqlite:///runs/mlflow.db``) and ``tracking=none``.

MLflow layout: one MLflow experiment per config ``name`` (tagged ``mlflow.experimentKind`` =
``custom_model_development``, so MLflow versions that read the tag open it on its runs, and with the shared
runs-table view ``sgnav``: ``/#/experiments/<id>/runs?viewStateShareKey=sgnav&workflowType=machine_learning``
shows the Dataset, SR, SPL and SoftSPL columns); one run per Hydra job.
A single run is named after its overrides; a multirun job after the values its sweep varies (``noise=off``,
:mod:`sgnav.variants`), its full overrides kept in the tag ``sgnav.overrides``. The jobs of a multirun are
children of one parent run, found through a small file in the shared sweep directory under a file lock, so it
also works when jobs run in other processes (joblib) or on other machines sharing the filesystem (submitit).
When the sweep ends, :class:`SweepReportCallback` logs the variants' comparison (``sgnav report``) to the
parent. A resumed job continues its MLflow run.

Logged:
- params: the flattened resolved config with secret-looking values redacted;
- metrics: the headline ``SR``, ``SPL``, ``SoftSPL`` (first in the UI's column pickers) and the same values as
  ``sr``, ``spl``, ``soft_spl`` for scripts; ``episodes`` and the model usage totals (``llm_calls``, ...)
  unprefixed; every other summary value under ``diag/`` (``diag/mean_steps``, ``diag/failures_<reason>``);
  per-episode ``episode/success``, ``episode/spl``, ``episode/soft_spl`` (step = episode index);
- input dataset: the job's episodes (name from the env, split and house-set seed or episodes file; digest from
  the episode ids), shown in the UI's Dataset column;
- tags: component names and providers, sgnav version, git commit, the protocol (``sgnav.protocol.*``: env,
  dataset, success distance, step budget, sensor resolution; runs that differ there are not compared in one
  table), ``sgnav.episodes`` (the job's episode count) and ``sgnav.model.<component>`` (every ``*.llm.model``);
- artifacts: ``episodes.json`` (the per-episode table, read it with ``mlflow.set_experiment(name);
  mlflow.load_table("episodes.json", run_ids=[...])``), ``config.yaml`` (resolved, redacted), ``summary.json``,
  ``calls.jsonl`` (one record per model call, see :mod:`sgnav.report.calls`) when the job called a model, and
  whatever components wrote under ``<run_dir>/artifacts/`` (BEV images, episode pictures and videos).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import re
import socket
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import yaml
from hydra.experimental.callback import Callback

from sgnav import ComponentSpec, hookimpl
from sgnav.context import ARTIFACTS_DIR
from sgnav.errors import ConfigError
from sgnav.offline_env import keep_mlflow_offline
from sgnav.results import json_safe
from sgnav.schema import NAME_KEY
from sgnav.secrets import flatten, redact, redact_text, redacted_flat_config
from sgnav.telemetry import CALLS_FILE
from sgnav.types import EpisodeInfo
from sgnav.variants import override_values, swept_keys, variant_name

from .measures import TOTALLED_COLUMNS

keep_mlflow_offline()  # before any mlflow import of this process or of the launcher's workers

RUN_ID_FILE = "mlflow_run.json"
TABLE_FILE = "episodes.json"
PARENT_FILE = "mlflow_parent.json"
PARAM_VALUE_LIMIT = 6000  # MLflow's limit on a param value [chars]
BATCH = 100  # MLflow's limit on params per log_batch call
HEADLINE_METRICS = {"sr": "SR", "spl": "SPL", "soft_spl": "SoftSPL"}  # upper case sorts first in the UI
UNPREFIXED_METRICS = frozenset({*HEADLINE_METRICS, "episodes", *TOTALLED_COLUMNS})
DIAGNOSTICS_PREFIX = "diag/"
EPISODE_METRICS = {"success": "episode/success", "spl": "episode/spl", "soft_spl": "episode/soft_spl"}
EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
EXPERIMENT_KIND = "custom_model_development"  # MLflow's kind for training-style runs (not GenAI traces)
# A shared view of the runs table (the UI's "share view" state, an experiment tag): opened with
# ?viewStateShareKey=sgnav it shows the Dataset, SR, SPL and SoftSPL columns without picking them.
RUNS_VIEW_KEY = "sgnav"
RUNS_VIEW_TAG = f"mlflow.sharedViewState.{RUNS_VIEW_KEY}"
RUNS_VIEW = {"selectedColumns": ["attributes.`Dataset`", *(f"metrics.`{m}`" for m in ("SR", "SPL", "SoftSPL"))]}
EXPERIMENT_TAGS = {EXPERIMENT_KIND_TAG: EXPERIMENT_KIND, RUNS_VIEW_TAG: json.dumps(RUNS_VIEW)}
DATASET_DIGEST_CHARS = 10
EPISODES_FILE_KEYS = ("episodes_path", "episodes_file", "data_path")  # env config keys naming an episodes file
SERVER_PORTS = {"http": 80, "https": 443, "postgresql": 5432, "mysql": 3306, "mssql": 1433}  # default ports
TRACKING_SCHEMES = ("sqlite", "file", *SERVER_PORTS, "databricks", "databricks-uc", "uc")  # what MLflow opens
CONNECT_TIMEOUT_S = 5.0
"""[s] how long a tracking server may take to accept a connection before the job is refused."""


def metric_name(key: str) -> str:
    """MLflow allows only letters, digits and ``_-. /`` in metric names: ``region_r@1`` -> ``region_r_at_1``."""
    return re.sub(r"[^\w\-. /]", "_", key.replace("@", "_at_"))


def summary_metric_names(key: str) -> list[str]:
    """The MLflow metric names of a summary value: ``sr`` -> ``SR`` and ``sr``; ``llm_calls`` stays;
    ``mean_steps`` -> ``diag/mean_steps``."""
    if key not in UNPREFIXED_METRICS:
        return [DIAGNOSTICS_PREFIX + metric_name(key)]
    return [HEADLINE_METRICS[key], key] if key in HEADLINE_METRICS else [metric_name(key)]


def run_name(job: Any) -> str:
    """A multirun job is named after the values its sweep varies; a single run (or a sweep whose config
    Hydra did not save) after all its overrides."""
    keys = swept_keys(Path(job.sweep_dir)) if job.sweep_dir is not None else []
    return variant_name(override_values(job.overrides), keys) if keys else job.run_name


def dataset_name(env: dict[str, Any]) -> str:
    """``proc_house/val/seed0`` from the env's name, split and house-set seed, or ``proc_house/<file>`` when
    its episodes come from a file."""
    parts = [str(env.get(NAME_KEY, "env"))]
    episodes_file = next((env[k] for k in EPISODES_FILE_KEYS if env.get(k)), None)
    if episodes_file:
        return "/".join([*parts, Path(str(episodes_file)).name])
    if env.get("split") not in (None, ""):
        parts.append(str(env["split"]))
    if env.get("seed") is not None:
        parts.append(f"seed{env['seed']}")
    return "/".join(parts)


def episodes_digest(episodes: list[EpisodeInfo]) -> str:
    import hashlib

    ids = "\n".join(e.episode_id for e in episodes)
    return hashlib.sha256(ids.encode()).hexdigest()[:DATASET_DIGEST_CHARS]


def protocol_tags(config: dict[str, Any], episodes: list[EpisodeInfo]) -> dict[str, str]:
    """What must match for runs to be compared (``sgnav.protocol.*``), the job's episode count and the model
    of each component (``sgnav.model.score`` from ``score.llm.model``), from the resolved config."""
    env = config.get("env") or {}
    tags = {"sgnav.protocol.env": str(env.get(NAME_KEY, "")), "sgnav.protocol.dataset": dataset_name(env)}
    if env.get("success_distance") is not None:
        tags["sgnav.protocol.success_distance"] = str(env["success_distance"])
    budgets = {e.max_steps for e in episodes}
    if env.get("max_steps") is not None or len(budgets) == 1:
        tags["sgnav.protocol.max_steps"] = str(env.get("max_steps", next(iter(budgets), "")))
    if env.get("width") is not None and env.get("height") is not None:
        tags["sgnav.protocol.resolution"] = f"{env['width']}x{env['height']}"
    tags["sgnav.episodes"] = str(len(episodes))
    suffix = ".llm.model"
    for key, value in flatten(config).items():
        if key.endswith(suffix) and value:
            tags[f"sgnav.model.{key[: -len(suffix)]}"] = str(value)
    return tags


@dataclass
class NoTrackingConfig:
    pass


class NoTracker:
    """Tracks nothing (results stay in the run directory's ``results.jsonl`` and ``summary.json``)."""

    def start(self, job: Any, config: dict[str, Any], tags: dict[str, str], episodes: list[EpisodeInfo]) -> None:
        pass

    def log_episode(self, row: dict[str, Any], index: int) -> None:
        pass

    def finish(self, summary: dict[str, float], rows: list[dict[str, Any]], status: str) -> None:
        pass


def uri_scheme(uri: str) -> str:
    """``sqlite`` of ``sqlite:///runs/mlflow.db``, ``postgresql`` of ``postgresql+psycopg2://...``, ``file`` of a
    plain path."""
    if uri in ("databricks", "databricks-uc", "uc"):  # a profile's default workspace
        return uri
    scheme = urlparse(uri).scheme
    return scheme.split("+")[0].lower() if scheme else "file"


def check_store(uri: str) -> None:
    """Refuse a tracking store this process cannot use, before the job records anything: a local store in a
    folder it cannot write (under a file, under /proc, read-only), a server that accepts no connection within
    :data:`CONNECT_TIMEOUT_S`. Creates nothing.

    Raises:
        ConfigError: naming the URI (credentials removed), what is wrong and what works.
    """
    scheme = uri_scheme(uri)
    if scheme == "sqlite":
        path = uri.split(":///", 1)[1] if ":///" in uri else ""
        if path and path != ":memory:":
            check_local_store(Path(path), uri, is_file=True)
    elif scheme == "file":
        check_local_store(Path(urlparse(uri).path if uri.startswith("file:") else uri), uri, is_file=False)
    elif scheme in SERVER_PORTS:
        check_server(uri, SERVER_PORTS[scheme])


def check_local_store(path: Path, uri: str, is_file: bool) -> None:
    """The store ``path`` (a database file, or a folder) can be created or written by this process."""
    shown = f"tracking.uri={redact_text(uri)!r}"
    if path.exists() and path.is_dir() == is_file:
        raise ConfigError(f"{shown}: {path} is a {'folder' if is_file else 'file'}; name a "
                          f"{'database file' if is_file else 'folder'} there")
    if path.exists() and not os.access(path, os.W_OK):
        raise ConfigError(f"{shown}: {path} is read-only; make it writable or track elsewhere")
    folder = path.parent if is_file else path
    while not folder.exists():  # the store's folders are created when the job starts
        folder = folder.parent
    if not folder.is_dir():
        raise ConfigError(f"{shown}: {folder} is a file, not a folder; put the store in a folder")
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise ConfigError(
            f"{shown}: cannot write in {folder} ({exc.strerror}); use a folder you may write, e.g. "
            "tracking.uri=sqlite:///runs/mlflow.db"
        ) from None


def check_server(uri: str, default_port: int) -> None:
    """A tracking server (or database server) accepts a TCP connection within :data:`CONNECT_TIMEOUT_S`."""
    shown = f"tracking.uri={redact_text(uri)!r}"
    try:
        parsed = urlparse(uri)
        host, port = parsed.hostname, parsed.port or default_port
    except ValueError as exc:  # a port that is not a number
        raise ConfigError(f"{shown}: {exc}") from None
    if not host:
        raise ConfigError(f"{shown} names no server; write <scheme>://<host>:<port>")
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        raise ConfigError(
            f"{shown}: no server accepts connections at {host}:{port} ({reason}, waited at most "
            f"{CONNECT_TIMEOUT_S:g} s); start it, or track locally with tracking.uri=sqlite:///runs/mlflow.db"
        ) from None


@dataclass
class MlflowTrackingConfig:
    uri: str = "sqlite:///runs/mlflow.db"
    experiment: str = "sgnav"
    artifact_location: str = ""  # empty: <db folder>/mlartifacts for sqlite stores, the server's default otherwise
    log_episode_metrics: bool = True

    def __post_init__(self) -> None:
        scheme = uri_scheme(self.uri)
        if not self.uri.strip() or scheme not in TRACKING_SCHEMES:
            raise ValueError(
                f"uri={redact_text(self.uri)!r} is no MLflow tracking URI (scheme {scheme!r}); allowed: "
                "sqlite:///<file>, a folder or file:///<folder>, http(s)://<server>, postgresql://, mysql://, "
                "mssql://, databricks"
            )


class MlflowTracker:
    def __init__(self, config: MlflowTrackingConfig) -> None:
        """Checks the store (:func:`check_store`) when built, so a job never starts without its tracking."""
        check_store(config.uri)
        self.config = config
        self.run_id: str | None = None

    # -- helpers ------------------------------------------------------------------------------------------

    def _sqlite_path(self) -> Path | None:
        prefix = "sqlite:///"
        return Path(self.config.uri[len(prefix) :]) if self.config.uri.startswith(prefix) else None

    @contextlib.contextmanager
    def _store_lock(self) -> Iterator[None]:
        """Serialise writers of one sqlite store across processes (schema creation races otherwise)."""
        db = self._sqlite_path()
        if db is None:
            yield
            return
        db.parent.mkdir(parents=True, exist_ok=True)
        with open(db.with_name(db.name + ".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    def _experiment_id(self) -> str:
        experiment = self.client.get_experiment_by_name(self.config.experiment)
        if experiment is not None:
            for key, value in EXPERIMENT_TAGS.items():  # also in stores written before sgnav set them
                if key not in experiment.tags:
                    self.client.set_experiment_tag(experiment.experiment_id, key, value)
            return experiment.experiment_id
        location = self.config.artifact_location or None
        db = self._sqlite_path()
        if location is None and db is not None:
            location = (db.resolve().parent / "mlartifacts").as_uri()
        return self.client.create_experiment(
            self.config.experiment, artifact_location=location, tags=EXPERIMENT_TAGS
        )

    def _log_episode_set(self, run_id: str, config: dict[str, Any], episodes: list[EpisodeInfo]) -> None:
        """The job's episodes as the run's input dataset (one row per episode: id, scene, goal, step budget)."""
        import pandas as pd
        from mlflow.data.pandas_dataset import from_pandas
        from mlflow.entities import DatasetInput, InputTag

        env = config.get("env") or {}
        frame = pd.DataFrame(
            [[e.episode_id, e.scene_id, e.goal_category, e.max_steps] for e in episodes],
            columns=["episode_id", "scene", "target", "max_steps"],
        )
        context = InputTag(key="mlflow.data.context", value="evaluation")
        with warnings.catch_warnings():
            # The schema hint is about integer columns with missing values; max_steps never has one, and the hint
            # would print once per job of every sweep.
            warnings.filterwarnings("ignore", message="Hint: Inferred schema contains integer column", category=UserWarning)
            dataset = from_pandas(frame, name=dataset_name(env), digest=episodes_digest(episodes))
            self.client.log_inputs(run_id, datasets=[DatasetInput(dataset._to_mlflow_entity(), tags=[context])])

    def _parent_run_id(self, sweep_dir: Path, experiment_id: str, tags: dict[str, str]) -> str:
        sweep_dir.mkdir(parents=True, exist_ok=True)
        with open(sweep_dir / f".{PARENT_FILE}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            info_path = sweep_dir / PARENT_FILE
            if info_path.exists():
                info = json.loads(info_path.read_text())
                if info.get("uri") == self.config.uri and info.get("experiment_id") == experiment_id:
                    return info["run_id"]
            run = self.client.create_run(
                experiment_id,
                run_name=f"{self.config.experiment} sweep",
                tags=tags | {"sgnav.role": "sweep", "sgnav.sweep_dir": str(sweep_dir)},
            )
            self.client.set_terminated(run.info.run_id, "FINISHED")
            info_path.write_text(json.dumps({"uri": self.config.uri, "experiment_id": experiment_id,
                                             "run_id": run.info.run_id}))
            return run.info.run_id

    def _tabled_episode_ids(self) -> set[str]:
        """Episode ids already in the run's ``episodes.json`` (from an earlier, resumed process)."""
        assert self.run_id is not None, "start() first"
        if TABLE_FILE not in {f.path for f in self.client.list_artifacts(self.run_id)}:
            return set()
        with tempfile.TemporaryDirectory() as tmp:
            path = self.client.download_artifacts(self.run_id, TABLE_FILE, tmp)
            table = json.loads(Path(path).read_text())
        column = table["columns"].index("episode_id")
        return {str(row[column]) for row in table["data"]}

    # -- Tracker protocol ----------------------------------------------------------------------------------

    def start(self, job: Any, config: dict[str, Any], tags: dict[str, str], episodes: list[EpisodeInfo]) -> None:
        from mlflow.entities import Param
        from mlflow.tracking import MlflowClient

        self.run_dir = Path(job.run_dir)
        run_file = Path(job.run_dir) / RUN_ID_FILE
        with self._store_lock():
            self.client = MlflowClient(tracking_uri=self.config.uri)  # creates the store's tables when new
            experiment_id = self._experiment_id()
            if run_file.exists():
                info = json.loads(run_file.read_text())
                if info.get("uri") == self.config.uri and info.get("experiment_id") == experiment_id:
                    self.run_id = info["run_id"]
                    self.client.update_run(self.run_id, status="RUNNING")
                    return
            all_tags = tags | protocol_tags(config, episodes) | {"sgnav.overrides": " ".join(job.overrides)}
            run_tags = {k: redact_text(str(v), config) for k, v in all_tags.items()}
            if job.sweep_dir is not None:
                run_tags["mlflow.parentRunId"] = self._parent_run_id(Path(job.sweep_dir), experiment_id, run_tags)
            run = self.client.create_run(experiment_id, run_name=redact_text(run_name(job), config), tags=run_tags)
            self.run_id = run.info.run_id
            params = [
                Param(key, str(value)[:PARAM_VALUE_LIMIT]) for key, value in redacted_flat_config(config).items()
            ]
            for start in range(0, len(params), BATCH):
                self.client.log_batch(self.run_id, params=params[start : start + BATCH])
            config_text = yaml.safe_dump(redact(config), sort_keys=False)
            self.client.log_text(self.run_id, redact_text(config_text, config), "config.yaml")
            self._log_episode_set(run.info.run_id, config, episodes)
        run_file.write_text(json.dumps({"uri": self.config.uri, "experiment_id": experiment_id,
                                        "run_id": self.run_id}))

    def log_episode(self, row: dict[str, Any], index: int) -> None:
        if not self.config.log_episode_metrics:
            return
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        metrics = [
            Metric(name, float(row[key]), now, index) for key, name in EPISODE_METRICS.items() if row.get(key) is not None
        ]
        assert self.run_id is not None, "start() first"
        with self._store_lock():
            self.client.log_batch(self.run_id, metrics=metrics)

    def finish(self, summary: dict[str, float], rows: list[dict[str, Any]], status: str) -> None:
        import mlflow
        from mlflow.entities import Metric

        if self.run_id is None:
            return
        now = int(time.time() * 1000)
        metrics = [
            Metric(name, float(value), now, 0)
            for key, value in summary.items()
            if isinstance(value, (int, float)) and math.isfinite(float(value))
            for name in summary_metric_names(key)
        ]
        with self._store_lock():
            for start in range(0, len(metrics), BATCH):
                self.client.log_batch(self.run_id, metrics=metrics[start : start + BATCH])
            new_rows = [row for row in rows if row["episode_id"] not in self._tabled_episode_ids()]
            if new_rows:  # log_table appends to an existing table: a resumed run adds only its new episodes
                columns = list(dict.fromkeys(key for row in new_rows for key in row))
                table = {column: [row.get(column) for row in new_rows] for column in columns}
                mlflow.set_tracking_uri(self.config.uri)
                mlflow.log_table(data=table, artifact_file=TABLE_FILE, run_id=self.run_id)
            self.client.log_text(self.run_id, json.dumps(json_safe(summary), indent=1, sort_keys=True), "summary.json")
            if (self.run_dir / CALLS_FILE).is_file():
                self.client.log_artifact(self.run_id, str(self.run_dir / CALLS_FILE))
            if (self.run_dir / ARTIFACTS_DIR).is_dir():
                self.client.log_artifacts(self.run_id, str(self.run_dir / ARTIFACTS_DIR), ARTIFACTS_DIR)
            self.client.set_terminated(self.run_id, status)


@hookimpl
def sgnav_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            kind="tracking",
            name="mlflow",
            factory=lambda config, ctx: MlflowTracker(config),
            schema=MlflowTrackingConfig,
            requires=("mlflow",),
            install_hint="pip install mlflow",
            description="MLflow runs (sqlite:///runs/mlflow.db by default, any tracking URI by config)",
        ),
        ComponentSpec(
            kind="tracking",
            name="none",
            factory=lambda config, ctx: NoTracker(),
            schema=NoTrackingConfig,
            description="no tracking; results stay in the run directory",
        ),
    ]


class SweepReportCallback(Callback):
    """Hydra callback (``hydra.callbacks`` in ``conf/config.yaml``): when a multirun ends, the sweep's parent run
    gets the variants' table (``report/report.md``, ``report/report.csv``) and charts from ``sgnav report``.
    Hydra calls it in the launching process after every job returned, whatever the launcher. A failed report
    is one warning line: the runs themselves are already recorded."""

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        from sgnav.errors import SgnavError, one_line
        from sgnav.report.command import write_report

        sweep_dir = Path(str(config.hydra.sweep.dir))
        info_path = sweep_dir / PARENT_FILE
        if not info_path.is_file():  # not tracked with mlflow
            return
        info = json.loads(info_path.read_text())
        try:
            _, files = write_report(info["uri"], sweep_dir / "report", parent=info["run_id"])
        except SgnavError as exc:
            print(f"sgnav: warning: no sweep report for parent run {info['run_id']}: "
                  f"{redact_text(one_line(str(exc)))}", file=sys.stderr)
            return
        print(f"sgnav: sweep report -> {files.markdown} (also on parent run {files.logged_to})", file=sys.stderr)
