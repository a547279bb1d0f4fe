"""Writing a plugin as a third party: registration errors in one line (a factory the host cannot call as
``factory(config, ctx)``, a schema that is not a dataclass), ``ctx.build_named`` for wrappers, the label
vocabulary, broken third-party plugins skipped with one warning (and ``SGNAV_DISABLE_PLUGINS``), install hints
printed literally."""

from __future__ import annotations

import dataclasses
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import pytest

from sgnav import ComponentSpec, ConfigError, MissingDependencyError, RegistryError, hookimpl
from sgnav.cli import format_labels, label_vocabulary
from sgnav.commands import Command
from sgnav.commonsense import OBJECT_VOCABULARY, ROOM_ANSWERS
from sgnav.context import BuildContext
from sgnav.registry import Registry, load_registry
from sgnav.types import GOAL_CATEGORIES, REGION_TYPES
from tests.conftest import REPO, TOY, TOY_OVERRIDES, run_sgnav


@dataclass
class EmptyConfig:
    pass


@dataclass
class GainConfig:
    gain: float = 1.0
    label: str = "x"


class StillDetector:
    def __init__(self, config, ctx) -> None:
        self.config = config

    def reset(self, episode) -> None:
        pass

    def detect(self, observation) -> list:
        return []


class ConfigOnlyDetector(StillDetector):
    def __init__(self, config) -> None:  # the host passes (config, ctx)
        self.config = config


def plugin(*specs: ComponentSpec, name: str = "acme_plugin", commands: tuple = ()) -> SimpleNamespace:
    @hookimpl
    def sgnav_register_components():
        return list(specs)

    @hookimpl
    def sgnav_register_commands():
        return list(commands)

    return SimpleNamespace(sgnav_register_components=sgnav_register_components,
                           sgnav_register_commands=sgnav_register_commands, __name__=name)


def detector(factory, schema: type = EmptyConfig, name: str = "mine") -> ComponentSpec:
    return ComponentSpec(kind="detector", name=name, factory=factory, schema=schema)


def registration_error(spec: ComponentSpec) -> str:
    with pytest.raises(RegistryError) as err:
        load_registry([plugin(spec)])
    message = str(err.value)
    assert "\n" not in message
    return message


# -- 1. the factory's signature -------------------------------------------------------------------------------


def test_a_class_taking_only_the_config_fails_at_registration_in_one_line():
    message = registration_error(detector(ConfigOnlyDetector, name="onearg"))
    assert message.startswith("detector 'onearg' (plugin acme_plugin): factory ConfigOnlyDetector(config)")
    assert "cannot be called as factory(config, ctx)" in message
    assert "expected a signature like (config, ctx)" in message
    assert "register factory=lambda config, ctx: ConfigOnlyDetector(config)" in message


def build_one(config):
    return StillDetector(config, None)


def build_three(config, ctx, extra):
    return StillDetector(config, ctx)


def build_keyword_only(config, ctx, *, extra):
    return StillDetector(config, ctx)


@pytest.mark.parametrize("factory", [build_one, build_three, build_keyword_only, lambda: None])
def test_factories_the_host_cannot_call_are_refused(factory):
    assert "cannot be called as factory(config, ctx)" in registration_error(detector(factory))


def test_a_factory_that_is_not_callable_is_refused():
    assert "factory 'StillDetector' is not callable" in registration_error(detector("StillDetector"))


def build_args(*args):
    return StillDetector(*args)


def build_defaults(config, ctx=None, extra=1, **more):
    return StillDetector(config, ctx)


def build_rest(config, *rest):
    return StillDetector(config, rest[0])


@pytest.mark.parametrize("factory", [StillDetector, build_args, build_defaults, build_rest, lambda c, ctx: None])
def test_factories_callable_as_factory_config_ctx_are_accepted(factory):
    registry = load_registry([plugin(detector(factory))])
    assert registry.get("detector", "mine").factory is factory


# -- 2. the schema ------------------------------------------------------------------------------------------


class PlainConfig:
    gain: float = 1.0


