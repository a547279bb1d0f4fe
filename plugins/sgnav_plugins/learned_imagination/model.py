"""The learned imagination model, its training (``sgnav imagination-train``) and its checkpoint (imports torch).

Model (:class:`ImaginationMLP`): the per-region features of :mod:`.features` -> two hidden layers (``hidden``
units, ReLU, dropout) -> two heads: the room type (16 logits, softmax) and the objects such a room holds (one
logit per label of the agent's vocabulary, sigmoid). Loss: cross-entropy on the room type (regions whose centre
lies in a room) + ``object_weight`` x binary cross-entropy on the objects.

Training: on the examples of one or more train datasets (``--data``; every house of them), with Adam in
minibatches, in an order drawn from ``seed`` and the epoch; the examples ``prediction_quality`` would judge
(:func:`.dataset.judged`) weigh ``--judged-weight`` (3) times the others in the loss. Model selection on
val-split houses (``--val-data``, a dataset written with ``--split val --allow-eval-split``; never test): after
every epoch the validation accuracy @1 of the judged examples (what ``prediction_quality`` reports) is computed,
and the checkpoint holds the weights of the first epoch with the best one. With ``--val-data none`` every
``val_every``-th train house is held out instead and the last epoch is kept. After every epoch the loss and the
validation accuracies are printed, logged to MLflow (default store ``sqlite:///runs/mlflow.db``, experiment
``imagination``) and the training state (model, optimiser, RNG, the best epoch so far, MLflow run id) is saved
beside the checkpoint (``<out>.state``); the same command resumes from the last finished epoch. The checkpoint
(float32 weights, the vocabularies, the feature version, the map cell size, the datasets' identities, the selected
epoch and its metrics) is written at the end and logged as the run's artifact. The shipped checkpoint
(``sgnav_plugins/data/imagination_learned.pt``) is what these commands reproduce, bit for bit from the same
examples (:data:`REPRODUCE`)::

    sgnav imagination-data --houses 120 --per-house 3 --out runs/imagination/train
    sgnav imagination-data --seed 1 --houses 60 --per-house 1 --out runs/imagination/train_s1
    sgnav imagination-data --seed 2 --houses 100 --per-house 1 --out runs/imagination/train_s2
    sgnav imagination-data --split val --allow-eval-split --houses 20 --per-house 2 --out runs/imagination/val
    sgnav imagination-train --out plugins/sgnav_plugins/data/imagination_learned.pt

(the examples follow the agent, so a change of the agent's behaviour changes them, and then the checkpoint).

Inference runs in float64 and its probabilities are snapped (:func:`sgnav.portable.snap`), so a decision taken
from them is the same on every CPU.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from sgnav import portable
from sgnav.errors import ConfigError, SgnavError
from sgnav.types import REGION_TYPES

from .dataset import FORMAT_VERSION, SHIPPED_TRAIN_DATA, SHIPPED_VAL_DATA, iter_records, judged, read_manifest
from .features import FEATURE_DIM, FEATURE_VERSION, OBJECT_LABELS, record_features

CHECKPOINT_FORMAT = "sgnav-imagination-learned"
CHECKPOINT_VERSION = 2
"""2: features of version 2, the map resolution, the selected epoch and the validation dataset recorded."""
SHIPPED_CHECKPOINT = Path(__file__).resolve().parent.parent / "data" / "imagination_learned.pt"
"""The checkpoint in the package: ``predictor.checkpoint`` empty loads it."""

DEFAULT_DATA = list(SHIPPED_TRAIN_DATA)
DEFAULT_VAL_DATA = next(iter(SHIPPED_VAL_DATA))
REPRODUCE = " && ".join([*SHIPPED_TRAIN_DATA.values(), *SHIPPED_VAL_DATA.values(), "sgnav imagination-train --out {path}"])


@dataclass
class TrainConfig:
    """``sgnav imagination-train`` options (defaults: the shipped checkpoint's)."""

    epochs: int = 24
    batch_size: int = 128
    lr: float = 2e-3
    weight_decay: float = 1e-3
    hidden: int = 128
    dropout: float = 0.5
    object_weight: float = 0.5
    val_every: int = 5
    seed: int = 0
    judged_weight: float = 3.0

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or self.hidden < 1 or self.val_every < 2:
            raise SgnavError("--epochs, --batch-size and --hidden must be >= 1, --val-every >= 2")
        if not (self.lr > 0 and self.weight_decay >= 0 and 0 <= self.dropout < 1 and self.object_weight >= 0):
            raise SgnavError("--lr must be > 0, --weight-decay and --object-weight >= 0, --dropout in [0, 1)")
        if not self.judged_weight > 0:
            raise SgnavError("--judged-weight must be > 0")


class ImaginationMLP(nn.Module):
    """Per-region features -> room-type logits (16) and object logits (|vocabulary|)."""

    def __init__(self, in_dim: int, hidden: int, rooms: int, objects: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.body = nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(), nn.Dropout(dropout),
                                  nn.Linear(hidden, hidden), nn.ReLU(), nn.Dropout(dropout))
        self.room = nn.Linear(hidden, rooms)
        self.objects = nn.Linear(hidden, objects)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.body(x)
        return self.room(h), self.objects(h)


# -- examples -----------------------------------------------------------------------------------------------


@dataclass
class Examples:
    """Features (n, d) float32, room labels (n,) int64 (index into REGION_TYPES), objects (n, |V|) float32,
    the shard (house) of each example (n,) int64, whether ``prediction_quality`` would judge it (n,) bool
    (:func:`.dataset.judged`)."""

    x: np.ndarray
    room: np.ndarray
    objects: np.ndarray
    shard: np.ndarray
    judged: np.ndarray

    def take(self, mask: np.ndarray) -> Examples:
        return Examples(self.x[mask], self.room[mask], self.objects[mask], self.shard[mask], self.judged[mask])


def load_examples(directory: Path) -> tuple[Examples, dict[str, Any]]:
    """The labelled examples of a dataset (regions whose centre lies in a room) and its manifest."""
    manifest = read_manifest(directory)
    room_index = {room: i for i, room in enumerate(REGION_TYPES)}
    object_index = {label: i for i, label in enumerate(OBJECT_LABELS)}
    shard_ids = {name: i for i, name in enumerate(sorted(manifest.get("shards", {})))}
    xs, rooms, objects, shards, judged_rows = [], [], [], [], []
    resolutions: set[float] = set()
    for name, record in iter_records(directory, manifest):
        if record.get("grid"):
            resolutions.add(float(record["grid"]["resolution"]))
        features = record_features(record)
        for row, truth in zip(features, record["truth"]):
            if truth["room_type"] not in room_index:
                continue
            xs.append(row)
            rooms.append(room_index[truth["room_type"]])
            target = np.zeros(len(OBJECT_LABELS), dtype=np.float32)
            for label in truth["objects"]:
                if label in object_index:
                    target[object_index[label]] = 1.0
            objects.append(target)
            shards.append(shard_ids[name])
            judged_rows.append(judged(record, truth))
    if not xs:
        raise SgnavError(f"{directory}: no labelled example (no unknown region inside a room); write more houses "
                         f"with sgnav imagination-data --out {directory}")
    if len(resolutions) > 1:
        raise SgnavError(f"{directory}: examples of maps with different cell sizes ({sorted(resolutions)} m); write "
                         f"each map size into its own folder with sgnav imagination-data")
    manifest = {**manifest, "map_resolution": next(iter(resolutions), None)}
    return Examples(np.array(xs, dtype=np.float32), np.array(rooms, dtype=np.int64),
                    np.array(objects, dtype=np.float32), np.array(shards, dtype=np.int64),
                    np.array(judged_rows, dtype=bool)), manifest


def load_training_examples(directories: Sequence[Path]) -> tuple[Examples, dict[str, Any], dict[str, Any]]:
    """The examples of one or more train datasets (their houses numbered apart), a manifest standing for them all
    (its ``map_resolution``) and their identity (:func:`dataset_identity`, of each part when several).

    Raises:
        SgnavError: a dataset of another split than train, or datasets of different map cell sizes.
    """
    parts, identities, offset = [], [], 0
    resolutions = set()
    for directory in directories:
        examples, manifest = load_examples(directory)
        if manifest.get("split") != "train":
            raise SgnavError(f"--data {directory}: examples of the {manifest.get('split')!r} split; learn from train "
                             f"houses: sgnav imagination-data --out {directory}")
        parts.append(Examples(examples.x, examples.room, examples.objects, examples.shard + offset, examples.judged))
        offset += len(manifest.get("shards", {}))
        identities.append(dataset_identity(directory, manifest))
        resolutions.add(manifest.get("map_resolution"))
    if len(resolutions) > 1:
        raise SgnavError(f"--data {' '.join(map(str, directories))}: examples of maps with different cell sizes "
                         f"({sorted(map(str, resolutions))}); train on one map size")
    merged = Examples(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("x", "room", "objects", "shard", "judged")))
    if len(identities) == 1:
        identity = identities[0]
    else:
        digest = hashlib.blake2b(json.dumps([i["digest"] for i in identities]).encode(), digest_size=8)
        identity = {"path": " ".join(i["path"] for i in identities), "version": identities[0]["version"],
                    "split": "train", "houses": sum(i["houses"] for i in identities), "digest": digest.hexdigest(),
                    "parts": identities}
    return merged, {"map_resolution": next(iter(resolutions))}, identity


