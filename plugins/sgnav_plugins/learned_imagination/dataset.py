"""Imagination examples: what a predictor is given at each prediction round of an exploring agent on train houses,
and what was really there (``sgnav imagination-data``).

The agent is the configured one (the default experiment unless overrides say otherwise); its predictor is wrapped
by :class:`RecordingPredictor`, which answers as the wrapped one does (so the agent explores as it would) and
writes down, at every round the :class:`~sgnav.imagination.scheduler.PredictionScheduler` schedules, the request
as a record (:func:`.features.request_record`) and each unknown region's truth: the type of the room at its centre
(``null`` outside every room, as ``prediction_quality`` judges) and the object categories in that room.

Layout of ``--out DIR`` (open it with ``zcat DIR/house_0000.jsonl.gz | head -1 | python -m json.tool``)::

    DIR/manifest.json          {"format": "sgnav-imagination-examples", "version": 1, "split": "train", "seed": 0,
                                "per_house": 3, "overrides": [...], "shards": {"house_0000.jsonl.gz": {"episodes": 3,
                                "rounds": 61, "regions": 170}, ...}}
    DIR/house_0000.jsonl.gz    one JSON line per round: episode_id, scene_id, step, floor, target, grid, graph,
                               regions (the unknown regions), truth (one {"room_type", "objects",
                               "observed_step"} per region), next_step (the step of the episode's next round,
                               null for its last)

``observed_step`` is the step the agent's map first covered the region's centre cell (-1: never in the episode),
from the agent's maps at the episode's end: a prediction of a round lives until the next round replaces it, and
``prediction_quality`` judges it when its centre is observed in the meantime (a centre the map covered already is
judged at once), so the regions with ``0 <= observed_step <= next_step`` (any ``observed_step >= 0`` in the last
round) are those that measure judges (:func:`judged`); training weighs them up (``sgnav imagination-train
--judged-weight``).

One shard per house, written to a temporary file and renamed when the house is done, then entered in the manifest:
an interrupted run loses at most the house in flight, and the same command skips the finished shards. A manifest
of another format version, split, seed, episodes per house or agent overrides is refused with one line.
"""

from __future__ import annotations

import gzip
import json
import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sgnav.errors import SgnavError
from sgnav.interfaces import PredictedRegion, PredictionRequest
from sgnav.types import REGION_TYPES, EpisodeInfo

from .features import request_record

FORMAT = "sgnav-imagination-examples"
FORMAT_VERSION = 2
"""2: ``observed_step`` per region and ``next_step`` per round."""
MANIFEST = "manifest.json"
SHIPPED_TRAIN_DATA = {
    "runs/imagination/train": "sgnav imagination-data --houses 120 --per-house 3 --out runs/imagination/train",
    "runs/imagination/train_s1": "sgnav imagination-data --seed 1 --houses 60 --per-house 1 --out runs/imagination/train_s1",
    "runs/imagination/train_s2": "sgnav imagination-data --seed 2 --houses 100 --per-house 1 --out runs/imagination/train_s2",
}
"""The train datasets of the shipped checkpoint (280 train houses of env seeds 0-2) and the commands that write
them: ``sgnav imagination-train``'s default ``--data``."""
SHIPPED_VAL_DATA = {
    "runs/imagination/val": "sgnav imagination-data --split val --allow-eval-split --houses 20 --per-house 2 "
                            "--out runs/imagination/val",
}
"""The val dataset the shipped checkpoint's epoch was chosen on (``--val-data``) and its command."""


class RecordingPredictor:
    """Answers as ``inner`` does and records each round's request with the truth from ``env.ground_truth()``."""

    imagines = True
    slow = False  # rounds run in the step: the records follow the agent deterministically

    def __init__(self, inner: Any, env: Any) -> None:
        self.inner = inner
        self.env = env
        self.records: list[dict[str, Any]] = []
        self.episode: EpisodeInfo | None = None

    def reset(self, episode: EpisodeInfo) -> None:
        self.episode = episode
        self.inner.reset(episode)

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]:
        record = request_record(request)
        record["episode_id"] = self.episode.episode_id if self.episode else ""
        record["scene_id"] = self.episode.scene_id if self.episode else ""
        record["truth"] = region_truth(self.env.ground_truth(), request.unknown_regions)
        self.records.append(record)
        return self.inner.predict(request) if self.inner.imagines else []


def mark_observed(records: Sequence[dict[str, Any]], floors: Sequence[Any]) -> None:
    """Fill in one episode's ``observed_step`` per region (from the agent's :class:`~sgnav.interfaces.MappedFloor`
    maps at its end) and ``next_step`` per round (see the module docstring)."""
    by_index = {int(f.index): f for f in floors}
    for record, following in zip(records, [*records[1:], None]):
        record["next_step"] = None if following is None else int(following["step"])
        floor = by_index.get(int(record["floor"]))
        for region, truth in zip(record["regions"], record["truth"]):
            observed = -1
            if floor is not None and getattr(floor, "explored_step", None) is not None:
                row, col = floor.grid.world_to_cell(region["center"][0], region["center"][2])
                if floor.grid.contains(row, col):
                    observed = int(floor.explored_step[int(row), int(col)])
            truth["observed_step"] = observed


