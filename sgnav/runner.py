"""The experiment runner: one Hydra job = the configured agent over the selected episodes of the configured env.

Steps: lock the run directory -> validate every component config -> check the rows of ``results.jsonl`` and the
run signature -> build tracking (which checks its store), env (which checks its episodes), agent, measures ->
select episodes (ids, shard, limit) -> record the environment (``environment.json``, :mod:`sgnav.environment_record`)
-> start the tracker -> skip the episodes already in ``results.jsonl`` -> run the rest, appending one row per
episode (the configured measures' columns) -> summarize (every measure's summary) -> hand rows and summary to the
tracker. A failure before the tracker starts leaves a run directory
that never ran as it was. The runner reads nothing of the agent but its ``episode_report()`` (called when an
episode ends, before its row is written); an agent's optional ``close()`` is called when the job ends.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sgnav import environment_record
from sgnav.context import BuildContext
from sgnav.errors import ConfigError, SgnavError
from sgnav.interfaces import Agent, Env, EpisodeOutcome, Measure
from sgnav.progress import EpisodeProgress
from sgnav.registry import SINGLE_CHOICE_KINDS, Registry
from sgnav.results import RESULTS_FILE, ResultsStore, json_safe
from sgnav.run_dir import discard_unstarted, run_dir_lock
from sgnav.schema import NAME_KEY, validate_config
from sgnav.secrets import redact_text, redacted_flat_config
from sgnav.telemetry import Telemetry
from sgnav.types import EpisodeInfo

SUMMARY_FILE = "summary.json"


@dataclass
class JobInfo:
    """Where and what this job is, as Hydra launched it."""

    run_dir: Path
    run_name: str  # the job's overrides as one string ("default" when none)
    overrides: list[str] = field(default_factory=list)
    sweep_dir: Path | None = None  # set for the jobs of a multirun: they share it
    job_num: int = 0
    launcher_files: list[Path] = field(default_factory=list)  # its files in run_dir (Hydra's .hydra/ and log)


@dataclass(frozen=True)
class Shard:
    index: int
    count: int

    @classmethod
    def parse(cls, text: str) -> Shard:
        try:
            index, count = (int(part) for part in str(text).split("/"))
        except ValueError:
            index, count = -1, 0
        if count < 1 or not 0 <= index < count:
            raise ConfigError(f"episodes.shard={text!r} is not valid; write 'i/n' with 0 <= i < n, e.g. '0/4'")
        return cls(index, count)


@dataclass
class EpisodeSelection:
    """The ``episodes`` node: which episodes of the env's split this job runs."""

    ids: list[str] = field(default_factory=list)  # only these (empty: all)
    shard: str = "0/1"  # "i/n": episodes i, i+n, i+2n, ...
    limit: int | None = None  # the first N after sharding

    def __post_init__(self) -> None:
        Shard.parse(self.shard)
        if self.limit is not None and self.limit < 0:
            raise ValueError(f"episodes.limit={self.limit} must be >= 0 or null")


@dataclass
class RunSettings:
    """The top-level values of a job's config besides the components."""

    name: str = "default"
    seed: int = 0
    artifact_episodes: int = 0  # the first N episodes save artifacts (scene graph, BEV images)
    episodes: EpisodeSelection = field(default_factory=EpisodeSelection)

    def __post_init__(self) -> None:
        if self.artifact_episodes < 0:
            raise ValueError(f"artifact_episodes={self.artifact_episodes} must be >= 0")


def run_settings(config: dict[str, Any]) -> RunSettings:
    """Validate the top-level values (one-line errors); a single episode id may be given as a plain value."""
    values: dict[str, Any] = {k: config[k] for k in ("name", "seed", "artifact_episodes", "episodes") if k in config}
    selection = dict(values.get("episodes") or {})
    ids = selection.get("ids")
    if ids is not None and not isinstance(ids, (list, tuple)):
        ids = [ids]
    if ids is not None:
        selection["ids"] = [str(i) for i in ids]
    values["episodes"] = selection
    return validate_config(RunSettings, values, "")


def select_episodes(episodes: list[EpisodeInfo], selection: EpisodeSelection) -> list[EpisodeInfo]:
    """Apply ``episodes.ids``, then ``episodes.shard`` (round robin), then ``episodes.limit``."""
    if selection.ids:
        known = {e.episode_id for e in episodes}
        missing = [i for i in selection.ids if i not in known]
        if missing:
            sample = ", ".join(sorted(known)[:5])
            raise ConfigError(f"episodes.ids names unknown episode {missing[0]!r}; ids look like: {sample}, ...")
        wanted = set(selection.ids)
        episodes = [e for e in episodes if e.episode_id in wanted]
    shard = Shard.parse(selection.shard)
    episodes = episodes[shard.index :: shard.count]
    return episodes if selection.limit is None else episodes[: selection.limit]


