"""Built-in measures: the columns of every episode's result row, and their run-level summaries.

- ``habitat``: the env's verdict with the habitat-lab definitions: ``success``, ``spl``, ``soft_spl``,
  ``distance_to_goal``, ``geodesic_start``, ``path_length``, ``steps``, ``collisions`` and the env's extra
  columns (``cross_floor``, ...); summary ``sr``, ``spl``, ``soft_spl``, ``mean_distance_to_goal``, ...
- ``failure_diagnosis``: ``failure_reason`` of a failed episode: the agent's own diagnosis corrected with the
  env's verdict where the agent cannot know (a STOP blamed on a false positive that ended within
  ``near_goal_distance`` of a real goal's view point is ``stop_off_viewpoint``), and ``agent_failure_reason``;
  summary ``failures_<reason>`` counts (every reason of :data:`sgnav.decision.progress.FAILURE_REASONS` and
  ``stop_off_viewpoint``, 0 when no episode failed so, and any other reason seen).
- ``model_usage``: time per module (``time_<module>_s``), model calls, tokens, cost, latency, fallbacks by
  fault kind, counters; summary totals and ``ms_per_step_<module>``.
- ``caption_quality``: region caption R@K / P@K of the agent's scene graph against the env's ground truth;
  summary the micro averages.
- ``agent_report``: the agent's own counters (``stop_reason``, ``frontiers_given_up``, ...).
- ``floor_change_stage``: how far a cross-floor episode got in changing floors (:data:`FLOOR_CHANGE_STAGES`):
  ``floor_change_stage`` (the stage a failure ended in, ``reached_goal`` for a success) and one 0/1 column
  per stage (``stage_never_saw_stair``, ...) so ``sgnav report --metric stage_never_saw_stair`` gives the share
  per variant with an interval; only episodes with no goal on their start floor get them (the strict
  cross-floor kind); summary ``floor_stage_<stage>`` counts. They also get one 0/1 column per
  :data:`CLIMBED_KINDS` (``stage_climbed_off_goal_floor``, ``stage_climbed_late``, ``stage_climbed_missed``: where
  a ``climbed_not_found`` failure ended), summary ``floor_stage_climbed_<kind>`` counts.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sgnav import ComponentSpec, hookimpl, portable
from sgnav.decision.progress import FAILURE_REASONS
from sgnav.interfaces import EpisodeOutcome
from sgnav.types import Action, EpisodeInfo, Observation

TOTALLED_COLUMNS = ("llm_calls", "llm_cached_calls", "prompt_tokens", "completion_tokens", "cost_usd")


def column_mean(rows: Sequence[dict[str, Any]], key: str) -> float:
    """Mean of a column over the rows that have a value (NaN when none has)."""
    values = [float(r[key]) for r in rows if r.get(key) is not None]
    return float(np.mean(values)) if values else float("nan")


class EndOfEpisodeMeasure:
    """A measure computed from the episode's outcome alone: nothing to track per step."""

    def reset(self, episode: EpisodeInfo) -> None:
        """Nothing to forget."""

    def update(self, action: Action, observation: Observation) -> None:
        """Nothing to track per step."""


@dataclass
class NoParameters:
    """This measure has no parameters."""


class HabitatMeasure(EndOfEpisodeMeasure):
    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        m = outcome.metrics
        columns: dict[str, Any] = {
            "success": int(bool(m.success)),
            "spl": float(m.spl),
            "soft_spl": float(m.soft_spl),
            "distance_to_goal": float(m.distance_to_goal),
            "geodesic_start": float(m.geodesic_start),
            "path_length": float(m.path_length),
            "steps": int(m.steps),
            "collisions": int(m.collisions),
        }
        return columns | {k: v for k, v in m.extra.items() if k not in columns}

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        """SR, SPL and SoftSPL as fractions in [0, 1] (the paper prints them x100), and per-episode means."""
        return {
            "sr": column_mean(rows, "success"),
            "spl": column_mean(rows, "spl"),
            "soft_spl": column_mean(rows, "soft_spl"),
            "mean_distance_to_goal": column_mean(rows, "distance_to_goal"),
            "mean_steps": column_mean(rows, "steps"),
            "mean_path_length": column_mean(rows, "path_length"),
            "mean_collisions": column_mean(rows, "collisions"),
        }


