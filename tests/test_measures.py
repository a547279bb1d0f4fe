"""Measures: a plugin's measure adds a column and a metric; the task's settings reach the agent and the planner
(``env.turn_angle=15`` turns them all 15 degrees); conflicting columns and settings are one-line errors."""

from __future__ import annotations

import json

import pytest

from tests.conftest import run_sgnav

PROBE = "tests.plugins.measure_probe"
ONE_EPISODE = ["env.num_houses=1", "env.episodes_per_house=1", "experiment=baseline", "+measures.turn_probe={}"]


def rows_in(run_dir):
    return [json.loads(line) for line in (run_dir / "results.jsonl").read_text().splitlines()]


def test_a_plugin_measure_adds_a_column_and_a_metric_and_the_turn_angle_reaches_every_part(workdir):
    result = run_sgnav(["-m", *ONE_EPISODE, "env.turn_angle=15,30"], workdir, SGNAV_PLUGINS=PROBE)
    assert result.returncode == 0, result.stderr[-2000:]
    rows = {}
    for job in (workdir / "runs" / "baseline" / "multirun").iterdir():
        if (job / "results.jsonl").is_file():
            (row,) = rows_in(job)
            rows[json.loads((job / "run_signature.json").read_text())["env.turn_angle"]] = row
    assert rows[15.0]["probe_turn_deg"] == [15.0] and rows[15.0]["probe_spin_turns"] == 24  # 360 / 15
    assert rows[30.0]["probe_turn_deg"] == [30.0] and rows[30.0]["probe_spin_turns"] == 12

    from mlflow.tracking import MlflowClient

    client = MlflowClient(f"sqlite:///{workdir}/runs/mlflow.db")
    experiment = client.get_experiment_by_name("baseline")
    children = [r for r in client.search_runs([experiment.experiment_id]) if "mlflow.parentRunId" in r.data.tags]
    spins = sorted(r.data.metrics["diag/probe_mean_spin_turns"] for r in children)
    assert spins == [12.0, 24.0]


def test_two_measures_writing_one_column_is_a_one_line_error(workdir):
    result = run_sgnav([*ONE_EPISODE, "+measures.column_thief={}", "tracking=none"], workdir, SGNAV_PLUGINS=PROBE)
    assert result.returncode == 2
    assert "sgnav: error: measures 'habitat' and 'column_thief' both write the column 'spl'" in result.stderr
    assert "Traceback" not in result.stderr


def test_an_unknown_measure_names_the_registered_ones(workdir):
    result = run_sgnav([*ONE_EPISODE, "+measures.nope={}", "tracking=none"], workdir, SGNAV_PLUGINS=PROBE)
    assert result.returncode == 2
    assert "unknown measure 'nope'; registered measures:" in result.stderr and "habitat" in result.stderr


def test_a_climb_pitch_the_camera_cannot_reach_in_tilt_steps_is_refused(workdir):
    result = run_sgnav([*ONE_EPISODE, "env.tilt_angle=20", "tracking=none"], workdir, SGNAV_PLUGINS=PROBE)
    assert result.returncode == 2
    assert "agent.stairs.climb_pitch=-30.0 must be a multiple of the env's tilt step tilt_angle=20.0" in result.stderr


def test_floor_change_stage_names_where_a_cross_floor_episode_stopped_short():
    from types import SimpleNamespace

    from sgnav_plugins.measures import FLOOR_CHANGE_STAGES, FloorChangeStage

    def outcome(success, extra, **counters):
        columns = {"stairs_seen": 0, "stair_attempts": 0, "stair_climbs": 0} | counters
        return SimpleNamespace(metrics=SimpleNamespace(success=success, extra=extra), report=SimpleNamespace(columns=columns))

    strict = {"cross_floor": 1, "goal_on_start_floor": 0}
    measure = FloorChangeStage()
    cases = [
        (outcome(False, strict), "never_saw_stair"),
        (outcome(False, strict, stairs_seen=2), "saw_never_tried"),
        (outcome(False, strict, stairs_seen=2, stair_attempts=1), "tried_never_climbed"),
        (outcome(False, strict, stairs_seen=2, stair_attempts=1, stair_climbs=1), "climbed_not_found"),
        (outcome(True, strict, stairs_seen=1, stair_attempts=1, stair_climbs=1), "reached_goal"),
    ]
    rows = []
    for case, stage in cases:
        row = measure.metrics(case)
        assert row["floor_change_stage"] == stage
        assert [row[f"stage_{name}"] for name in FLOOR_CHANGE_STAGES] == [int(stage == n) for n in FLOOR_CHANGE_STAGES]
        rows.append(row)
    # the nearest-goal kind with the category on the start floor too, and a same-floor episode, are not staged
    assert measure.metrics(outcome(False, {"cross_floor": 1, "goal_on_start_floor": 1})) == {}
    assert measure.metrics(outcome(False, {"cross_floor": 0})) == {}
    assert measure.metrics(outcome(False, {"cross_floor": 1})) == {}  # an env that does not say the kind
    assert measure.summary(rows + [{}]) == {f"floor_stage_{name}": 1.0 for name in (*FLOOR_CHANGE_STAGES, "reached_goal")}


@pytest.mark.parametrize("goal_on_final_floor, last_climb_step, kind", [
    (0, 150, "off_goal_floor"), (1, 420, "late"), (1, 150, "missed"), (1, 400, "missed"), (1, 401, "late")],
    ids=["came back or went on", "arrived with under 100 steps left", "arrived in time", "100 left", "99 left"])
def test_a_climbed_not_found_failure_says_where_its_climbs_left_it(goal_on_final_floor, last_climb_step, kind):
    from types import SimpleNamespace

    from sgnav_plugins.measures import CLIMBED_KINDS, FloorChangeStage

    extra = {"cross_floor": 1, "goal_on_start_floor": 0, "goal_on_final_floor": goal_on_final_floor}
    columns = {"stairs_seen": 1, "stair_attempts": 1, "stair_climbs": 1, "last_climb_step": last_climb_step}
    failed = SimpleNamespace(metrics=SimpleNamespace(success=False, extra=extra),
                             report=SimpleNamespace(columns=columns), episode=SimpleNamespace(max_steps=500))
    measure = FloorChangeStage()
    row = measure.metrics(failed)
    assert row["floor_change_stage"] == "climbed_not_found"
    assert {name: row[f"stage_climbed_{name}"] for name in CLIMBED_KINDS} == {n: int(n == kind) for n in CLIMBED_KINDS}
    never_climbed = SimpleNamespace(metrics=SimpleNamespace(success=False, extra=extra), episode=failed.episode,
                                    report=SimpleNamespace(columns=columns | {"stair_climbs": 0, "last_climb_step": None}))
    quiet = measure.metrics(never_climbed)
    assert quiet["floor_change_stage"] == "tried_never_climbed"
    assert all(quiet[f"stage_climbed_{name}"] == 0 for name in CLIMBED_KINDS)
    summary = measure.summary([row, quiet])
    assert summary[f"floor_stage_climbed_{kind}"] == 1.0 and summary["floor_stage_tried_never_climbed"] == 1.0
