"""The run directory's lock, and what a job that never started leaves there (nothing)."""

from __future__ import annotations

import os

import pytest

from sgnav.errors import SgnavError
from sgnav.run_dir import LOCK_FILE, discard_unstarted, run_dir_lock


def test_the_lock_admits_one_holder_and_names_it_to_the_others(tmp_path):
    with run_dir_lock(tmp_path):
        with pytest.raises(SgnavError, match=rf"is in use by sgnav process {os.getpid()} on .* \(since "):
            with run_dir_lock(tmp_path):  # a second open file: flock refuses it as it would another process
                pass
    with run_dir_lock(tmp_path):  # released with its holder
        pass
    assert (tmp_path / LOCK_FILE).is_file()  # left for the next job: the kernel lock, not the file, excludes


def test_a_job_that_never_started_leaves_its_run_dir_as_it_found_it(tmp_path):
    fresh, used = tmp_path / "fresh", tmp_path / "used"
    for run_dir in (fresh, used):
        (run_dir / ".hydra").mkdir(parents=True)
        (run_dir / ".hydra" / "config.yaml").write_text("a: 1\n")
        (run_dir / "sgnav.log").write_text("")
    (used / "notes.txt").write_text("the user's")
    for run_dir in (fresh, used):
        with run_dir_lock(run_dir):
            discard_unstarted(run_dir, [run_dir / ".hydra", run_dir / "sgnav.log", run_dir / "run_signature.json"])
    assert not fresh.exists()
    assert sorted(p.name for p in used.iterdir()) == ["notes.txt"]


def test_a_result_row_quoting_a_secret_is_written_scrubbed(monkeypatch):
    """Rows go to results.jsonl and the tracker's table: text a measure quotes (a model's answer, a fault) passes
    the same redaction as a log line."""
    from types import SimpleNamespace

    from sgnav.runner import run_episode
    from sgnav.telemetry import Telemetry
    from tests.plugins.toy import ToyLineConfig, ToyLineEnv, ToyWalker, ToyWalkerConfig

    monkeypatch.setenv("SGNAV_QUOTED_TOKEN", "tok-quoted-0123456789")

    class Quoting:
        def reset(self, episode): ...
        def update(self, action, observation): ...
        def metrics(self, outcome):
            return {"quote": "the server said tok-quoted-0123456789 at http://user:pw-4567@host/v1"}
        def summary(self, rows):
            return {}

    env, telemetry = ToyLineEnv(ToyLineConfig(num_episodes=1)), Telemetry()
    agent = ToyWalker(ToyWalkerConfig(), SimpleNamespace(env=env, telemetry=telemetry))
    row = run_episode(env, agent, [("quoting", Quoting())], env.episodes()[0], telemetry)
    assert row["episode_id"] == "toy_000" and row["quote"] == "the server said *** at http://***@host/v1"
