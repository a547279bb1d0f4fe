"""Jobs racing to create the same MLflow experiment and sweep parent run, against a real ``mlflow server`` on
127.0.0.1 (issue 24: a 4-job joblib sweep into a new experiment lost a job to ``RESOURCE_ALREADY_EXISTS``)."""

from __future__ import annotations

import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from tests.conftest import run_sgnav
from tests.mlflow_server import mlflow_server

THREADS = 8
ROUNDS = 5
TAGS = {"sgnav.role": "sweep"}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("race_server")
    with mlflow_server(f"sqlite:///{folder}/server.db", folder / "artifacts", folder / "server.log") as url:
        yield url


def race(count: int, work) -> list:
    """``work(index)`` in ``count`` threads released at once; their results in order."""
    start = threading.Barrier(count)

    def one(index: int):
        start.wait()
        return work(index)

    with ThreadPoolExecutor(count) as pool:
        return list(pool.map(one, range(count)))


def test_jobs_racing_to_create_an_experiment_on_a_server_all_get_the_one_experiment(server):
    from mlflow.tracking import MlflowClient

    from sgnav_plugins.tracking import EXPERIMENT_TAGS, get_or_create_experiment

    for round_ in range(ROUNDS):
        name = f"race_experiment_{round_}"
        clients = [MlflowClient(tracking_uri=server) for _ in range(THREADS)]
        ids = race(THREADS, lambda i, c=clients, n=name: get_or_create_experiment(c[i], n, None, EXPERIMENT_TAGS))
        assert len(set(ids)) == 1, ids
        found = MlflowClient(tracking_uri=server).search_experiments(filter_string=f"name = '{name}'")
        assert [e.experiment_id for e in found] == ids[:1]
        assert EXPERIMENT_TAGS.items() <= found[0].tags.items()


def test_jobs_racing_to_create_a_sweep_parent_on_a_server_end_with_one(server):
    from mlflow.entities import ViewType
    from mlflow.tracking import MlflowClient

    from sgnav_plugins.tracking import SWEEP_ID_TAG, get_or_create_experiment, sweep_parent, sweep_parents

    client = MlflowClient(tracking_uri=server)
    experiment_id = get_or_create_experiment(client, "race_parent", None, {})
    for round_ in range(ROUNDS):
        sweep = f"sweep{round_}"
        clients = [MlflowClient(tracking_uri=server) for _ in range(THREADS)]
        # No file lock here: every thread may create a candidate, as jobs on a filesystem whose locks do not bind.
        ids = race(THREADS, lambda i, c=clients, s=sweep: sweep_parent(c[i], experiment_id, s, "race sweep", TAGS))
        assert len(set(ids)) == 1, ids
        assert [r.info.run_id for r in sweep_parents(client, experiment_id, sweep)] == ids[:1]
        every = client.search_runs([experiment_id], f"tags.`{SWEEP_ID_TAG}` = '{sweep}'", ViewType.ALL)
        assert all(r.info.lifecycle_stage == "deleted" for r in every if r.info.run_id != ids[0])
        again = sweep_parent(client, experiment_id, sweep, "race sweep", TAGS)  # a late job finds it
        assert again == ids[0]


class ClientProxy:
    """An MLflow client that forwards every call to ``client``; a test overrides the call whose timing it sets."""

    def __init__(self, client):
        self.client = client

    def __getattr__(self, name):
        return getattr(self.client, name)


def test_a_rival_parent_that_lands_after_a_job_kept_its_own_defers_to_it(tmp_path, monkeypatch):
    """Under load a rival's create, stamped before this job's, can land after this job settled on its own
    candidate; it would outrank it by age, and jobs would split over two parents. The kept candidate wins."""
    from mlflow.tracking import MlflowClient

    import sgnav_plugins.tracking as tracking

    monkeypatch.setattr(tracking, "SWEEP_SETTLE_S", 0.0)
    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    experiment_id = client.create_experiment("late_rival")
    tags = {tracking.SWEEP_ROLE_TAG: "sweep", tracking.SWEEP_ID_TAG: "s"}

    class LateRival(ClientProxy):  # the rival lands just after this job marked its own candidate
        def set_tag(self, run_id, key, value):
            client.set_tag(run_id, key, value)
            self.rival = client.create_run(experiment_id, tags=tags, start_time=1).info.run_id

    job = LateRival(client)
    kept = tracking.sweep_parent(job, experiment_id, "s", "late sweep", TAGS, start_time=1000)
    assert kept != job.rival
    assert client.get_run(kept).data.tags[tracking.SWEEP_KEPT_TAG] == "1"
    # the rival's own job, and any later one, keep the marked candidate although the rival is older
    assert [r.info.run_id for r in tracking.sweep_parents(client, experiment_id, "s")] == [kept, job.rival]
    assert tracking.sweep_parent(client, experiment_id, "s", "late sweep", TAGS) == kept


