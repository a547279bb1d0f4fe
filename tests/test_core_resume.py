"""A job killed with SIGKILL resumes without redoing or duplicating finished episodes."""

from __future__ import annotations

import json
import signal

import pytest

from sgnav.errors import SgnavError
from sgnav.results import ResultsStore
from tests.conftest import TOY_OVERRIDES, run_sgnav


def read_ids(run_dir):
    return [json.loads(line)["episode_id"] for line in (run_dir / "results.jsonl").read_text().splitlines()]


def test_killed_run_resumes_without_duplicates(workdir):
    args = [*TOY_OVERRIDES, "env.num_episodes=5"]
    killed = run_sgnav(args, workdir, TOY_KILL_AT_EPISODE="3")
    assert killed.returncode == -signal.SIGKILL
    run_dir = next(p.parent for p in workdir.glob("runs/default/*/results.jsonl"))
    assert read_ids(run_dir) == ["toy_000", "toy_001", "toy_002"]

    resumed = run_sgnav(args, workdir)
    assert resumed.returncode == 0, resumed.stderr
    assert read_ids(run_dir) == [f"toy_{i:03d}" for i in range(5)]
    # only the two missing episodes ran in the second process
    assert resumed.stdout.count("episode=") == 2

    again = run_sgnav(args, workdir)
    assert again.returncode == 0 and again.stdout.count("episode=") == 0
    assert len(read_ids(run_dir)) == 5


def test_torn_last_line_is_dropped(tmp_path):
    store = ResultsStore(tmp_path)
    store.append({"episode_id": "a", "success": 1})
    with store.path.open("a") as f:
        f.write('{"episode_id": "b", "succ')  # the process died mid-write
    assert [r["episode_id"] for r in store.load()] == ["a"]
    store.append({"episode_id": "b", "success": 0})
    assert [r["episode_id"] for r in store.load()] == ["a", "b"]


def test_resuming_with_another_config_is_refused(tmp_path):
    store = ResultsStore(tmp_path)
    store.check_signature({"env.seed": 1, "tracking.uri": "x"}, have_rows=False)
    store.check_signature({"env.seed": 1, "tracking.uri": "y"}, have_rows=True)  # tracking does not matter
    with pytest.raises(SgnavError, match=r"different config \(changed: env.seed\)"):
        store.check_signature({"env.seed": 2, "tracking.uri": "y"}, have_rows=True)


def test_rows_repeated_by_two_processes_of_older_versions_are_removed_from_the_file(tmp_path):
    store = ResultsStore(tmp_path)
    for episode_id, success in [("a", 1), ("b", 0), ("a", 0), ("c", 1), ("b", 1)]:
        store.append({"episode_id": episode_id, "success": success})
    kept = [("a", 1), ("b", 0), ("c", 1)]  # the first row of each episode
    assert [(r["episode_id"], r["success"]) for r in store.load()] == kept
    assert [(r["episode_id"], r["success"]) for r in map(json.loads, store.path.read_text().splitlines())] == kept
    assert not list(tmp_path.glob("*.partial"))


def test_a_line_that_is_not_a_row_is_refused_naming_it(tmp_path):
    store = ResultsStore(tmp_path)
    store.append({"episode_id": "a", "success": 1})
    with store.path.open("a") as f:
        f.write('{"success": 1}\n')  # complete, but no episode id
    store.append({"episode_id": "b", "success": 1})
    with pytest.raises(SgnavError, match=r"results.jsonl line 2 is not an episode row"):
        store.load()
