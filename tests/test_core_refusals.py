"""Mistakes found before the first episode: one ``sgnav: error:`` line, exit 2, within seconds, and nothing left
behind: no file in ``runs/`` (no ``.hydra/``, log or run signature) and no MLflow store."""

from __future__ import annotations

import gzip
import json
import os
import socket
import time
from pathlib import Path

import pytest

from sgnav.cli import check_secret_overrides
from sgnav.errors import ConfigError
from sgnav.run_dir import run_dir_lock
from tests.conftest import TOY_OVERRIDES, assert_one_line_error, bound_by_permissions, run_sgnav

CANARY = "pw-SGNAV-CLI-CANARY-7f3e"
TOY_MLFLOW = ["env=toy_line", "agent=toy_walker", "env.num_episodes=2", "tracking=mlflow"]


def files_under(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.is_file()] if folder.exists() else []


def assert_refused(result, workdir: Path, *fragments: str) -> None:
    assert_one_line_error(result, *fragments)
    assert files_under(workdir / "runs") == []
    assert not list(workdir.rglob("mlflow.db"))


def dead_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# -- secrets on the command line -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("override", "hint"),
    [
        (f"+foo.token={CANARY}", "foo.token_env=<VARIABLE>"),
        (f"score.llm.api_key={CANARY}", "score.llm.api_key_env=<VARIABLE>"),
        (f"score.llm.api_base=http://user:{CANARY}@127.0.0.1:1/v1", "'<scheme>://<user>:${oc.env:<VARIABLE>}@"),
        (f"+foo.bar={CANARY}", "holds the secret of an environment variable"),  # SGNAV_CANARY_TOKEN's value
    ],
)
def test_secrets_on_the_command_line_are_refused_without_being_shown(workdir, override, hint):
    result = run_sgnav([*TOY_OVERRIDES, override], workdir, SGNAV_CANARY_TOKEN=CANARY)
    assert_refused(result, workdir, override.lstrip("+").split("=")[0], hint)
    assert CANARY not in result.stdout + result.stderr


def test_secrets_by_variable_and_harmless_values_pass_the_command_line_check():
    check_secret_overrides([
        "score.llm.api_key_env=MY_KEY", "+foo.token='${oc.env:MY_TOKEN}'", "~foo.token", "foo.password=null",
        "score.llm.api_base='http://user:${oc.env:LLM_PASSWORD}@127.0.0.1:8000/v1'", "llm.max_tokens=512",
        "score.llm.api_base=http://127.0.0.1:8000/v1", "-m",
    ])  # fmt: skip
    with pytest.raises(ConfigError, match="a URL with credentials"):
        check_secret_overrides(["tracking.uri=https://admin:literal-password@mlflow.example.org"])


# -- Hydra's own mistakes and unwritable run directories -------------------------------------------------------


def test_an_unknown_launcher_is_one_line_listing_the_launchers(workdir):
    result = run_sgnav([*TOY_OVERRIDES, "hydra/launcher=nope"], workdir)
    assert_refused(result, workdir, "unknown hydra/launcher 'nope'; available: basic, joblib")


def test_a_read_only_runs_folder_is_one_line(workdir):
    (workdir / "runs").mkdir(mode=0o555)
    result = run_sgnav(TOY_OVERRIDES, workdir, prefix=bound_by_permissions())
    assert_refused(result, workdir, "cannot create runs/default: Permission denied", "hydra.run.dir")


def test_an_unset_variable_in_a_value_leaves_no_run_directory(workdir):
    result = run_sgnav([*TOY_OVERRIDES, "hydra.run.dir=runs/job", "env.api_token=${oc.env:SGNAV_NOT_SET_ANYWHERE}"],
                       workdir)
    assert_refused(result, workdir, "Environment variable 'SGNAV_NOT_SET_ANYWHERE' not found")


# -- the tracking store --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("uri", "fragments"),
    [
        ("sqlite:////proc/sgnav/mlflow.db", ["cannot write in /proc"]),
        ("sqlite:///a_file/mlflow.db", ["a_file is a file, not a folder"]),
        ("sqlite:///read_only/mlflow.db", ["cannot write in read_only (Permission denied)"]),
        ("s3://bucket/mlflow", ["is no MLflow tracking URI (scheme 's3')", "sqlite:///<file>"]),
        (f"http://user:{CANARY}@127.0.0.1:DEAD", ["no server accepts connections at 127.0.0.1:", "http://***@"]),
    ],
)
def test_an_unusable_tracking_store_is_refused_before_anything_is_recorded(workdir, uri, fragments):
    (workdir / "a_file").write_text("not a folder")
    (workdir / "read_only").mkdir(mode=0o555)
    uri = uri.replace("DEAD", str(dead_port()))
    if CANARY in uri:  # credentials reach a URI only through a variable
        uri, env = uri.replace(CANARY, "${oc.env:SGNAV_URI_PASSWORD}"), {"SGNAV_URI_PASSWORD": CANARY}
    else:
        env = {}
    started = time.monotonic()
    result = run_sgnav([*TOY_MLFLOW, f"tracking.uri='{uri}'"], workdir, prefix=bound_by_permissions(), **env)
    assert time.monotonic() - started < 30  # the dead server too: a connection check, not MLflow's retries
    assert_refused(result, workdir, *fragments)
    assert CANARY not in result.stdout + result.stderr


