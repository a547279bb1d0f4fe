"""The canary: secrets given the ways a user gives them reach the model server and nothing else.

Two jobs against one fake server that echoes every request's headers back inside its answers (and fails the
first request with an error quoting the ``Authorization`` header, as a careless proxy might):
``key`` (a single run; the key from the variable ``score.llm.api_key_env`` names, sent as a Bearer token) and
``url`` (a multirun, so Hydra's sweep files, the parent run and the sweep report are written too; the password in
``score.llm.api_base``'s user-info, given as ``${oc.env:...}``, sent as a Basic token). Then every file under the
work directory (run directories with ``.hydra/``, ``sgnav.log`` and ``calls.jsonl``, the MLflow store and its
artifacts, the response cache, the sweep report), every path, and the captured stdout and stderr are searched for
every form of both secrets.
"""

from __future__ import annotations

import base64
import json
from dataclasses import replace

import pytest

from tests.conftest import run_sgnav
from tests.conftest_llm import scoring_server_reply
from tests.fake_openai_server import FakeOpenAIServer, RecordedRequest, Reply

KEY_VARIABLE = "SGNAV_CANARY_LLM_KEY"
KEY = "sk-SGNAV-CANARY-KEY-93b1c4"
PASSWORD_VARIABLE = "SGNAV_CANARY_URL_PASSWORD"  # a harmless name: api_base's user-info is what makes it secret
PASSWORD = "pw-SGNAV-CANARY-URL-5e02"
BASIC = base64.b64encode(f"canary:{PASSWORD}".encode()).decode()
FORMS = (KEY, PASSWORD, BASIC)


def echo_headers(request: RecordedRequest) -> Reply:
    return replace(scoring_server_reply(request), echo_headers=True)


def error_quoting_the_key(request: RecordedRequest) -> Reply:
    authorization = {k.lower(): v for k, v in request.headers.items()}.get("authorization")
    return Reply(status=500, body=json.dumps({"error": {"message": f"upstream refused {authorization}"}}).encode())


@pytest.fixture(scope="module")
def jobs(tmp_path_factory):
    workdir = tmp_path_factory.mktemp("canary")
    common = [
        "name=canary", "env=toy_line", "env.num_episodes=2", "agent=llm_probe", "score=llm",
        "score.llm.model=openai/fake-model", "score.llm.retries=0",
        "tracking=mlflow", f"tracking.uri=sqlite:///{workdir}/store/mlflow.db",
    ]  # fmt: skip
    env = {"SGNAV_PLUGINS": "tests.plugins.toy,tests.llm_probe_plugin", KEY_VARIABLE: KEY, PASSWORD_VARIABLE: PASSWORD}
    with FakeOpenAIServer(default=echo_headers) as server:
        server.script(error_quoting_the_key)
        key_job = run_sgnav([*common, f"score.llm.api_base={server.url}", f"score.llm.api_key_env={KEY_VARIABLE}"],
                            workdir, **env)
        server.script(error_quoting_the_key)
        url = server.url.replace("http://", f"http://canary:${{oc.env:{PASSWORD_VARIABLE}}}@")
        url_job = run_sgnav(["-m", *common, f"score.llm.api_base='{url}'", "score.llm.api_key_env=null",
                             "score.llm.cache_path=runs/url_cache.sqlite"], workdir, **env)  # asks the server again
        sent = [r.headers.get("Authorization") or r.headers.get("authorization") for r in server.requests]
    assert key_job.returncode == 0, key_job.stderr[-3000:]
    assert url_job.returncode == 0, url_job.stderr[-3000:]
    return {"workdir": workdir, "sent": sent, "outputs": [key_job.stdout, key_job.stderr, url_job.stdout,
                                                          url_job.stderr]}


def test_both_secrets_reached_the_server(jobs):
    assert set(jobs["sent"]) == {f"Bearer {KEY}", f"Basic {BASIC}"}
    assert len(jobs["sent"]) == 4  # two episodes a job, one request each


def test_no_file_path_or_output_of_the_runs_holds_either_secret(jobs):
    written = [p for p in jobs["workdir"].rglob("*") if p.is_file()]
    names = {p.name for p in written}
    # what is searched: the run directories with Hydra's copies, the log, MLflow's store and artifacts, the cache
    assert {"config.yaml", "overrides.yaml", "hydra.yaml", "multirun.yaml", "sgnav.log", "results.jsonl",
            "run_signature.json", "summary.json", "mlflow.db", "episodes.json", "llm_cache.sqlite",
            "url_cache.sqlite", "report.md", "calls.jsonl"} <= names  # fmt: skip
    assert any(b"Bearer ***" in p.read_bytes() for p in written)  # the echoes were kept, scrubbed
    assert any(b"upstream refused" in p.read_bytes() for p in written if p.suffix == ".log")
    leaks = [(str(p), form) for p in written for form in FORMS if form.encode() in p.read_bytes()]
    assert leaks == []
    assert not [p for p in jobs["workdir"].rglob("*") if any(form in str(p) for form in FORMS)]
    assert not [form for output in jobs["outputs"] for form in FORMS if form in output]
