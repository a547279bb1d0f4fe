"""A prediction round belongs to its episode: one still in flight when the episode ends is called off, charged
to that episode's row as the ``abandoned`` fault, never waited for by the next episode, and none of its calls
reaches ``calls.jsonl`` without its row, at the job's end neither.

The fake server hangs every request for :data:`HANG_S` seconds, longer than an episode of the test lasts (a
round's request can be answered in no episode); before the fix the next episode's reset waited for the leftover
round and was charged its calls, and the last round's calls landed after the last row (``cannot schedule new
futures after shutdown`` at the interpreter's exit). Near its budget's end the job's first episode waits until the
server has the round's request: on a loaded machine (CI, beside other work) the 12-step episode once ended before
the round's request was sent, and nothing was in flight to call off.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from collections import Counter

import pytest

from sgnav.context import BuildContext
from sgnav.imagination.scheduler import ROUND_GRACE_S
from sgnav.registry import default_registry
from sgnav.telemetry import CALLS_FILE
from sgnav.testing import Box, BoxWorld, BoxWorldEnv, room
from sgnav.types import Pose
from tests.conftest import REPO
from tests.conftest_llm import FAKE_KEY, FAKE_KEY_ENV, fake_server, fake_server_config  # noqa: F401 (fixture)
from tests.fake_openai_server import FakeOpenAIServer, Reply

HANG_S = 6.0  # [s] the server's silence per request: longer than an episode here, far shorter than a real deadline
SLACK_S = 1.5  # [s] for a loaded 2-core machine

JOB = """
import sys
import time
from pathlib import Path

import litellm  # imported before the job, as after a first round: the rounds' calls are then on the wire
from sgnav.registry import default_registry
from sgnav_plugins.proc_house.env import ProcHouseEnv
from sgnav.runner import JobInfo, run_job
from tests.test_core_configs import compose_config

url, run_dir, key_env, asked = sys.argv[1:5]
max_steps = 12
waited = False


def step_after_the_round_is_asked(self, action):
    # Near its budget's end the first episode waits (30 s at most) until the server has the round's request, so
    # that the round is in flight when the episode ends however slowly a loaded machine sends it.
    global waited
    observation = step(self, action)
    if observation.step >= max_steps - 2 and not waited:
        waited = True
        deadline = time.monotonic() + 30.0
        while not Path(asked).exists() and time.monotonic() < deadline:
            time.sleep(0.02)
    return observation