# -- the episodes file ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> dict:
    from sgnav_plugins.proc_house.config import ProcHouseConfig
    from sgnav_plugins.proc_house.env import ProcHouseEnv

    path = ProcHouseEnv(ProcHouseConfig(num_houses=1, episodes_per_house=2)).export_habitat(
        tmp_path_factory.mktemp("episodes") / "val.json"
    )
    return json.loads(path.read_text())


def broken(dataset: dict, how: str) -> dict:
    data = json.loads(json.dumps(dataset))
    first = data["episodes"][0]
    if how == "typed":
        first["start_position"] = "1,2,3"
    elif how == "category":
        first["object_category"] = "unicorn"
    return data


@pytest.mark.parametrize(
    ("how", "fragments"),
    [
        ("truncated", ["is not readable JSON", "end-of-stream"]),
        ("typed", ["episodes[0] (id 'val_0_0000_00'): start_position must be a list of 3 finite numbers, got '1,2,3'"]),
        ("category", ["episodes[0] (id 'val_0_0000_00'): object_category 'unicorn' is not a goal category"]),
    ],
)
def test_a_bad_episodes_file_is_refused_before_anything_is_recorded(workdir, dataset, how, fragments):
    path = workdir / "episodes.json.gz"
    text = json.dumps(broken(dataset, how)).encode()
    packed = gzip.compress(text)
    path.write_bytes(packed[: len(packed) // 2] if how == "truncated" else packed)
    result = run_sgnav(
        ["env=proc_house", f"env.episodes_path={path}", "agent=toy_walker", "tracking=mlflow",
         f"tracking.uri=sqlite:///{workdir}/mlflow.db"],
        workdir,
    )  # fmt: skip
    assert_refused(result, workdir, f"episodes_path='{path}'", *fragments)


def test_a_configuration_that_selects_no_episode_is_refused(workdir):
    result = run_sgnav(
        ["env=proc_house", "env.num_houses=1", "env.episodes_per_house=1", "env.min_geodesic=29", "agent=toy_walker",
         "tracking=mlflow", f"tracking.uri=sqlite:///{workdir}/mlflow.db"],
        workdir,
    )  # fmt: skip
    assert_refused(result, workdir, "env 'proc_house' has no episodes with this configuration")


# -- the run directory ---------------------------------------------------------------------------------------


def test_a_corrupt_row_in_the_middle_of_the_results_is_one_line_and_kept(workdir):
    args = [*TOY_OVERRIDES, "env.num_episodes=3", "hydra.run.dir=runs/job"]
    assert run_sgnav(args, workdir).returncode == 0
    results = workdir / "runs" / "job" / "results.jsonl"
    lines = results.read_text().splitlines()
    lines[1] = lines[1][:20] + "\x00garbage"
    results.write_text("\n".join(lines) + "\n")
    result = run_sgnav(args, workdir)
    assert_one_line_error(result, f"{results} line 2 is not an episode row", "delete that line")
    assert results.read_text().splitlines() == lines  # the finished rows are the user's to repair
    assert (workdir / "runs" / "job" / ".hydra").is_dir()  # a run directory that ran keeps its files


def test_a_second_process_on_a_run_directory_stops_at_once_naming_the_first(workdir):
    run_dir = workdir / "runs" / "job"
    run_dir.mkdir(parents=True)
    with run_dir_lock(run_dir):  # this test process is the first
        started = time.monotonic()
        result = run_sgnav([*TOY_OVERRIDES, "hydra.run.dir=runs/job"], workdir)
        waited = time.monotonic() - started
    assert_one_line_error(result, f"the run directory {run_dir} is in use by sgnav process {os.getpid()} on")
    assert waited < 30 and not (run_dir / "results.jsonl").exists()  # it did not wait, nor run an episode
    assert run_sgnav([*TOY_OVERRIDES, "hydra.run.dir=runs/job"], workdir).returncode == 0  # released
    assert len((run_dir / "results.jsonl").read_text().splitlines()) == 4