def run_episode(
    env: Env, agent: Agent, measures: list[tuple[str, Measure]], episode: EpisodeInfo, telemetry: Telemetry
) -> dict[str, Any]:
    """Run one episode to its end and return its result row: the episode's identity, the wall time, and the
    columns of every measure (a column belongs to one measure: two writing it is a config error)."""
    telemetry.reset(episode.episode_id)
    started = time.perf_counter()
    for _, measure in measures:
        measure.reset(episode)
    with telemetry.total("env"):
        obs = env.reset(episode.episode_id)
    agent.reset(episode, obs)
    # The env ends episodes itself (STOP or budget); the cap only guards against an env that never does.
    for _ in range(episode.max_steps + 1):
        if obs.done:
            break
        with telemetry.total("agent"):
            action = agent.act(obs)
        with telemetry.total("env"):
            obs = env.step(action)
        for _, measure in measures:
            measure.update(action, obs)
    else:
        raise RuntimeError(f"env did not end episode {episode.episode_id} after {episode.max_steps} steps")
    outcome = EpisodeOutcome(episode, env.episode_metrics(), agent.episode_report(), telemetry, env)
    row: dict[str, Any] = {
        "episode_id": episode.episode_id,
        "scene": episode.scene_id,
        "target": episode.goal_category,
        "wall_time_s": round(time.perf_counter() - started, 4),
    }
    writer = dict.fromkeys(row, "the runner")
    for name, measure in measures:
        for key, value in measure.metrics(outcome).items():
            if key in writer:
                raise ConfigError(
                    f"measures '{writer[key]}' and '{name}' both write the column '{key}'; drop one "
                    f"(~measures.{name}) or rename the column in your measure"
                )
            writer[key] = name
            row[key] = value
    # the row goes to results.jsonl and the tracker: a measure quoting a model's text must not carry a key there
    return {key: redact_text(value) if isinstance(value, str) else value for key, value in json_safe(row).items()}


def summarize(rows: list[dict[str, Any]], measures: list[tuple[str, Measure]]) -> dict[str, float]:
    """The run's metrics: ``episodes`` and every measure's summary of the rows."""
    summary: dict[str, float] = {"episodes": len(rows)}
    if not rows:
        return summary
    for _, measure in measures:
        summary.update(measure.summary(rows))
    return summary


def warn_unused_choices(ctx: BuildContext, overrides: list[str]) -> None:
    """One line on stderr for each component the user chose on the command line that nothing built
    (e.g. ``score=llm`` with ``fusion=nearest``, which ignores semantic scores)."""
    chosen = {o.lstrip("+~").partition("=")[0] for o in overrides}
    for kind in SINGLE_CHOICE_KINDS:
        if kind in chosen and kind not in ctx.built:
            agent = ctx.config["agent"][NAME_KEY]
            print(f"sgnav: warning: {kind} '{ctx.config[kind][NAME_KEY]}' is configured but agent '{agent}' "
                  "does not use it with this configuration", file=sys.stderr)


def component_tags(ctx: BuildContext) -> dict[str, str]:
    """``sgnav.<kind>`` = name and ``sgnav.<kind>.provider`` = distribution/module of each configured component."""
    tags: dict[str, str] = {}
    for kind in SINGLE_CHOICE_KINDS:
        node = ctx.config.get(kind)
        if isinstance(node, dict) and NAME_KEY in node:
            spec = ctx.registry.get(kind, node[NAME_KEY])
            tags[f"sgnav.{kind}"] = spec.name
            tags[f"sgnav.{kind}.provider"] = spec.provider
    return tags


def git_commit(start: Path | None = None) -> str:
    """The commit of the checkout sgnav runs from, or ``unknown``."""
    where = start or Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_job(config: dict[str, Any], job: JobInfo, registry: Registry) -> dict[str, float]:
    """Run one job and return its summary. Finished episodes found in ``job.run_dir`` are not redone.

    One process at a time per run directory (:mod:`sgnav.run_dir`). Everything that can be checked is checked
    before the first episode and before the tracker records anything: a job that fails there leaves a run
    directory that never ran as it found it.
    """
    job.run_dir.mkdir(parents=True, exist_ok=True)
    with run_dir_lock(job.run_dir):
        ran_before = has_run(job.run_dir)
        store = ResultsStore(job.run_dir)
        try:
            started = start_job(config, job, registry, store)
        except BaseException:
            if not ran_before:
                discard_unstarted(job.run_dir, [*job.launcher_files, store.signature_path,
                                                job.run_dir / environment_record.ENVIRONMENT_FILE])
            raise
        return run_episodes(started, job, registry, store)


