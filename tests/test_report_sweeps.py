"""``sgnav report`` over real sweeps: 2 variants x 2 episodes under joblib and submitit_local (jobs in their own
processes), a sharded sweep merged into its variants, and a run logged to and read back from a real
``mlflow server`` on 127.0.0.1."""

from __future__ import annotations

import csv
import io
import json

import pytest

from tests.conftest import run_sgnav
from tests.mlflow_server import mlflow_server

LAUNCHERS = {
    "joblib": ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
    "submitit_local": ["hydra/launcher=submitit_local"],
}
TOY = ["env=toy_line", "agent=toy_walker", "tracking=mlflow"]


def parent_run_id(workdir, name="default") -> str:
    return json.loads((workdir / "runs" / name / "multirun" / "mlflow_parent.json").read_text())["run_id"]


def report_csv(result) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(result)))


@pytest.mark.parametrize("launcher", sorted(LAUNCHERS))
def test_two_variant_sweep_then_report(launcher, tmp_path):
    import mlflow

    uri = f"sqlite:///{tmp_path}/store/mlflow.db"
    swept = run_sgnav(["-m", *LAUNCHERS[launcher], *TOY, f"tracking.uri={uri}", "agent.overshoot=0,1",
                       "env.num_episodes=2"], tmp_path, timeout=600)
    assert swept.returncode == 0, swept.stderr[-3000:]
    assert "sgnav: sweep report ->" in swept.stderr  # the Hydra callback ran after the last job
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(search_all_experiments=True)
    parents = runs[runs["tags.sgnav.role"] == "sweep"]
    children = runs[runs["tags.sgnav.role"] != "sweep"]
    assert len(parents) == 1 and len(children) == 2
    parent = parent_run_id(tmp_path)
    assert parents.iloc[0]["run_id"] == parent
    logged = {a.path for a in mlflow.MlflowClient().list_artifacts(parent, "report")}
    assert {"report/report.md", "report/report.csv", "report/bars.png"} <= logged

    reported = run_sgnav(["report", "--uri", uri, "--parent", parent, "--baseline", "overshoot=0",
                          "--out", str(tmp_path / "out"), "--resamples", "500", "--no-log"], tmp_path)
    assert reported.returncode == 0, reported.stderr[-3000:]
    assert "| overshoot=0 | 1 | 2 | 100.0 [100.0, 100.0]" in reported.stdout
    assert "| overshoot=1 | 1 | 2 | 0.0 [0.0, 0.0]" in reported.stdout
    rows = {r["variant"]: r for r in report_csv((tmp_path / "out" / "report.csv").read_text())}
    assert set(rows) == {"overshoot=0", "overshoot=1"}
    failing = rows["overshoot=1"]
    assert (failing["paired_episodes"], failing["mcnemar_b"], failing["mcnemar_c"]) == ("2", "2", "0")
    assert float(failing["mcnemar_p"]) == pytest.approx(0.5) and float(failing["delta_sr"]) == -1.0
    assert float(failing["delta_spl"]) == pytest.approx(-1.0)

    # --parent finds the store the sweep recorded (no --uri); --metric compares any column or logged metric
    more = run_sgnav(["report", "--parent", parent, "--metric", "steps", "--metric", "mean_steps",
                      "--metric", "failures_stuck", "--metric", "failures_overshoot", "--out", str(tmp_path / "more"), "--resamples", "500",
                      "--no-log"], tmp_path)
    assert more.returncode == 0, more.stderr[-3000:]
    assert "| steps | mean_steps | failures_stuck | failures_overshoot |" in more.stdout
    extra = {r["variant"]: r for r in report_csv((tmp_path / "more" / "report.csv").read_text())}
    assert {float(r["metric:failures_stuck"]) for r in extra.values()} == {0.0}  # logged as 0, not missing
    assert float(extra["overshoot=1"]["metric:failures_overshoot"]) == 2.0
    steps = extra["overshoot=1"]
    assert float(steps["metric:steps_low"]) <= float(steps["metric:steps"]) <= float(steps["metric:steps_high"])
    by_folder = run_sgnav(["report", "--parent", "runs/default/multirun", "--no-log", "--resamples", "200",
                           "--out", str(tmp_path / "folder")], tmp_path)
    assert by_folder.returncode == 0 and "| overshoot=0 | 1 | 2 |" in by_folder.stdout
    unknown = run_sgnav(["report", "--parent", parent, "--metric", "nope", "--no-log"], tmp_path)
    assert unknown.returncode == 2 and "--metric 'nope' is neither an episode column nor a logged metric" in (
        unknown.stderr)


