"""The experiment runner: one Hydra job = the configured agent over the selected episodes of the configured env.

Steps: validate every component config -> build tracking, env, agent -> select episodes (ids, shard, limit)
-> skip the episodes already in ``results.jsonl`` -> run the rest, appending one row per episode -> summarize
-> hand rows and summary to the tracker.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sgnav.aggregate import summarize
from sgnav.context import BuildContext
from sgnav.errors import ConfigError
from sgnav.interfaces import Agent, Env
from sgnav.progress import EpisodeProgress
from sgnav.registry import KINDS, Registry
from sgnav.results import ResultsStore, json_safe
from sgnav.schema import NAME_KEY, validate_config
from sgnav.secrets import flatten, redact
from sgnav.telemetry import Telemetry
from sgnav.types import EpisodeInfo, EpisodeMetrics

SUMMARY_FILE = "summary.json"


@dataclass
class JobInfo:
    """Where and what this job is, as Hydra launched it."""

    run_dir: Path
    run_name: str  # the job's overrides as one string ("default" when none)
    overrides: list[str] = field(default_factory=list)
    sweep_dir: Path | None = None  # set for the jobs of a multirun: they share it
    job_num: int = 0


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
    values = {k: config[k] for k in ("name", "seed", "artifact_episodes", "episodes") if k in config}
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


NEAR_GOAL_DISTANCE = 1.0  # [m] geodesic to a goal view point: the agent stopped beside a real goal object


def diagnose_failure(agent_reason: str, metrics: EpisodeMetrics) -> str:
    """The failure reason of a row: the agent's own diagnosis, corrected with the env's verdict where the
    agent cannot know. A STOP the agent blames on a false positive that ended within 1 m of a real goal's
    view point is ``stop_off_viewpoint`` (right object, STOP not within 0.1 m of a view point)."""
    if agent_reason == "false_positive_stop" and metrics.distance_to_goal <= NEAR_GOAL_DISTANCE:
        return "stop_off_viewpoint"
    return agent_reason


def run_episode(env: Env, agent: Agent, episode: EpisodeInfo, telemetry: Telemetry) -> dict[str, Any]:
    """Run one episode to its end and return its result row."""
    telemetry.reset()
    started = time.perf_counter()
    with telemetry.time("env"):
        obs = env.reset(episode.episode_id)
    agent.reset(episode, obs)
    # The env ends episodes itself (STOP or budget); the cap only guards against an env that never does.
    for _ in range(episode.max_steps + 1):
        if obs.done:
            break
        with telemetry.time("agent"):
            action = agent.act(obs)
        with telemetry.time("env"):
            obs = env.step(action)
    else:
        raise RuntimeError(f"env did not end episode {episode.episode_id} after {episode.max_steps} steps")
    metrics = env.episode_metrics()
    summary = dict(agent.episode_summary() or {})
    reason = str(summary.pop("failure_reason", "") or "unknown")
    failure = "" if metrics.success else diagnose_failure(reason, metrics)
    row: dict[str, Any] = {
        "episode_id": episode.episode_id,
        "scene": episode.scene_id,
        "target": episode.goal_category,
        "success": int(bool(metrics.success)),
        "spl": float(metrics.spl),
        "soft_spl": float(metrics.soft_spl),
        "distance_to_goal": float(metrics.distance_to_goal),
        "geodesic_start": float(metrics.geodesic_start),
        "path_length": float(metrics.path_length),
        "steps": int(metrics.steps),
        "collisions": int(metrics.collisions),
        "failure_reason": failure,
        "agent_failure_reason": "" if metrics.success else reason,
        "wall_time_s": round(time.perf_counter() - started, 4),
    }
    row.update(telemetry.snapshot())
    row.update(scene_graph_quality(agent, env))
    row.update({k: v for k, v in metrics.extra.items() if k not in row})
    row.update({k: v for k, v in summary.items() if k not in row})
    return json_safe(row)


def scene_graph_quality(agent: Agent, env: Env) -> dict[str, float]:
    """Region caption R@K / P@K of the agent's scene graph against the env's ground truth (a metric: the agent
    itself never sees the ground truth). Empty when the agent keeps no ``scene_graph`` or the env has no rooms."""
    graph = getattr(agent, "scene_graph", None)
    ground_truth = env.ground_truth() if graph is not None else None
    if graph is None or not hasattr(ground_truth, "room_at"):
        return {}
    from sgnav.scene_graph.quality import region_caption_quality

    return region_caption_quality(graph, ground_truth)


def warn_unused_choices(ctx: BuildContext, overrides: list[str]) -> None:
    """One line on stderr for each component the user chose on the command line that nothing built
    (e.g. ``score=llm`` with ``fusion=nearest``, which ignores semantic scores)."""
    chosen = {o.lstrip("+~").partition("=")[0] for o in overrides}
    for kind in KINDS:
        if kind in chosen and kind not in ctx.built:
            agent = ctx.config["agent"][NAME_KEY]
            print(f"sgnav: warning: {kind} '{ctx.config[kind][NAME_KEY]}' is configured but agent '{agent}' "
                  "does not use it with this configuration", file=sys.stderr)


def component_tags(ctx: BuildContext) -> dict[str, str]:
    """``sgnav.<kind>`` = name and ``sgnav.<kind>.provider`` = distribution/module of each configured component."""
    tags: dict[str, str] = {}
    for kind in KINDS:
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
    """Run one job and return its summary. Finished episodes found in ``job.run_dir`` are not redone."""
    import sgnav

    job.run_dir.mkdir(parents=True, exist_ok=True)
    settings = run_settings(config)
    ctx = BuildContext(registry=registry, config=config, run_dir=job.run_dir, seed=settings.seed)
    ctx.validate_all()

    store = ResultsStore(job.run_dir)
    previous = store.load()
    store.check_signature(flatten(redact(config)), have_rows=bool(previous))

    tracker = ctx.build("tracking")
    env = ctx.build("env")
    ctx.env = env
    agent = ctx.build("agent")
    warn_unused_choices(ctx, job.overrides)
    episodes = select_episodes(env.episodes(), settings.episodes)
    selected_ids = {e.episode_id for e in episodes}
    rows = [r for r in previous if r["episode_id"] in selected_ids]
    done_ids = {r["episode_id"] for r in rows}

    tags = component_tags(ctx) | {"sgnav.version": sgnav.__version__, "mlflow.source.git.commit": git_commit()}
    tracker.start(job, config, tags, episodes)
    progress = EpisodeProgress(
        total=len(episodes), done=len(rows), successes=sum(int(r["success"]) for r in rows), label=job.run_name
    )
    status = "FAILED"
    try:
        for index, episode in enumerate(episodes):
            if episode.episode_id in done_ids:
                continue
            row = run_episode(env, agent, episode, ctx.telemetry)
            if index < settings.artifact_episodes and hasattr(agent, "save_episode_artifacts"):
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
        summary = summarize(rows)
        (job.run_dir / SUMMARY_FILE).write_text(json.dumps(json_safe(summary), indent=1, sort_keys=True))
        tracker.finish(summary, rows, status)
    return summary
