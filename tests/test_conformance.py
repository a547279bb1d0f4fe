"""Every registered component conforms to its kind's contract, and one that does not fails to build with one
line naming the method."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest

from sgnav import ComponentSpec
from sgnav.context import BuildContext
from sgnav.errors import ConfigError
from sgnav.interfaces import CONTRACTS
from sgnav.registry import KINDS, default_registry, load_registry
from sgnav.testing import assert_conforms
from sgnav_plugins.fusion import NearestFusion
from tests.test_captioners import TINY_CLIP

DEFAULTS = {
    "env": {"name": "proc_house", "num_houses": 1, "episodes_per_house": 1},
    "agent": {"name": "sgnav"},
    "detector": {"name": "sim_semantic"},
    "captioner": {"name": "cooccurrence"},
    "score": {"name": "none"},
    "predictor": {"name": "none"},
    "verifier": {"name": "none"},
    "fusion": {"name": "nearest"},
    "planner": {"name": "fmm"},
    "tracking": {"name": "none"},
}
TINY = {"model": "sgnav-tiny-clip", "pretrained": None}
OFFLINE = {("captioner", "clip"): TINY, ("score", "clip_text"): TINY, ("score", "clip_visual"): TINY}
"""Values that let a component build offline (a tiny CLIP config instead of pretrained weights)."""


@pytest.fixture(scope="module")
def offline_models(tmp_path_factory):
    import open_clip

    folder = tmp_path_factory.mktemp("open_clip_config")
    (folder / "sgnav-tiny-clip.json").write_text(json.dumps(TINY_CLIP))
    open_clip.add_model_config(folder)


@pytest.fixture(scope="module")
def env():
    ctx = BuildContext(default_registry(), dict(DEFAULTS), run_dir=None)
    return ctx.build("env")


def test_every_kind_has_a_contract():
    assert set(CONTRACTS) == set(KINDS)


@pytest.mark.parametrize(
    "kind, name", [(s.kind, s.name) for s in default_registry().specs()], ids=lambda v: str(v)
)
def test_every_registered_component_conforms(kind, name, env, offline_models, tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-not-used")  # model components check the key is set; no call
    monkeypatch.chdir(tmp_path)  # caches land here
    config = {k: dict(v) for k, v in DEFAULTS.items()}
    if kind == "measure":
        config["measures"] = {name: {}}
        ctx = BuildContext(default_registry(), config, tmp_path, env=env)
        assert [n for n, _ in ctx.build_measures()] == [name]
        return
    if (kind, name) == ("env", "habitat"):  # habitat-lab's habitat.Env, on one exported proc_house house
        from sgnav_plugins.habitat.stand_ins import habitat_lab_version
        from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv

        if habitat_lab_version() is None:
            pytest.skip("env=habitat needs habitat-lab (tests/test_habitat_env.py; .ci/run installs it)")
        path = ProcHouseEnv(ProcHouseConfig(num_houses=1, episodes_per_house=1)).export_habitat(tmp_path / "e.json.gz")
        config[kind] = {"name": name, "data_path": str(path), "resolution": "160x120"}
        BuildContext(default_registry(), config, tmp_path).build(kind)
        return
    small = DEFAULTS["env"] if kind == "env" else {}  # the env's values keep it to one small house
    config[kind] = {**small, "name": name, **OFFLINE.get((kind, name), {})}
    ctx = BuildContext(default_registry(), config, tmp_path, env=None if kind == "env" else env)
    ctx.build(kind)  # builds, checks requirements and conformance


@dataclass
class Empty:
    pass


class FusionWithoutCandidates:
    uses_gains = frozenset()

    def choose(self):  # the contract is choose(candidates)
        return None


def test_a_wrong_signature_fails_to_build_with_one_line_naming_the_method(tmp_path):
    spec = ComponentSpec("fusion", "broken", lambda config, ctx: FusionWithoutCandidates(), Empty)

    class Plugin:
        @staticmethod
        def sgnav_register_components():
            return [spec]

    from sgnav import hookimpl

    Plugin.sgnav_register_components = hookimpl(Plugin.sgnav_register_components)
    registry = load_registry([Plugin])
    ctx = BuildContext(registry, {"fusion": {"name": "broken"}}, tmp_path)
    with pytest.raises(ConfigError) as error:
        ctx.build("fusion")
    message = str(error.value)
    assert "\n" not in message
    assert "fusion 'broken'" in message and "method choose()" in message and "choose(candidates" in message


def test_a_missing_attribute_and_a_missing_method_are_named():
    class NoGains:
        def choose(self, candidates):
            return None

    with pytest.raises(ConfigError, match="no attribute 'uses_gains'"):
        assert_conforms("fusion", NoGains())
    class NoVerify:
        uses_frames = False

    with pytest.raises(ConfigError, match=r"has no method verify\(request"):
        assert_conforms("verifier", NoVerify())
    assert_conforms("fusion", NearestFusion())


def test_building_a_kind_twice_returns_the_same_instance(tmp_path, env):
    ctx = BuildContext(default_registry(), {k: dict(v) for k, v in DEFAULTS.items()}, tmp_path, env=env)
    assert ctx.build("fusion") is ctx.build("fusion")
    agent = ctx.build("agent")
    assert agent.nav.planner is ctx.build("planner")
