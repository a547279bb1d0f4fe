"""The CLI as a user meets it: one-line errors, Hydra's flags, the plugin listing."""

from __future__ import annotations

import json

from tests.conftest import TOY_OVERRIDES, assert_one_line_error, run_sgnav


def test_unknown_detector_is_one_line_listing_the_registered_ones(workdir):
    result = run_sgnav(["detector=nope"], workdir)
    assert_one_line_error(result, "unknown detector 'nope'", "registered detectors:", "sim_semantic")


def test_unknown_component_key_is_one_line_listing_the_valid_keys(workdir):
    result = run_sgnav([*TOY_OVERRIDES, "env.num_episodez=3"], workdir)
    assert_one_line_error(result, "unknown key 'env.num_episodez'", "valid keys for env:", "num_episodes")


def test_wrong_type_and_bad_value_are_one_line(workdir):
    assert_one_line_error(run_sgnav([*TOY_OVERRIDES, "env.num_episodes=many"], workdir), "env.num_episodes='many'")
    assert_one_line_error(run_sgnav([*TOY_OVERRIDES, "env.num_episodes=0"], workdir), "num_episodes=0 must be >= 1")
    assert_one_line_error(run_sgnav([*TOY_OVERRIDES, "episodes.shard=5/2"], workdir), "episodes.shard='5/2'")


def test_unknown_experiment_lists_the_presets(workdir):
    assert_one_line_error(run_sgnav(["experiment=nope"], workdir), "unknown experiment 'nope'", "available")


def test_a_run_writes_rows_and_a_summary(workdir):
    result = run_sgnav([*TOY_OVERRIDES, "env.num_episodes=3"], workdir)
    assert result.returncode == 0, result.stderr
    run_dir = workdir / "runs" / "default" / "agent=toy_walker,env.num_episodes=3,env=toy_line"
    rows = [json.loads(line) for line in (run_dir / "results.jsonl").read_text().splitlines()]
    assert [r["episode_id"] for r in rows] == ["toy_000", "toy_001", "toy_002"]
    expected = {"episode_id", "scene", "target", "success", "spl", "soft_spl", "distance_to_goal",
                "geodesic_start", "path_length", "steps", "collisions", "failure_reason", "llm_calls",
                "prompt_tokens", "completion_tokens", "cost_usd", "time_planning_s"}
    assert expected <= set(rows[0])
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["sr"] == 1.0 and summary["episodes"] == 3


def test_failures_carry_the_agents_reason(workdir):
    result = run_sgnav([*TOY_OVERRIDES, "env.num_episodes=1", "agent.overshoot=2"], workdir)
    assert result.returncode == 0, result.stderr
    rows = [json.loads(line) for line in next(workdir.glob("runs/default/*/results.jsonl")).read_text().splitlines()]
    assert rows[0]["success"] == 0 and rows[0]["failure_reason"] == "overshoot"


def test_cfg_job_and_help_work(workdir):
    shown = run_sgnav([*TOY_OVERRIDES, "--cfg", "job"], workdir)
    assert shown.returncode == 0, shown.stderr
    assert "toy_line" in shown.stdout and "episodes:" in shown.stdout
    helped = run_sgnav(["--help"], workdir)
    assert helped.returncode == 0 and "detector" in helped.stdout


def test_sharding_splits_the_episodes(workdir):
    for shard in ("0/2", "1/2"):
        assert run_sgnav([*TOY_OVERRIDES, f"episodes.shard={shard}"], workdir).returncode == 0
    ids = []
    for path in sorted(workdir.glob("runs/default/*shard*/results.jsonl")):
        ids.append([json.loads(line)["episode_id"] for line in path.read_text().splitlines()])
    assert ids == [["toy_000", "toy_002"], ["toy_001", "toy_003"]]


def test_run_folder_names_stay_short_and_unique():
    from sgnav.cli import run_folder_name, run_name

    many = [f"env.option_{i}={'x' * 30}" for i in range(12)]
    folder = run_folder_name(many)
    assert len(folder.encode()) <= 200 and folder != run_folder_name(many[:-1] + ["env.option_11=y"])
    assert run_name(["+a.b=1", "hydra/launcher=joblib", "x.api_key=abc"]) == "a.b=1,x.api_key=***"
    assert run_name([]) == "default"


def test_override_mistakes_hydra_would_report_in_several_lines(workdir):
    assert_one_line_error(run_sgnav(["nope=1"], workdir), "unknown key 'nope'", "top-level keys:", "+nope=1")
    assert_one_line_error(run_sgnav(["llm=gpt4o"], workdir), "'llm' is not chosen at the top level", "llm@score.llm=")
    assert_one_line_error(run_sgnav([*TOY_OVERRIDES, "env.length=1,2"], workdir), "add -m (multirun)")
    assert_one_line_error(run_sgnav([*TOY_OVERRIDES, "seed=abc"], workdir), "seed='abc' has the wrong type")
    assert_one_line_error(run_sgnav([*TOY_OVERRIDES, "artifact_episodes=-1"], workdir), "must be >= 0")


def test_a_single_episode_id_selects_one_episode(workdir):
    assert run_sgnav([*TOY_OVERRIDES, "episodes.ids=toy_002"], workdir).returncode == 0
    rows = next(workdir.glob("runs/default/*/results.jsonl")).read_text().splitlines()
    assert [json.loads(line)["episode_id"] for line in rows] == ["toy_002"]


def test_a_chosen_component_that_nothing_uses_is_reported(workdir):
    result = run_sgnav([*TOY_OVERRIDES, "env.num_episodes=1", "fusion=nearest"], workdir)
    assert result.returncode == 0, result.stderr
    assert "warning: fusion 'nearest' is configured but agent 'toy_walker' does not use it" in result.stderr
