"""Whole CLI jobs whose agent calls a model: the key never lands on disk; accounting and replay in the results.

Two jobs run ``sgnav`` in subprocesses against one fake server, with MLflow tracking into the work directory:
``record`` (3 episodes; the first request fails with a 500 whose message echoes the key, as a careless
provider might) and ``replay`` (``score.llm.cache=read_only``, episodes 1 and 2) which must not reach the server.
Both write ``calls.jsonl`` (one record per model call), which ``sgnav report`` summarises from the MLflow store.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sgnav.report.calls import CALL_FIELDS, parse_calls
from tests.conftest import run_sgnav
from tests.conftest_llm import FAKE_KEY, FAKE_KEY_ENV, scoring_server_reply
from tests.fake_openai_server import FakeOpenAIServer, RecordedRequest, Reply

PLUGINS = "tests.plugins.toy,tests.llm_probe_plugin"
PRICE_IN, PRICE_OUT = 3.0, 5.0  # [USD per 1e6 tokens]


def echo_key_error(request: RecordedRequest) -> Reply:
    headers = {k.lower(): v for k, v in request.headers.items()}
    message = json.dumps({"error": {"message": f"upstream failed for {headers.get('authorization')}"}})
    return Reply(status=500, body=message.encode())


def job_args(server: FakeOpenAIServer, workdir: Path, name: str, *extra: str) -> list[str]:
    return [
        f"name={name}", f"hydra.run.dir={workdir}/runs/{name}/job",  # many overrides: too long for a dir name
        "env=toy_line", "env.num_episodes=3", "agent=llm_probe", "score=llm",
        "tracking=mlflow", f"tracking.uri=sqlite:///{workdir}/runs/mlflow.db",
        "score.llm.model=openai/fake-model", f"score.llm.api_base={server.url}",
        f"score.llm.api_key_env={FAKE_KEY_ENV}", "score.llm.retries=0",
        f"score.llm.input_usd_per_million_tokens={PRICE_IN}", f"score.llm.output_usd_per_million_tokens={PRICE_OUT}",
        *extra,
    ]  # fmt: skip


def results(workdir: Path, name: str) -> list[dict]:
    (path,) = (workdir / "runs" / name).rglob("results.jsonl")
    return [json.loads(line) for line in path.read_text().splitlines()]


def calls(workdir: Path, name: str) -> list[dict]:
    (path,) = (workdir / "runs" / name).rglob("calls.jsonl")
    return parse_calls(path.read_text(), source=str(path))


@pytest.fixture(scope="module")
def jobs(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("llm_cli")
    with FakeOpenAIServer(default=scoring_server_reply) as server:
        server.script(echo_key_error)
        env = {"SGNAV_PLUGINS": PLUGINS, FAKE_KEY_ENV: FAKE_KEY}
        record = run_sgnav(job_args(server, workdir, "record"), workdir, **env)
        hits_after_record = server.hits
        replay = run_sgnav(
            job_args(server, workdir, "replay", "score.llm.cache=read_only", "episodes.ids=[toy_001,toy_002]"),
            workdir, **env,
        )  # fmt: skip
        hits_after_replay = server.hits
        authorizations = {r.headers.get("Authorization") or r.headers.get("authorization") for r in server.requests}
    assert record.returncode == 0, record.stderr[-3000:]
    assert replay.returncode == 0, replay.stderr[-3000:]
    return {
        "workdir": workdir,
        "outputs": [record.stdout, record.stderr, replay.stdout, replay.stderr],
        "hits": (hits_after_record, hits_after_replay),
        "authorizations": authorizations,
    }


def test_api_key_is_used_but_never_written(jobs):
    assert jobs["authorizations"] == {f"Bearer {FAKE_KEY}"}  # the key really travelled, from the env var
    written = [p for p in jobs["workdir"].rglob("*") if p.is_file()]
    names = {p.name for p in written}
    expected = {"config.yaml", "overrides.yaml", "hydra.yaml", "sgnav.log", "results.jsonl", "llm_cache.sqlite"}
    assert expected | {"mlflow.db", "episodes.json", "summary.json"} <= names  # run dir, Hydra, MLflow, cache
    assert any(p.suffix == ".log" and b"server_error" in p.read_bytes() for p in written)  # the echo was logged
    leaked = [str(p) for p in written if FAKE_KEY.encode() in p.read_bytes()]
    assert leaked == []
    assert not any(FAKE_KEY in output for output in jobs["outputs"])


def test_mlflow_run_holds_the_key_variable_name_and_the_totals(jobs):
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{jobs['workdir']}/runs/mlflow.db")
    runs = mlflow.search_runs(search_all_experiments=True)
    record = runs[runs["params.score.llm.cache"] == "read_write"].iloc[0]
    assert record["params.score.llm.api_key_env"] == FAKE_KEY_ENV  # the name is logged, the key is not
    assert record["params.score.llm.input_usd_per_million_tokens"] == str(PRICE_IN)
    assert record["metrics.llm_calls"] == 3 and record["metrics.cost_usd"] > 0


def test_results_count_calls_tokens_cost_and_faults(jobs):
    first, second, third = results(jobs["workdir"], "record")
    assert first["fallback_server_error"] == 1 and first["max_score"] == 0.0  # the fallback: no semantics
    for row in (second, third):
        assert row["llm_calls"] == 1 and row["llm_cached_calls"] == 0 and "fallback_server_error" not in row
        cost = (row["prompt_tokens"] * PRICE_IN + row["completion_tokens"] * PRICE_OUT) / 1e6
        assert row["cost_usd"] == pytest.approx(cost)
        assert row["cost_usd"] > 0 and row["max_score"] > 0
    assert jobs["hits"][0] == 3


def test_replay_job_is_served_from_the_cache_without_the_server(jobs):
    recorded = {row["episode_id"]: row for row in results(jobs["workdir"], "record")}
    replayed = results(jobs["workdir"], "replay")
    assert jobs["hits"][1] == jobs["hits"][0]
    assert [row["episode_id"] for row in replayed] == ["toy_001", "toy_002"]
    for row in replayed:
        assert (row["llm_calls"], row["llm_cached_calls"], row["cost_usd"]) == (1, 1, 0)
        assert row["max_score"] == recorded[row["episode_id"]]["max_score"]


def test_calls_jsonl_holds_one_record_per_model_call(jobs):
    rows, records = results(jobs["workdir"], "record"), calls(jobs["workdir"], "record")
    assert len(records) == sum(row["llm_calls"] for row in rows) == 3
    assert [r["episode_id"] for r in records] == [row["episode_id"] for row in rows]
    assert all(set(CALL_FIELDS) <= set(r) for r in records)
    failed, *answered = records
    assert (failed["fallback"], failed["parse"], failed["cost_usd"], failed["prompt_tokens"]) == ("server_error",
                                                                                                  "none", 0, 0)
    for record, row in zip(answered, rows[1:]):
        assert (record["component"], record["model"], record["cached"]) == ("score", "openai/fake-model", False)
        assert (record["parse"], record["fallback"]) == ("ok", "")
        assert (record["prompt_tokens"], record["completion_tokens"]) == (row["prompt_tokens"], row["completion_tokens"])
        assert record["cost_usd"] == pytest.approx(row["cost_usd"]) and record["latency_s"] > 0
    replayed = calls(jobs["workdir"], "replay")
    assert [(r["episode_id"], r["cached"], r["cost_usd"]) for r in replayed] == [("toy_001", True, 0),
                                                                                  ("toy_002", True, 0)]
    assert [r["prompt_hash"] for r in replayed] == [r["prompt_hash"] for r in answered]  # the same requests
    assert len({r["prompt_hash"] for r in records}) == 3  # each episode asked its own question


def test_report_summarises_the_logged_call_records(jobs, tmp_path):
    from sgnav.report.command import write_report

    uri = f"sqlite:///{jobs['workdir']}/runs/mlflow.db"
    text, _ = write_report(uri, tmp_path, experiment="record", resamples=50)
    (line,) = [line for line in text.splitlines() if "| score | openai/fake-model |" in line]
    cells = [cell.strip() for cell in line.strip("|").split("|")]
    assert cells[2:5] == ["openai/fake-model", "3", "0"]  # model, calls, cached
    assert cells[-2:] == ["0", "server_error 1"]  # parse errors, fallbacks


def test_unset_key_variable_stops_the_job_before_the_first_episode(tmp_path):
    with FakeOpenAIServer() as server:
        result = run_sgnav(job_args(server, tmp_path, "nokey"), tmp_path, SGNAV_PLUGINS=PLUGINS)
        assert server.hits == 0
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].startswith("sgnav: error: score.llm.api_key_env names")
    assert FAKE_KEY_ENV in result.stderr and "Traceback" not in result.stderr
    assert not list((tmp_path / "runs").rglob("results.jsonl"))
