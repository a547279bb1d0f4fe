"""What an episode's picture and video cost (run by hand, never in tests).

    python benchmarks/bench_pictures.py                      # 3 episodes on each of env.seed=0 and 1
    python benchmarks/bench_pictures.py --episodes 5 --seeds 0 1 2
    python benchmarks/bench_pictures.py --quick              # smoke run: 1 episode of 25 steps, a 1-house env

Runs the default experiment (``sgnav`` with its default config) on ``proc_house`` val episodes, recording each
episode as the ``pictures`` measure does, then times, per episode: drawing and saving ``episode.png``, building
and writing ``episode.gif``; per step: the world model's stamping of newly explored cells (which every episode
pays, pictured or not) and the measure's recording of the step. Prints medians over the episodes, with the
episode's own wall time for the ratio, and the GIF's size.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from timing_table import print_timing_table

from sgnav.episode_pictures import draw_episode, video_frames, write_video
from sgnav.interfaces import EpisodeOutcome
from sgnav_plugins.pictures import EpisodePictures, goal_objects, start_position, title_lines


class RecordingPictures(EpisodePictures):
    """The ``pictures`` measure, keeping what it would draw instead of drawing it."""

    recorded: list[tuple[EpisodeOutcome, Any, Any]] = []  # (outcome, trace, goal objects) per episode

    def update(self, action: Any, observation: Any) -> None:
        started = time.perf_counter()
        super().update(action, observation)
        TIMES["record step"].append(time.perf_counter() - started)

    def metrics(self, outcome: EpisodeOutcome) -> dict[str, Any]:
        trace, self.trace = self.trace, None
        truth = outcome.env.ground_truth()
        trace.start = start_position(truth)
        self.recorded.append((outcome, trace, goal_objects(truth)))
        return {}


TIMES: dict[str, list[float]] = {"stamp explored (per step)": [], "record step": []}
QUICK_ENV = ["env.num_houses=1", "env.episodes_per_house=1", "env.max_steps=25"]


def default_config(seed: int, episodes: int, overrides: Sequence[str] = ()) -> dict[str, Any]:
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from sgnav.cli import find_config_dir, register_resolvers, store_plugin_defaults
    from sgnav.registry import default_registry

    config_dir = find_config_dir()
    store_plugin_defaults(default_registry(), config_dir)
    register_resolvers()
    with initialize_config_dir(str(config_dir), version_base="1.3"):
        cfg = compose("config", overrides=[f"env.seed={seed}", f"artifact_episodes={episodes}",
                                           "agent.prediction.mode=sync", "tracking=none", *overrides])
    config = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(config, dict)
    return config


def record(seed: int, episodes: int, run_dir: Path, overrides: Sequence[str] = ()) -> list[float]:
    """Run the first ``episodes`` episodes of house set ``seed``; returns their wall times [s]."""
    from sgnav.context import BuildContext
    from sgnav.registry import default_registry
    from sgnav.runner import run_episode

    ctx = BuildContext(default_registry(), default_config(seed, episodes, overrides), run_dir)
    ctx.env = ctx.build("env")
    agent = ctx.build("agent")
    stamp = agent.world._stamp_explored

    def timed_stamp(observation: Any) -> None:
        started = time.perf_counter()
        stamp(observation)
        TIMES["stamp explored (per step)"].append(time.perf_counter() - started)

    agent.world._stamp_explored = timed_stamp
    measures = [(name, m) for name, m in ctx.build_measures() if name != "pictures"]
    config = next(config for spec, config in ctx.measure_configs() if spec.name == "pictures")
    measures.append(("pictures", RecordingPictures(config, ctx)))
    walls = []
    for episode in ctx.env.episodes()[:episodes]:
        row = run_episode(ctx.env, agent, measures, episode, ctx.telemetry)
        walls.append(row["wall_time_s"])
    ctx.env.close()
    return walls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3, help="episodes per house set")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="house sets (env.seed)")
    parser.add_argument("--quick", action="store_true",
                        help="smoke run at tiny sizes: 1 episode of 25 steps of a 1-house env, env.seed=0")
    args = parser.parse_args()
    overrides: list[str] = []
    if args.quick:
        args.episodes, args.seeds, overrides = 1, [0], QUICK_ENV
    walls: list[float] = []
    per_episode: dict[str, list[float]] = {"picture (draw + PNG)": [], "video (frames + GIF)": []}
    frame_times, sizes, steps = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            walls += record(seed, args.episodes, Path(tmp) / f"seed{seed}", overrides)
        for number, (outcome, trace, goals) in enumerate(RecordingPictures.recorded):
            started = time.perf_counter()
            draw_episode(outcome.report, trace, goals, title_lines(outcome)).save(Path(tmp) / f"{number}.png")
            per_episode["picture (draw + PNG)"].append(time.perf_counter() - started)
            started = time.perf_counter()
            gif = Path(tmp) / f"{number}.gif"
            frames = write_video(gif, video_frames(outcome.report, trace, goals), fps=8.0)
            elapsed = time.perf_counter() - started
            per_episode["video (frames + GIF)"].append(elapsed)
            frame_times.append(elapsed / max(1, frames))
            sizes.append(gif.stat().st_size / 1e6)
            steps.append(len(trace.steps))
    print(f"\n{len(walls)} episodes (house sets env.seed={' '.join(map(str, args.seeds))}), "
          f"median {np.median(steps):.0f} steps, median episode wall time {np.median(walls):.1f} s")
    print_timing_table({**per_episode, "video frame": frame_times, **TIMES}, {}, "operation")
    for name, values in per_episode.items():
        print(f"{name}: {np.median(values) / np.median(walls):.1%} of the median episode's wall time")
    print(f"GIF size: median {np.median(sizes):.1f} MB, max {np.max(sizes):.1f} MB")


if __name__ == "__main__":
    main()
