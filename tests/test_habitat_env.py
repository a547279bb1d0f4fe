"""``env=habitat``: habitat-lab's own ``habitat.Env``, ObjectNav task and measures on ``ProcHouseSim-v0``, checked against
``env=proc_house`` on exported episodes: the same actions step by step, and habitat-lab's success, SPL and SoftSPL
equal to sgnav's within 1e-6 on every episode; ``SgnavHabitatAgent`` under ``habitat.Benchmark``; the MLflow
protocol tags; the one-line errors; the habitat-sim stand-ins.

Skipped where habitat-lab is not installed (``.ci/run`` installs it after the main tests: the ``habitat`` extra,
then ``habitat-lab==0.3.320260507`` with ``--no-deps``).
"""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from sgnav_plugins.habitat.stand_ins import STAND_IN_MODULES, habitat_lab_version
from tests.conftest import assert_one_line_error, run_sgnav

if habitat_lab_version() is None:
    pytest.skip("habitat-lab is not installed (see .ci/run: the habitat extra, then habitat-lab --no-deps)",
                allow_module_level=True)

from sgnav.context import BuildContext  # noqa: E402
from sgnav.errors import MissingDependencyError, SgnavError  # noqa: E402
from sgnav.registry import default_registry  # noqa: E402
from sgnav.runner import run_episode  # noqa: E402
from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv  # noqa: E402
from tests.test_core_configs import compose_config  # noqa: E402

STEPS = 150  # short episodes: starts within 5 m of a goal
TOLERANCE = 1e-6
FAST = ["tracking=none", "artifact_episodes=0", "~measures.pictures"]
HABITAT_OVERRIDES = ["env.resolution=160x120", f"env.overrides=['habitat.environment.max_episode_steps={STEPS}']"]
RUNS: dict[tuple[str, str], dict[str, tuple[list[int], dict[str, Any]]]] = {}


@pytest.fixture(scope="module")
def episodes_file(tmp_path_factory) -> Path:
    """10 proc_house episodes (5 houses, some with 2 floors) as habitat ObjectNav JSON (``sgnav episodes``)."""
    env = ProcHouseEnv(ProcHouseConfig(num_houses=5, episodes_per_house=2, max_geodesic=5.0))
    return env.export_habitat(tmp_path_factory.mktemp("episodes") / "short.json.gz")


def env_overrides(kind: str, path: Path) -> list[str]:
    if kind == "proc_house":
        return [f"env.episodes_path={path}", f"env.max_steps={STEPS}"]
    return ["env=habitat", f"env.data_path={path}", *HABITAT_OVERRIDES]


def run_all(kind: str, experiment: str, path: Path, run_dir: Path) -> dict[str, tuple[list[int], dict[str, Any]]]:
    """episode id -> (the agent's actions, the result row) of every episode, built as the runner builds a job."""
    key = (kind, experiment)
    if key not in RUNS:
        overrides = FAST + env_overrides(kind, path) + ([f"experiment={experiment}"] if experiment != "default" else [])
        config = compose_config(overrides)
        ctx = BuildContext(default_registry(), config, run_dir)
        env = ctx.build("env")
        ctx.env = env
        agent, measures = ctx.build("agent"), ctx.build_measures()
        results = {}
        for episode in env.episodes():
            actions: list[int] = []
            act = agent.act

            def recording(obs, act=act, actions=actions):
                action = act(obs)
                actions.append(int(action))
                return action

            agent.act = recording
            row = run_episode(env, agent, measures, episode, ctx.telemetry)
            agent.act = act
            results[episode.episode_id] = (actions, row)
        env.close()
        RUNS[key] = results
    return RUNS[key]


# -- the stand-ins ----------------------------------------------------------------------------------------------

