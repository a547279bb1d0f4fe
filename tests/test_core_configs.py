"""Every YAML under conf/ composes with the main config and validates against its plugin's schema."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from sgnav.cli import register_resolvers, store_plugin_defaults
from sgnav.context import BuildContext
from sgnav.registry import SINGLE_CHOICE_KINDS, default_registry

CONF = Path(__file__).resolve().parents[1] / "conf"
ALL_YAML = sorted(p for p in CONF.glob("*/*.yaml"))


def users_of_group(group: str) -> list[tuple[str, str, str]]:
    """(kind, component, package) of component configs that pick an option of ``group`` in their defaults list."""
    users = []
    for path in sorted(CONF.glob("*/*.yaml")):
        for entry in (yaml.safe_load(path.read_text()) or {}).get("defaults", []) or []:
            if isinstance(entry, dict):
                for key in entry:
                    name, _, package = str(key).lstrip("/").partition("@")
                    if name == group:
                        users.append((path.parent.name, path.stem, package or group))
    return users


def is_global_preset(group: str) -> bool:
    """A group of ``# @package _global_`` presets that nothing chooses by default (``conf/split/``): ``+group=``."""
    return group != "experiment" and all(
        p.read_text().startswith("# @package _global_") for p in (CONF / group).glob("*.yaml")
    )


def overrides_selecting(group: str, option: str) -> list[str]:
    if group in SINGLE_CHOICE_KINDS or group == "experiment":
        return [f"{group}={option}"]
    if is_global_preset(group):
        return [f"+{group}={option}"]
    users = users_of_group(group)
    assert users, f"conf/{group}/ is used by no component config"
    kind, component, package = users[0]
    return [f"{kind}={component}", f"{group}@{kind}.{package}={option}"]


def compose_config(overrides: list[str]) -> dict:
    registry = default_registry()
    store_plugin_defaults(registry, CONF)
    register_resolvers()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="config", overrides=overrides)
    return OmegaConf.to_container(cfg, resolve=True)


def test_the_default_config_composes_and_validates(tmp_path):
    config = compose_config([])
    BuildContext(default_registry(), config, tmp_path).validate_all()
    assert all(kind in config for kind in SINGLE_CHOICE_KINDS), "config.yaml must choose one component per kind"
    assert {"habitat", "failure_diagnosis", "model_usage"} <= set(config["measures"])


@pytest.mark.parametrize("path", ALL_YAML, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_every_yaml_composes_and_validates(path, tmp_path):
    group, option = path.parent.name, path.stem
    config = compose_config(overrides_selecting(group, option))
    BuildContext(default_registry(), config, tmp_path).validate_all()
    if group in SINGLE_CHOICE_KINDS:
        assert config[group]["name"] == option, f"{path}: 'name' must equal the file stem"


def test_the_multi_floor_split_composes_with_an_experiment(tmp_path):
    config = compose_config(["+split=multi_floor", "experiment=baseline"])
    BuildContext(default_registry(), config, tmp_path).validate_all()
    assert config["name"] == "baseline"
    assert (config["env"]["min_floors"], config["env"]["multi_floor_share"], config["env"]["cross_floor_share"]) == (2, 1, 1)
