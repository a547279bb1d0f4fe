"""Episode pictures and videos: the ``pictures`` measure, and ``sgnav episode RUN_DIR EPISODE_ID``.

The measure draws the first ``artifact_episodes`` episodes of a job (the same episodes whose scene graph and BEV
images the agent saves) into ``<run_dir>/artifacts/<episode_id>/``, which the tracker logs to MLflow:

- ``episode.png``: a panel per floor the agent mapped (titled with the env's floor numbers, those of the row's
  ``start_floor`` and ``final_floor``), with its trajectory, scene graph, imagined and retired regions, the
  stairs, the frontiers it chose with their gains, the start and the goal, under a legend
  (:mod:`sgnav.episode_pictures`);
- ``episode.gif``: the first-person RGB frame beside the map as it grew, step by step.

It is a measure, like habitat-lab's top-down map, because a measure sees what a picture needs and the agent
must not: every step's observation (``update``), and at the end the agent's report (maps, graph, decisions) and
the env's ground truth (the goal objects, the start, the stairs and the floors' heights; envs whose ground truth
has ``goals`` with ``position`` and ``view_points``, an ``episode.start_position``, ``stairs`` with ``bottom``,
``top``, ``bbox_min``, ``bbox_max``, ``from_floor`` and ``to_floor``, and ``floors`` with ``index`` and
``base_height``, as ``proc_house``'s; what one lacks is left out). An agent that reports no maps
(``EpisodeReport.floors``) gets no picture. It adds no column to the results.

``sgnav episode RUN_DIR EPISODE_ID`` draws one episode of a finished run after the fact (:mod:`sgnav.replay`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sgnav import ComponentSpec, hookimpl
from sgnav.episode_pictures import (
    GoalObject,
    StairMarker,
    Trace,
    TraceStep,
    draw_episode,
    floor_numbers,
    save_picture,
    video_frames,
    write_video,
)
from sgnav.interfaces import EpisodeOutcome
from sgnav.types import Action, EpisodeInfo, Observation

PICTURE_FILE = "episode.png"
VIDEO_FILE = "episode.gif"


@dataclass
class PicturesConfig:
    """``measures.pictures``: what the first ``artifact_episodes`` episodes of a job draw.

    Attributes:
        picture: write ``episode.png``.
        video: write ``episode.gif`` (keeps every step's RGB frame of the episode in memory meanwhile).
        scale: pixels per map cell of the picture.
        video_height: height of the video [pixels].
        video_fps: frames per second of the video.
        video_stride: one video frame every this many steps.
    """

    picture: bool = True
    video: bool = True
    scale: int = 2
    video_height: int = 240
    video_fps: float = 8.0
    video_stride: int = 1

    def __post_init__(self) -> None:
        if not 1 <= self.scale <= 8:
            raise ValueError(f"scale={self.scale} must be 1 to 8 [pixels per cell]")
        if not 64 <= self.video_height <= 1080:
            raise ValueError(f"video_height={self.video_height} must be 64 to 1080 [pixels]")
        if not 0 < self.video_fps <= 60:
            raise ValueError(f"video_fps={self.video_fps} must be > 0 and <= 60")
        if self.video_stride < 1:
            raise ValueError(f"video_stride={self.video_stride} must be >= 1 [steps]")


def pictured_episodes(ctx: Any) -> set[str]:
    """The ids of the job's first ``artifact_episodes`` episodes, in the runner's order."""
    from sgnav.runner import run_settings, select_episodes

    settings = run_settings(ctx.config)
    if ctx.env is None or settings.artifact_episodes == 0:
        return set()
    episodes = select_episodes(ctx.env.episodes(), settings.episodes)
    return {e.episode_id for e in episodes[: settings.artifact_episodes]}


def goal_objects(truth: Any) -> list[GoalObject]:
    """The episode's goal objects from the env's ground truth (none when it does not list them)."""
    return [GoalObject(np.asarray(g.position, dtype=float), np.asarray(g.view_points, dtype=float).reshape(-1, 3))
            for g in getattr(truth, "goals", None) or []]


def stair_markers(truth: Any) -> list[StairMarker]:
    """The flights of stairs of the env's ground truth (none when it does not list them), their width [m] the
    extent of their box across the flight."""
    markers = []
    for stair in getattr(truth, "stairs", None) or []:
        bottom, top = np.asarray(stair.bottom, dtype=float), np.asarray(stair.top, dtype=float)
        extent = np.asarray(stair.bbox_max, dtype=float) - np.asarray(stair.bbox_min, dtype=float)
        along_x = abs(top[0] - bottom[0]) >= abs(top[2] - bottom[2])
        markers.append(StairMarker(bottom, top, float(extent[2] if along_x else extent[0]),
                                   int(stair.from_floor), int(stair.to_floor)))
    return markers


def floor_levels(truth: Any) -> list[tuple[int, float]]:
    """(number, base height [m]) of the env's floors, as its result rows number them (none when unknown)."""
    return [(int(f.index), float(f.base_height)) for f in getattr(truth, "floors", None) or []]


def start_position(truth: Any) -> tuple[float, float, float] | None:
    start = getattr(getattr(truth, "episode", None), "start_position", None)
    return None if start is None else (float(start[0]), float(start[1]), float(start[2]))


def title_lines(outcome: EpisodeOutcome) -> list[str]:
    episode, metrics, report = outcome.episode, outcome.metrics, outcome.report
    verdict = "success" if metrics.success else f"failure ({report.failure_reason})"
    return [
        f"{episode.episode_id} in {episode.scene_id}: find {episode.goal_category}",
        f"{verdict} after {metrics.steps} steps; SPL {metrics.spl:.3f}, SoftSPL {metrics.soft_spl:.3f}, "
        f"distance to goal {metrics.distance_to_goal:.2f} m, path {metrics.path_length:.2f} m, "
        f"stop reason {report.columns.get('stop_reason', '-')}",
    ]


class EpisodePictures:
    """The ``pictures`` measure (see the module docstring)."""

    def __init__(self, config: PicturesConfig, ctx: Any) -> None:
        self.config = config
        self.ctx = ctx
        self.pictured = pictured_episodes(ctx)
        self.trace: Trace | None = None

    def reset(self, episode: EpisodeInfo) -> None:
        self.trace = Trace() if episode.episode_id in self.pictured else None

    def update(self, action: Action, observation: Observation) -> None:
        if self.trace is None:
            return
        pose = observation.pose
        rgb = observation.rgb.copy() if self.config.video else None
        position = (float(pose.position[0]), float(pose.position[1]), float(pose.position[2]))
        self.trace.steps.append(TraceStep(observation.step, position, float(pose.yaw), action.name.lower(), rgb))

    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        trace, self.trace = self.trace, None  # the frames are not kept past the episode
        if trace is None or not outcome.report.floors:
            return {}
        truth = outcome.env.ground_truth()
        trace.start = start_position(truth)
        goals = goal_objects(truth)
        directory = Path(self.ctx.artifacts_dir) / outcome.episode.episode_id
        directory.mkdir(parents=True, exist_ok=True)
        if self.config.picture:
            start_floor = outcome.metrics.extra.get("start_floor")
            numbers = floor_numbers(outcome.report.floors, floor_levels(truth),
                                    None if start_floor is None else int(start_floor))
            picture = draw_episode(outcome.report, trace, goals, title_lines(outcome), self.config.scale,
                                   stair_markers(truth), numbers)
            save_picture(picture, directory / PICTURE_FILE)
        if self.config.video:
            frames = video_frames(outcome.report, trace, goals, self.config.video_height, self.config.video_stride)
            write_video(directory / VIDEO_FILE, frames, self.config.video_fps)
        return {}

    def summary(self, rows: Sequence[dict[str, Any]]) -> dict[str, float]:
        return {}


def run_episode_command(args: list[str]) -> int:
    from sgnav.replay import replay_episode

    parser = argparse.ArgumentParser(
        prog="sgnav episode",
        description="Re-run one episode of a finished run from its saved config and draw its picture and video "
                    "(agent.prediction.mode is forced to sync, tracking is off).",
    )
    parser.add_argument("run_dir", type=Path, help="the run's directory (runs/<name>/<overrides>)")
    parser.add_argument("episode_id", help="an episode id of the run (its results.jsonl lists them)")
    parser.add_argument("--out", type=Path, help="where the files go (default RUN_DIR/episodes/EPISODE_ID)")
    parser.add_argument("--no-video", action="store_true", help="draw the picture only")
    options = parser.parse_args(args)
    out = options.out or options.run_dir / "episodes" / options.episode_id
    replay = replay_episode(options.run_dir, options.episode_id, out, video=not options.no_video)
    for path in replay.files:
        print(path)
    if replay.recorded is None:
        print(f"sgnav: {options.episode_id} has no recorded row in {options.run_dir}: nothing to compare")
    elif replay.differences:
        print(f"sgnav: the re-run differs from the recorded episode: {'; '.join(replay.differences)}"
              f"{replay.async_note}")
    else:
        print("sgnav: the re-run reproduces the recorded episode (" + ", ".join(replay.compared) + ")")
    return 0


@hookimpl
def sgnav_register_components() -> list[ComponentSpec]:
    return [
        ComponentSpec(kind="measure", name="pictures", factory=EpisodePictures, schema=PicturesConfig,
                      description="a PNG and a GIF video of the first artifact_episodes episodes (artifacts/)"),
    ]


@hookimpl
def sgnav_register_commands():
    from sgnav.commands import Command

    return [Command("episode", "re-run one episode of a finished run and draw its picture and video",
                    run_episode_command)]