IMPORT_PROBE = r"""
import importlib.abc, json, sys
SIM = ("habitat_sim", "magnum", "corrade")
importers = set()

class Recorder(importlib.abc.MetaPathFinder):
    # who asks for habitat-sim or its bindings; they stay missing (find_spec None: ModuleNotFoundError)
    def find_spec(self, fullname, path, target=None):
        if fullname.split(".")[0] in SIM:
            frame = sys._getframe(1)
            while frame is not None and not str(frame.f_globals.get("__name__", "")).startswith(("habitat", "sgnav")):
                frame = frame.f_back
            importers.add(frame.f_globals["__name__"] if frame is not None else "?")
        return None

sys.meta_path.insert(0, Recorder())
mode = sys.argv[1]
if mode == "all":
    from sgnav_plugins.habitat.stand_ins import import_habitat
    import_habitat()
    import habitat.tasks.nav.object_nav_task, habitat.datasets.object_nav.object_nav_dataset, habitat.core.benchmark
    import sgnav_plugins.habitat.sim, sgnav_plugins.habitat.agent
    print(json.dumps(sorted(importers)))
else:  # every stand-in but one: the real one must fail on habitat-sim
    from sgnav_plugins.habitat import stand_ins
    stand_ins.install_stand_ins()
    del sys.modules[mode]
    if mode == "habitat.tasks.rearrange.rearrange_sim":  # the real submodule, below the stand-in package
        import importlib.util
        root = list(importlib.util.find_spec("habitat").submodule_search_locations)[0]
        sys.modules["habitat.tasks.rearrange"].__path__ = [root + "/tasks/rearrange"]
    try:
        import habitat, habitat.gym.gym_wrapper, habitat.core.vector_env
        print(json.dumps("imported"))
    except ImportError as exc:
        print(json.dumps(exc.name))
"""


def probe(mode: str) -> Any:
    run = subprocess.run([sys.executable, "-c", IMPORT_PROBE, mode], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


GUARDED_IMPORTERS = [
    "habitat.sims.habitat_simulator",  # _try_register_habitat_sim: a placeholder Sim-v0 without it
    "habitat.sims.habitat_simulator.habitat_simulator",  # imported under habitat-lab's own try/except
    "habitat.tasks.nav.instance_image_nav_task",
    "habitat.tasks.nav.nav",  # VelocityControl, only for the velocity action
    "habitat.utils.profiling_wrapper",
    "sgnav_plugins.habitat.stand_ins",  # the check whether habitat-sim is there
]
"""Modules on the path of ``import habitat`` (and what env=habitat imports) that ask for habitat-sim and cope
with its absence (habitat-lab 0.3.3)."""


def test_the_stand_ins_are_exactly_what_import_habitat_needs_without_habitat_sim():
    # with the stand-ins everything env=habitat needs imports, and only modules that cope with its absence ask for
    # habitat-sim: a new import of habitat-sim on this path (an import error or a new importer) fails here
    assert probe("all") == GUARDED_IMPORTERS
    for module in STAND_IN_MODULES:  # each stand-in replaces a module that does import habitat-sim or magnum
        assert probe(module) in ("habitat_sim", "magnum"), module


# -- the simulator and the env ----------------------------------------------------------------------------------


def test_proc_house_sim_renders_and_judges_as_proc_house(episodes_file):
    import numpy as np

    from sgnav_plugins.habitat.config import HabitatEnvConfig
    from sgnav_plugins.habitat.env import HabitatEnv

    habitat_env = HabitatEnv(HabitatEnvConfig(data_path=str(episodes_file), resolution="160x120"))
    proc_env = ProcHouseEnv(ProcHouseConfig(episodes_path=str(episodes_file)))
    assert habitat_env.simulator == "proc_house"
    assert habitat_env.task_spec() == proc_env.task_spec()
    assert [e.episode_id for e in habitat_env.episodes()] == [e.episode_id for e in proc_env.episodes()]
    assert [e.scene_id for e in habitat_env.episodes()] == [e.scene_id for e in proc_env.episodes()]
    tags = habitat_env.protocol_tags()
    assert tags["sgnav.protocol.habitat_lab"].startswith("0.3.3 ") and tags["sgnav.protocol.simulator"] == "ProcHouseSim-v0"
    for episode in habitat_env.episodes()[:3]:
        a, b = proc_env.reset(episode.episode_id), habitat_env.reset(episode.episode_id)
        stored = habitat_env.habitat_episode(episode.episode_id).info["geodesic_distance"]
        assert habitat_env.habitat_start == pytest.approx(proc_env.geodesic_start, abs=TOLERANCE)
        assert habitat_env.habitat_start == pytest.approx(stored, abs=1e-5)
        for action in [None, "move_forward", "turn_left", "move_forward", "look_down", "look_down", "turn_right",
                       "move_forward", "look_up", "stop"]:
            if action is not None:
                a, b = proc_env.step(action), habitat_env.step(action)
            assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.semantic, b.semantic)
            assert a.semantic_categories == b.semantic_categories and a.goal_category == b.goal_category
            assert np.abs(a.depth - b.depth).max() <= 1e-6 and np.array_equal(a.depth == 0, b.depth == 0)
            assert a.pose == b.pose and (a.done, a.collided, a.step) == (b.done, b.collided, b.step)
            np.testing.assert_allclose(b.gps, a.gps, atol=1e-5)  # habitat-lab's GPS sensor works in float32
            assert b.compass == pytest.approx(a.compass, abs=1e-6)
        mine, theirs = proc_env.episode_metrics(), habitat_env.episode_metrics()
        for key in ("spl", "soft_spl", "distance_to_goal", "geodesic_start", "path_length"):
            assert getattr(theirs, key) == pytest.approx(getattr(mine, key), abs=TOLERANCE), key
        assert (theirs.success, theirs.steps, theirs.collisions) == (mine.success, mine.steps, mine.collisions)
        assert theirs.extra["sgnav_spl"] == mine.spl and theirs.extra["sgnav_distance_to_goal"] == mine.distance_to_goal
    habitat_env.close()