@dataclass
class FailureDiagnosisConfig:
    """``near_goal_distance``: a failed STOP this close (geodesic) to a goal view point was at a real goal [m]."""

    near_goal_distance: float = 1.0

    def __post_init__(self) -> None:
        if self.near_goal_distance < 0:
            raise ValueError(f"near_goal_distance={self.near_goal_distance} must be >= 0 [m]")


class FailureDiagnosis(EndOfEpisodeMeasure):
    def __init__(self, config: FailureDiagnosisConfig) -> None:
        self.config = config

    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        if outcome.metrics.success:
            return {"failure_reason": "", "agent_failure_reason": ""}
        reason = outcome.report.failure_reason or "unknown"
        corrected = reason
        if reason == "false_positive_stop" and outcome.metrics.distance_to_goal <= self.config.near_goal_distance:
            corrected = "stop_off_viewpoint"  # the right object, but the STOP was not within a view point's reach
        return {"failure_reason": corrected, "agent_failure_reason": reason}

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        counts = Counter(r.get("failure_reason") or "unknown" for r in rows if not r.get("success"))
        # every known reason, 0 when none failed so: runs compared side by side show 0, not a missing value
        merged = dict.fromkeys((*FAILURE_REASONS, "stop_off_viewpoint"), 0) | dict(counts)
        return {f"failures_{reason}": float(count) for reason, count in sorted(merged.items())}


class ModelUsage(EndOfEpisodeMeasure):
    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        return dict(outcome.telemetry.snapshot())

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        summary = {key: float(sum(float(r.get(key) or 0) for r in rows)) for key in TOTALLED_COLUMNS}
        total_steps = max(1, sum(int(r.get("steps") or 0) for r in rows))
        for key in sorted({k for r in rows for k in r if k.startswith("time_") and k.endswith("_s")}):
            module = key[len("time_") : -len("_s")]
            summary[f"ms_per_step_{module}"] = 1000.0 * sum(float(r.get(key) or 0) for r in rows) / total_steps
        for key in sorted({k for r in rows for k in r if k.startswith("fallback_")}):
            summary[key] = float(sum(int(r.get(key) or 0) for r in rows))
        return summary


CAPTION_VIEWS: dict[str, tuple[bool, Literal["seen", "floors"]]] = {
    "region_": (False, "seen"),  # the observed graph over the rooms holding an object node
    "floor_region_": (False, "floors"),  # the observed graph over every room of the floors holding one
    "imagined_region_": (True, "floors"),  # observed + predicted regions over the same rooms
}
"""Column prefix -> (predicted regions judged too, the rooms recall is over): the last two compare the graph
with and without imagination on the same rooms (the paper's prediction table)."""


def with_prefix(values: dict[str, Any], prefix: str) -> dict[str, Any]:
    return {prefix + key[len("region_"):]: value for key, value in values.items()}


def without_prefix(row: dict[str, Any], prefix: str) -> dict[str, Any]:
    return {"region_" + key[len(prefix):]: value for key, value in row.items() if key.startswith(prefix)}


class CaptionQuality(EndOfEpisodeMeasure):
    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        graph = outcome.report.scene_graph
        truth = outcome.env.ground_truth() if graph is not None else None
        if graph is None or not hasattr(truth, "room_at"):
            return {}
        from sgnav.scene_graph.quality import region_caption_quality

        columns: dict[str, Any] = {}
        for prefix, (predicted, rooms) in CAPTION_VIEWS.items():
            columns.update(with_prefix(region_caption_quality(graph, truth, predicted, rooms), prefix))
        return columns

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        from sgnav.scene_graph.quality import aggregate_caption_quality

        summary: dict[str, float] = {}
        for prefix in CAPTION_VIEWS:
            judged = [without_prefix(r, prefix) for r in rows if f"{prefix}n" in r]
            if judged:
                summary.update(with_prefix(aggregate_caption_quality(judged), prefix))
        return summary