step, ProcHouseEnv.step = ProcHouseEnv.step, step_after_the_round_is_asked
config = compose_config([
    "env.num_houses=1", "env.max_floors=1", f"env.max_steps={max_steps}", "episodes.limit=2", "tracking=none",
    "artifact_episodes=0", "~measures.pictures", "predictor=vlm", "predictor.tries=2",
    "predictor.llm.model=openai/fake-model", f"predictor.llm.api_base={url}",
    f"predictor.llm.api_key_env={key_env}", "predictor.llm.cache=off", "predictor.llm.retries=0",
])
run_job(config, JobInfo(run_dir=Path(run_dir), run_name="rounds"), default_registry())
"""


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    """Two short episodes of the method with the VLM predictor against a server that never answers in time; the
    process exits right after the job, as ``sgnav`` does."""
    run_dir = tmp_path_factory.mktemp("rounds")
    asked = run_dir / "asked"  # the job's first episode ends only once this exists (or 30 s passed)

    def hang(request):
        asked.touch()
        return Reply(content="{}", delay_s=HANG_S)

    with FakeOpenAIServer(default=hang) as server:
        env = {**os.environ, FAKE_KEY_ENV: FAKE_KEY, "PYTHONPATH": str(REPO)}
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", JOB, server.url, str(run_dir), FAKE_KEY_ENV, str(asked)],
                              cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
        elapsed = time.perf_counter() - started
        hits = server.hits
    assert done.returncode == 0, done.stderr[-3000:]
    rows = [json.loads(line) for line in (run_dir / "results.jsonl").read_text().splitlines()]
    path = run_dir / CALLS_FILE
    calls = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    return {"rows": rows, "calls": calls, "stderr": done.stderr, "elapsed": elapsed, "hits": hits}


def test_a_round_that_never_returned_is_the_abandoned_fault_of_its_own_episode(job):
    first, second = job["rows"]
    assert job["hits"] >= 1, "no prediction round reached the server"
    assert first.get("fallback_abandoned") == 1  # the round's fault, in its own row
    assert first["prediction_abandoned_rounds"] == 1 and first["prediction_rounds"] == 0
    assert first["llm_calls"] == sum(c["episode_id"] == first["episode_id"] for c in job["calls"]) >= 1
    # the next episode carries its own round (called off in turn), nothing of the first one's
    assert second["llm_calls"] <= 1 and second.get("time_predictor_llm_s", 0.0) < HANG_S
    assert second["wall_time_s"] < HANG_S  # its reset waited for no leftover round


def test_at_the_job_end_every_recorded_call_is_counted_in_its_episodes_row(job):
    rows = {r["episode_id"]: r for r in job["rows"]}
    recorded = Counter(c["episode_id"] for c in job["calls"])
    assert set(recorded) <= set(rows), "calls of an episode without a row"
    for episode_id, row in rows.items():
        assert recorded[episode_id] == row["llm_calls"], episode_id
        faults = Counter(c["fallback"] for c in job["calls"] if c["episode_id"] == episode_id and c["fallback"])
        assert all(row.get(f"fallback_{kind}", 0) >= n for kind, n in faults.items()), (episode_id, faults)
    assert "cannot schedule new futures after shutdown" not in job["stderr"]
    assert job["elapsed"] < 60  # the process did not wait for a last round at its exit either


def test_the_next_episode_starts_without_waiting_for_the_hung_round(tmp_path, fake_server, monkeypatch):
    monkeypatch.setenv(FAKE_KEY_ENV, FAKE_KEY)
    asked, answer = threading.Event(), threading.Event()

    def hang(request):  # silent until the test lets it answer (HANG_S at most)
        asked.set()
        answer.wait(HANG_S)
        return Reply(content="{}")

    fake_server.default = hang
    llm = vars(fake_server_config(fake_server, cache="off", timeout_s=60.0, deadline_s=60.0))
    walls = room(8.0, 6.0)[:3] + [Box((8.0, 0, 0), (8.1, 2.5, 2.5)), Box((8.0, 0, 3.5), (8.1, 2.5, 6.0))]
    env = BoxWorldEnv(BoxWorld(walls), Pose((5.0, 0.0, 3.0), 0.0), goal_category="bed", max_steps=120)
    config = {
        "agent": {"name": "sgnav", "prediction": {"interval": 5, "mode": "async"}},
        "detector": {"name": "sim_semantic", "noise": "off"}, "planner": {"name": "fmm"},
        "fusion": {"name": "fallback"}, "verifier": {"name": "none"}, "score": {"name": "cooccurrence"},
        "captioner": {"name": "cooccurrence"}, "predictor": {"name": "vlm", "tries": 2, "llm": llm},
    }
    ctx = BuildContext(default_registry(), config, tmp_path, env=env)
    agent, telemetry = ctx.build("agent"), ctx.telemetry
    telemetry.reset("ep0")
    obs = env.reset()
    agent.reset(env.episode, obs)
    while not asked.wait(0.0) and not obs.done:
        obs = env.step(agent.act(obs))
    assert asked.wait(30.0), "no prediction round reached the server"

    started = time.perf_counter()
    report = agent.episode_report()  # the episode ends with its round on the wire
    ended = time.perf_counter() - started
    row = telemetry.snapshot()
    telemetry.reset("ep1")  # what the runner does for the next episode
    started = time.perf_counter()
    agent.reset(env.episode, env.reset())
    reset = time.perf_counter() - started

    answer.set()  # the server answers now: nobody waits for it any more
    assert ended < ROUND_GRACE_S + SLACK_S and reset < SLACK_S  # not the HANG_S (times tries) of the round
    assert report.columns["prediction_abandoned_rounds"] == 1
    assert row["fallback_abandoned"] == 1 and row["llm_calls"] == 1 and row["time_predictor_llm_s"] < HANG_S
    time.sleep(1.0)
    assert not telemetry.fallbacks and telemetry.usage.calls == 0 and fake_server.hits == 1
    records = [json.loads(line) for line in (tmp_path / CALLS_FILE).read_text().splitlines()]
    assert [(r["episode_id"], r["fallback"]) for r in records] == [("ep0", "abandoned")]


HALL = """
    ############
    #A.........
    #..........
    #.........#
    ############
"""


class StubbornPredictor:
    """A slow predictor that calls no model: nothing can cancel it, it answers when released."""

    imagines = True
    slow = True

    def __init__(self) -> None:
        self.started = threading.Semaphore(0)
        self.release = threading.Event()

    def reset(self, episode) -> None:
        pass

    def predict(self, request):
        self.started.release()
        self.release.wait(HANG_S)
        return []


def test_a_round_that_ignores_the_call_off_is_left_behind_within_the_grace_and_counted():
    from sgnav.imagination.scheduler import PredictionConfig, PredictionScheduler
    from sgnav.testing import PictureWorld
    from sgnav.world_model import WorldUpdate

    world = PictureWorld(HALL, block=0.5)
    predictor = StubbornPredictor()
    scheduler = PredictionScheduler(PredictionConfig(mode="async"), predictor, world.world, world.telemetry)
    scheduler.tick(world.situation(step=1), WorldUpdate(mapping=None))
    assert predictor.started.acquire(timeout=10.0), "no round was started"
    started = time.perf_counter()
    scheduler.end_episode()
    elapsed = time.perf_counter() - started
    assert ROUND_GRACE_S - 0.1 <= elapsed < ROUND_GRACE_S + SLACK_S  # the grace, not the predictor's HANG_S
    assert world.telemetry.fallbacks == {"abandoned": 1}  # the round's fault, though no call of it met one
    assert scheduler.columns()["prediction_abandoned_rounds"] == 1
    scheduler.reset(None)
    scheduler.tick(world.situation(step=1), WorldUpdate(mapping=None))
    assert predictor.started.acquire(timeout=SLACK_S)  # the next round runs on a fresh worker, not behind the old
    predictor.release.set()
    scheduler.close()
