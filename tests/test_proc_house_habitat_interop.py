"""Episode files that habitat-lab itself reads and writes: sgnav export -> habitat-lab's ``ObjectNavDatasetV1``
(``from_json``, then its own ``to_json``) -> sgnav import, compared field by field.

habitat-lab's package imports habitat-sim and its magnum / corrade bindings at import time, though reading and
writing dataset files uses none of them, and habitat-sim is not on PyPI. So the habitat-lab side runs in a
subprocess that stands in for those simulator modules with empty fake modules in ``sys.modules`` (any attribute
is a placeholder class) while habitat-lab is imported; all the dataset code that runs is habitat-lab's own.
Skipped where habitat-lab is not installed (``.ci/run`` installs it: see the ``interop`` extra).
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv
from sgnav_plugins.proc_house.episodes import GoalObject
from sgnav_plugins.proc_house.habitat_json import read_dataset

HABITAT_FLOAT = 1e-5  # habitat-lab writes floats with 5 decimals (DatasetFloatJSONEncoder)

HABITAT_ROUND_TRIP = r"""
import importlib.abc, importlib.machinery, importlib.util, json, sys, types

SIMULATOR_MODULES = {"habitat_sim", "magnum", "corrade"}


class Placeholder:
    def __init__(self, *args, **kwargs):
        pass


class PlaceholderType(type):
    # any attribute of a placeholder class is another one: annotations, decorators and base classes all resolve
    def __getattr__(cls, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return PlaceholderType(name, (Placeholder,), {})

    def __getitem__(cls, item):
        return cls

    def __or__(cls, other):
        return cls

    __ror__ = __or__


class FakeModule(types.ModuleType):
    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return PlaceholderType(name, (Placeholder,), {})


class FakeSimulatorFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def __init__(self, names):
        self.names = names

    def find_spec(self, fullname, path, target=None):
        if fullname.split(".")[0] in self.names:
            return importlib.machinery.ModuleSpec(fullname, self, is_package=True)
        return None

    def create_module(self, spec):
        module = FakeModule(spec.name)
        module.__path__ = []
        return module

    def exec_module(self, module):
        pass


missing = {name for name in SIMULATOR_MODULES if importlib.util.find_spec(name) is None}
sys.meta_path.insert(0, FakeSimulatorFinder(missing))

import habitat
from habitat.core.simulator import AgentState
from habitat.datasets.object_nav.object_nav_dataset import ObjectNavDatasetV1
from habitat.tasks.nav.object_nav_task import ObjectGoal, ObjectGoalNavEpisode, ObjectViewLocation

source, target = sys.argv[1], sys.argv[2]
dataset = ObjectNavDatasetV1()
with open(source, encoding="utf-8") as handle:
    dataset.from_json(handle.read())
goals = [g for objects in dataset.goals_by_category.values() for g in objects]
views = [v for g in goals for v in g.view_points]
assert all(type(e) is ObjectGoalNavEpisode and e.goals for e in dataset.episodes)
assert all(type(g) is ObjectGoal for g in goals)
assert all(type(v) is ObjectViewLocation and type(v.agent_state) is AgentState for v in views)
with open(target, "w", encoding="utf-8") as handle:
    handle.write(dataset.to_json())
print(json.dumps({"version": habitat.__version__, "episodes": len(dataset.episodes), "goals": len(goals),
                  "view_points": len(views), "stand_ins": sorted(missing)}))
"""


def habitat_lab_version() -> str:
    try:
        return importlib.metadata.version("habitat-lab")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("habitat-lab is not installed (see .ci/run: the interop extra, then habitat-lab --no-deps)")


def assert_goal_matches(read: GoalObject, made: GoalObject) -> None:
    for field in dataclasses.fields(GoalObject):
        value, expected = getattr(read, field.name), getattr(made, field.name)
        if isinstance(expected, np.ndarray):
            np.testing.assert_allclose(value, expected, atol=HABITAT_FLOAT, rtol=0, err_msg=field.name)
        elif isinstance(expected, tuple):
            np.testing.assert_allclose(value, expected, atol=HABITAT_FLOAT, rtol=0, err_msg=field.name)
        else:
            assert value == expected and type(value) is type(expected), field.name


def test_habitat_lab_reads_and_writes_the_export_and_sgnav_reads_it_back(tmp_path):
    version = habitat_lab_version()
    env = ProcHouseEnv(ProcHouseConfig(num_houses=2, episodes_per_house=3, min_floors=2, max_floors=2))
    exported = env.export_habitat(tmp_path / "sgnav.json")
    rewritten = tmp_path / "habitat.json"
    run = subprocess.run([sys.executable, "-c", HABITAT_ROUND_TRIP, str(exported), str(rewritten)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert report["version"] == "0.3.3", f"habitat-lab {version} reports {report['version']}"

    made_episodes, made_goals = read_dataset(exported)
    episodes, goals = read_dataset(rewritten)
    assert report["episodes"] == len(episodes) == len(made_episodes) == len(env.episodes())
    assert report["goals"] == sum(len(g) for g in made_goals.values())
    assert report["view_points"] == sum(len(g.view_points) for objects in made_goals.values() for g in objects)
    assert {g.floor for objects in goals.values() for g in objects} == {0, 1}  # goal floors came back from info
    for read, made in zip(episodes, made_episodes):
        assert (read.episode_id, read.scene_id, read.object_category, read.info) == (
            made.episode_id, made.scene_id, made.object_category, made.info)
        np.testing.assert_allclose(read.start_position, made.start_position, atol=HABITAT_FLOAT, rtol=0)
        assert math.isclose(read.start_yaw, made.start_yaw, abs_tol=4 * HABITAT_FLOAT)
        assert math.isclose(read.geodesic_distance, made.geodesic_distance, abs_tol=HABITAT_FLOAT)
        assert math.isclose(read.euclidean_distance, made.euclidean_distance, abs_tol=HABITAT_FLOAT)
    assert goals.keys() == made_goals.keys()
    for key, objects in made_goals.items():
        assert len(goals[key]) == len(objects)
        for read_goal, made_goal in zip(goals[key], objects):
            assert_goal_matches(read_goal, made_goal)

    rerun = ProcHouseEnv(ProcHouseConfig(episodes_path=str(rewritten)))
    assert [e.episode_id for e in rerun.episodes()] == [e.episode_id for e in env.episodes()]
    obs = rerun.reset(rerun.episodes()[0].episode_id)
    assert obs.pose.position == pytest.approx(env.objectnav_episodes()[0].start_position, abs=HABITAT_FLOAT)