class PredictionQuality(EndOfEpisodeMeasure):
    """How often the imagination was right: every predicted region dropped because its centre was observed,
    judged against the true room there. Columns ``predicted_judged``, ``predicted_correct@1`` (its top caption
    is the room's type), ``predicted_correct@2``; summary ``predicted_accuracy@1``, ``predicted_accuracy@2``."""

    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        truth = outcome.env.ground_truth()
        if not hasattr(truth, "room_at"):
            return {}
        counts = {"predicted_judged": 0, "predicted_correct@1": 0, "predicted_correct@2": 0}
        for prediction in outcome.report.retired_predictions:
            room = truth.room_at(np.asarray(prediction["center"]))
            if room is None:
                continue
            captions = list(prediction["caption"])
            counts["predicted_judged"] += 1
            counts["predicted_correct@1"] += int(captions[:1] == [room.type])
            counts["predicted_correct@2"] += int(room.type in captions[:2])
        return counts

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        judged = sum(int(r.get("predicted_judged") or 0) for r in rows)
        return {
            f"predicted_accuracy@{k}": sum(int(r.get(f"predicted_correct@{k}") or 0) for r in rows) / judged
            if judged else float("nan")
            for k in (1, 2)
        }


@dataclass
class VerifierQualityConfig:
    """``match_distance``: a candidate whose centre lies this close to a real goal object's box is one [m]."""

    match_distance: float = 0.75

    def __post_init__(self) -> None:
        if self.match_distance <= 0:
            raise ValueError(f"match_distance={self.match_distance} must be > 0 [m]")


def box_distance(point: np.ndarray, low: np.ndarray, high: np.ndarray) -> float:
    """Euclidean distance of a point to an axis-aligned box [m]; 0 inside."""
    return float(portable.norm(np.maximum(np.maximum(low - point, point - high), 0.0)))


class VerifierQuality(EndOfEpisodeMeasure):
    """The verifier judged against the ground truth: each candidate's last verdict, and whether a real object of
    the goal category lies at it. Columns ``verifier_tp`` (accepted, real), ``verifier_fp`` (accepted, not
    real), ``verifier_fn`` (real, not accepted), ``verifier_tn``; summary ``verifier_precision`` and
    ``verifier_recall`` (micro averages)."""

    def __init__(self, config: VerifierQualityConfig) -> None:
        self.config = config

    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        truth = outcome.env.ground_truth()
        if not hasattr(truth, "objects"):
            return {}
        goals = [o for o in truth.objects if o.category == outcome.episode.goal_category]
        last = {v["node_id"]: v for v in outcome.report.verdicts}  # the latest verdict of each candidate
        counts = dict.fromkeys(("verifier_tp", "verifier_fp", "verifier_fn", "verifier_tn"), 0)
        for verdict in last.values():
            point = np.asarray(verdict["position"])
            real = any(box_distance(point, o.bbox_min, o.bbox_max) <= self.config.match_distance for o in goals)
            accepted = verdict["decision"] == "accepted"
            counts["verifier_" + {(True, True): "tp", (True, False): "fp", (False, True): "fn", (False, False): "tn"}[
                (accepted, real)]] += 1
        return counts

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        total = {k: sum(int(r.get(k) or 0) for r in rows) for k in ("verifier_tp", "verifier_fp", "verifier_fn")}
        accepted, real = total["verifier_tp"] + total["verifier_fp"], total["verifier_tp"] + total["verifier_fn"]
        return {
            "verifier_precision": total["verifier_tp"] / accepted if accepted else float("nan"),
            "verifier_recall": total["verifier_tp"] / real if real else float("nan"),
        }


FLOOR_CHANGE_STAGES = ("never_saw_stair", "saw_never_tried", "tried_never_climbed", "climbed_not_found")
"""Where a failed cross-floor episode stopped short, in the order a floor change goes: no stair was ever
mapped; one was, and never attempted; attempts never completed a climb; a climb was made and the target still
not reached."""


def floor_change_stage(columns: dict[str, Any]) -> str:
    """The stage a failed cross-floor episode ended in (:data:`FLOOR_CHANGE_STAGES`), from the agent's stair
    counters (``stairs_seen``, ``stair_attempts``, ``stair_climbs``)."""
    if not columns.get("stairs_seen"):
        return "never_saw_stair"
    if not columns.get("stair_attempts"):
        return "saw_never_tried"
    if not columns.get("stair_climbs"):
        return "tried_never_climbed"
    return "climbed_not_found"


CLIMBED_KINDS = ("off_goal_floor", "late", "missed")
"""What a ``climbed_not_found`` failure did with its climbs (every strict cross-floor episode gets a 0/1 column
per kind, 1 for the kind of its failure): it ended on a floor without the goal category (came
back, or went on to the wrong floor); it ended on a goal floor it last climbed to with fewer than
:data:`LATE_STEPS` steps left; it ended on a goal floor with more time than that and did not find the target."""

