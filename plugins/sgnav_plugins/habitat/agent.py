"""``SgnavHabitatAgent``: the configured sgnav agent as a habitat-lab ``habitat.core.agent.Agent``, so a habitat-lab
user evaluates it with ``habitat.Benchmark`` (or any loop of ``reset()`` / ``act(observations)``) in their own
pipeline::

    benchmark = habitat.Benchmark("my_objectnav.yaml")
    agent = SgnavHabitatAgent(habitat.get_config("my_objectnav.yaml"), categories, overrides=["experiment=baseline"])
    agent.attach(benchmark._env)  # optional, see below
    print(benchmark.local_evaluate(agent))

(``categories``: the dataset's ``category_to_task_category_id``). The sgnav config is composed from sgnav's ``conf/`` with ``overrides`` (as on the command line: ``experiment=...``,
``detector.noise=off``); the task's settings come from the habitat config (``task_spec_of``), the goal category
from the dataset's ``category_to_task_category_id``. A habitat-lab Agent sees only observations: without
``attach(env)`` the pose comes from GPS and compass (the start frame, no height: one floor) and episodes are
numbered; attached to the ``habitat.Env`` it runs in, the pose comes from the simulator's agent state and each
episode's id (which seeds the detector's noise) from the env's current episode, exactly as ``env=habitat``, so
both give the same actions. Semantic instance ids are named through the attached simulator's semantic
annotations; unattached, the ``sim_semantic`` detector sees no categories.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sgnav.context import BuildContext
from sgnav.registry import default_registry
from sgnav.types import Action, EpisodeInfo, TaskSpec

from .env import episode_key, outside_hydra_app, scene_name
from .mapping import (
    ACTION_NAMES,
    ObservationMapper,
    semantic_table,
    sensor_layout,
    step_collided,
    task_spec_of,
    tilt_angles,
)
from .stand_ins import import_habitat

import_habitat()

from habitat.core.agent import Agent as HabitatAgent  # noqa: E402


class TaskOnlyEnv:
    """What the sgnav agent's builders read of an env: its task settings."""

    def __init__(self, spec: TaskSpec) -> None:
        self.spec = spec

    def task_spec(self) -> TaskSpec:
        return self.spec


def compose_sgnav_config(overrides: Sequence[str]) -> dict[str, Any]:
    """sgnav's resolved config (``conf/config.yaml`` with ``overrides``), as the CLI composes it."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from sgnav.cli import find_config_dir, register_resolvers, store_plugin_defaults

    config_dir = find_config_dir()
    store_plugin_defaults(default_registry(), config_dir)
    register_resolvers()
    with outside_hydra_app(), initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
        composed = compose(config_name="config", overrides=list(overrides))
    resolved = OmegaConf.to_container(composed, resolve=True)
    assert isinstance(resolved, dict)
    return {str(k): v for k, v in resolved.items()}


class SgnavHabitatAgent(HabitatAgent):
    """The sgnav agent of ``overrides`` as a habitat-lab Agent (see the module docstring)."""

    def __init__(self, habitat_config: Any, category_to_task_category_id: dict[str, int],
                 overrides: Sequence[str] = (), run_dir: str | Path | None = None) -> None:
        self.habitat_config = habitat_config
        self.config = compose_sgnav_config(overrides)
        self.spec = task_spec_of(habitat_config)
        self.layout = sensor_layout(habitat_config)
        self.category_of_id = {int(v): str(k) for k, v in category_to_task_category_id.items()}
        self._run_dir = Path(run_dir) if run_dir is not None else Path(tempfile.mkdtemp(prefix="sgnav_habitat_agent_"))
        ctx = BuildContext(default_registry(), self.config, self._run_dir)
        ctx.validate_all()
        ctx.env = TaskOnlyEnv(self.spec)
        self.ctx = ctx
        self.agent = ctx.build("agent")
        self.scenes_dir = str(habitat_config.habitat.dataset.scenes_dir)
        self._env: Any = None
        self._mapper: ObservationMapper | None = None
        self._last: Action | None = None
        self._count = 0
        self._semantic: tuple[str, dict[int, str]] = ("", {})

    def attach(self, env: Any) -> SgnavHabitatAgent:
        """Read the pose from ``env``'s simulator and the episode from ``env.current_episode`` (a ``habitat.Env``)."""
        self._env = env
        return self

    def reset(self) -> None:
        self._mapper = None
        self._last = None

    def act(self, observations: Any) -> dict[str, str]:
        env = self._env
        pose = "agent_state" if env is not None else "gps_compass"
        sim = env.sim if env is not None else None
        state = sim.get_agent_state() if sim is not None else None
        if self._mapper is None:
            self._mapper = ObservationMapper(self.spec, self.layout, self.category_of_id, pose, tilt_angles(self.habitat_config))
            episode = env.current_episode if env is not None else None
            self._mapper.reset(episode.start_rotation if episode is not None else [0.0, 0.0, 0.0, 1.0])
            obs = self._mapper.observation(observations, state, self._table(sim, episode), False, False)
            self._count += 1
            if episode is not None:
                info = EpisodeInfo(episode_key(episode, self.scenes_dir), scene_name(str(episode.scene_id), self.scenes_dir),
                                   obs.goal_category, self.spec.max_steps)
            else:
                info = EpisodeInfo(f"episode_{self._count - 1}", "", obs.goal_category, self.spec.max_steps)
            self.agent.reset(info, obs)
        else:
            assert self._last is not None
            self._mapper.record(self._last)
            collided = self._last == Action.MOVE_FORWARD and sim is not None and step_collided(sim)
            episode = env.current_episode if env is not None else None
            obs = self._mapper.observation(observations, state, self._table(sim, episode), collided, False)
        action = Action.parse(self.agent.act(obs))
        self._last = action
        return {"action": ACTION_NAMES[action]}

    def _table(self, sim: Any, episode: Any) -> dict[int, str]:
        if self.layout.semantic is None or sim is None:
            return {}
        scene = str(getattr(episode, "scene_id", ""))
        if self._semantic[0] != scene:
            self._semantic = (scene, semantic_table(sim))
        return self._semantic[1]