def abandon_job(run_dir: Path, launcher_files: list[Path]) -> None:
    """Remove the launcher's files of a job that failed before :func:`run_job` (its config does not resolve),
    unless ``run_dir`` holds a job that ran or another process holds it."""
    try:
        with run_dir_lock(run_dir):
            if not has_run(run_dir):
                discard_unstarted(run_dir, launcher_files)
    except SgnavError:  # the directory is another process's: so are the files
        pass


def has_run(run_dir: Path) -> bool:
    """Whether a job in ``run_dir`` got as far as its episodes (its rows or its summary are there)."""
    return (run_dir / RESULTS_FILE).exists() or (run_dir / SUMMARY_FILE).exists()


@dataclass
class StartedJob:
    """A job past its checks: its components built, its tracker started."""

    settings: RunSettings
    ctx: BuildContext
    tracker: Any
    env: Env
    agent: Agent
    measures: list[tuple[str, Measure]]
    episodes: list[EpisodeInfo]
    rows: list[dict[str, Any]]  # the finished rows of the selected episodes, from earlier processes


def start_job(config: dict[str, Any], job: JobInfo, registry: Registry, store: ResultsStore) -> StartedJob:
    """Validate the config, check the stored rows, build the components (the tracker checks its store, the env
    its episodes), then start the tracker."""
    import sgnav

    settings = run_settings(config)
    ctx = BuildContext(registry=registry, config=config, run_dir=job.run_dir, seed=settings.seed)
    ctx.validate_all()

    previous = store.load()
    store.check_signature(redacted_flat_config(config), have_rows=bool(previous))

    tracker = ctx.build("tracking")
    env = ctx.build("env")
    ctx.env = env
    all_episodes = env.episodes()
    if not all_episodes:
        raise ConfigError(f"env '{config['env'][NAME_KEY]}' has no episodes with this configuration")
    agent = ctx.build("agent")
    measures = ctx.build_measures()
    warn_unused_choices(ctx, job.overrides)
    episodes = select_episodes(all_episodes, settings.episodes)
    selected_ids = {e.episode_id for e in episodes}
    rows = [r for r in previous if r["episode_id"] in selected_ids]

    commit = git_commit()
    record = environment_record.collect(commit=None if commit == "unknown" else commit)
    environment_record.write(job.run_dir, record)  # before the tracker starts: it logs the file as an artifact
    tags = component_tags(ctx) | {"sgnav.version": sgnav.__version__, "mlflow.source.git.commit": commit}
    tags |= getattr(env, "protocol_tags", dict)()  # an env's own protocol tags (env=habitat: habitat-lab's version, ...)
    tracker.start(job, config, tags | environment_record.environment_tags(record), episodes)
    return StartedJob(settings, ctx, tracker, env, agent, measures, episodes, rows)


def run_episodes(started: StartedJob, job: JobInfo, registry: Registry, store: ResultsStore) -> dict[str, float]:
    """Run the selected episodes not yet in the rows, appending each row as its episode ends; summarize."""
    ctx, tracker, env, agent, measures = started.ctx, started.tracker, started.env, started.agent, started.measures
    episodes, rows = started.episodes, started.rows
    done_ids = {r["episode_id"] for r in rows}
    progress = EpisodeProgress(
        total=len(episodes), done=len(rows), successes=sum(int(r["success"]) for r in rows), label=job.run_name
    )
    status = "FAILED"
    try:
        for index, episode in enumerate(episodes):
            if episode.episode_id in done_ids:
                continue
            row = run_episode(env, agent, measures, episode, ctx.telemetry)
            if index < started.settings.artifact_episodes and hasattr(agent, "save_episode_artifacts"):
                agent.save_episode_artifacts(ctx.artifacts_dir / episode.episode_id)
            store.append(row)
            rows.append(row)
            tracker.log_episode(row, index)
            registry.plugin_manager.hook.sgnav_episode_end(row=row, run_dir=str(job.run_dir))
            progress.episode_done(bool(row["success"]), episode.episode_id)
        status = "FINISHED"
    except KeyboardInterrupt:
        status = "KILLED"
        raise
    finally:
        progress.close()
        close_agent = getattr(agent, "close", None)
        if close_agent is not None:  # its model work ends with the job: no call is recorded without a row
            close_agent()
        env.close()
        summary = summarize(rows, measures)
        (job.run_dir / SUMMARY_FILE).write_text(json.dumps(json_safe(summary), indent=1, sort_keys=True))
        tracker.finish(summary, rows, status)
    return summary