@pytest.mark.parametrize("experiment", ["baseline", "default"])
def test_same_actions_and_habitat_measures_equal_sgnav_metrics(experiment, episodes_file, tmp_path):
    ours = run_all("proc_house", experiment, episodes_file, tmp_path / "proc_house")
    theirs = run_all("habitat", experiment, episodes_file, tmp_path / "habitat")
    assert len(ours) >= 10 and ours.keys() == theirs.keys()
    for episode_id, (actions, row) in ours.items():
        habitat_actions, habitat_row = theirs[episode_id]
        assert habitat_actions == actions, episode_id
        for key in ("success", "spl", "soft_spl", "distance_to_goal", "geodesic_start", "path_length"):
            assert habitat_row[key] == pytest.approx(row[key], abs=TOLERANCE), (episode_id, key)
        for key in ("success", "spl", "soft_spl", "distance_to_goal", "geodesic_start"):  # the check columns
            assert habitat_row[f"sgnav_{key}"] == pytest.approx(row[key], abs=TOLERANCE), (episode_id, key)
        assert habitat_row["steps"] == row["steps"] and habitat_row["failure_reason"] == row["failure_reason"]
    assert 0 < sum(r["success"] for _, r in ours.values()) <= len(ours)


def test_habitat_benchmark_with_sgnav_habitat_agent_gives_the_same_sr_and_spl(episodes_file, tmp_path):
    import habitat
    from habitat.config import read_write
    from omegaconf import OmegaConf

    from sgnav_plugins.habitat.agent import SgnavHabitatAgent
    from sgnav_plugins.habitat.config import HabitatEnvConfig
    from sgnav_plugins.habitat.env import HabitatEnv, outside_hydra_app

    env = HabitatEnv(HabitatEnvConfig(data_path=str(episodes_file), resolution="160x120",
                                      overrides=[f"habitat.environment.max_episode_steps={STEPS}"]))
    config = env.habitat_config
    with read_write(config):
        config.habitat.environment.iterator_options.shuffle = False
    OmegaConf.save(config, tmp_path / "objectnav_proc_house.yaml")  # a user's habitat-lab config file
    categories = dict(env.dataset.category_to_task_category_id)
    env.close()
    with outside_hydra_app():
        benchmark = habitat.Benchmark(str(tmp_path / "objectnav_proc_house.yaml"))
    agent = SgnavHabitatAgent(config, categories, overrides=["tracking=none", "experiment=baseline"], run_dir=tmp_path)
    metrics = benchmark.local_evaluate(agent.attach(benchmark._env))
    rows = [row for _, row in run_all("proc_house", "baseline", episodes_file, tmp_path / "proc_house").values()]
    assert metrics["success"] == pytest.approx(sum(r["success"] for r in rows) / len(rows), abs=TOLERANCE)
    assert metrics["spl"] == pytest.approx(sum(r["spl"] for r in rows) / len(rows), abs=TOLERANCE)


