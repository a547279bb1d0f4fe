"""MLflow tracking of a 2-job multirun in separate processes (joblib, submitit): one parent, two children, no secrets."""

from __future__ import annotations

import pytest

from tests.conftest import run_sgnav

SECRET = "sk-SGNAV-TEST-SECRET-4242"
SECRET_VARIABLE = "SGNAV_TEST_VALUE"  # a harmless name: the config key (api_token) is what makes it secret


LAUNCHERS = {  # each runs the jobs in processes of their own
    "joblib": ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
    "submitit_local": ["hydra/launcher=submitit_local"],
}


@pytest.fixture(scope="module", params=sorted(LAUNCHERS))
def multirun(request, tmp_path_factory):
    workdir = tmp_path_factory.mktemp(f"mlflow_{request.param}")
    uri = f"sqlite:///{workdir}/store/mlflow.db"
    result = run_sgnav(
        ["-m", *LAUNCHERS[request.param], "env=toy_line", "agent=toy_walker",
         "tracking=mlflow", f"tracking.uri={uri}", "env.num_episodes=2,3",
         f"env.api_token=${{oc.env:{SECRET_VARIABLE}}}"],  # the command line takes secrets only this way
        workdir, timeout=600, **{SECRET_VARIABLE: SECRET},
    )
    assert result.returncode == 0, result.stderr[-3000:]
    (workdir / "stderr.txt").write_text(result.stderr)
    return workdir, uri


def search_runs(uri: str):
    import mlflow

    mlflow.set_tracking_uri(uri)
    return mlflow.search_runs(search_all_experiments=True)


def test_one_parent_and_two_children(multirun):
    _, uri = multirun
    runs = search_runs(uri)
    assert len(runs) == 3
    parents = runs[runs["tags.sgnav.role"] == "sweep"]
    children = runs[runs["tags.sgnav.role"] != "sweep"]
    assert len(parents) == 1 and len(children) == 2
    parent_id = parents.iloc[0]["run_id"]
    assert set(children["tags.mlflow.parentRunId"]) == {parent_id}
    assert sorted(children["params.env.num_episodes"]) == ["2", "3"]
    for metric in ("metrics.SR", "metrics.SPL", "metrics.SoftSPL"):
        assert children[metric].notna().all()
    assert (children["metrics.SR"] == 1.0).all()
    assert set(children["metrics.episodes"]) == {2.0, 3.0}
    assert sorted(children["tags.mlflow.runName"]) == ["2", "3"]  # the one value the sweep varies
    assert children["tags.sgnav.overrides"].str.contains("env=toy_line").all()  # the full overrides stay a tag
    assert children["tags.sgnav.env"].eq("toy_line").all()
    assert children["tags.sgnav.env.provider"].eq("tests.plugins.toy").all()
    assert children["tags.mlflow.source.git.commit"].notna().all()
    parent = parents.iloc[0]
    assert "env.num_episodes=2,3" in parent["tags.sgnav.overrides"]  # the sweep's own overrides
    assert (children["tags.sgnav.role"] == "job").all()
    assert parent["tags.sgnav.env"] == "toy_line"  # a tag all children share stays on the parent
    assert not isinstance(parent["tags.sgnav.episodes"], str)  # 2 and 3: not shared, not the first child's
    assert parent["status"] == "FINISHED"
    assert parent["start_time"] <= children["start_time"].min() and parent["end_time"] >= children["end_time"].max()


def test_episode_table_reads_back(multirun):
    import mlflow

    _, uri = multirun
    runs = search_runs(uri)
    child_ids = list(runs[runs["tags.sgnav.role"] != "sweep"]["run_id"])
    mlflow.set_experiment("default")  # load_table looks in the active experiment: the config's name
    table = mlflow.load_table("episodes.json", run_ids=child_ids, extra_columns=["run_id"])
    assert len(table) == 5
    assert {"episode_id", "success", "spl", "soft_spl", "failure_reason"} <= set(table.columns)


def test_no_secret_in_params_tags_or_artifacts(multirun):
    workdir, uri = multirun
    runs = search_runs(uri)
    assert not runs.astype(str).apply(lambda col: col.str.contains(SECRET)).any().any()
    assert (runs["params.env.api_token"].dropna() == "***").all()
    store = workdir / "store"
    leaked = [p for p in store.rglob("*") if p.is_file() and SECRET.encode() in p.read_bytes()]
    assert leaked == []
    assert any(store.glob("mlartifacts/**/episodes.json"))


