"""Re-running one episode of a finished run to draw it: ``sgnav episode RUN_DIR EPISODE_ID``.

Steps:

1. ``load_run_config``: the run's saved config, ``<run_dir>/.hydra/config.yaml``, resolved;
2. ``replay_config``: that config on the one episode, drawn (``artifact_episodes=1``, the ``pictures``
   measure on), without tracking, and with ``agent.prediction.mode=sync``;
3. ``replay_episode``: the episode is run in a scratch run directory (the run's own files are left alone); what
   the agent and the measures wrote for it is copied to the output folder with the re-run's result row
   (``row.json``), and the row is compared with the one the run recorded.

How far a re-run reproduces the run: the env and the detector's noise are seeded per episode, so the agent sees
the same frames as long as it acts the same. Model answers come from the response cache (``*.llm.cache_path`` is
relative to the working directory: run the command where the run was made). The predictor's ``async`` mode
hands a prediction over whenever the worker thread finishes, which depends on timing; the re-run is ``sync``
(the prediction is used at the step it was asked), so a run made in ``sync`` mode is reproduced step for step,
and one made in ``async`` mode may differ from the step its first prediction arrived.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sgnav.context import MEASURES_KEY, BuildContext
from sgnav.errors import SgnavError
from sgnav.registry import Registry, default_registry
from sgnav.results import ResultsStore
from sgnav.schema import NAME_KEY
from sgnav.telemetry import CALLS_FILE

SAVED_CONFIG = Path(".hydra") / "config.yaml"
ROW_FILE = "row.json"
PICTURES_MEASURE = "pictures"
COMPARED_COLUMNS = ("steps", "path_length", "success", "spl", "distance_to_goal", "collisions", "stop_reason")
"""Result columns a faithful re-run reproduces exactly (those the run's row has)."""


@dataclass
class Replay:
    """A re-run episode: its row, the run's recorded row (None when it has none), and the files written."""

    row: dict[str, Any]
    recorded: dict[str, Any] | None
    files: list[Path] = field(default_factory=list)
    prediction_mode: str | None = None  # the run's agent.prediction.mode, when its agent has one

    @property
    def compared(self) -> list[str]:
        return [k for k in COMPARED_COLUMNS if self.recorded is not None and k in self.recorded]

    @property
    def differences(self) -> list[str]:
        """``column recorded -> re-run`` for each compared column that differs."""
        assert self.recorded is not None or not self.compared
        return [f"{k} {self.recorded[k]} -> {self.row.get(k)}" for k in self.compared
                if self.recorded is not None and self.recorded[k] != self.row.get(k)]

    @property
    def async_note(self) -> str:
        if self.prediction_mode != "async":
            return ""
        return (" (the run used agent.prediction.mode=async, whose predictions arrive when the worker finishes; "
                "the re-run is sync)")


def load_run_config(run_dir: Path) -> dict[str, Any]:
    """The config a run was made with, resolved to plain values."""
    from omegaconf import OmegaConf

    path = Path(run_dir) / SAVED_CONFIG
    if not path.is_file():
        raise SgnavError(f"no saved config {path}: give the directory of a sgnav run (runs/<name>/<overrides>)")
    config = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    assert isinstance(config, dict)
    return {str(key): value for key, value in config.items()}


def replay_config(config: dict[str, Any], episode_id: str, video: bool = True) -> dict[str, Any]:
    """``config`` run on ``episode_id`` alone, drawn, untracked, with a synchronous predictor."""
    config = json.loads(json.dumps(config))  # a deep copy of plain values
    config["episodes"] = {"ids": [episode_id], "shard": "0/1", "limit": None}
    config["artifact_episodes"] = 1
    config["tracking"] = {NAME_KEY: "none"}
    measures = config.get(MEASURES_KEY) or {}
    measures[PICTURES_MEASURE] = {**(measures.get(PICTURES_MEASURE) or {}), "picture": True, "video": video}
    config[MEASURES_KEY] = measures
    prediction = (config.get("agent") or {}).get("prediction")
    if isinstance(prediction, dict):
        prediction["mode"] = "sync"
    return config


def replay_episode(
    run_dir: Path, episode_id: str, out: Path, video: bool = True, registry: Registry | None = None
) -> Replay:
    """Re-run ``episode_id`` of the run in ``run_dir`` and put its pictures (and the agent's artifacts) in ``out``.

    Raises:
        SgnavError: no saved config in ``run_dir``, or the episode is not one of the run's env.
    """
    from sgnav.runner import run_episode, run_settings, select_episodes

    saved = load_run_config(run_dir)
    config = replay_config(saved, episode_id, video)
    settings = run_settings(config)
    mode = ((saved.get("agent") or {}).get("prediction") or {}).get("mode")
    with tempfile.TemporaryDirectory(prefix="sgnav_episode_") as scratch:
        ctx = BuildContext(registry or default_registry(), config, Path(scratch), seed=settings.seed)
        ctx.validate_all()
        env = ctx.build("env")
        ctx.env = env
        try:
            known = [e.episode_id for e in env.episodes()]
            if episode_id not in known:
                raise SgnavError(f"episode {episode_id!r} is not one of the run's env; ids look like: "
                                 f"{', '.join(known[:5])}, ...")
            agent = ctx.build("agent")
            measures = ctx.build_measures()
            (episode,) = select_episodes(env.episodes(), settings.episodes)
            row = run_episode(env, agent, measures, episode, ctx.telemetry)
            drawn = ctx.artifacts_dir / episode_id
            if hasattr(agent, "save_episode_artifacts"):
                agent.save_episode_artifacts(drawn)
        finally:
            env.close()
        out.mkdir(parents=True, exist_ok=True)
        files = []
        for path in sorted(drawn.iterdir()) if drawn.is_dir() else []:
            files.append(Path(shutil.copy2(path, out / path.name)))
        if (Path(scratch) / CALLS_FILE).is_file():
            files.append(Path(shutil.copy2(Path(scratch) / CALLS_FILE, out / CALLS_FILE)))
    (out / ROW_FILE).write_text(json.dumps(row, indent=1))
    recorded = next((r for r in ResultsStore(run_dir).load() if r["episode_id"] == episode_id), None)
    return Replay(row, recorded, [*files, out / ROW_FILE], mode)