def test_an_mlflow_run_from_env_habitat_names_habitat_lab_and_the_dataset(episodes_file, workdir):
    import mlflow

    uri = f"sqlite:///{workdir / 'mlflow.db'}"
    result = run_sgnav(["env=habitat", f"env.data_path={episodes_file}", *HABITAT_OVERRIDES[:1],
                        "env.overrides=['habitat.environment.max_episode_steps=20']", "experiment=baseline",
                        "episodes.limit=1", "artifact_episodes=0", "tracking=mlflow", f"tracking.uri={uri}"], workdir)
    assert result.returncode == 0, result.stderr[-3000:]
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(search_all_experiments=True)
    assert len(runs) == 1
    tags = mlflow.get_run(runs["run_id"][0]).data.tags
    assert tags["sgnav.protocol.env"] == "habitat"
    assert tags["sgnav.protocol.habitat_lab"] == f"0.3.3 ({habitat_lab_version()})"
    assert tags["sgnav.protocol.habitat_dataset"] == f"ObjectNav-v1:{episodes_file}"
    assert tags["sgnav.protocol.dataset"] == f"habitat/{episodes_file.name}"
    assert tags["sgnav.protocol.simulator"] == "ProcHouseSim-v0" and tags["sgnav.protocol.pose"] == "agent_state"
    assert (tags["sgnav.protocol.max_steps"], tags["sgnav.protocol.resolution"]) == ("20", "160x120")


# -- one-line errors --------------------------------------------------------------------------------------------


def real_scene_dataset(episodes_file: Path, target: Path) -> Path:
    """The exported episodes moved to an HM3D-like scene (a real scene needs habitat-sim)."""
    data = json.loads(gzip.decompress(episodes_file.read_bytes()))
    for episode in data["episodes"]:
        episode["scene_id"] = "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
        episode["info"].pop("sgnav_episode_id")
    data["goals_by_category"] = {f"TEEsavR23oF.basis.glb_{k.rsplit('_', 1)[1]}": v
                                 for k, v in data["goals_by_category"].items()}
    target.write_bytes(gzip.compress(json.dumps(data).encode()))
    return target


def test_habitat_only_mistakes_are_one_line_errors(episodes_file, workdir):
    base = ["env=habitat", "tracking=none"]
    assert_one_line_error(run_sgnav(base, workdir), "no dataset file data/datasets/objectnav/hm3d/v1/val/val.json.gz",
                          "env.data_path")
    assert_one_line_error(run_sgnav([*base, f"env.data_path={episodes_file}", "env.categories=[cushion]"], workdir),
                          "'cushion' is not a goal category", "chair")
    real = real_scene_dataset(episodes_file, workdir / "real.json.gz")
    scenes = workdir / "scene_datasets"
    assert_one_line_error(run_sgnav([*base, f"env.data_path={real}", f"env.scenes_dir={scenes}"], workdir),
                          "TEEsavR23oF.basis.glb not found", "env.scenes_dir")
    glb = scenes / "hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
    glb.parent.mkdir(parents=True)
    glb.write_bytes(b"glTF")
    assert_one_line_error(run_sgnav([*base, f"env.data_path={real}", f"env.scenes_dir={scenes}"], workdir),
                          "needs habitat-sim", "conda install habitat-sim")


def test_habitat_lab_missing_is_one_line_naming_the_install(monkeypatch):
    import importlib.util

    from sgnav_plugins.habitat import stand_ins

    real_find_spec = importlib.util.find_spec
    monkeypatch.delitem(sys.modules, "habitat", raising=False)
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "habitat" else real_find_spec(name, *a))
    with pytest.raises(MissingDependencyError) as error:
        stand_ins.import_habitat()
    assert isinstance(error.value, SgnavError) and "\n" not in str(error.value)
    assert "pip install" in str(error.value) and "habitat-lab==0.3.320260507" in str(error.value)


def test_semantic_annotations_name_instances_by_goal_category():
    """HM3D-style annotations (habitat-sim's form): raw names map to sgnav's labels, goal aliases resolved."""
    from types import SimpleNamespace

    from sgnav_plugins.habitat.mapping import semantic_table

    def annotated(semantic_id: int, name: str | None) -> SimpleNamespace:
        category = None if name is None else SimpleNamespace(name=lambda: name)
        return SimpleNamespace(semantic_id=semantic_id, category=category)

    objects = [annotated(3, "Couch"), annotated(4, "TV"), annotated(5, "potted plant"), annotated(6, "Chair"),
               annotated(7, "kitchen counter"), annotated(8, None), None]
    sim = SimpleNamespace(semantic_annotations=lambda: SimpleNamespace(objects=objects))
    assert semantic_table(sim) == {3: "sofa", 4: "tv_monitor", 5: "plant", 6: "chair", 7: "kitchen_counter"}
