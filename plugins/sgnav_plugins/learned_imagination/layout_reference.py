"""The layout reference (``sgnav imagination-layout``): how often a room's type follows from the house's layout
alone, so that a predictor's accuracy @1 can be read against what knowing the layout, without a look inside the
room, would give.

The generator draws each room's type at random, with weights set by its floor and the house's floor count, its
area, whether it is narrow, whether it touches the footprint's boundary, the types of the rooms it shares a wall
with and the types already on its floor (:func:`sgnav_plugins.proc_house.house.assign_room_types`); then it
furnishes the room by its type. A classifier told all of the former exactly, for every room, knows the layout far
better than an agent that has not seen the room, but nothing of what is inside it: its accuracy is what the
layout alone can say. An agent's predictor can do better only from evidence of the room itself (objects seen
through its door, a glimpse of it).

1. :func:`room_context`: per room of a house (stair halls excepted: the generator places them, nothing draws
   them), the :data:`CONTEXT` numbers and the type;
2. :func:`fit_room_classifier`: a two-layer MLP (torch, CPU, a fixed seed and epoch count) on train houses;
3. :func:`judged_rooms`: the room at the centre of each region an example dataset's rounds would have judged
   (:func:`.dataset.judged`: what ``predicted_accuracy@1`` is measured on), one per region;
4. :func:`layout_rows`: accuracy on the fitted rooms, on held-out houses' rooms and on the judged regions' rooms,
   beside the most common type's share and, on the judged regions, the accuracy of ``predictor=learned``'s model
   (:func:`learned_answers`) on the very same regions.

The table reports; nothing reads it (torch's float sums may move its third decimal from one CPU to another).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sgnav.errors import SgnavError
from sgnav.types import REGION_TYPES

ROOM_TYPES = tuple(t for t in REGION_TYPES if t != "stair hall")
CONTEXT = ("ground_floor", "first_floor", "higher_floor", "floors", "area", "narrow", "exterior",
           *(f"wall_shared_with_{t}" for t in REGION_TYPES), *(f"on_floor_{t}" for t in REGION_TYPES))
"""Per room: its floor level (one-hot: 0, 1, 2+), the house's floor count / 3, its area / 40 m^2 (at most 2), 1 if
narrow (the generator's hallway rule), 1 if it touches the footprint's boundary, per type the rooms of that type
it shares a wall with (at most 3, / 3), and per type whether another room of its floor has it."""
DEFAULT_HOUSES, DEFAULT_HELD_OUT = 2000, 300
EPOCHS, HIDDEN, BATCH = 20, 128, 128


def room_context(house: Any) -> tuple[np.ndarray, list[str], list[Any]]:
    """Step 1: (rooms, len(CONTEXT)) float32 features, the types and the rooms, stair halls left out."""
    from sgnav_plugins.proc_house.house import is_narrow, shared_edge, touches_boundary

    index = {t: i for i, t in enumerate(REGION_TYPES)}
    xs = [r.rect[k] for r in house.rooms for k in (0, 2)]
    zs = [r.rect[k] for r in house.rooms for k in (1, 3)]
    footprint = (min(xs), min(zs), max(xs), max(zs))
    rows, types, rooms = [], [], []
    for room in house.rooms:
        if room.type == "stair hall":
            continue
        walls, on_floor = np.zeros(len(REGION_TYPES)), np.zeros(len(REGION_TYPES))
        for other in house.rooms:
            if other.floor != room.floor or other.room_id == room.room_id:
                continue
            on_floor[index[other.type]] = 1.0
            if shared_edge(room.rect, other.rect):
                walls[index[other.type]] += 1.0
        rows.append(np.concatenate([
            [room.floor == 0, room.floor == 1, room.floor >= 2, house.num_floors / 3.0, min(room.area / 40.0, 2.0),
             is_narrow(room.rect), touches_boundary(room.rect, footprint)],
            np.minimum(walls, 3.0) / 3.0, on_floor]))
        types.append(room.type)
        rooms.append(room)
    return np.array(rows, dtype=np.float32).reshape(len(rows), len(CONTEXT)), types, rooms


@dataclass
class RoomClassifier:
    """A fitted :func:`fit_room_classifier`: ``predict`` gives a type per row of :func:`room_context` features."""

    model: Any

    def predict(self, features: np.ndarray) -> list[str]:
        import torch

        self.model.eval()
        with torch.no_grad():
            logits = self.model(torch.from_numpy(features))
        return [ROOM_TYPES[i] for i in logits.argmax(dim=1).tolist()]


def fit_room_classifier(features: np.ndarray, types: Sequence[str], seed: int = 0,
                        epochs: int = EPOCHS) -> RoomClassifier:
    """Step 2: a two-layer MLP (``HIDDEN`` units, dropout 0.3, Adam 2e-3, weight decay 1e-3) on the rooms."""
    import torch
    from torch import nn

    torch.manual_seed(seed)
    model = nn.Sequential(nn.Linear(len(CONTEXT), HIDDEN), nn.ReLU(), nn.Dropout(0.3), nn.Linear(HIDDEN, HIDDEN),
                          nn.ReLU(), nn.Linear(HIDDEN, len(ROOM_TYPES)))
    optimizer = torch.optim.Adam(model.parameters(), lr=2e-3, weight_decay=1e-3)
    x = torch.from_numpy(features)
    y = torch.tensor([ROOM_TYPES.index(t) for t in types], dtype=torch.int64)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        model.train()
        order = torch.randperm(len(x), generator=generator)
        for start in range(0, len(x), BATCH):
            batch = order[start:start + BATCH]
            loss = nn.functional.cross_entropy(model(x[batch]), y[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return RoomClassifier(model)


@dataclass(frozen=True, eq=False)
class JudgedRegion:
    """A judged unknown region of an example dataset: its house, the room at its centre, its round's record and
    its index in the record's ``regions``."""

    house: Any
    room: Any
    record: dict[str, Any]
    index: int


def judged_rooms(directories: Sequence[Path]) -> list[JudgedRegion]:
    """Step 3: each judged region of the example datasets whose centre lies in a room other than a stair hall
    (the generator places those; a predictor is never asked to draw one)."""
    from sgnav_plugins.proc_house.env import parse_scene_id
    from sgnav_plugins.proc_house.house import generate_house

    from .dataset import iter_records, judged

    houses: dict[str, Any] = {}
    out = []
    for directory in directories:
        for _, record in iter_records(directory):
            scene = record["scene_id"]
            if scene not in houses:
                houses[scene] = generate_house(*parse_scene_id(scene))
            house = houses[scene]
            for index, (region, truth) in enumerate(zip(record["regions"], record["truth"])):
                if not judged(record, truth) or truth["room_type"] in (None, "stair hall"):
                    continue
                room = house.room_at(region["center"])
                if room is not None:
                    out.append(JudgedRegion(house, room, record, index))
    return out


def learned_answers(regions: Sequence[JudgedRegion], loaded: Any) -> list[str]:
    """The top room type ``predictor=learned``'s model (a loaded checkpoint) gives each judged region."""
    from .features import record_features

    if not regions:
        return []
    features: dict[int, np.ndarray] = {}
    rows = []
    for region in regions:
        if id(region.record) not in features:
            features[id(region.record)] = record_features(region.record)
        rows.append(features[id(region.record)][region.index])
    rooms, _ = loaded.predict(np.array(rows, dtype=np.float32).reshape(len(rows), -1))
    return [REGION_TYPES[int(i)] for i in np.argmax(rooms, axis=1)]


def layout_rows(train: Sequence[Any], held_out: Sequence[Any], judged_sets: dict[str, list[JudgedRegion]],
                seed: int = 0, loaded: Any = None) -> list[tuple[str, int, float, float, float]]:
    """Step 4: per set of rooms ``(name, rooms, majority, layout, learned)``: how many, the share of the train
    rooms' most common type among them, the classifier's accuracy, and for the judged-region sets that of
    ``loaded`` (a ``predictor=learned`` checkpoint; NaN without one and for the other rows); the fitted rooms
    (``train``), the rooms of ``held_out`` houses, and the rooms of each judged-region set."""
    contexts = [room_context(h) for h in train]
    features = np.concatenate([c[0] for c in contexts]) if contexts else np.zeros((0, len(CONTEXT)), np.float32)
    types = [t for c in contexts for t in c[1]]
    if not types:
        raise SgnavError("no room to fit: give more train houses (--houses)")
    classifier = fit_room_classifier(features, types, seed)
    majority = Counter(types).most_common(1)[0][0]
    nan = float("nan")

    def row(name: str, feature_rows: np.ndarray, truth: list[str], learned: list[str] | None = None) -> tuple:
        if not truth:
            return name, 0, nan, nan, nan
        predicted = classifier.predict(feature_rows)
        n = len(truth)
        right = sum(t == p for t, p in zip(truth, learned)) / n if learned is not None else nan
        return (name, n, sum(t == majority for t in truth) / n, sum(t == p for t, p in zip(truth, predicted)) / n,
                right)

    rows = [row("train houses (fitted)", features, types)]
    held = [room_context(h) for h in held_out]
    rows.append(row(f"{len(held_out)} val houses",
                    np.concatenate([c[0] for c in held]) if held else np.zeros((0, len(CONTEXT)), np.float32),
                    [t for c in held for t in c[1]]))
    for name, regions in judged_sets.items():
        per_house: dict[int, tuple[np.ndarray, dict[int, int]]] = {}  # id(house): ``regions`` keeps them alive
        feature_list = []
        for region in regions:
            if id(region.house) not in per_house:
                house_features, _, house_rooms = room_context(region.house)
                per_house[id(region.house)] = house_features, {r.room_id: i for i, r in enumerate(house_rooms)}
            house_features, row_of = per_house[id(region.house)]
            feature_list.append(house_features[row_of[region.room.room_id]])
        rows.append(row(f"judged regions of {name}",
                        np.array(feature_list, dtype=np.float32).reshape(len(regions), len(CONTEXT)),
                        [r.room.type for r in regions], learned_answers(regions, loaded) if loaded else None))
    return rows


def run_layout_command(args: list[str]) -> int:
    """``sgnav imagination-layout``: print the layout reference table (see the module docstring)."""
    import argparse

    import torch

    parser = argparse.ArgumentParser(
        prog="sgnav imagination-layout",
        description="How often a room's type follows from the layout of proc_house houses alone: a classifier told "
                    "each room's floor, size, shape, boundary and neighbours' types, fitted on train houses.")
    parser.add_argument("--houses", type=int, default=DEFAULT_HOUSES, help=f"train houses (default {DEFAULT_HOUSES})")
    parser.add_argument("--held-out", type=int, default=DEFAULT_HELD_OUT,
                        help=f"val houses of env seed 0 to measure on (default {DEFAULT_HELD_OUT})")
    parser.add_argument("--judged", nargs="*", default=[], metavar="DIR[,DIR...]",
                        help="example datasets (sgnav imagination-data) whose judged regions' rooms to measure on; "
                             "a comma-separated group is one row")
    parser.add_argument("--checkpoint", default="",
                        help="predictor=learned checkpoint to score on the same judged regions (default: the shipped one)")
    parser.add_argument("--seed", type=int, default=0, help="the classifier's seed")
    options = parser.parse_args(args)
    if options.houses < 1 or options.held_out < 0:
        raise SgnavError("--houses must be >= 1 and --held-out >= 0")
    torch.set_num_threads(2)
    started = time.monotonic()
    judged_sets = {group: judged_rooms([Path(d) for d in group.split(",")]) for group in options.judged}
    loaded = None
    if judged_sets:
        from .model import SHIPPED_CHECKPOINT, load_checkpoint

        loaded = load_checkpoint(Path(options.checkpoint) if options.checkpoint else SHIPPED_CHECKPOINT)
    from sgnav_plugins.proc_house.env import split_houses

    rows = layout_rows(list(split_houses("train", options.houses)), list(split_houses("val", options.held_out)),
                       judged_sets, options.seed, loaded)
    width = max(len(r[0]) for r in rows) + 2
    print(f"{'rooms':<{width}} {'n':>7} {'majority':>9} {'layout':>8} {'learned':>8}")
    for name, n, majority, layout, learned in rows:
        shown = "-" if np.isnan(learned) else f"{learned:.3f}"
        print(f"{name:<{width}} {n:>7} {majority:>9.3f} {layout:>8.3f} {shown:>8}")
    print(f"layout: a classifier told each room's {', '.join(CONTEXT[:7])} and its wall neighbours' and floor's "
          f"types, fitted on {options.houses} train houses ({time.monotonic() - started:.0f} s)")
    return 0