@pytest.mark.parametrize("schema", [PlainConfig, dict, GainConfig(), None])
def test_a_schema_that_is_not_a_dataclass_type_fails_at_registration_in_one_line(schema):
    message = registration_error(detector(StillDetector, schema=schema, name="plain"))
    assert message.startswith("detector 'plain' (plugin acme_plugin): schema must be a dataclass type")
    assert repr(schema) in message


def test_a_schema_field_without_a_default_fails_at_registration():
    @dataclass
    class NeedsGain:
        gain: float
        label: str = ""

    message = registration_error(detector(StillDetector, schema=NeedsGain))
    assert "schema NeedsGain field(s) gain need a default" in message


# -- 3. ctx.build_named ---------------------------------------------------------------------------------------


def test_build_named_builds_a_registered_component_from_its_defaults_and_overrides(tmp_path):
    registry = load_registry([plugin(detector(StillDetector, GainConfig, "gainy"), detector(StillDetector))])
    ctx = BuildContext(registry=registry, config={"detector": {"name": "mine"}}, run_dir=tmp_path)
    built = ctx.build_named("detector", "gainy", gain=2)
    assert built.config == GainConfig(gain=2.0)  # validated: the int became a float
    assert ctx.build_named("detector", "gainy").config == GainConfig()
    assert ctx.build_named("detector", "gainy") is not ctx.build_named("detector", "gainy")
    assert ctx.built == {}  # the configured detector is another matter
    assert ctx.build("detector").config == EmptyConfig()


def test_build_named_validates_like_any_config(tmp_path):
    needy = ComponentSpec("detector", "needy", StillDetector, EmptyConfig, requires=("sgnav_absent_xyz",))
    broken = ComponentSpec("detector", "broken", lambda c, ctx: object(), EmptyConfig)
    registry = load_registry([plugin(detector(StillDetector, GainConfig, "gainy"), needy, broken)])
    ctx = BuildContext(registry=registry, config={}, run_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"unknown key 'detector\[gainy\]\.gian'; valid keys for "
                                          r"detector\[gainy\]: gain, label"):
        ctx.build_named("detector", "gainy", gian=2)
    with pytest.raises(ConfigError, match=r"detector\[gainy\]\.gain='high' has the wrong type: expected float"):
        ctx.build_named("detector", "gainy", gain="high")
    with pytest.raises(ConfigError, match="unknown detector 'nope'; registered detectors: broken, gainy, needy"):
        ctx.build_named("detector", "nope")
    with pytest.raises(MissingDependencyError, match="needs sgnav_absent_xyz"):
        ctx.build_named("detector", "needy")
    with pytest.raises(ConfigError, match="detector 'broken' .* does not conform to the detector contract"):
        ctx.build_named("detector", "broken")


def test_build_named_builds_a_built_in_without_importing_its_classes(tmp_path):
    registry = load_registry()
    ctx = BuildContext(registry=registry, config={}, run_dir=tmp_path, seed=3)
    inner = ctx.build_named("detector", "sim_semantic", noise="off", min_area=5)
    schema = registry.get("detector", "sim_semantic").schema
    assert inner.config == dataclasses.replace(schema(), noise="off", min_area=5)


# -- 4. the label vocabulary ----------------------------------------------------------------------------------


def test_labels_lists_every_vocabulary_literally():
    text = format_labels()
    lines = set(text.splitlines())
    for label in (*ROOM_ANSWERS, *GOAL_CATEGORIES, *OBJECT_VOCABULARY):
        assert f"  {label}" in lines, label
    assert "  living room" in lines and "  living_room" not in lines
    sizes = {source: len(labels) for _, source, labels in label_vocabulary()}
    assert sizes["sgnav.types.REGION_TYPES"] == 16 and sizes["sgnav.types.GOAL_CATEGORIES"] == 6


def test_the_readme_table_holds_the_vocabulary_as_the_code_defines_it():
    readme = (REPO / "README.md").read_text()
    rows = {}
    for line in readme.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[1].startswith("`") and "`" in cells[2]:
            rows[cells[1]] = re.findall(r"`([^`]+)`", cells[2])
    for _, source, labels in label_vocabulary():
        key = next(cell for cell in rows if cell.startswith(f"`{source.split(',')[0]}`"))
        assert rows[key] == list(labels), source
    assert rows["`sgnav.types.REGION_TYPES`"] == list(REGION_TYPES)