def judged(record: dict[str, Any], truth: dict[str, Any]) -> bool:
    """Whether ``prediction_quality`` would judge this round's prediction of the region (module docstring)."""
    observed, following = truth.get("observed_step"), record.get("next_step")
    return observed is not None and observed >= 0 and (following is None or observed <= following)


def region_truth(truth: Any, regions: Sequence[Any]) -> list[dict[str, Any]]:
    """Per unknown region: the type of the room at its centre (None outside every room) and its object categories."""
    out: list[dict[str, Any]] = []
    for region in regions:
        room = truth.room_at(np.asarray(region.center, dtype=np.float64))
        if room is None:
            out.append({"room_type": None, "objects": []})
            continue
        objects = sorted({o.category for o in truth.objects if o.room_id == room.room_id})
        out.append({"room_type": room.type if room.type in REGION_TYPES else None, "objects": objects})
    return out


# -- files --------------------------------------------------------------------------------------------------


def shard_name(house: int) -> str:
    return f"house_{house:04d}.jsonl.gz"


def write_shard(path: Path, records: Sequence[dict[str, Any]]) -> None:
    """Write ``records`` as gzip JSON lines, atomically (a temporary file renamed)."""
    tmp = path.with_name(path.name + ".tmp")
    with gzip.open(tmp, "wt", encoding="utf-8") as handle:
        for record in records:
            handle.write(json.dumps(record, separators=(",", ":")) + "\n")
    os.replace(tmp, path)


