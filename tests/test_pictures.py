"""Episode pictures and videos: the map's growth the agent records, the drawing, the ``pictures`` measure in a
tracked job (PNG and GIF logged to MLflow), and ``sgnav episode`` re-running an episode of a finished run."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image, ImageDraw, ImageFont

from sgnav.context import BuildContext
from sgnav.episode_pictures import (
    FRONTIER,
    FRONTIER_LINES,
    GOAL,
    HEADER,
    LINE,
    REGION,
    STAIRS,
    TRAJECTORY,
    GoalObject,
    LabelPlacer,
    StairMarker,
    Trace,
    TraceStep,
    chosen_frontiers,
    draw_episode,
    floor_numbers,
    overlaps,
    panel_window,
    picture_layout,
    video_frames,
    write_video,
)
from sgnav.grid import GridSpec
from sgnav.interfaces import EpisodeReport, MappedFloor
from sgnav.registry import load_registry
from sgnav.scene_graph.bev import FREE, OBSTACLE, UNEXPLORED, BevFrame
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


# -- reading the picture: legend, stairs, floor numbers, labels, the frontier list ---------------------------


class FurnishedGraph:
    """A scene graph as the picture reads it: two regions over a crowd of objects in one corner of the corridor."""

    def __init__(self, objects: int = 24) -> None:
        rng = np.random.default_rng(0)
        centres = np.column_stack([1.2 + 3.8 * rng.random(objects), np.zeros(objects), 2.6 + 0.8 * rng.random(objects)])
        self.grids = {0: GRID}
        self.objects = {i: SimpleNamespace(floor=0, center=c, category=f"chair_{i}") for i, c in enumerate(centres)}
        self.regions = [SimpleNamespace(region_id=k, label=label, object_ids=tuple(range(k, objects, 2)),
                                        center=np.array([2.0 + 2 * k, 0.0, 3.0]),  # (x = column, y = row) cells:
                                        grid_bbox=np.array([[24.0, 52.0], [100.0, 52.0], [100.0, 68.0], [24.0, 68.0]]))
                        for k, label in enumerate(["living room", "dining room"])]
        self.predicted: dict = {}

    def regions_on(self, floor: int) -> list:
        return self.regions if floor == 0 else []


def two_floor_episode() -> tuple[EpisodeReport, Trace]:
    """The corridor walked on the floor the agent started on (y = 3 m, the env's floor 1), the second half one
    floor down (y = 0 m, the env's floor 0): the agent's indices 0 and 1 are the env's 1 and 0."""
    report, trace = corridor_episode(30)
    start = report.floors[0]
    report.floors[0] = MappedFloor(0, 3.0, GRID, start.explored, start.occupancy, start.explored_step)
    report.floors.append(MappedFloor(1, 0.0, GRID, start.explored, start.occupancy, start.explored_step + 15))
    trace.start = (1.0, 3.0, 3.0)
    trace.steps[:15] = [TraceStep(s.step, (s.position[0], 3.0, s.position[2]), s.yaw, s.action, s.rgb)
                        for s in trace.steps[:15]]
    report.decisions.append({**decision(20, (55, 70)), "floor": 1})
    return report, trace


def test_label_placer_moves_a_label_off_another_and_skips_one_with_no_room():
    picture = Image.new("RGB", (200, 100))
    draw, font = ImageDraw.Draw(picture), ImageFont.load_default(size=12)
    placer = LabelPlacer(picture.size)
    first = placer.place(draw, (100, 50), "bedroom", font, (255, 0, 0), radius=3)
    second = placer.place(draw, (100, 50), "bedroom", font, (255, 0, 0), radius=3)
    assert first is not None and second is not None and not overlaps(first.box, second.box)
    assert second.box[2] <= 100 - 3  # moved to the point's left
    for _ in range(8):
        placer.place(draw, (100, 50), "bedroom", font, (255, 0, 0), radius=3)
    boxes = [label.box for label in placer.placed]
    assert 4 <= len(boxes) < 10 and len(placer.skipped) == 10 - len(boxes)  # around it until no room is left
    assert all(not overlaps(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])


def test_labels_of_a_furnished_room_do_not_overlap():
    report, trace = corridor_episode(50)
    report.scene_graph = FurnishedGraph(objects=24)
    picture = draw_episode(report, trace)
    (panel,) = picture_layout(picture).panels
    boxes = [label.box for label in panel.labels]
    texts = [label.text for label in panel.labels]
    assert "R0 living room" in texts and "R1 dining room" in texts and "1" in texts  # regions, frontiers first
    assert sum(t.startswith("chair_") for t in texts) >= 3 and panel.skipped  # crowded: some names left out
    assert all(not overlaps(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])
    assert all(panel.box[0] <= b[0] and b[2] <= panel.box[2] and HEADER <= b[1] and b[3] <= panel.box[3]
               for b in boxes)


def test_the_legend_names_unknown_obstacle_region_outline_and_stairs_in_distinct_colours():
    report, trace = corridor_episode()
    report.scene_graph = FurnishedGraph(objects=4)
    picture = draw_episode(report, trace)
    pixels = np.asarray(picture)
    layout = picture_layout(picture)
    legend = {entry: (colour, box) for entry, colour, box in layout.legend}
    wanted = {"unknown": UNEXPLORED, "obstacle": OBSTACLE, "region outline": REGION, "stairs": STAIRS}
    for entry, colour in wanted.items():
        assert legend[entry][0] == colour
        left, top, right, bottom = (int(v) for v in legend[entry][1])
        swatch = pixels[top + 1 : bottom, left + 1 : right]  # inside its frame
        assert swatch.size and (swatch == colour).all(), entry
        assert top >= layout.panels[0].box[3]  # under the panels
    assert np.abs(np.subtract(REGION, UNEXPLORED)).sum() > 150  # a region's outline reads on unknown space
    panel = pixels[HEADER : layout.panels[0].box[3]]
    assert (panel == REGION).all(axis=-1).sum() > 50 and not (panel == (0, 0, 0)).all(axis=-1).any()


def test_stairs_are_marked_on_both_floors_they_join_with_the_rows_floor_numbers():
    report, trace = two_floor_episode()
    stair = StairMarker(np.array([2.0, 0.0, 3.0]), np.array([3.5, 3.0, 3.0]), 0.9, from_floor=0, to_floor=1)
    picture = draw_episode(report, trace, stairs=[stair], numbers={0: 1, 1: 0})
    pixels = np.asarray(picture)
    upper, lower = picture_layout(picture).panels
    for panel, text in ((upper, "stairs down to floor 0"), (lower, "stairs up to floor 1")):
        assert text in [label.text for label in panel.labels]
        left, _, right, bottom = (int(v) for v in panel.box)
        assert (pixels[HEADER:bottom, left:right] == STAIRS).all(axis=-1).sum() > 100
    unmarked = np.asarray(draw_episode(report, trace, numbers={0: 1, 1: 0}))
    assert not (unmarked == STAIRS).all(axis=-1)[: upper.box[3]].any()


def test_floor_numbers_follow_the_env_as_the_rows_start_floor_does():
    report, trace = two_floor_episode()  # started on the env's floor 1 (y = 3 m), ended on its floor 0
    floors = report.floors
    assert floor_numbers(floors, [(0, 0.0), (1, 3.0), (2, 6.0)]) == {0: 1, 1: 0}
    assert floor_numbers(floors, start_floor=1) == {0: 1, 1: 0}  # no heights: the start floor's number
    assert floor_numbers(floors) == {0: 0, 1: 1}  # nothing known: the agent's indices
    layout = picture_layout(draw_episode(report, trace, numbers=floor_numbers(floors, start_floor=1)))
    assert [p.title for p in layout.panels] == ["floor 1 (start; y = 3.00 m)", "floor 0 (end; y = 0.00 m)"]
    assert any("floor 0, S_s" in line for line in layout.lines)  # the frontier chosen downstairs
    last = trace.steps[-1]
    trace.steps[-1] = TraceStep(last.step, (last.position[0], 1.5, last.position[2]), last.yaw, last.action)
    layout = picture_layout(draw_episode(report, trace))  # it ends on the stairs, on neither floor
    assert "the episode ended between floors (on a stair): no E drawn" in layout.lines
    assert [p.title for p in layout.panels] == ["floor 0 (start; y = 3.00 m)", "floor 1 (y = 0.00 m)"]


def test_the_frontier_list_is_cut_to_what_fits():
    report, trace = corridor_episode()
    few = picture_layout(draw_episode(report, trace))
    report.decisions = [decision(i, (5 + 11 * (i // 10), 5 + 11 * (i % 10))) for i in range(100)]
    assert len(chosen_frontiers(report.decisions, GRID.resolution)) == 100
    picture = draw_episode(report, trace)
    layout = picture_layout(picture)
    top, bottom = layout.frontier_rows
    assert bottom - top <= (2 + FRONTIER_LINES) * LINE  # its header (at most two lines) and FRONTIER_LINES
    assert picture.height - few.frontier_rows[1] <= 8 + (FRONTIER_LINES + 1) * LINE + few.frontier_rows[1] - top
    last = layout.lines[-1]
    assert last.startswith("... and ") and last.endswith("more (decisions.json has every decision)")
    shown = sum(line.count(", S_s ") for line in layout.lines)
    assert shown + int(last.split()[2]) == 100 and shown >= FRONTIER_LINES - 1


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
        titles = picture.info["sgnav.panels"].split("; ")  # its PNG text chunk
    # the panels number the floors as the row does (the agent's own index of its start floor is always 0)
    start = next(t for t in titles if "start" in t.split("(")[1])
    end = next(t for t in titles if "end" in t.split("(")[1].split("y =")[0])
    assert start.startswith(f"floor {row['start_floor']} (") and end.startswith(f"floor {row['final_floor']} (")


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
