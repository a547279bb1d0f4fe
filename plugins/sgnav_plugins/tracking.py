"""Experiment tracking: ``tracking=mlflow`` (default, ``sqlite:///runs/mlflow.db``) and ``tracking=none``.

MLflow layout: one MLflow experiment per config ``name``, or per sweep (:mod:`sgnav.sweep`: the jobs of a multirun
track into the sweep's experiment, under one parent run that keeps only the tags they share, the sweep's
overrides and the sweep's duration) (tagged ``mlflow.experimentKind`` =
``custom_model_development``, so MLflow versions that read the tag open it on its runs, and with the shared
runs-table view ``sgnav``: ``/#/experiments/<id>/runs?viewStateShareKey=sgnav&workflowType=machine_learning``
shows the Dataset, SR, SPL and SoftSPL columns); one run per Hydra job.
A single run is named after its overrides; a multirun job after the values its sweep varies (``noise=off``,
:mod:`sgnav.variants`), its full overrides kept in the tag ``sgnav.overrides``. The jobs of a multirun are
children of one parent run, found through a small file in the shared sweep directory under a file lock, so it
also works when jobs run in other processes (joblib) or on other machines sharing the filesystem (submitit).
Concurrent jobs are safe with every tracking URI (sqlite, a server, a database): the experiment is created or got
(:func:`get_or_create_experiment`: a job that loses the race to create it reads the winner's by name), a dataset
that jobs log at once is inserted once (:func:`retry_duplicates`), and the parent run, should two jobs ever create
one each (a filesystem whose locks do not bind), is the oldest run tagged with the sweep's ``sgnav.sweep_id``
(:func:`sweep_parent`): a job whose own candidate lost deletes it.
When the sweep ends, :class:`SweepReportCallback` logs the variants' comparison (``sgnav report``) to the
parent. A resumed job continues its MLflow run.

Logged:
- params: the flattened resolved config with secret-looking values redacted;
- metrics (non-integers to :data:`METRIC_DIGITS` significant digits): the headline ``SR``, ``SPL``, ``SoftSPL``
  (one spelling, first in the UI's column pickers); ``episodes`` and the model usage totals (``llm_calls``, ...)
  unprefixed; every other summary value under ``diag/`` (``diag/mean_steps``, ``diag/failures_<reason>``);
  per-episode ``episode/success``, ``episode/spl``, ``episode/soft_spl`` (step = episode index);
- input dataset: the job's episodes (name from the env, split and house-set seed or episodes file; digest from
  the episode ids), shown in the UI's Dataset column;
- tags: component names and providers, sgnav version, git commit, the protocol (``sgnav.protocol.*``: env,
  dataset, success distance, step budget, sensor resolution; runs that differ there are not compared in one
  table), ``sgnav.episodes`` (the job's episode count), ``sgnav.model.<component>`` (every ``*.llm.model``) and
  ``sgnav.environment.*`` (package versions, Python, platform, CPU, SIMD, BLAS: :mod:`sgnav.environment_record`);
- artifacts: ``episodes.json`` (the per-episode table, read it with ``mlflow.set_experiment(name);
  mlflow.load_table("episodes.json", run_ids=[...])``), ``config.yaml`` (resolved, redacted), ``environment.json``
  (the full environment record), ``summary.json``,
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
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import yaml
from hydra.experimental.callback import Callback

from sgnav import ComponentSpec, hookimpl
from sgnav.context import ARTIFACTS_DIR
from sgnav.environment_record import ENVIRONMENT_FILE
from sgnav.environment_record import TAG_PREFIX as ENVIRONMENT_TAG_PREFIX
from sgnav.errors import ConfigError
from sgnav.offline_env import keep_mlflow_offline
from sgnav.results import json_safe
from sgnav.schema import NAME_KEY
from sgnav.secrets import flatten, redact, redact_text, redacted_flat_config
from sgnav.sweep import SweepRecord, read_sweep
from sgnav.telemetry import CALLS_FILE
from sgnav.types import EpisodeInfo
from sgnav.variants import SWEEP_CONFIG_FILE, override_values, run_label, swept_keys

from .measures import TOTALLED_COLUMNS

keep_mlflow_offline()  # before any mlflow import of this process or of the launcher's workers

RUN_ID_FILE = "mlflow_run.json"
TABLE_FILE = "episodes.json"
PARENT_FILE = "mlflow_parent.json"
PARAM_VALUE_LIMIT = 6000  # MLflow's limit on a param value [chars]
BATCH = 100  # MLflow's limit on params per log_batch call
HEADLINE_METRICS = {"sr": "SR", "spl": "SPL", "soft_spl": "SoftSPL"}  # one spelling; upper case sorts first in the UI
METRIC_DIGITS = 4
"""Significant digits of the non-integer metrics logged to MLflow (its UI prints every digit it gets); the exact
values stay in ``summary.json`` and ``episodes.json``."""
UNPREFIXED_METRICS = frozenset({*HEADLINE_METRICS, "episodes", *TOTALLED_COLUMNS})
DIAGNOSTICS_PREFIX = "diag/"
EPISODE_METRICS = {"success": "episode/success", "spl": "episode/spl", "soft_spl": "episode/soft_spl"}
EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
EXPERIMENT_KIND = "custom_model_development"  # MLflow's kind for training-style runs (not GenAI traces)
# A shared view of the runs table (the UI's "share view" state, an experiment tag): opened with
# ?viewStateShareKey=sgnav it shows the Dataset, SR, SPL and SoftSPL columns without picking them.
# Its chart view (&compareRunsMode=CHART) opens on the headline section: SR, SPL, SoftSPL, then the other unprefixed
# metrics, then episode/ and diag/ (MLflow sorts the sections by name, its "Model metrics" last, unless the view
# says the order). A sweep gets a view of its own, ?viewStateShareKey=sweep-<sweep id> (:func:`sweep_view`): the
# same, filtered to the sweep's jobs, so its table lists them without the parent and its charts leave it out.
SHARED_VIEW_PREFIX = "mlflow.sharedViewState."
RUNS_VIEW_KEY = "sgnav"
RUNS_VIEW_TAG = f"{SHARED_VIEW_PREFIX}{RUNS_VIEW_KEY}"
HEADLINE_SECTION = "Model metrics"  # MLflow's section of the unprefixed metrics
CHART_SECTIONS = (HEADLINE_SECTION, "episode", "diag")


def runs_view(search_filter: str = "") -> dict[str, Any]:
    """A shared view of the runs page (MLflow 3.18's view-state keys): the Dataset and headline columns, the
    headline charts first; ``search_filter`` limits the runs."""
    sections = [{"uuid": f"sgnav-{name.replace(' ', '-').lower()}", "name": name, "display": True,
                 "isReordered": name == HEADLINE_SECTION, "deleted": False, "isGenerated": True}
                for name in CHART_SECTIONS]
    charts = [{"type": "BAR", "uuid": f"sgnav-chart-{metric}", "metricSectionId": sections[0]["uuid"],
               "metricKey": metric, "displayName": metric, "runsCountToCompare": 100, "deleted": False,
               "isGenerated": True} for metric in HEADLINE_METRICS.values()]
    view: dict[str, Any] = {
        "selectedColumns": ["attributes.`Dataset`", *(f"metrics.`{m}`" for m in HEADLINE_METRICS.values())],
        "compareRunCharts": charts, "compareRunSections": sections, "isAccordionReordered": True,
        "hideEmptyCharts": True,
    }
    if search_filter:  # a sort other than by date lists the runs flat: no parent to expand first
        view |= {"searchFilter": search_filter, "runsHiddenMode": "SHOW_ALL", "orderByKey": "metrics.`SR`",
                 "orderByAsc": False}
        # a sweep's jobs run the same episodes: without the wide Dataset column SoftSPL fits at 1600 px beside
        # MLflow's assistant panel
        view["selectedColumns"] = view["selectedColumns"][1:]
    return view


def sweep_view_key(sweep: str) -> str:
    return f"sweep-{sweep}"


def sweep_view(sweep: str) -> dict[str, Any]:
    """The shared view of one sweep: its jobs only (``sgnav.sweep_id`` and ``sgnav.role=job``), all in the charts."""
    return runs_view(f"tags.`{SWEEP_ID_TAG}` = '{sweep}' and tags.`{SWEEP_ROLE_TAG}` = '{JOB_ROLE}'")


EXPERIMENT_TAGS = {EXPERIMENT_KIND_TAG: EXPERIMENT_KIND}
DATASET_DIGEST_CHARS = 10
EPISODES_FILE_KEYS = ("episodes_path", "episodes_file", "data_path")  # env config keys naming an episodes file
SERVER_PORTS = {"http": 80, "https": 443, "postgresql": 5432, "mysql": 3306, "mssql": 1433}  # default ports
TRACKING_SCHEMES = ("sqlite", "file", *SERVER_PORTS, "databricks", "databricks-uc", "uc")  # what MLflow opens
CONNECT_TIMEOUT_S = 5.0
"""[s] how long a tracking server may take to accept a connection before the job is refused."""
ALREADY_EXISTS = "RESOURCE_ALREADY_EXISTS"  # MLflow's error code of a name another writer took first
DUPLICATE_MARKERS = ("UNIQUE constraint failed", "IntegrityError", "duplicate key", "Duplicate entry")  # SQL stores
CREATE_ATTEMPTS = 6
"""How often :func:`get_or_create_experiment` tries (read, then create) before giving up."""
SWEEP_ROLE_TAG = "sgnav.role"  # "sweep" on a sweep's parent run, "job" on every job's run
JOB_ROLE = "job"
SWEEP_ID_TAG = "sgnav.sweep_id"  # on a sweep's parent and its jobs
OVERRIDES_TAG = "sgnav.overrides"
SWEEP_KEPT_TAG = "sgnav.sweep_kept"  # "1" on the parent candidate a job settled on: every later look keeps it
PARENT_OWN_TAGS = frozenset({SWEEP_ROLE_TAG, SWEEP_ID_TAG, SWEEP_KEPT_TAG, OVERRIDES_TAG, "sgnav.sweep_dir",
                             "sgnav.sweep_name", "mlflow.runName", "mlflow.note.content"})
"""Tags of a sweep's parent that are its own; every other tag it has, all its jobs share (:func:`share_tags`)."""
UNFINISHED = ("RUNNING", "SCHEDULED")
SWEEP_SETTLE_S = 0.5
"""[s] how long a job that created a sweep's parent run waits between looks for rivals (:func:`sweep_parent`)."""

SWEEP_SETTLE_READS = 20
"""Looks at most: SWEEP_AGREEING_READS in a row that name a job's own candidate the oldest end its wait, and so
does the oldest marked kept (:data:`SWEEP_KEPT_TAG`); a job whose candidate's rival never gets marked (its job
died) keeps the oldest after the last look."""

SWEEP_AGREEING_READS = 3
"""Reads in a row that must agree: under load a rival's create becomes visible a second or more after it was
stamped, and a job that stopped looking before it showed would keep its own candidate beside it (two agreeing
reads, 0.5 s of calm, were not enough at load 4)."""


def metric_name(key: str) -> str:
    """MLflow allows only letters, digits and ``_-. /`` in metric names: ``region_r@1`` -> ``region_r_at_1``."""
    return re.sub(r"[^\w\-. /]", "_", key.replace("@", "_at_"))


def summary_metric_names(key: str) -> list[str]:
    """The MLflow metric name of a summary value (a list: a key could once have several): ``sr`` -> ``SR``;
    ``llm_calls`` stays; ``mean_steps`` -> ``diag/mean_steps``."""
    if key not in UNPREFIXED_METRICS:
        return [DIAGNOSTICS_PREFIX + metric_name(key)]
    return [HEADLINE_METRICS.get(key, metric_name(key))]


def rounded(value: float) -> float:
    """``value`` to :data:`METRIC_DIGITS` significant digits (0.11359431 -> 0.1136); whole numbers stay exact."""
    value = float(value)
    if not math.isfinite(value) or value == int(value):
        return value
    return float(f"{value:.{METRIC_DIGITS}g}")


def run_name(job: Any) -> str:
    """A multirun job is named after the values its sweep varies (:func:`sgnav.variants.run_label`:
    ``baseline``, ``noise=off``); a single run (or a sweep whose config Hydra did not save) after all its
    overrides."""
    keys = swept_keys(Path(job.sweep_dir)) if job.sweep_dir is not None else []
    if not keys:
        return str(job.run_name)
    record = read_sweep(job.sweep_dir)
    return run_label(override_values(job.overrides), keys, record.groups if record else ())


def share_tags(client: Any, parent_id: str, tags: dict[str, str]) -> None:
    """Drop from the sweep's parent run every tag a job's ``tags`` lack or set otherwise: the parent, created
    with its first job's tags, keeps only the tags all its jobs share."""
    parent = client.get_run(parent_id)
    for key, value in parent.data.tags.items():
        if key not in PARENT_OWN_TAGS and tags.get(key) != value:
            client.delete_tag(parent_id, key)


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


def is_duplicate(exc: BaseException) -> bool:
    """Whether ``exc`` says another writer created the same thing first: MLflow's ``RESOURCE_ALREADY_EXISTS``
    (a server, or a SQL store that caught its unique constraint), or a unique-constraint failure it did not wrap."""
    code = str(getattr(exc, "error_code", "") or "")
    return code == ALREADY_EXISTS or any(marker in str(exc) for marker in DUPLICATE_MARKERS)


def get_or_create_experiment(client: Any, name: str, artifact_location: str | None, tags: dict[str, str]) -> str:
    """The id of the experiment ``name``, created (with ``artifact_location`` and ``tags``) when there is none.

    Safe when jobs race to create it, with any store: the loser of the race (its create fails as a duplicate,
    :func:`is_duplicate`) reads the winner's experiment by name. Missing ``tags`` are added to an existing
    experiment (stores written before sgnav set them); a job that races another to add one keeps whichever landed.

    Raises:
        ConfigError: the experiment exists but is deleted (MLflow keeps its name until it is purged).
        MlflowException: any other failure of the store, or the experiment still unreadable after
            :data:`CREATE_ATTEMPTS` tries.
    """
    from mlflow.exceptions import MlflowException

    for attempt in range(CREATE_ATTEMPTS):
        experiment = client.get_experiment_by_name(name)
        if experiment is not None:
            if experiment.lifecycle_stage == "deleted":
                raise ConfigError(
                    f"MLflow experiment {name!r} (id {experiment.experiment_id}) is deleted; restore it "
                    f"(mlflow experiments restore --experiment-id {experiment.experiment_id}) or track into "
                    "another one (tracking.experiment=<name>)"
                )
            add_missing_experiment_tags(client, experiment, tags)
            return str(experiment.experiment_id)
        try:
            return str(client.create_experiment(name, artifact_location=artifact_location, tags=tags))
        except MlflowException as exc:
            if not is_duplicate(exc) or attempt == CREATE_ATTEMPTS - 1:
                raise
        time.sleep(0.05 * 2**attempt)  # the winner's experiment is normally readable at once
    raise AssertionError("unreachable")


def retry_duplicates(write: Callable[[], Any]) -> Any:
    """``write()``, tried again (up to :data:`CREATE_ATTEMPTS` times in all) while it fails as a duplicate
    (:func:`is_duplicate`): for writes that look up what exists before inserting it, in one transaction."""
    from mlflow.exceptions import MlflowException

    for attempt in range(CREATE_ATTEMPTS):
        try:
            return write()
        except MlflowException as exc:
            if not is_duplicate(exc) or attempt == CREATE_ATTEMPTS - 1:
                raise
        time.sleep(0.05 * 2**attempt)
    raise AssertionError("unreachable")


def add_missing_experiment_tags(client: Any, experiment: Any, tags: dict[str, str]) -> None:
    from mlflow.exceptions import MlflowException

    for key, value in tags.items():
        if key in experiment.tags:
            continue
        try:
            client.set_experiment_tag(experiment.experiment_id, key, value)
        except MlflowException:
            if key not in client.get_experiment(experiment.experiment_id).tags:  # not another job's write
                raise


def set_view(client: Any, experiment_id: str, key: str, view: dict[str, Any]) -> None:
    """The experiment's shared runs view ``key`` (``?viewStateShareKey=<key>``), written when it differs: sgnav's
    views follow its version. Jobs that race to write a new view's tag (the store inserts it, and the loser's
    insert fails as a duplicate) write again, which then updates the winner's row with the same value."""
    value = json.dumps(view)
    if client.get_experiment(experiment_id).tags.get(SHARED_VIEW_PREFIX + key) != value:
        retry_duplicates(lambda: client.set_experiment_tag(experiment_id, SHARED_VIEW_PREFIX + key, value))


def end_sweep(client: Any, parent_id: str, exclude: str | None = None, wait_for_jobs: bool = True) -> None:
    """End the sweep's parent run now, as FAILED when a job failed or was killed, else FINISHED; unless (with
    ``wait_for_jobs``) a job other than ``exclude`` still runs."""
    parent = client.get_run(parent_id)
    jobs = client.search_runs([parent.info.experiment_id], filter_string=f"tags.`mlflow.parentRunId` = '{parent_id}'",
                              max_results=1000)
    statuses = {run.info.status for run in jobs if run.info.run_id != exclude}
    if exclude is not None:
        statuses.add(client.get_run(exclude).info.status)
    if wait_for_jobs and any(run.info.status in UNFINISHED for run in jobs if run.info.run_id != exclude):
        return
    failed = statuses & {"FAILED", "KILLED"}
    client.set_terminated(parent_id, "FAILED" if failed else "FINISHED")


def sweep_id(sweep_dir: Path) -> str:
    """What the jobs of one sweep share and a later sweep into the same folder does not: the sweep folder
    (resolved) and the time Hydra saved the sweep's config there, before launching any job."""
    import hashlib

    folder = Path(sweep_dir).resolve()
    try:
        saved = str((folder / SWEEP_CONFIG_FILE).stat().st_mtime_ns)
    except OSError:  # a sweeper that saves no config: the folder alone
        saved = ""
    return hashlib.sha256(f"{folder}\n{saved}".encode()).hexdigest()[:16]


def sweep_parents(client: Any, experiment_id: str, sweep: str) -> list[Any]:
    """The live parent runs of the sweep ``sweep`` in the experiment: those a job kept (tag
    :data:`SWEEP_KEPT_TAG`) first, then oldest first by (start time, run id)."""
    runs = client.search_runs(
        [experiment_id], filter_string=f"tags.`{SWEEP_ID_TAG}` = '{sweep}' and tags.`{SWEEP_ROLE_TAG}` = 'sweep'",
        max_results=1000,
    )
    parents = [run for run in runs if run.data.tags.get(SWEEP_ROLE_TAG) == "sweep"]
    return sorted(parents, key=lambda run: (not is_kept(run), run.info.start_time, run.info.run_id))


def is_kept(run: Any) -> bool:
    """A job settled on this parent candidate (:data:`SWEEP_KEPT_TAG`)."""
    return run.data.tags.get(SWEEP_KEPT_TAG) == "1"


def sweep_parent(
    client: Any, experiment_id: str, sweep: str, run_name: str, tags: dict[str, str], start_time: int | None = None
) -> str:
    """The run id of the sweep's one parent run: found by its tag ``sgnav.sweep_id``, or created.

    Idempotent when jobs race (with any store): each job that finds none creates a candidate, re-reads every
    :data:`SWEEP_SETTLE_S` until :data:`SWEEP_AGREEING_READS` reads in a row agree so rivals created meanwhile are
    visible, then keeps the oldest candidate by
    (start time, run id) and deletes its own if that lost. Only the oldest's own job settles on it, and marks it
    (:data:`SWEEP_KEPT_TAG`); the other jobs wait for that mark, since a rival stamped earlier but slow to land
    under load may still outrank it, and every later look keeps a marked candidate, so such a rival arriving
    after the mark defers to it. Jobs of a sweep also hold the sweep folder's file lock
    around this (:meth:`MlflowTracker._join_sweep`), so on a filesystem whose locks bind only one job ever gets
    here without finding the parent's file.
    """
    def create() -> str:  # running until its last job ends (:meth:`MlflowTracker.finish`)
        return str(client.create_run(experiment_id, run_name=run_name, tags=tags | {SWEEP_ID_TAG: sweep},
                                     start_time=start_time).info.run_id)

    own = None if sweep_parents(client, experiment_id, sweep) else create()
    winner = settle_sweep_parent(client, experiment_id, sweep, own)
    if winner is None:  # the candidates seen were all deleted (each lost to another): none is left
        return create()
    if own is not None and winner != own:
        client.delete_run(own)
    return winner


def settle_sweep_parent(client: Any, experiment_id: str, sweep: str, own: str | None) -> str | None:
    """The candidate :func:`sweep_parent` keeps: the first marked kept (:data:`SWEEP_KEPT_TAG`), or ``own`` (this
    job's candidate, if it made one) once :data:`SWEEP_AGREEING_READS` looks in a row found it the oldest, then
    marked; the oldest after :data:`SWEEP_SETTLE_READS` looks (a rival's job died before marking it); None when
    no candidate is left."""
    winner: str | None = None
    agreeing = 0
    for look in range(SWEEP_SETTLE_READS):  # until reads a settle apart agree: under load a rival shows up late
        if look:
            time.sleep(SWEEP_SETTLE_S)
        found = sweep_parents(client, experiment_id, sweep)
        if found and is_kept(found[0]):  # its job settled on it: final
            return str(found[0].info.run_id)
        oldest = str(found[0].info.run_id) if found else own
        agreeing = agreeing + 1 if oldest == winner else 1
        winner = oldest
        # Only the oldest's own job decides (it may yet see an older rival land); the others wait for its mark.
        if agreeing >= SWEEP_AGREEING_READS and oldest == own:
            client.set_tag(own, SWEEP_KEPT_TAG, "1")
            # two marked at once: the older, for every look that sees both marks
            return str(sweep_parents(client, experiment_id, sweep)[0].info.run_id)
    return winner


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
        self.parent_id: str | None = None
        self.sweep_dir: Path | None = None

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

    def _experiment_id(self, name: str) -> str:
        location = self.config.artifact_location or None
        db = self._sqlite_path()
        if location is None and db is not None:
            location = (db.resolve().parent / "mlartifacts").as_uri()
        experiment_id = get_or_create_experiment(self.client, name, location, EXPERIMENT_TAGS)
        set_view(self.client, experiment_id, RUNS_VIEW_KEY, runs_view())
        return experiment_id

    def store_uri(self) -> str:
        """The tracking URI as any folder reads it: a relative sqlite or file store made absolute."""
        db = self._sqlite_path()
        if db is not None:
            return f"sqlite:///{db.resolve()}"
        if uri_scheme(self.config.uri) == "file":
            return Path(urlparse(self.config.uri).path if self.config.uri.startswith("file:") else
                        self.config.uri).resolve().as_uri()
        return self.config.uri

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
            inputs = [DatasetInput(dataset._to_mlflow_entity(), tags=[context])]
        # Jobs of a sweep on the same episodes log the same dataset: a job whose insert of it lost the race to
        # another job's (a duplicate, rolled back) finds it on its next try and only links it to its run.
        retry_duplicates(lambda: self.client.log_inputs(run_id, datasets=inputs))

    @contextlib.contextmanager
    def _sweep_lock(self, sweep_dir: Path) -> Iterator[None]:
        """The jobs of a sweep take turns at its parent run (the sweep folder's file lock)."""
        sweep_dir.mkdir(parents=True, exist_ok=True)
        with open(sweep_dir / f".{PARENT_FILE}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)

    def _join_sweep(self, sweep_dir: Path, experiment_id: str, tags: dict[str, str], name: str,
                    record: SweepRecord | None) -> str:
        """The sweep's parent run (found, or created with this job's tags, the sweep's own overrides and start
        time), left with only the tags its jobs share and marked running while this job runs."""
        with self._sweep_lock(sweep_dir):
            info_path = sweep_dir / PARENT_FILE
            run_id = None
            if info_path.exists():
                info = json.loads(info_path.read_text())
                if info.get("uri") == self.config.uri and info.get("experiment_id") == experiment_id:
                    run_id = info["run_id"]
            sweep = sweep_id(sweep_dir)
            if run_id is None:
                own = {SWEEP_ROLE_TAG: "sweep", "sgnav.sweep_dir": str(sweep_dir), "sgnav.sweep_name": name,
                       OVERRIDES_TAG: " ".join(record.overrides) if record else tags.get(OVERRIDES_TAG, "")}
                own = {key: redact_text(value) for key, value in own.items()}
                shared = {k: v for k, v in tags.items() if k not in PARENT_OWN_TAGS}
                run_id = sweep_parent(self.client, experiment_id, sweep, f"{name} sweep", shared | own,
                                      start_time=record.started_ms if record and record.started_ms else None)
                set_view(self.client, experiment_id, sweep_view_key(sweep), sweep_view(sweep))
                info_path.write_text(json.dumps({"uri": self.config.uri, "store": self.store_uri(),
                                                 "experiment_id": experiment_id, "run_id": run_id,
                                                 "view": sweep_view_key(sweep)}))
            share_tags(self.client, run_id, tags)
            if self.client.get_run(run_id).info.status != "RUNNING":
                self.client.update_run(run_id, status="RUNNING")
            return str(run_id)

    def _end_sweep_part(self, sweep_dir: Path) -> None:
        """When no other job of the sweep runs, the parent ends with the latest job: its status the worst of
        its jobs', its end time now (the sweep's end; the sweep callback sets it again when every job returned)."""
        assert self.parent_id is not None
        with self._sweep_lock(sweep_dir):
            end_sweep(self.client, self.parent_id, exclude=self.run_id)

    def _log_environment(self, tags: dict[str, str]) -> None:
        """The job's ``environment.json`` (written by the runner) as an artifact, and ``tags`` (a resumed run's
        ``sgnav.environment.*``: the record describes the latest process)."""
        from mlflow.entities import RunTag

        assert self.run_id is not None, "start() first"
        if tags:
            self.client.log_batch(self.run_id, tags=[RunTag(k, v) for k, v in tags.items()])
        if (self.run_dir / ENVIRONMENT_FILE).is_file():
            self.client.log_artifact(self.run_id, str(self.run_dir / ENVIRONMENT_FILE))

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
        self.sweep_dir = Path(job.sweep_dir) if job.sweep_dir is not None else None
        record = read_sweep(self.sweep_dir)
        # every job of a sweep tracks into the sweep's experiment (sgnav.sweep), whatever name its preset set
        experiment = (record.experiment if record else None) or self.config.experiment
        run_file = Path(job.run_dir) / RUN_ID_FILE
        with self._store_lock():
            self.client = MlflowClient(tracking_uri=self.config.uri)  # creates the store's tables when new
            experiment_id = self._experiment_id(experiment)
            if run_file.exists():
                info = json.loads(run_file.read_text())
                if info.get("uri") == self.config.uri and info.get("experiment_id") == experiment_id:
                    self.run_id = info["run_id"]
                    self.client.update_run(self.run_id, status="RUNNING")
                    self.parent_id = self.client.get_run(self.run_id).data.tags.get("mlflow.parentRunId")
                    self._log_environment({k: v for k, v in tags.items() if k.startswith(ENVIRONMENT_TAG_PREFIX)})
                    if self.parent_id and self.sweep_dir is not None:
                        with self._sweep_lock(self.sweep_dir):
                            self.client.update_run(self.parent_id, status="RUNNING")
                    return
            all_tags = tags | protocol_tags(config, episodes) | {OVERRIDES_TAG: " ".join(job.overrides),
                                                                 SWEEP_ROLE_TAG: JOB_ROLE}
            if self.sweep_dir is not None:
                all_tags[SWEEP_ID_TAG] = sweep_id(self.sweep_dir)
            run_tags = {k: redact_text(str(v), config) for k, v in all_tags.items()}
            if self.sweep_dir is not None:
                self.parent_id = self._join_sweep(self.sweep_dir, experiment_id, run_tags,
                                                  record.name if record else experiment, record)
                run_tags["mlflow.parentRunId"] = self.parent_id
            run = self.client.create_run(experiment_id, run_name=redact_text(run_name(job), config), tags=run_tags)
            self.run_id = run.info.run_id
            params = [
                Param(key, str(value)[:PARAM_VALUE_LIMIT]) for key, value in redacted_flat_config(config).items()
            ]
            for start in range(0, len(params), BATCH):
                self.client.log_batch(self.run_id, params=params[start : start + BATCH])
            config_text = yaml.safe_dump(redact(config), sort_keys=False)
            self.client.log_text(self.run_id, redact_text(config_text, config), "config.yaml")
            self._log_environment({})  # its tags are among the run's
            self._log_episode_set(run.info.run_id, config, episodes)
        run_file.write_text(json.dumps({"uri": self.config.uri, "experiment_id": experiment_id,
                                        "run_id": self.run_id}))

    def log_episode(self, row: dict[str, Any], index: int) -> None:
        if not self.config.log_episode_metrics:
            return
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        metrics = [
            Metric(name, rounded(row[key]), now, index) for key, name in EPISODE_METRICS.items()
            if row.get(key) is not None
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
            Metric(name, rounded(value), now, 0)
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
            if self.parent_id is not None and self.sweep_dir is not None:
                self._end_sweep_part(self.sweep_dir)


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
        try:  # the sweep's duration: from its start (sgnav.sweep) to now, when every job returned
            from mlflow.tracking import MlflowClient

            end_sweep(MlflowClient(tracking_uri=info["uri"]), info["run_id"], wait_for_jobs=False)
        except Exception as exc:  # noqa: BLE001 - the jobs are recorded; the parent's end is a detail
            print(f"sgnav: warning: could not end parent run {info['run_id']}: {redact_text(one_line(str(exc)))}",
                  file=sys.stderr)
        try:
            _, files = write_report(info["uri"], sweep_dir / "report", parent=info["run_id"])
        except SgnavError as exc:
            print(f"sgnav: warning: no sweep report for parent run {info['run_id']}: "
                  f"{redact_text(one_line(str(exc)))}", file=sys.stderr)
            return
        print(f"sgnav: sweep report -> {files.markdown} (also on parent run {files.logged_to})", file=sys.stderr)
        if info.get("view"):
            print(f"sgnav: the sweep in the MLflow UI: /#/experiments/{info['experiment_id']}/runs?viewStateShareKey="
                  f"{info['view']}&workflowType=machine_learning (&compareRunsMode=CHART for its charts)",
                  file=sys.stderr)