def test_sgnav_plugins_labels_prints_them(workdir):
    shown = run_sgnav(["plugins", "--labels"], workdir)
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout.strip() == format_labels()


# -- 5. broken third-party plugins ----------------------------------------------------------------------------


def test_a_broken_lenient_plugin_is_skipped_whole_and_the_others_stay(capsys):
    registry = Registry()
    good = plugin(detector(StillDetector, name="sim_semantic"), name="builtin")
    bad_name = plugin(detector(StillDetector, name="sim_semantic"), detector(StillDetector, name="extra"), name="dup")
    bad_command = plugin(detector(StillDetector, name="other"), name="cmd",
                         commands=(Command("plugins", "shadows the listing", lambda args: 0),))
    wrong = plugin(detector(ConfigOnlyDetector, name="onearg"), name="arity")
    registry.register_plugin(good, "builtin")
    for obj in (bad_name, bad_command, wrong):
        registry.register_plugin(obj, obj.__name__, strict=False, disable_name=obj.__name__)
    registry.collect_components()
    assert registry.names("detector") == ["sim_semantic"]
    assert registry.get("detector", "sim_semantic").provider == "builtin"
    assert [provider for provider, _ in registry.skipped] == ["dup", "cmd", "arity"]
    assert not any(registry.plugin_manager.is_registered(obj) for obj in (bad_name, bad_command, wrong))
    warnings = capsys.readouterr().err.splitlines()
    assert len(warnings) == 3
    assert warnings[0].startswith("sgnav: warning: skipping the plugin: detector 'sim_semantic' is registered twice")
    assert "command name 'plugins' is taken" in warnings[1]
    assert warnings[2].endswith("; to silence this, set SGNAV_DISABLE_PLUGINS=arity")


def test_a_strict_plugin_whose_hook_raises_still_raises():
    @hookimpl
    def sgnav_register_components():
        raise ValueError("a bug")

    with pytest.raises(ValueError, match="a bug"):
        load_registry([SimpleNamespace(sgnav_register_components=sgnav_register_components, __name__="strict")])


def write_module(folder: Path, name: str, body: str) -> None:
    header = "from dataclasses import dataclass\nfrom sgnav import ComponentSpec, hookimpl\n"
    (folder / f"{name}.py").write_text(header + textwrap.dedent(body))


def third_party_plugins(folder: Path) -> None:
    """A good plugin and four broken ones, as a researcher's package could ship them."""
    write_module(folder, "good_plugin", '''
        @dataclass
        class C:
            gain: float = 1.0

        class Fusion:
            uses_gains = frozenset({"exploitation"})

            def __init__(self, config, ctx):
                self.config = config

            def choose(self, candidates):
                return 0 if candidates else None

        @hookimpl
        def sgnav_register_components():
            return [ComponentSpec("fusion", "good_fusion", Fusion, C, install_hint="pip install 'sgnav[llm]'",
                                  description="a [bold]literal[/bold] description")]
    ''')
    write_module(folder, "arity_plugin", '''
        @dataclass
        class C:
            pass

        class OneArg:
            def __init__(self, config):
                self.config = config

        @hookimpl
        def sgnav_register_components():
            return [ComponentSpec("score", "onearg", OneArg, C)]
    ''')
    write_module(folder, "schema_plugin", '''
        class NotADataclass:
            gain: float = 1.0

        @hookimpl
        def sgnav_register_components():
            return [ComponentSpec("score", "plain", lambda c, ctx: None, NotADataclass)]
    ''')
    write_module(folder, "raising_plugin", '''
        @hookimpl
        def sgnav_register_components():
            raise KeyError("boom")
    ''')
    (folder / "import_plugin.py").write_text("import sgnav_no_such_dependency_xyz\n")


BROKEN = ("arity_plugin", "schema_plugin", "raising_plugin", "import_plugin")


def run_with_plugins(args: list[str], folder: Path, modules: tuple[str, ...], **env: str):
    return run_sgnav(args, folder, SGNAV_PLUGINS=",".join((TOY, *modules)), PYTHONPATH=f"{folder}:{REPO}", **env)


