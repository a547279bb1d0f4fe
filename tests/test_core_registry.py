"""The registry: duplicates, unknown names, missing dependencies, entry points, autoload switch."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import pytest

from sgnav import ComponentSpec, ConfigError, MissingDependencyError, RegistryError, hookimpl
from sgnav.context import BuildContext
from sgnav.registry import load_registry
from tests.conftest import sgnav_env


@dataclass
class EmptyConfig:
    pass


def make_plugin(*specs: ComponentSpec) -> SimpleNamespace:
    @hookimpl
    def sgnav_register_components():
        return list(specs)

    return SimpleNamespace(sgnav_register_components=sgnav_register_components, __name__=f"plugin{id(specs)}")


@dataclass
class StillDetector:
    """A detector that sees nothing; keeps the config it was built with."""

    config: EmptyConfig

    def reset(self, episode) -> None:
        pass

    def detect(self, observation) -> list:
        return []


def spec(kind: str = "detector", name: str = "mine", **kw) -> ComponentSpec:
    return ComponentSpec(kind=kind, name=name, factory=lambda c, ctx: StillDetector(c), schema=EmptyConfig, **kw)


def test_duplicate_kind_and_name_is_an_error():
    with pytest.raises(RegistryError, match="detector 'twin' is registered twice"):
        load_registry([make_plugin(spec(name="twin")), make_plugin(spec(name="twin"))])


def test_same_name_in_two_kinds_is_fine():
    registry = load_registry([make_plugin(spec("detector", "same"), spec("planner", "same"))])
    assert "same" in registry.names("detector") and "same" in registry.names("planner")


def test_unknown_kind_is_an_error():
    with pytest.raises(RegistryError, match="unknown kind 'gizmo'; valid kinds: env, agent"):
        load_registry([make_plugin(spec(kind="gizmo"))])


def test_unknown_name_lists_the_registered_ones():
    registry = load_registry([make_plugin(spec(name="alpha"), spec(name="beta"))])
    with pytest.raises(ConfigError) as err:
        registry.get("detector", "nope")
    assert "unknown detector 'nope'" in str(err.value)
    assert "alpha" in str(err.value) and "beta" in str(err.value)


def test_missing_dependency_fails_only_when_built(tmp_path):
    needy = spec(name="needy", requires=("sgnav_no_such_module_xyz",), install_hint="pip install 'sgnav[xyz]'")
    registry = load_registry([make_plugin(needy)])  # registering is fine
    assert registry.get("detector", "needy").missing_requirements() == ["sgnav_no_such_module_xyz"]
    ctx = BuildContext(registry=registry, config={"detector": {"name": "needy"}}, run_dir=tmp_path)
    ctx.validate_all()  # validating is fine too
    with pytest.raises(MissingDependencyError, match=r"needs sgnav_no_such_module_xyz.*pip install 'sgnav\[xyz\]'"):
        ctx.build("detector")


def test_build_passes_the_typed_config(tmp_path):
    registry = load_registry([make_plugin(spec(name="plain"))])
    ctx = BuildContext(registry=registry, config={"detector": {"name": "plain"}}, run_dir=tmp_path)
    assert ctx.build("detector") == StillDetector(EmptyConfig())


def test_builtin_plugins_come_through_the_entry_point_group():
    registry = load_registry()
    providers = {s.provider for s in registry.specs()}
    assert any(p.startswith("sgnav 0.1.0 (sgnav_plugins.") for p in providers)
    assert {"mlflow", "none"} <= set(registry.names("tracking"))


def fake_distribution(root: Path) -> None:
    """An installed distribution 'acme-nav' with one entry point in the sgnav group."""
    (root / "acme_nav.py").write_text(textwrap.dedent('''
        from dataclasses import dataclass
        from sgnav import ComponentSpec, hookimpl

        @dataclass
        class AcmeConfig:
            gain: float = 2.0

        @hookimpl
        def sgnav_register_components():
            return [ComponentSpec(kind="fusion", name="acme_fusion", factory=lambda c, ctx: c, schema=AcmeConfig,
                                  description="third-party fusion")]
    '''))
    info = root / "acme_nav-1.2.3.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: acme-nav\nVersion: 1.2.3\n")
    (info / "entry_points.txt").write_text("[sgnav]\nacme = acme_nav\n")


def list_plugins(tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    environment = sgnav_env()
    environment["PYTHONPATH"] = f"{tmp_path}:{environment['PYTHONPATH']}"
    environment.pop("SGNAV_PLUGINS")
    environment.update(env)
    return subprocess.run([sys.executable, "-m", "sgnav.cli", "plugins"], env=environment, capture_output=True,
                          text=True, timeout=120)


def test_third_party_entry_point_is_found_and_autoload_can_be_turned_off(tmp_path):
    fake_distribution(tmp_path)
    shown = list_plugins(tmp_path)
    assert shown.returncode == 0, shown.stderr
    assert "acme_fusion" in shown.stdout and "acme-nav 1.2.3" in shown.stdout

    hidden = list_plugins(tmp_path, SGNAV_DISABLE_PLUGIN_AUTOLOAD="1")
    assert hidden.returncode == 0, hidden.stderr
    assert "acme_fusion" not in hidden.stdout
    assert "mlflow" in hidden.stdout  # built-ins still load

    explicit = list_plugins(tmp_path, SGNAV_DISABLE_PLUGIN_AUTOLOAD="1", SGNAV_PLUGINS="acme_nav")
    assert "acme_fusion" in explicit.stdout


def test_plugins_listing_reports_missing_dependencies(tmp_path):
    (tmp_path / "needy_plugin.py").write_text(textwrap.dedent('''
        from dataclasses import dataclass
        from sgnav import ComponentSpec, hookimpl

        @dataclass
        class C:
            pass

        @hookimpl
        def sgnav_register_components():
            return [ComponentSpec(kind="score", name="needy", factory=lambda c, ctx: None, schema=C,
                                  requires=("sgnav_absent_pkg",), install_hint="pip install 'sgnav[absent]'")]
    '''))
    shown = list_plugins(tmp_path, SGNAV_PLUGINS="needy_plugin")
    assert shown.returncode == 0, shown.stderr
    line = next(line for line in shown.stdout.splitlines() if "needy" in line)
    assert "missing sgnav_absent_pkg" in line
    assert "(pip install 'sgnav[absent]')" in line  # printed literally: rich markup would swallow "[absent]"


def test_a_misspelled_hook_is_an_error():
    @hookimpl
    def sgnav_register_component():  # missing the final "s"
        return []

    plugin = SimpleNamespace(sgnav_register_component=sgnav_register_component, __name__="typo_plugin")
    with pytest.raises(RegistryError, match="sgnav_register_component.*known hooks: .*sgnav_register_components"):
        load_registry([plugin])


def test_a_broken_third_party_plugin_is_skipped_with_one_line_naming_it(tmp_path):
    fake_distribution(tmp_path)
    (tmp_path / "acme_nav.py").write_text("raise ImportError('acme needs libfoo')\n")
    shown = list_plugins(tmp_path)
    assert shown.returncode == 0 and "Traceback" not in shown.stderr, shown.stderr
    (warning,) = shown.stderr.splitlines()
    assert warning.startswith("sgnav: warning: skipping the plugin: plugin acme-nav 1.2.3 (acme_nav)")
    assert "acme needs libfoo" in warning and "SGNAV_DISABLE_PLUGINS=acme" in warning
    assert "mlflow" in shown.stdout  # everything else still works

    for name in ("acme", "acme-nav", "acme_nav"):  # its entry point, its distribution, its module
        quiet = list_plugins(tmp_path, SGNAV_DISABLE_PLUGINS=f"other,{name}")
        assert quiet.returncode == 0, quiet.stderr
        assert "acme" not in quiet.stderr and "mlflow" in quiet.stdout
        assert "SGNAV_DISABLE_PLUGINS names other, which matches no plugin" in quiet.stderr