def test_shards_of_a_variant_become_one_row_and_mistakes_are_one_line(tmp_path):
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    swept = run_sgnav(["-m", *TOY, f"tracking.uri={uri}", "agent.overshoot=0,1", "episodes.shard=0/2,1/2",
                       "env.num_episodes=4"], tmp_path, timeout=600)
    assert swept.returncode == 0, swept.stderr[-3000:]
    reported = run_sgnav(["report", "--uri", uri, "--experiment", "default", "--out", str(tmp_path / "out"),
                          "--resamples", "200"], tmp_path)
    assert reported.returncode == 0, reported.stderr[-3000:]
    rows = report_csv((tmp_path / "out" / "report.csv").read_text())
    assert sorted((r["variant"], r["runs"], r["episodes"]) for r in rows) == [
        ("overshoot=0", "2", "4"), ("overshoot=1", "2", "4")]
    assert (tmp_path / "out" / "sr_spl_vs_agent_overshoot.png").is_file()
    bad = run_sgnav(["report", "--uri", uri, "--experiment", "default", "--baseline", "nope"], tmp_path)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines()[-1] == (
        "sgnav: error: --baseline 'nope' is not a variant here; variants: overshoot=0, overshoot=1")
    missing = run_sgnav(["report", "--uri", f"sqlite:///{tmp_path}/none.db", "--experiment", "x"], tmp_path)
    assert missing.returncode == 2 and "no MLflow store at" in missing.stderr
    neither = run_sgnav(["report", "--uri", uri], tmp_path)
    assert neither.returncode == 2 and "--parent" in neither.stderr


def test_a_run_logged_to_a_real_mlflow_server_reads_back(tmp_path):
    from mlflow.tracking import MlflowClient

    with mlflow_server(f"sqlite:///{tmp_path}/server.db", tmp_path / "artifacts", tmp_path / "server.log") as url:
        ran = run_sgnav([*TOY, f"tracking.uri={url}", "env.num_episodes=3", "agent.overshoot=1"], tmp_path)
        # the server's log too: a server that shut down mid-run (seen once, under load) says so there
        server_log = (tmp_path / "server.log").read_text()[-1500:]
        assert ran.returncode == 0, ran.stderr[-3000:] + "\n--- server log ---\n" + server_log
        client = MlflowClient(tracking_uri=url)
        experiment = client.get_experiment_by_name("default")
        (run,) = client.search_runs([experiment.experiment_id])
        assert run.data.metrics["SR"] == 0.0 and run.data.metrics["episodes"] == 3.0
        assert run.data.tags["sgnav.protocol.env"] == "toy_line"
        assert run.inputs.dataset_inputs[0].dataset.name == "toy_line"
        assert "episodes.json" in {a.path for a in client.list_artifacts(run.info.run_id)}
        reported = run_sgnav(["report", "--uri", url, "--experiment", "default", "--out", str(tmp_path / "out"),
                              "--resamples", "200"], tmp_path)
        assert reported.returncode == 0, reported.stderr[-3000:]
        # a lone variant is named by all its overrides
        assert "| agent=toy_walker,overshoot=1,env=toy_line,num_episodes=3 | 1 | 3 | 0.0 [0.0, 0.0]" in reported.stdout
        assert f"{url}/#/experiments/{experiment.experiment_id}/runs?workflowType=machine_learning" in reported.stderr
    assert list((tmp_path / "artifacts").rglob("episodes.json"))  # the server stored the artifacts
