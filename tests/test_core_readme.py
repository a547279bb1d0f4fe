"""The README's plugin example works as written, and its test command is the one CI runs."""

from __future__ import annotations

import csv
import json
import re

from tests.conftest import REPO, TOY, run_sgnav

README = (REPO / "README.md").read_text()


def example(name: str) -> str:
    match = re.search(rf"<!-- example: {re.escape(name)} -->\n```python\n(.*?)```", README, re.S)
    assert match, f"README has no example {name}"
    return match.group(1)


def test_readme_plugin_example_registers_and_runs(workdir):
    (workdir / "my_plugins.py").write_text(example("my_plugins.py"))
    env = {"SGNAV_PLUGINS": f"{TOY},my_plugins", "PYTHONPATH": f".:{REPO}"}  # as the README says: PYTHONPATH=.
    listed = run_sgnav(["plugins"], workdir, **env)
    assert "random_walk" in listed.stdout, listed.stderr
    ran = run_sgnav(["env=toy_line", "tracking=none", "agent=random_walk", "agent.max_steps=3"], workdir, **env)
    assert ran.returncode == 0, ran.stderr
    rows = [json.loads(line) for line in next(workdir.glob("runs/default/*/results.jsonl")).read_text().splitlines()]
    assert len(rows) == 4 and all(r["steps"] == 3 for r in rows)
    bad = run_sgnav(["env=toy_line", "tracking=none", "agent=random_walk", "agent.forward_prob=2"], workdir, **env)
    assert bad.returncode == 2 and "forward_prob=2.0 must lie in [0, 1]" in bad.stderr


def test_ci_runs_the_readme_test_command():
    ci = next(line for line in (REPO / ".ci" / "run").read_text().splitlines() if line.startswith("python3 -m venv"))
    assert ci in README


def test_readme_score_and_fusion_example_builds_conforms_and_runs(workdir):
    (workdir / "my_decisions.py").write_text(example("my_decisions.py"))
    env = {"SGNAV_PLUGINS": "my_decisions", "PYTHONPATH": f".:{REPO}"}
    ran = run_sgnav(["score=keyword", "fusion=greedy_semantic", "env.num_houses=1", "episodes.limit=1",
                     "tracking=none"], workdir, **env)
    assert ran.returncode == 0, ran.stderr[-2000:]
    (row,) = [json.loads(line) for line in next(workdir.glob("runs/default/*/results.jsonl")).read_text().splitlines()]
    assert row["frontier_decisions"] > 0


def test_readme_wrapper_and_measure_example_runs_with_the_score_and_fusion(workdir):
    """A third-party package's score, fusion, detector wrapper and measure, all in one run."""
    for name in ("my_decisions.py", "my_wrappers.py"):
        (workdir / name).write_text(example(name))
    env = {"SGNAV_PLUGINS": "my_decisions,my_wrappers", "PYTHONPATH": f".:{REPO}"}
    small = ["env.num_houses=1", "episodes.limit=1", "tracking=none"]
    ran = run_sgnav(["score=keyword", "fusion=greedy_semantic", "detector=confident", "detector.min_confidence=0.7",
                     "+measures.goal_sightings={}", *small], workdir, **env)
    assert ran.returncode == 0, ran.stderr[-2000:]
    (run_dir,) = workdir.glob("runs/default/*detector=confident*")
    (row,) = [json.loads(line) for line in (run_dir / "results.jsonl").read_text().splitlines()]
    assert isinstance(row["goal_sightings"], int) and 0 <= row["goal_sightings"] <= row["steps"]
    assert row["frontier_decisions"] > 0
    assert json.loads((run_dir / "summary.json").read_text())["mean_goal_sightings"] == row["goal_sightings"]
    bad = run_sgnav(["detector=confident", "detector.inner_config.nois=off", *small], workdir, **env)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr, bad.stderr[-2000:]
    assert "unknown key 'detector[sim_semantic].nois'; valid keys for detector[sim_semantic]: " in bad.stderr


def test_the_third_party_measure_compares_in_sgnav_report(workdir):
    """The README package's measure as a column of ``sgnav report --metric``: a sweep of its detector wrapper
    against the built-in detector, then the report of the sweep's parent, found through the sweep folder."""
    for name in ("my_decisions.py", "my_wrappers.py"):
        (workdir / name).write_text(example(name))
    env = {"SGNAV_PLUGINS": "my_decisions,my_wrappers", "PYTHONPATH": f".:{REPO}"}
    swept = run_sgnav(["-m", "detector=sim_semantic,confident", "+measures.goal_sightings={}", "env.num_houses=1",
                       "episodes.limit=2", "name=sightings", "artifact_episodes=0"], workdir, timeout=600, **env)
    assert swept.returncode == 0, swept.stderr[-3000:]
    reported = run_sgnav(["report", "--parent", "runs/sightings/multirun", "--metric", "goal_sightings",
                          "--resamples", "200", "--no-log", "--out", "report"], workdir, **env)
    assert reported.returncode == 0, reported.stderr[-3000:]
    assert "goal_sightings" in reported.stdout
    rows = {r["variant"]: r for r in csv.DictReader((workdir / "report" / "report.csv").open())}
    assert set(rows) == {"detector=sim_semantic", "detector=confident"}  # report rows keep the override
    for row in rows.values():
        low, value, high = (float(row[f"metric:goal_sightings{end}"]) for end in ("_low", "", "_high"))
        assert 0 <= low <= value <= high