def test_broken_third_party_plugins_are_skipped_and_every_command_still_works(tmp_path):
    third_party_plugins(tmp_path)
    shown = run_with_plugins(["plugins"], tmp_path, ("good_plugin", *BROKEN))
    assert shown.returncode == 0 and "Traceback" not in shown.stderr, shown.stderr
    warnings = shown.stderr.splitlines()
    assert len(warnings) == 4, shown.stderr
    imported, arity, schema, raising = warnings  # imports first, then registrations in SGNAV_PLUGINS order
    assert arity.startswith("sgnav: warning: skipping the plugin: score 'onearg' (plugin arity_plugin): factory "
                            "OneArg(config) cannot be called as factory(config, ctx)")
    assert arity.endswith("; to silence this, set SGNAV_DISABLE_PLUGINS=arity_plugin")
    assert schema.startswith("sgnav: warning: skipping the plugin: score 'plain' (plugin schema_plugin): schema "
                             "must be a dataclass type")
    assert raising.startswith("sgnav: warning: skipping plugin raising_plugin: a hook raised KeyError: 'boom'")
    assert imported.startswith("sgnav: warning: skipping the plugin: SGNAV_PLUGINS names 'import_plugin', which "
                               "cannot be imported: ModuleNotFoundError")
    listing = shown.stdout
    assert "good_fusion" in listing and "toy_line" in listing and "sim_semantic" in listing
    assert "onearg" in listing and "plain" in listing  # only in the "skipped:" lines at the end
    assert "a [bold]literal[/bold] description" in listing  # rich markup is not applied to plugin text
    assert "skipped: arity_plugin: score 'onearg'" in listing

    ran = run_with_plugins(TOY_OVERRIDES, tmp_path, ("good_plugin", *BROKEN))
    assert ran.returncode == 0, ran.stderr
    assert any(tmp_path.glob("runs/default/*/results.jsonl"))

    quiet = run_with_plugins(["plugins"], tmp_path, ("good_plugin", *BROKEN),
                             SGNAV_DISABLE_PLUGINS=",".join(BROKEN))
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr


def test_a_hook_signature_unlike_its_spec_skips_the_plugin(tmp_path):
    write_module(tmp_path, "wrong_hook", '''
        @hookimpl
        def sgnav_episode_end(row, run_dir, extra):
            pass
    ''')
    shown = run_with_plugins(["plugins"], tmp_path, ("wrong_hook",))
    assert shown.returncode == 0, shown.stderr
    (warning,) = shown.stderr.splitlines()
    assert warning.startswith("sgnav: warning: skipping the plugin: Plugin 'wrong_hook' for hook 'sgnav_episode_end'")
    assert "extra" in warning and warning.endswith("set SGNAV_DISABLE_PLUGINS=wrong_hook")


# -- 6. install hints -----------------------------------------------------------------------------------------


def test_install_hints_print_literally(tmp_path):
    write_module(tmp_path, "needs_clip", '''
        @dataclass
        class C:
            pass

        @hookimpl
        def sgnav_register_components():
            return [ComponentSpec("score", "needs_clip", lambda c, ctx: None, C, requires=("sgnav_absent_clip",),
                                  install_hint="pip install 'sgnav[clip]'")]
    ''')
    shown = run_with_plugins(["plugins"], tmp_path, ("needs_clip",))
    assert shown.returncode == 0, shown.stderr
    line = next(line for line in shown.stdout.splitlines() if "needs_clip" in line)
    assert "missing sgnav_absent_clip (pip install 'sgnav[clip]')" in line


def test_the_built_in_hints_name_their_extras():
    hints = {spec.install_hint for spec in load_registry().specs() if spec.install_hint}
    assert any("[clip]" in hint for hint in hints)  # what `sgnav plugins` prints when open_clip is missing


def test_plugins_help_names_the_labels_flag(workdir):
    shown = run_sgnav(["plugins", "--help"], workdir)
    assert shown.returncode == 0 and "--labels" in shown.stdout, shown.stderr
