"""Episode pictures and videos: the map's growth the agent records, the drawing, the ``pictures`` measure in a
tracked job (PNG and GIF logged to MLflow), and ``sgnav episode`` re-running an episode of a finished run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from sgnav.context import BuildContext
from sgnav.episode_pictures import (
    FRONTIER,
    GOAL,
    HEADER,
    TRAJECTORY,
    GoalObject,
    Trace,
    TraceStep,
    chosen_frontiers,
    draw_episode,
    panel_window,
    video_frames,
    write_video,
)
from sgnav.grid import GridSpec
from sgnav.interfaces import EpisodeReport, MappedFloor
from sgnav.registry import load_registry
from sgnav.scene_graph.bev import FREE, BevFrame
from sgnav.testing import BoxWorld, BoxWorldEnv, room
from sgnav.types import Pose
from tests.conftest import run_sgnav

GRID = GridSpec(0.05, 0.0, 0.0, (120, 120))


def decision(step: int, cell: tuple[int, int], exploitation: float = 0.4, exploration: float = 0.1) -> dict:
    return {"step": step, "floor": 0, "chosen": 0, "candidates": [
        {"cell": list(cell), "distance": 1.0, "exploitation_gain": exploitation, "exploration_gain": exploration}]}


def corridor_episode(steps: int = 30) -> tuple[EpisodeReport, Trace]:
    """An agent walking +x along a corridor (rows 50-70) that it explores one column per step."""
    explored = np.zeros(GRID.shape, bool)
    explored[50:70, 20 : 20 + 2 * steps] = True
    explored_step = np.full(GRID.shape, -1, np.int32)
    columns = np.arange(GRID.shape[1])
    explored_step[50:70] = np.where((columns >= 20) & (columns < 20 + 2 * steps), (columns - 20) // 2, -1)
    occupancy = np.zeros(GRID.shape, bool)
    occupancy[50, 20 : 20 + 2 * steps] = True  # the corridor's wall
    floor = MappedFloor(0, 0.0, GRID, explored, occupancy, explored_step)
    rgb = np.full((30, 40, 3), 90, np.uint8)
    trace = Trace(start=(1.0, 0.0, 3.0), steps=[
        TraceStep(t, (1.0 + 0.05 * t, 0.0, 3.0), -np.pi / 2, "move_forward", rgb) for t in range(1, steps + 1)])
    decisions = [decision(1, (60, 80)), decision(2, (61, 81)), decision(10, (60, 40), 0.1, 0.3)]
    return EpisodeReport("", {"stop_reason": "target"}, decisions=decisions, floors=[floor]), trace


def test_explored_steps_replay_the_map_as_it_grew(tmp_path):
    env = BoxWorldEnv(BoxWorld(room(5.0, 4.0)), Pose((1.5, 0.0, 1.5), 0.0), goal_category="bed", max_steps=40)
    # The geometric agent: the appendix's stair procedure, so no score has to rate the floors.
    config = {"agent": {"name": "sgnav", "build_scene_graph": False, "stairs": {"strategy": "exhaust"}},
              "detector": {"name": "sim_semantic"},
              "planner": {"name": "fmm"}, "fusion": {"name": "nearest"}, "verifier": {"name": "none"},
              "predictor": {"name": "none"}}
    agent = BuildContext(load_registry(), config, tmp_path, env=env).build("agent")
    obs = env.reset()
    agent.reset(env.episode, obs)
    seen = {}
    while not obs.done:
        action = agent.act(obs)
        seen[obs.step] = agent.world.active_floor.explored.copy()
        obs = env.step(action)
    (floor,) = agent.episode_report().floors
    assert len(seen) > 10 and seen[max(seen)].sum() > seen[0].sum()  # the map grew
    for step, explored in seen.items():
        assert np.array_equal((floor.explored_step >= 0) & (floor.explored_step <= step), explored), step


def test_chosen_frontiers_merge_a_drifting_waypoint():
    report, _ = corridor_episode()
    first, second = chosen_frontiers(report.decisions, GRID.resolution)
    assert (first.number, first.step, first.cell, first.exploitation_gain) == (1, 1, (60, 80), 0.4)
    assert (second.number, second.step, second.cell, second.exploration_gain) == (2, 10, (60, 40), 0.3)


def test_picture_marks_the_trajectory_goal_and_chosen_frontiers():
    report, trace = corridor_episode()
    goal = GoalObject(np.array([4.0, 0.5, 3.5]), np.array([[3.8, 0.0, 3.2], [4.2, 0.0, 3.2]]))
    picture = np.asarray(draw_episode(report, trace, [goal], ["a title"], scale=2))
    window = panel_window(report.floors[0], [*trace.positions(), goal.center])
    frame = BevFrame(GRID, window, 2)

    def colour_near(x: float, z: float, colour: tuple[int, int, int], radius: int = 5) -> bool:
        px, py = frame.to_pixel(x, z)
        patch = picture[int(py) + HEADER - radius : int(py) + HEADER + radius, int(px) - radius : int(px) + radius]
        return bool((patch == colour).all(axis=-1).any())

    assert colour_near(1.5, 3.0, TRAJECTORY) and not colour_near(1.5, 3.6, TRAJECTORY)
    assert colour_near(4.0, 3.5, GOAL)
    x, z = GRID.cell_to_world(60, 40)
    assert colour_near(float(x), float(z), FRONTIER)
    assert picture.shape[1] >= 640 and picture.shape[0] > window[2] - window[0]


def test_each_mapped_floor_gets_its_panel_with_its_part_of_the_trajectory():
    report, trace = corridor_episode(30)
    ground = report.floors[0]
    upstairs = MappedFloor(1, 3.0, GRID, ground.explored, ground.occupancy, ground.explored_step + 15)
    report.floors.append(upstairs)
    trace.steps[15:] = [TraceStep(s.step, (s.position[0], 3.0, s.position[2]), s.yaw, s.action, s.rgb)
                        for s in trace.steps[15:]]
    picture = np.asarray(draw_episode(report, trace))
    positions = trace.positions()
    ground_width = 2 * np.diff(panel_window(ground, positions[:16])[1::2])[0]  # scale 2
    upstairs_width = 2 * np.diff(panel_window(upstairs, positions[16:])[1::2])[0]
    trajectory = (picture == TRAJECTORY).all(axis=-1)
    assert trajectory[:, :ground_width].any() and trajectory[:, ground_width + 10 :].any()
    assert picture.shape[1] >= ground_width + 10 + upstairs_width
    frames = list(video_frames(report, trace, height=120))
    assert len({f.shape for f in frames}) == 1  # one size, whichever floor a frame shows


def test_video_frames_show_the_map_as_it_grew(tmp_path):
    report, trace = corridor_episode(30)
    frames = list(video_frames(report, trace, height=120, stride=2))
    assert len(frames) == 15 and len({f.shape for f in frames}) == 1 and frames[0].shape[0] == 120
    camera_width = 160  # 40 x 30 frames scaled to 120 high
    free = [int((f[:, camera_width:] == FREE).all(axis=-1).sum()) for f in frames]
    assert all(a < b for a, b in zip(free, free[1:]))
    assert write_video(tmp_path / "episode.gif", iter(frames), fps=8) == 15
    with Image.open(tmp_path / "episode.gif") as gif:
        assert gif.n_frames == 15 and gif.size == (frames[0].shape[1], 120) and gif.info["loop"] == 0


# -- a tracked job, and ``sgnav episode`` ------------------------------------------------------------------

JOB = ["env.num_houses=1", "env.episodes_per_house=1", "env.max_steps=60", "artifact_episodes=1",
       "agent.prediction.mode=sync"]


@pytest.fixture(scope="module")
def tracked_job(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("pictures")
    result = run_sgnav([*JOB, f"tracking.uri=sqlite:///{workdir}/mlflow.db", f"hydra.run.dir={workdir}/run"], workdir,
                       SGNAV_PLUGINS="")
    assert result.returncode == 0, result.stderr[-3000:]
    row = json.loads((workdir / "run" / "results.jsonl").read_text().splitlines()[0])
    return workdir, row


def test_episode_picture_and_video_are_logged_as_mlflow_artifacts(tracked_job, tmp_path):
    from mlflow.tracking import MlflowClient

    workdir, row = tracked_job
    client = MlflowClient(tracking_uri=f"sqlite:///{workdir}/mlflow.db")
    (run,) = client.search_runs([e.experiment_id for e in client.search_experiments()])
    folder = f"artifacts/{row['episode_id']}"
    logged = {Path(f.path).name for f in client.list_artifacts(run.info.run_id, folder)}
    assert {"episode.png", "episode.gif", "decisions.json", "bev_floor0.png"} <= logged
    gif = client.download_artifacts(run.info.run_id, f"{folder}/episode.gif", str(tmp_path))
    with Image.open(gif) as video:
        assert video.n_frames == row["steps"]  # a frame per step
    png = client.download_artifacts(run.info.run_id, f"{folder}/episode.png", str(tmp_path))
    with Image.open(png) as picture:
        assert picture.format == "PNG" and picture.width >= 640


def test_sgnav_episode_redraws_an_episode_of_a_finished_run(tracked_job, tmp_path):
    workdir, row = tracked_job
    result = run_sgnav(["episode", str(workdir / "run"), row["episode_id"], "--out", str(tmp_path / "out")], workdir,
                       SGNAV_PLUGINS="")
    assert result.returncode == 0, result.stderr[-3000:]
    assert "the re-run reproduces the recorded episode (steps, path_length, success, spl" in result.stdout
    assert {"episode.png", "episode.gif", "decisions.json", "row.json"} <= {p.name for p in (tmp_path / "out").iterdir()}
    rerun = json.loads((tmp_path / "out" / "row.json").read_text())
    assert (rerun["steps"], rerun["path_length"], rerun["spl"]) == (row["steps"], row["path_length"], row["spl"])
    recorded = Image.open(workdir / "run" / "artifacts" / row["episode_id"] / "episode.png")
    assert np.array_equal(np.asarray(Image.open(tmp_path / "out" / "episode.png")), np.asarray(recorded))
    assert not (workdir / "run" / "episodes").exists()  # --out given: the run directory is left alone


def test_sgnav_episode_mistakes_are_one_line(tracked_job, tmp_path):
    workdir, _ = tracked_job
    unknown = run_sgnav(["episode", str(workdir / "run"), "val_9_9999_99"], workdir, SGNAV_PLUGINS="")
    assert unknown.returncode == 2 and "Traceback" not in unknown.stderr
    assert unknown.stderr.strip().splitlines()[-1].startswith("sgnav: error: episode 'val_9_9999_99' is not")
    not_a_run = run_sgnav(["episode", str(tmp_path), "x"], workdir, SGNAV_PLUGINS="")
    assert not_a_run.returncode == 2 and "no saved config" in not_a_run.stderr