LATE_STEPS = 100
"""[steps] left after the last climb below which a search of the floor reached counts as too late: about what the
default's successes spend on their goal floor after the climb (90-110 steps at the median on val and test)."""


def climbed_kind(columns: dict[str, Any], goal_on_final_floor: int, max_steps: int) -> str:
    """The :data:`CLIMBED_KINDS` of a ``climbed_not_found`` failure, from the env's ``goal_on_final_floor`` and
    the agent's ``last_climb_step``."""
    if not goal_on_final_floor:
        return "off_goal_floor"
    return "late" if max_steps - int(columns["last_climb_step"]) < LATE_STEPS else "missed"


class FloorChangeStage(EndOfEpisodeMeasure):
    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        extra = outcome.metrics.extra
        strict_cross_floor = extra.get("cross_floor") and extra.get("goal_on_start_floor") == 0  # known to be
        columns = outcome.report.columns
        if not strict_cross_floor or "stairs_seen" not in columns:
            return {}  # a same-floor episode, or an agent without stair counters
        stage = "reached_goal" if outcome.metrics.success else floor_change_stage(columns)
        row = {"floor_change_stage": stage} | {f"stage_{name}": int(stage == name) for name in FLOOR_CHANGE_STAGES}
        if "goal_on_final_floor" in extra and "last_climb_step" in columns:
            kind = None
            if stage == "climbed_not_found":
                kind = climbed_kind(columns, extra["goal_on_final_floor"], outcome.episode.max_steps)
            row |= {f"stage_climbed_{name}": int(kind == name) for name in CLIMBED_KINDS}
        return row

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        staged = [r["floor_change_stage"] for r in rows if r.get("floor_change_stage")]
        if not staged:
            return {}
        counts = Counter(staged)
        out = {f"floor_stage_{name}": float(counts[name]) for name in (*FLOOR_CHANGE_STAGES, "reached_goal")}
        if any(f"stage_climbed_{CLIMBED_KINDS[0]}" in r for r in rows):
            out |= {f"floor_stage_climbed_{name}": float(sum(int(r.get(f"stage_climbed_{name}") or 0) for r in rows))
                    for name in CLIMBED_KINDS}
        return out


class AgentReportColumns(EndOfEpisodeMeasure):
    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        return dict(outcome.report.columns)

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        return {}


@hookimpl
def sgnav_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(kind="measure", name="habitat", factory=lambda c, ctx: HabitatMeasure(), schema=NoParameters,
                      description="success, SPL, SoftSPL, distances, steps (habitat-lab definitions)"),
        ComponentSpec(kind="measure", name="failure_diagnosis", factory=lambda c, ctx: FailureDiagnosis(c),
                      schema=FailureDiagnosisConfig,
                      description="why a failed episode failed: the agent's diagnosis, corrected by the env's verdict"),
        ComponentSpec(kind="measure", name="model_usage", factory=lambda c, ctx: ModelUsage(), schema=NoParameters,
                      description="time per module, model calls, tokens, cost, fallbacks"),
        ComponentSpec(kind="measure", name="caption_quality", factory=lambda c, ctx: CaptionQuality(),
                      schema=NoParameters, description="region caption R@K / P@K against the env's ground truth"),
        ComponentSpec(kind="measure", name="prediction_quality", factory=lambda c, ctx: PredictionQuality(),
                      schema=NoParameters,
                      description="how often a predicted region's room type was right once its area was observed"),
        ComponentSpec(kind="measure", name="verifier_quality", factory=lambda c, ctx: VerifierQuality(c),
                      schema=VerifierQualityConfig,
                      description="the verifier's precision and recall against the env's ground truth"),
        ComponentSpec(kind="measure", name="agent_report", factory=lambda c, ctx: AgentReportColumns(),
                      schema=NoParameters, description="the agent's own counters (stop reason, give-ups, ...)"),
        ComponentSpec(kind="measure", name="floor_change_stage", factory=lambda c, ctx: FloorChangeStage(),
                      schema=NoParameters,
                      description="the stage a failed cross-floor episode ended in (never saw a stair, ...)"),
    ]
