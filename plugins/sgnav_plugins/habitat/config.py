"""The typed config of ``env=habitat`` (free of habitat-lab imports, so registering the plugin stays light)."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

RESOLUTION = re.compile(r"^(\d+)x(\d+)$")


@dataclass
class HabitatEnvConfig:
    """Config of the ``habitat`` env: habitat-lab's ``habitat.Env`` built from a habitat-lab config.

    ``config_path`` is a habitat-lab config (a path inside habitat-lab's config folder, or a file), ``overrides``
    any habitat-lab values in Hydra syntax (``habitat.environment.max_episode_steps=100``). ``data_path``,
    ``scenes_dir`` and ``split`` set the dataset's (``""`` keeps the habitat config's). ``simulator``: ``auto``
    runs ProcHouseSim-v0 when every episode is a proc_house scene (exported by ``sgnav episodes``) and
    habitat-sim's ``Sim-v0`` otherwise. ``pose``: where the agent's pose comes from: ``agent_state`` (the
    simulator's agent state: world position with its height, as the authors' code) or ``gps_compass`` (the
    task's GPS and compass only: the start frame, no height). ``categories``: only episodes of these goal
    categories (empty: all). ``resolution``: ``WxH`` of every camera sensor (``""`` keeps the config's).
    ``semantic_sensor``: add a semantic sensor on the depth camera where the config has none (the ``sim_semantic``
    detector reads instance ids; habitat-lab's ObjectNav configs have rgb and depth only).
    """

    config_path: str = "benchmark/nav/objectnav/objectnav_hm3d.yaml"
    overrides: list[str] = field(default_factory=list)
    data_path: str = ""
    scenes_dir: str = ""
    split: str = "val"
    simulator: Literal["auto", "habitat_sim", "proc_house"] = "auto"
    pose: Literal["agent_state", "gps_compass"] = "agent_state"
    categories: list[str] = field(default_factory=list)
    resolution: str = ""
    semantic_sensor: bool = True

    def __post_init__(self) -> None:
        if not self.config_path:
            raise ValueError("config_path='' : name a habitat-lab config, e.g. benchmark/nav/objectnav/objectnav_hm3d.yaml")
        if self.resolution and not RESOLUTION.match(self.resolution):
            raise ValueError(f"resolution={self.resolution!r}: must be WxH in pixels (e.g. 640x480), or '' for the config's")
        for override in self.overrides:
            if "=" not in override:
                raise ValueError(f"overrides: {override!r} is not key=value (habitat-lab's Hydra syntax)")
