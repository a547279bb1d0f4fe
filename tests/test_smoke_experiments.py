"""Smoke runs of the real stack through the CLI: the default experiment and a multirun over presets."""

from __future__ import annotations

import json

from tests.conftest import run_sgnav


def rows_of(run_dir):
    return [json.loads(line) for line in (run_dir / "results.jsonl").read_text().splitlines()]


def test_default_experiment_runs_and_saves_artifacts(workdir):
    result = run_sgnav(["episodes.limit=2", "tracking=none", "artifact_episodes=1"], workdir, SGNAV_PLUGINS="")
    assert result.returncode == 0, result.stderr[-2000:]
    run_dir = workdir / "runs" / "default" / "artifact_episodes=1,episodes.limit=2"
    rows = rows_of(run_dir)
    assert len(rows) == 2
    for r in rows:
        assert 0.0 <= r["spl"] <= 1.0 and 0.0 <= r["soft_spl"] <= 1.0
        if r["success"]:
            assert r["spl"] > 0 and r["failure_reason"] == ""
        else:
            assert r["spl"] == 0 and r["failure_reason"] and r["agent_failure_reason"]
    assert {"time_mapping_s", "time_scene_graph_s", "region_n", "failure_reason"} <= set(rows[0])
    saved = sorted(p.name for p in (run_dir / "artifacts").rglob("*") if p.is_file())
    assert "scene_graph.json" in saved and any(name.startswith("bev_floor") for name in saved)
    assert "decisions.json" in saved  # every frontier decision with its gains
    assert any(n.startswith("prediction_") and n.endswith(".png") for n in saved)  # the BEV image of a prompt
    assert any(n.startswith("prediction_") and n.endswith(".json") for n in saved)  # and its parsed prediction
    assert len(list((run_dir / "artifacts").iterdir())) == 1  # only the first episode


def test_multirun_over_detector_noise_with_the_baseline_preset(workdir):
    result = run_sgnav(
        ["-m", "experiment=baseline", "episodes.limit=1", "tracking=none", "detector.noise=off,on"],
        workdir, SGNAV_PLUGINS="",
    )
    assert result.returncode == 0, result.stderr[-2000:]
    jobs = sorted(p.name for p in (workdir / "runs" / "baseline" / "multirun").iterdir() if p.is_dir())
    assert jobs == [
        "detector.noise=off,episodes.limit=1,experiment=baseline", "detector.noise=on,episodes.limit=1,experiment=baseline"
    ]
    for job in jobs:
        assert len(rows_of(workdir / "runs" / "baseline" / "multirun" / job)) == 1