def test_resumed_job_continues_its_run_without_duplicate_rows(tmp_path):
    import mlflow

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    args = ["env=toy_line", "agent=toy_walker", "tracking=mlflow", f"tracking.uri={uri}", "env.num_episodes=4"]
    killed = run_sgnav(args, tmp_path, TOY_KILL_AT_EPISODE="2")
    assert killed.returncode != 0
    for _ in range(2):  # the resume, then a rerun with nothing left to do
        assert run_sgnav(args, tmp_path).returncode == 0
    runs = search_runs(uri)
    assert len(runs) == 1 and runs.iloc[0]["status"] == "FINISHED"
    mlflow.set_experiment("default")
    table = mlflow.load_table("episodes.json", run_ids=[runs.iloc[0]["run_id"]])
    assert sorted(table["episode_id"]) == [f"toy_{i:03d}" for i in range(4)]


def test_headline_metrics_first_and_diagnostics_grouped(multirun):
    _, uri = multirun
    runs = search_runs(uri)
    assert "metrics.sr" not in runs.columns and "metrics.soft_spl" not in runs.columns  # one spelling
    metrics = sorted(c[len("metrics."):] for c in runs.columns if c.startswith("metrics."))
    assert metrics[:3] == ["SPL", "SR", "SoftSPL"]  # code-point order, as MLflow's column picker sorts
    assert "diag/mean_steps" in metrics and "mean_steps" not in metrics
    assert {"episode/success", "episode/spl", "episode/soft_spl", "llm_calls", "episodes"} <= set(metrics)
    assert not [m for m in metrics if "/" not in m and m not in
                {"SR", "SPL", "SoftSPL", "episodes", "llm_calls", "llm_cached_calls",
                 "prompt_tokens", "completion_tokens", "cost_usd"}]


def test_episode_set_is_the_input_dataset_and_protocol_is_tagged(multirun):
    import mlflow

    workdir, uri = multirun
    runs = search_runs(uri)
    children = runs[runs["tags.sgnav.role"] != "sweep"].sort_values("params.env.num_episodes")
    assert "Inferred schema contains integer column" not in (workdir / "stderr.txt").read_text()  # no hint per job
    datasets = [mlflow.get_run(run_id).inputs.dataset_inputs for run_id in children["run_id"]]
    assert [len(d) for d in datasets] == [1, 1]
    assert {d[0].dataset.name for d in datasets} == {"toy_line"}
    assert datasets[0][0].dataset.digest != datasets[1][0].dataset.digest  # 2 vs 3 episodes
    assert list(children["tags.sgnav.episodes"]) == ["2", "3"]
    assert set(children["tags.sgnav.protocol.env"]) == {"toy_line"}
    assert set(children["tags.sgnav.protocol.max_steps"]) == {"50"}
    experiment = mlflow.get_experiment(children.iloc[0]["experiment_id"])
    assert experiment.tags["mlflow.experimentKind"] == "custom_model_development"
    assert "metrics.`SR`" in experiment.tags["mlflow.sharedViewState.sgnav"]


def test_each_job_records_its_environment_in_its_run_dir_and_run(multirun):
    import json
    import tempfile
    from pathlib import Path

    import mlflow

    from sgnav.environment_record import ENVIRONMENT_FILE

    workdir, uri = multirun
    records = sorted((workdir / "runs" / "default" / "multirun").glob(f"*/{ENVIRONMENT_FILE}"))
    assert len(records) == 2
    for path in records:
        record = json.loads(path.read_text())
        assert {"packages", "sgnav", "python", "platform", "cpu", "numpy_simd", "blas",
                "environment_variables"} <= set(record)
        assert record["packages"]["numpy"] and record["packages"]["mlflow"] and record["packages"]["hydra-core"]
    children = search_runs(uri).query("`tags.sgnav.role` != 'sweep'")
    for tag in ("python", "platform", "numpy", "scipy", "mlflow", "hydra-core", "sgnav", "cpu_simd"):
        assert children[f"tags.sgnav.environment.{tag}"].str.len().gt(0).all(), tag
    assert children["tags.sgnav.environment.var.SGNAV_PLUGINS"].eq("tests.plugins.toy").all()
    client = mlflow.MlflowClient(tracking_uri=uri)
    for run_id in children["run_id"]:
        assert ENVIRONMENT_FILE in {f.path for f in client.list_artifacts(run_id)}
        with tempfile.TemporaryDirectory() as tmp:
            logged = json.loads(Path(client.download_artifacts(run_id, ENVIRONMENT_FILE, tmp)).read_text())
        assert logged["packages"] == json.loads(records[0].read_text())["packages"]