def dataset_identity(directory: Path, manifest: dict[str, Any]) -> dict[str, Any]:
    """What a checkpoint remembers of its dataset: format version, split, seed, houses, a digest of the shards,
    and the first shard's entry (its episodes, rounds and regions), which rewriting that one house checks against
    (the examples follow the agent: a change of its behaviour makes the checkpoint's commands write others)."""
    shards = manifest.get("shards", {})
    digest = hashlib.blake2b(json.dumps(shards, sort_keys=True).encode(), digest_size=8)
    first = dict(sorted(shards.items())[:1])
    return {"path": str(directory), "version": manifest.get("version"), "split": manifest.get("split"),
            "seed": manifest.get("seed"), "houses": len(shards), "per_house": manifest.get("per_house"),
            "overrides": manifest.get("overrides"), "digest": digest.hexdigest(), "first_shard": first}


# -- training -----------------------------------------------------------------------------------------------


def losses(model: ImaginationMLP, x: torch.Tensor, room: torch.Tensor, objects: torch.Tensor,
           object_weight: float, weights: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, room cross-entropy, object binary cross-entropy) of a batch, each the ``weights``-weighted mean
    over its examples (plain means without weights)."""
    room_logits, object_logits = model(x)
    if weights is None:
        room_loss = nn.functional.cross_entropy(room_logits, room)
        object_loss = nn.functional.binary_cross_entropy_with_logits(object_logits, objects)
    else:
        total = weights.sum()
        room_loss = (nn.functional.cross_entropy(room_logits, room, reduction="none") * weights).sum() / total
        per_example = nn.functional.binary_cross_entropy_with_logits(object_logits, objects, reduction="none").mean(1)
        object_loss = (per_example * weights).sum() / total
    return room_loss + object_weight * object_loss, room_loss, object_loss


def example_weights(data: Examples, judged_weight: float) -> torch.Tensor:
    """Per example: ``judged_weight`` for the ones ``prediction_quality`` would judge, 1 for the others."""
    return torch.from_numpy(np.where(data.judged, judged_weight, 1.0).astype(np.float32))


def train_epoch(model: ImaginationMLP, optimizer: torch.optim.Optimizer, data: Examples, config: TrainConfig,
                epoch: int) -> float:
    """One pass over ``data`` in the order drawn from (seed, epoch); the mean training loss."""
    model.train()
    order = torch.randperm(len(data.x), generator=torch.Generator().manual_seed(config.seed * 1000 + epoch))
    x, room, objects = torch.from_numpy(data.x), torch.from_numpy(data.room), torch.from_numpy(data.objects)
    weights = example_weights(data, config.judged_weight)
    total, count = 0.0, 0
    for start in range(0, len(order), config.batch_size):
        batch = order[start:start + config.batch_size]
        loss, _, _ = losses(model, x[batch], room[batch], objects[batch], config.object_weight, weights[batch])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        total += float(loss.detach()) * len(batch)
        count += len(batch)
    return total / max(count, 1)


@torch.no_grad()
def evaluate(model: ImaginationMLP, data: Examples, object_weight: float) -> dict[str, float]:
    """Loss and room-type accuracy @1 / @2 on ``data``, and the accuracies on its judged examples alone
    (``judged_accuracy_at_1``, ``_at_2``: what ``prediction_quality`` measures)."""
    model.eval()
    if not len(data.x):
        return {}
    x, room = torch.from_numpy(data.x), torch.from_numpy(data.room)
    loss, room_loss, _ = losses(model, x, room, torch.from_numpy(data.objects), object_weight)
    top2 = model(x)[0].topk(2, dim=1).indices
    hit1, hit2 = (top2[:, 0] == room).double(), (top2 == room[:, None]).any(dim=1).double()
    out = {"loss": float(loss), "room_loss": float(room_loss),
           "accuracy_at_1": float(hit1.mean()), "accuracy_at_2": float(hit2.mean())}
    judged_mask = torch.from_numpy(data.judged)
    if bool(judged_mask.any()):
        out["judged_accuracy_at_1"] = float(hit1[judged_mask].mean())
        out["judged_accuracy_at_2"] = float(hit2[judged_mask].mean())
    return out


def selection_score(metrics: dict[str, float]) -> float:
    """What model selection maximises: the validation accuracy @1 of the judged examples (all, without any)."""
    return metrics.get("val_judged_accuracy_at_1", metrics.get("val_accuracy_at_1", 0.0))


def split_by_house(data: Examples, val_every: int) -> tuple[Examples, Examples]:
    """Every ``val_every``-th shard (house) is validation; with fewer shards than that, validation is empty."""
    val = (data.shard % val_every) == val_every - 1
    if val.all():
        val = np.zeros_like(val)

    return data.take(~val), data.take(val)


class EpochProgress:
    """A rich bar on a terminal, one line per epoch otherwise."""

    def __init__(self, total: int, done: int, stream: Any = None) -> None:
        self.total, self.done, self.stream = total, done, stream or sys.stdout
        self.started, self.new = time.monotonic(), 0
        self.bar = None
        if self.stream.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("[bold]imagination-train"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.fields[info]}"), TimeRemainingColumn(),
                                console=Console(file=self.stream, force_terminal=True))
            self.task = self.bar.add_task("train", total=total, completed=done, info="")
            self.bar.start()

    def epoch_done(self, info: str) -> None:
        self.done += 1
        self.new += 1
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done, info=info)
            return
        eta = (time.monotonic() - self.started) / self.new * (self.total - self.done)
        print(f"[imagination-train] epoch {self.done}/{self.total} {info} ETA={time.strftime('%H:%M:%S', time.gmtime(eta))}",
              file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


class Tracking:
    """The MLflow run of a training (``uri`` ``none``: nothing is tracked)."""

    def __init__(self, uri: str, experiment: str, run_id: str | None, name: str, params: dict[str, Any]) -> None:
        self.client: Any = None
        self.run_id = run_id
        if uri == "none":
            return
        from mlflow.tracking import MlflowClient

        from sgnav_plugins.tracking import check_store, get_or_create_experiment, uri_scheme

        check_store(uri)
        location = None
        if uri_scheme(uri) == "sqlite":
            db = Path(uri.split(":///", 1)[1])
            db.parent.mkdir(parents=True, exist_ok=True)
            location = (db.resolve().parent / "mlartifacts").as_uri()
        self.client = MlflowClient(tracking_uri=uri)
        if self.run_id is None:
            experiment_id = get_or_create_experiment(self.client, experiment, location, {})
            run = self.client.create_run(experiment_id, run_name=name, tags={"sgnav.kind": "imagination-train"})
            self.run_id = run.info.run_id
            for key, value in params.items():
                self.client.log_param(self.run_id, key, value)

    def metrics(self, values: dict[str, float], epoch: int) -> None:
        if self.client is not None:
            for key, value in values.items():
                self.client.log_metric(self.run_id, key, value, step=epoch)

    def finish(self, checkpoint: Path | None, status: str) -> None:
        if self.client is not None:
            if checkpoint is not None:
                self.client.log_artifact(self.run_id, str(checkpoint))
            self.client.set_terminated(self.run_id, status)


def state_path(out: Path) -> Path:
    return out.with_name(out.name + ".state")


def load_validation(val_dir: Path) -> tuple[Examples, dict[str, Any]]:
    """The validation examples of ``val_dir``: a dataset of val-split houses (never test: test is for reporting).

    Raises:
        SgnavError: a dataset of another split (one line naming it and what to run).
    """
    examples, manifest = load_examples(val_dir)
    if manifest.get("split") != "val":
        raise SgnavError(f"--val-data {val_dir}: examples of the {manifest.get('split')!r} split; model selection "
                         f"uses val houses: sgnav imagination-data --split val --allow-eval-split --out {val_dir}")
    return examples, manifest


def train(data_dir: Path | Sequence[Path], out: Path, config: TrainConfig, tracking_uri: str = "sqlite:///runs/mlflow.db",
          experiment: str = "imagination", stream: Any = None, val_dir: Path | None = None) -> dict[str, Any]:
    """Train on ``data_dir`` (one train dataset or several), resuming from ``<out>.state``; write the checkpoint
    ``out`` (see the module docstring).

    With ``val_dir`` (examples of val-split houses), every train house is trained on and the checkpoint holds the
    weights of the epoch with the best validation accuracy @1 there (the first such epoch); without it, every
    ``val_every``-th train house is held out and the last epoch's weights are kept.

    Returns the checkpoint's metadata (its ``metrics`` are the kept epoch's)."""
    stream = stream or sys.stdout
    examples, manifest, identity = load_training_examples([data_dir] if isinstance(data_dir, Path) else list(data_dir))
    signature: dict[str, Any] = {"train": asdict(config), "dataset": {k: v for k, v in identity.items() if k != "path"},
                                 "feature_version": FEATURE_VERSION}
    val_identity = None
    if val_dir is not None:
        val_set, val_manifest = load_validation(val_dir)
        val_identity = dataset_identity(val_dir, val_manifest)
        signature["validation"] = {k: v for k, v in val_identity.items() if k != "path"}
        train_set = examples
    else:
        train_set, val_set = split_by_house(examples, config.val_every)
    torch.manual_seed(config.seed)
    model = ImaginationMLP(FEATURE_DIM, config.hidden, len(REGION_TYPES), len(OBJECT_LABELS), config.dropout)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    first_epoch, run_id, history = 0, None, []
    best: dict[str, Any] | None = None  # {"epoch", "metrics", "model"}: the selected epoch so far (with val_dir)
    saved_state = state_path(out)
    if saved_state.exists():
        try:
            state = torch.load(saved_state, weights_only=False)
        except Exception:  # noqa: BLE001 (a damaged state: start again)
            state = None
        if state is not None and state.get("signature") == signature:
            model.load_state_dict(state["model"])
            optimizer.load_state_dict(state["optimizer"])
            torch.set_rng_state(state["rng"])
            first_epoch, run_id, history = state["epoch"], state["run_id"], state["history"]
            best = state.get("best")
            print(f"resuming {out} from epoch {first_epoch} ({saved_state})", file=stream)
        else:
            print(f"{saved_state}: another training (options or dataset changed); starting again", file=stream)
    params = {**{f"train.{k}": v for k, v in asdict(config).items()},
              **{f"dataset.{k}": v for k, v in identity.items()}, "feature_version": FEATURE_VERSION,
              "feature_dim": FEATURE_DIM, "train_examples": len(train_set.x), "val_examples": len(val_set.x),
              **{f"validation.{k}": v for k, v in (val_identity or {}).items()}}
    tracking = Tracking(tracking_uri, experiment, run_id, out.stem, params)
    progress = EpochProgress(config.epochs, first_epoch, stream)
    status = "FAILED"
    metrics: dict[str, float] = {}
    started = time.perf_counter()
    try:
        for epoch in range(first_epoch, config.epochs):
            train_loss = train_epoch(model, optimizer, train_set, config, epoch)
            metrics = {"train_loss": train_loss,
                       **{f"val_{k}": v for k, v in evaluate(model, val_set, config.object_weight).items()}}
            history.append(metrics)
            if val_dir is not None and (best is None or selection_score(metrics) > selection_score(best["metrics"])):
                best = {"epoch": epoch + 1, "metrics": dict(metrics),
                        "model": {k: v.detach().clone() for k, v in model.state_dict().items()}}
            tracking.metrics(metrics, epoch)
            out.parent.mkdir(parents=True, exist_ok=True)
            tmp = saved_state.with_name(saved_state.name + ".tmp")
            torch.save({"signature": signature, "model": model.state_dict(), "optimizer": optimizer.state_dict(),
                        "rng": torch.get_rng_state(), "epoch": epoch + 1, "run_id": tracking.run_id,
                        "history": history, "best": best}, tmp)
            os.replace(tmp, saved_state)
            progress.epoch_done(" ".join(f"{k}={v:.3f}" for k, v in metrics.items()))
        status = "FINISHED"
    except KeyboardInterrupt:
        status = "KILLED"
        raise
    finally:
        progress.close()
        if status != "FINISHED":
            tracking.finish(None, status)
    if not metrics and history:
        metrics = history[-1]
    state_dict = model.state_dict()
    selected_epoch = len(history)
    if best is not None:
        metrics, state_dict, selected_epoch = best["metrics"], best["model"], best["epoch"]
    meta = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "feature_version": FEATURE_VERSION,
            "feature_dim": FEATURE_DIM, "map_resolution": manifest.get("map_resolution"), "room_types": list(REGION_TYPES), "object_labels": list(OBJECT_LABELS),
            "hidden": config.hidden, "dataset": identity, "validation": val_identity, "train": asdict(config),
            "metrics": metrics, "selected_epoch": selected_epoch,
            "train_examples": len(train_set.x), "val_examples": len(val_set.x),
            "train_time_s": round(time.perf_counter() - started, 2)}
    weights = {k: v.detach().to(torch.float32).clone() for k, v in state_dict.items()}
    tmp = out.with_name(out.name + ".tmp")
    torch.save({**meta, "state_dict": weights}, tmp)
    os.replace(tmp, out)
    saved_state.unlink(missing_ok=True)
    tracking.finish(out, "FINISHED")
    return meta


# -- checkpoints --------------------------------------------------------------------------------------------


@dataclass
class LoadedModel:
    """A checkpoint's model (float64, eval mode) and metadata."""

    model: ImaginationMLP
    meta: dict[str, Any]

    @torch.no_grad()
    def predict(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(room-type probabilities (n, 16), object probabilities (n, |V|)), float64, snapped."""
        x = torch.from_numpy(np.asarray(features, dtype=np.float64))
        room_logits, object_logits = self.model(x)
        return (portable.snap(torch.softmax(room_logits, dim=1).numpy()),
                portable.snap(torch.sigmoid(object_logits).numpy()))


def load_checkpoint(path: str | Path, map_resolution: float | None = None) -> LoadedModel:
    """The model of checkpoint ``path``; ``map_resolution`` [m per cell]: the agent's map cell size, if known.

    Raises:
        ConfigError: a missing, truncated or foreign file, or one trained for other room types, objects,
            features or map cell sizes: one line naming the file and what to run.
    """
    path = Path(path)
    rerun = "retrain it: " + REPRODUCE.format(path=path)
    if not path.exists():
        raise ConfigError(f"predictor.checkpoint={path}: no such file; {rerun}")
    if not path.is_file():
        raise ConfigError(f"predictor.checkpoint={path}: is a folder, not a checkpoint file; {rerun}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 (truncated zip, a text file, a pickle of something else)
        raise ConfigError(f"predictor.checkpoint={path}: not a readable torch checkpoint (truncated, or another kind "
                          f"of file: {type(exc).__name__}); {rerun}") from None
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise ConfigError(f"predictor.checkpoint={path}: not an sgnav learned-imagination checkpoint; {rerun}")
    if data.get("version") != CHECKPOINT_VERSION:
        raise ConfigError(f"predictor.checkpoint={path}: checkpoint version {data.get('version')}, this sgnav reads "
                          f"{CHECKPOINT_VERSION}; {rerun}")
    if list(data.get("room_types", [])) != list(REGION_TYPES):
        raise ConfigError(f"predictor.checkpoint={path}: trained for other room types ({len(data.get('room_types', []))} "
                          f"types, this sgnav has the {len(REGION_TYPES)} of sgnav.types.REGION_TYPES); {rerun}")
    if list(data.get("object_labels", [])) != list(OBJECT_LABELS):
        raise ConfigError(f"predictor.checkpoint={path}: trained for another object vocabulary; {rerun}")
    if data.get("feature_version") != FEATURE_VERSION or data.get("feature_dim") != FEATURE_DIM:
        raise ConfigError(f"predictor.checkpoint={path}: trained on other features (version "
                          f"{data.get('feature_version')}, {data.get('feature_dim')} per region; this sgnav computes "
                          f"version {FEATURE_VERSION}, {FEATURE_DIM}); {rerun}")
    trained_resolution = data.get("map_resolution")
    if map_resolution is not None and trained_resolution is not None and \
            abs(float(trained_resolution) - float(map_resolution)) > 1e-9:
        raise ConfigError(f"predictor.checkpoint={path}: trained on maps of {trained_resolution} m cells, this agent "
                          f"maps {map_resolution} m cells (agent.mapping.resolution); write examples with that map "
                          f"size and train: sgnav imagination-data --out DIR agent.mapping.resolution={map_resolution} "
                          f"&& sgnav imagination-train --data DIR --out {path}")
    dataset = data.get("dataset") or {}
    if dataset.get("version") != FORMAT_VERSION:
        raise ConfigError(f"predictor.checkpoint={path}: trained on imagination examples of format version "
                          f"{dataset.get('version')}, this sgnav writes {FORMAT_VERSION}; {rerun}")
    model = ImaginationMLP(FEATURE_DIM, int(data["hidden"]), len(REGION_TYPES), len(OBJECT_LABELS))
    try:
        model.load_state_dict(data["state_dict"])
    except (KeyError, RuntimeError) as exc:
        reason = " ".join(str(exc).split())[:120]
        raise ConfigError(f"predictor.checkpoint={path}: weights do not fit the model ({reason}); {rerun}") from None
    model = model.double().eval()
    return LoadedModel(model, {k: v for k, v in data.items() if k != "state_dict"})


# -- the command --------------------------------------------------------------------------------------------


def run_train_command(args: list[str]) -> int:
    """``sgnav imagination-train``: train ``predictor=learned`` (see the module docstring)."""
    import argparse

    defaults = TrainConfig()
    parser = argparse.ArgumentParser(prog="sgnav imagination-train",
                                     description="Train predictor=learned on imagination examples (sgnav "
                                                 "imagination-data) on the CPU; resumes per epoch; tracked in MLflow.")
    parser.add_argument("--data", nargs="+", default=DEFAULT_DATA,
                        help="the examples folder(s) of train houses (default: %(default)s)")
    parser.add_argument("--out", default="runs/imagination/learned.pt", help="the checkpoint to write")
    parser.add_argument("--epochs", type=int, default=defaults.epochs)
    parser.add_argument("--batch-size", type=int, default=defaults.batch_size)
    parser.add_argument("--lr", type=float, default=defaults.lr)
    parser.add_argument("--weight-decay", type=float, default=defaults.weight_decay)
    parser.add_argument("--hidden", type=int, default=defaults.hidden)
    parser.add_argument("--dropout", type=float, default=defaults.dropout)
    parser.add_argument("--object-weight", type=float, default=defaults.object_weight)
    parser.add_argument("--val-data", default=DEFAULT_VAL_DATA,
                        help="examples of val-split houses for model selection (the best epoch's weights are kept); "
                             "'none': hold out every --val-every-th train house and keep the last epoch")
    parser.add_argument("--val-every", type=int, default=defaults.val_every,
                        help="with --val-data none: every N-th train house is validation")
    parser.add_argument("--seed", type=int, default=defaults.seed)
    parser.add_argument("--judged-weight", type=float, default=defaults.judged_weight,
                        help="loss weight of the examples prediction_quality judges (their centre observed before "
                             "the next round), the others 1")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    parser.add_argument("--tracking-uri", default="sqlite:///runs/mlflow.db", help="MLflow store, or none")
    parser.add_argument("--experiment", default="imagination", help="MLflow experiment")
    options = parser.parse_args(args)
    config = TrainConfig(options.epochs, options.batch_size, options.lr, options.weight_decay, options.hidden,
                         options.dropout, options.object_weight, options.val_every, options.seed,
                         options.judged_weight)
    torch.set_num_threads(max(1, options.threads))
    out = Path(options.out)
    val_dir = None if options.val_data == "none" else Path(options.val_data)
    meta = train([Path(d) for d in options.data], out, config, options.tracking_uri, options.experiment, val_dir=val_dir)
    m = meta["metrics"]
    shown = ", ".join(f"{k}={v:.3f}" for k, v in m.items() if not math.isnan(v))
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, {meta['train_examples']} training / "
          f"{meta['val_examples']} validation regions, {meta['train_time_s']:.0f} s): {shown}; use it with "
          f"predictor=learned predictor.checkpoint={out}")
    return 0