def read_manifest(directory: Path) -> dict[str, Any]:
    """The dataset's manifest, checked for this format and version.

    Raises:
        SgnavError: no manifest, an unreadable one, or another format or version (one line, naming what to run).
    """
    path = directory / MANIFEST
    rerun = f"run: sgnav imagination-data --out {directory}"
    if not path.is_file():
        raise SgnavError(f"{path}: no imagination dataset here (no {MANIFEST}); {rerun}")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SgnavError(f"{path}: unreadable manifest ({type(exc).__name__}); delete {directory} and {rerun}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise SgnavError(f"{path}: not an sgnav imagination dataset manifest; {rerun} into an empty folder")
    if manifest.get("version") != FORMAT_VERSION:
        raise SgnavError(f"{path}: imagination dataset format version {manifest.get('version')}, this sgnav reads "
                         f"version {FORMAT_VERSION}; write it again: delete {directory} and {rerun}")
    return manifest


def iter_records(directory: Path, manifest: dict[str, Any] | None = None) -> Iterator[tuple[str, dict[str, Any]]]:
    """(shard name, record) of every finished shard, in shard order.

    Raises:
        SgnavError: a shard listed in the manifest is missing or damaged (one line naming it).
    """
    manifest = manifest or read_manifest(directory)
    for name in sorted(manifest.get("shards", {})):
        path = directory / name
        try:
            with gzip.open(path, "rt", encoding="utf-8") as handle:
                lines = handle.readlines()
        except (OSError, EOFError) as exc:
            raise SgnavError(f"{path}: shard missing or damaged ({type(exc).__name__}); delete it, drop it from "
                             f"{MANIFEST} and run sgnav imagination-data --out {directory} again") from None
        for number, line in enumerate(lines, 1):
            try:
                yield name, json.loads(line)
            except ValueError:
                raise SgnavError(f"{path}: line {number} is not JSON; delete the shard, drop it from {MANIFEST} and "
                                 f"run sgnav imagination-data --out {directory} again") from None


# -- the writer ---------------------------------------------------------------------------------------------


def compose_config(overrides: Sequence[str]) -> dict[str, Any]:
    """sgnav's resolved config (``conf/config.yaml`` with ``overrides``), as the CLI composes it."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from sgnav.cli import find_config_dir, register_resolvers, store_plugin_defaults
    from sgnav.registry import default_registry

    config_dir = find_config_dir()
    store_plugin_defaults(default_registry(), config_dir)
    register_resolvers()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(config_dir), version_base="1.3"):
            composed = compose(config_name="config", overrides=list(overrides))
    except Exception as exc:  # a bad override: Hydra's message, one line
        raise SgnavError(f"imagination-data: bad agent override: {' '.join(str(exc).split())}") from None
    resolved = OmegaConf.to_container(composed, resolve=True)
    assert isinstance(resolved, dict)
    return {str(k): v for k, v in resolved.items()}


def house_of(episode_id: str) -> int:
    """The house index of a generated episode id ``<split>_<seed>_<house>_<episode>``."""
    return int(episode_id.rsplit("_", 2)[1])


def write_dataset(out: Path, split: str = "train", seed: int = 0, houses: int = 40, per_house: int = 3,
                  overrides: Sequence[str] = (), stream: Any = None) -> dict[str, Any]:
    """Run the agent on ``houses`` houses of ``split`` and write one shard per house (see the module docstring).

    Returns the manifest. Shards already in ``out``'s manifest are skipped.
    """
    from sgnav.context import BuildContext
    from sgnav.progress import EpisodeProgress
    from sgnav.registry import default_registry
    from sgnav.runner import run_episode

    stream = stream or sys.stdout
    out.mkdir(parents=True, exist_ok=True)
    wanted = {"format": FORMAT, "version": FORMAT_VERSION, "split": split, "seed": seed, "per_house": per_house,
              "overrides": list(overrides)}
    if (out / MANIFEST).exists():
        manifest = read_manifest(out)
        for key in ("split", "seed", "per_house", "overrides"):
            if manifest.get(key) != wanted[key]:
                raise SgnavError(f"{out / MANIFEST}: written with {key}={manifest.get(key)!r}, not {wanted[key]!r}; "
                                 f"use another --out, or the same options to add houses")
    else:
        manifest = {**wanted, "shards": {}}
    agent_overrides = [f"env.split={split}", f"env.seed={seed}", f"env.num_houses={houses}",
                       f"env.episodes_per_house={per_house}", "tracking=none", "artifact_episodes=0", *overrides]
    config = compose_config(agent_overrides)
    if config["env"]["name"] != "proc_house":
        raise SgnavError("imagination-data needs env=proc_house (its ground truth labels the examples)")
    ctx = BuildContext(default_registry(), config, out / ".work", seed=int(config.get("seed", 0)))
    ctx.validate_all()
    env = ctx.build("env")
    ctx.env = env
    recorder = RecordingPredictor(ctx.build("predictor"), env)
    ctx.built["predictor"] = recorder  # the agent takes its predictor from here
    agent = ctx.build("agent")
    by_house: dict[int, list[EpisodeInfo]] = {}
    for episode in env.episodes():
        by_house.setdefault(house_of(episode.episode_id), []).append(episode)
    todo = [h for h in sorted(by_house) if shard_name(h) not in manifest["shards"]]
    total = sum(len(v) for v in by_house.values())
    progress = EpisodeProgress(total=total, done=total - sum(len(by_house[h]) for h in todo), successes=0,
                               label="imagination-data", stream=stream)
    started = time.perf_counter()
    try:
        for house in todo:
            recorder.records = []
            for episode in by_house[house]:
                first = len(recorder.records)
                run_episode(env, agent, [], episode, ctx.telemetry)
                mark_observed(recorder.records[first:], agent.mapped_floors() if hasattr(agent, "mapped_floors") else [])
                progress.episode_done(env.episode_metrics().success, episode.episode_id)
            write_shard(out / shard_name(house), recorder.records)
            manifest["shards"][shard_name(house)] = {
                "episodes": len(by_house[house]), "rounds": len(recorder.records),
                "regions": sum(len(r["regions"]) for r in recorder.records),
            }
            tmp = out / (MANIFEST + ".tmp")
            tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))
            os.replace(tmp, out / MANIFEST)
    finally:
        progress.close()
        close = getattr(agent, "close", None)
        if close is not None:
            close()
        env.close()
    if not (out / MANIFEST).exists():  # nothing to do and nothing written before
        (out / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True))
    manifest["wall_time_s"] = round(time.perf_counter() - started, 1)
    return manifest


def run_data_command(args: list[str]) -> int:
    """``sgnav imagination-data``: write imagination examples of train houses (see the module docstring)."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="sgnav imagination-data",
        description="Run an exploring agent on proc_house train houses and write, at every prediction round, what "
                    "a predictor is given and the true rooms and objects of the unknown regions (one shard per "
                    "house; the same command resumes). Extra arguments are agent overrides (e.g. fusion=explore).")
    parser.add_argument("--split", default="train", help="train (default); val and test are for judging, not learning")
    parser.add_argument("--seed", type=int, default=0, help="env seed (selects the houses of the split)")
    parser.add_argument("--houses", type=int, default=40, help="number of houses (default 40)")
    parser.add_argument("--per-house", type=int, default=3, help="episodes per house (default 3)")
    parser.add_argument("--out", default="runs/imagination/train", help="output folder")
    parser.add_argument("--allow-eval-split", action="store_true", help="allow --split val or test (for checks)")
    options, overrides = parser.parse_known_args(args)
    if options.split not in ("train", "val", "test"):
        raise SgnavError(f"--split={options.split!r} is not allowed; choose one of: train, val, test")
    if options.split != "train" and not options.allow_eval_split:
        raise SgnavError(f"--split={options.split}: examples to learn from come from train houses; pass "
                         "--allow-eval-split to write val or test examples for checks")
    if options.houses < 1 or options.per_house < 1:
        raise SgnavError("--houses and --per-house must be >= 1")
    unknown = [o for o in overrides if o.startswith("-")]
    if unknown:
        raise SgnavError(f"unknown option {unknown[0]}; see sgnav imagination-data --help")
    manifest = write_dataset(Path(options.out), options.split, options.seed, options.houses, options.per_house,
                             overrides)
    shards = manifest["shards"]
    print(f"wrote {len(shards)} shards ({sum(s['rounds'] for s in shards.values())} rounds, "
          f"{sum(s['regions'] for s in shards.values())} unknown regions) to {options.out}; train with: "
          f"sgnav imagination-train --data {options.out}")
    return 0