def test_jobs_racing_to_write_a_new_experiments_view_on_a_server_all_succeed(server):
    """Every job of a sweep writes the runs view into a new experiment; the store inserts the tag, so all but one
    insert fail as duplicates (CI lost a sweep to this) and must write again."""
    from mlflow.tracking import MlflowClient

    from sgnav_plugins.tracking import SHARED_VIEW_PREFIX, get_or_create_experiment, set_view

    view = {"selectedColumns": ["metrics.`SR`"]}
    for round_ in range(ROUNDS):
        experiment_id = get_or_create_experiment(MlflowClient(tracking_uri=server), f"race_view_{round_}", None, {})
        clients = [MlflowClient(tracking_uri=server) for _ in range(THREADS)]
        race(THREADS, lambda i, c=clients, e=experiment_id: set_view(c[i], e, "sgnav", view))
        tags = MlflowClient(tracking_uri=server).get_experiment(experiment_id).tags
        assert json.loads(tags[SHARED_VIEW_PREFIX + "sgnav"]) == view


def test_a_view_write_that_loses_the_race_writes_again(tmp_path):
    """The loser's insert fails as a duplicate; its second write lands, and a failure of another kind is raised."""
    from mlflow.exceptions import MlflowException
    from mlflow.tracking import MlflowClient

    from sgnav_plugins.tracking import SHARED_VIEW_PREFIX, set_view

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    experiment_id = client.create_experiment("views")

    class FailsFirstWrite(ClientProxy):
        def __init__(self, message):
            super().__init__(client)
            self.message, self.writes = message, 0

        def set_experiment_tag(self, *args):
            self.writes += 1
            if self.writes == 1:
                raise MlflowException(self.message, error_code="BAD_REQUEST")
            client.set_experiment_tag(*args)

    loser = FailsFirstWrite("(sqlite3.IntegrityError) UNIQUE constraint failed: experiment_tags.key")
    set_view(loser, experiment_id, "sgnav", {"v": 1})
    assert loser.writes == 2
    assert client.get_experiment(experiment_id).tags[SHARED_VIEW_PREFIX + "sgnav"] == '{"v": 1}'
    refused = FailsFirstWrite("the store refused the tag")
    with pytest.raises(MlflowException, match="refused"):
        set_view(refused, experiment_id, "sgnav", {"v": 2})
    assert refused.writes == 1


def test_a_create_that_loses_the_race_reads_the_winner(tmp_path):
    """The loser's create fails as a duplicate (here: a sqlite store's unique constraint, as MLflow reports
    it), and it reads the experiment another writer created between its look-up and its create."""
    from mlflow.exceptions import MlflowException
    from mlflow.tracking import MlflowClient

    from sgnav_plugins.tracking import get_or_create_experiment, is_duplicate

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path}/mlflow.db")
    winner = client.create_experiment("taken")
    with pytest.raises(MlflowException) as duplicate:
        client.create_experiment("taken")
    assert is_duplicate(duplicate.value)
    assert not is_duplicate(MlflowException("Experiment with id '7' does not exist.", error_code="RESOURCE_DOES_NOT_EXIST"))

    class LateLookup(ClientProxy):  # the first look-up comes before the winner's create
        def __init__(self):
            super().__init__(client)
            self.lookups = 0

        def get_experiment_by_name(self, name):
            self.lookups += 1
            return None if self.lookups == 1 else client.get_experiment_by_name(name)

    late = LateLookup()
    assert get_or_create_experiment(late, "taken", None, {"sgnav.added": "1"}) == winner
    assert late.lookups == 2
    assert client.get_experiment(winner).tags["sgnav.added"] == "1"


JOBS = 8


@pytest.mark.slow
def test_sweeps_of_8_jobs_in_4_processes_into_new_experiments_on_a_server_lose_no_job(server, tmp_path):
    """5 sweeps in a row, each of 8 jobs run 4 at a time (joblib) into an experiment that does not exist yet:
    every sweep exits 0 with 8 children under one parent."""
    import mlflow

    mlflow.set_tracking_uri(server)
    started = time.monotonic()
    for round_ in range(ROUNDS):
        name = f"race_sweep_{round_}"
        result = run_sgnav(
            ["-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=4", f"name={name}", "env=toy_line",
             "agent=toy_walker", "env.num_episodes=1", "tracking=mlflow", f"tracking.uri={server}",
             f"agent.overshoot={','.join(map(str, range(JOBS)))}"],  # one dataset: the jobs also race to log it
            tmp_path, timeout=600,
        )
        assert result.returncode == 0, result.stderr[-3000:]
        assert "Traceback" not in result.stderr, result.stderr[-3000:]
        experiment = mlflow.get_experiment_by_name(name)
        runs = mlflow.search_runs([experiment.experiment_id])
        parents = runs[runs["tags.sgnav.role"] == "sweep"]
        children = runs[runs["tags.sgnav.role"] != "sweep"]
        assert len(parents) == 1, (round_, list(parents["run_id"]))
        assert len(children) == JOBS, (round_, sorted(children["tags.mlflow.runName"]))
        assert set(children["tags.mlflow.parentRunId"]) == {parents.iloc[0]["run_id"]}
        assert (children["status"] == "FINISHED").all()
    print(f"{ROUNDS} sweeps of {JOBS} jobs: {time.monotonic() - started:.1f} s")
