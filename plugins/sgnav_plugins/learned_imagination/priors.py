"""``priors: learned``: the four commonsense tables of :class:`sgnav.commonsense.Priors` estimated from train houses
(``sgnav imagination-priors``), a choice beside the hand-written ``general`` tables.

Estimated from the ground truth of the generated houses of ``env.split=train`` (never val or test), each table as
:mod:`sgnav.commonsense` defines it, with add-a-half smoothing so that no room type or pair is certain:

- ``room_prior[room]``: the share of rooms of that type, ``(n_room + 0.5) / (N + 0.5 * 16)``;
- ``room_objects[room][label]``: the share of rooms of that type that hold at least one ``label``
  (``(k + 0.5) / (n_room + 1)``; labels never seen there are left out and get ``absent_weight``); a stair hall
  holds its flights (``stairs``);
- ``room_neighbours[other][room]``: the share of rooms of type ``room`` with a door or an open-plan opening to a
  room of type ``other`` (``(k + 0.5) / (n_room + 1)``, pairs never seen get ``neighbour_default``);
- ``upper_floor_share[room]``: in houses of two or more floors, the share of that type's rooms above the ground
  floor (``(k + 0.5) / (n + 1)``).

The file (``sgnav_plugins/data/priors_learned.json``, a few kB) is plain JSON with its provenance (split, seed,
houses, generator settings); :func:`load_priors` refuses a file of another format or version, or one missing
room types, in one line naming the file and the command that writes it.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

from sgnav.commonsense import ABSENT_WEIGHT, NEIGHBOUR_DEFAULT, Priors, register_priors
from sgnav.errors import ConfigError, SgnavError
from sgnav.types import REGION_TYPES

PRIORS_FORMAT = "sgnav-learned-priors"
PRIORS_VERSION = 1
SHIPPED_PRIORS = Path(__file__).resolve().parent.parent / "data" / "priors_learned.json"
DEFAULT_HOUSES = 400
REPRODUCE = f"sgnav imagination-priors --houses {DEFAULT_HOUSES} --out {{path}}"


def _smoothed(k: float, n: float) -> float:
    return round((k + 0.5) / (n + 1.0), 6)


def house_counts(house: Any) -> dict[str, Any]:
    """One house's counts: rooms per type, rooms per (type, label) holding the label, rooms per (type, other)
    with an opening to an ``other``, upper-floor rooms per type (multi-floor houses)."""
    from sgnav_plugins.proc_house.house import shared_edge

    rooms = house.rooms
    holds: dict[int, set[str]] = defaultdict(set)
    for obj in house.objects:
        holds[obj.room_id].add(obj.category)
    for room in rooms:
        if room.type == "stair hall" and house.stairs:
            holds[room.room_id].add("stairs")
    opened: dict[int, set[str]] = defaultdict(set)
    for a in rooms:
        for b in rooms:
            if a.room_id >= b.room_id or a.floor != b.floor:
                continue
            edge = shared_edge(a.rect, b.rect)
            if edge is None:
                continue
            axis, coord, lo, hi = edge
            if any(o.axis == axis and abs(o.coord - coord) < 1e-6 and o.lo < hi and o.hi > lo
                   for o in house.openings.get(a.floor, [])):
                opened[a.room_id].add(b.type)
                opened[b.room_id].add(a.type)
    multi = house.num_floors > 1
    return {
        "rooms": Counter(r.type for r in rooms),
        "holds": Counter((r.type, label) for r in rooms for label in holds[r.room_id]),
        "opens": Counter((other, r.type) for r in rooms for other in opened[r.room_id]),
        "multi_rooms": Counter(r.type for r in rooms if multi),
        "upper_rooms": Counter(r.type for r in rooms if multi and r.floor > 0),
    }


def estimate_priors(houses: int = DEFAULT_HOUSES, seed: int = 0, stream: Any = None) -> dict[str, Any]:
    """The learned tables (as the JSON file holds them) from ``houses`` houses of the train split."""
    from sgnav_plugins.proc_house.config import ProcHouseConfig
    from sgnav_plugins.proc_house.env import split_houses

    stream = stream or sys.stdout
    config = ProcHouseConfig(split="train", seed=seed)  # split_houses' settings, for the file's provenance
    total: dict[str, Counter] = {k: Counter() for k in ("rooms", "holds", "opens", "multi_rooms", "upper_rooms")}
    started = time.monotonic()
    for index, house in enumerate(split_houses("train", houses, seed)):
        counts = house_counts(house)
        for key, value in counts.items():
            total[key].update(value)
        if stream.isatty() or (index + 1) % 50 == 0 or index + 1 == houses:
            print(f"[imagination-priors] {index + 1}/{houses} houses ({time.monotonic() - started:.0f} s)",
                  file=stream, flush=True)
    n = total["rooms"]
    all_rooms = sum(n.values())
    room_prior = {r: round((n[r] + 0.5) / (all_rooms + 0.5 * len(REGION_TYPES)), 6) for r in REGION_TYPES}
    room_objects = {r: {label: _smoothed(k, n[r]) for (room, label), k in sorted(total["holds"].items()) if room == r}
                    for r in REGION_TYPES}
    neighbours = {o: {r: _smoothed(k, n[r]) for (other, r), k in sorted(total["opens"].items()) if other == o}
                  for o in REGION_TYPES}
    upper = {r: _smoothed(total["upper_rooms"][r], total["multi_rooms"][r]) for r in REGION_TYPES}
    return {"format": PRIORS_FORMAT, "version": PRIORS_VERSION,
            "source": {"split": "train", "seed": seed, "houses": houses, "table_noise": config.table_noise,
                       "min_floors": config.min_floors, "max_floors": config.max_floors,
                       "multi_floor_share": config.multi_floor_share, "rooms": all_rooms},
            "absent_weight": ABSENT_WEIGHT, "neighbour_default": NEIGHBOUR_DEFAULT,
            "room_prior": room_prior, "room_objects": room_objects, "room_neighbours": neighbours,
            "upper_floor_share": upper}


def write_priors(tables: dict[str, Any], out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(tables, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, out)


def load_priors(path: str | Path = SHIPPED_PRIORS, name: str = "learned") -> Priors:
    """The :class:`~sgnav.commonsense.Priors` of a file written by ``sgnav imagination-priors``.

    Raises:
        ConfigError: a missing, unreadable or foreign file, another version, or one without every room type
            (one line naming the file and what to run).
    """
    path = Path(path)
    rerun = "write it: " + REPRODUCE.format(path=path)
    if not path.is_file():
        raise ConfigError(f"priors={name}: {path}: no such file; {rerun}")
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"priors={name}: {path}: not readable JSON ({type(exc).__name__}: truncated or another "
                          f"kind of file); {rerun}") from None
    if not isinstance(data, dict) or data.get("format") != PRIORS_FORMAT:
        raise ConfigError(f"priors={name}: {path}: not an sgnav learned-priors file; {rerun}")
    if data.get("version") != PRIORS_VERSION:
        raise ConfigError(f"priors={name}: {path}: learned-priors version {data.get('version')}, this sgnav reads "
                          f"{PRIORS_VERSION}; {rerun}")
    tables: list[dict[str, Any]] = []
    for key in ("room_prior", "room_objects", "room_neighbours", "upper_floor_share"):
        table = data.get(key)
        if not isinstance(table, dict) or set(table) != set(REGION_TYPES):
            raise ConfigError(f"priors={name}: {path}: tables for other room types (this sgnav has the "
                              f"{len(REGION_TYPES)} of sgnav.types.REGION_TYPES); {rerun}")
        tables.append(table)
    room_prior, room_objects, neighbours, upper = tables
    return Priors(name, {r: dict(room_objects[r]) for r in REGION_TYPES}, {r: float(room_prior[r]) for r in REGION_TYPES},
                  {r: dict(neighbours[r]) for r in REGION_TYPES}, {r: float(upper[r]) for r in REGION_TYPES},
                  float(data.get("absent_weight", ABSENT_WEIGHT)), float(data.get("neighbour_default", NEIGHBOUR_DEFAULT)))


def register() -> None:
    """Register ``learned`` (the shipped file), once per process."""
    from sgnav.commonsense import prior_names

    if "learned" not in prior_names():
        register_priors("learned", lambda: load_priors(SHIPPED_PRIORS))


def run_priors_command(args: list[str]) -> int:
    """``sgnav imagination-priors``: estimate ``priors: learned`` from train houses (see the module docstring)."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="sgnav imagination-priors",
        description="Estimate room-object co-occurrence, room adjacency and upper-floor priors from the ground "
                    "truth of proc_house train houses and write them as JSON (selectable as priors: learned).")
    parser.add_argument("--houses", type=int, default=DEFAULT_HOUSES, help=f"train houses (default {DEFAULT_HOUSES})")
    parser.add_argument("--seed", type=int, default=0, help="env seed of the train houses")
    parser.add_argument("--out", default=str(SHIPPED_PRIORS), help="the file to write (default: the shipped one)")
    options = parser.parse_args(args)
    if options.houses < 1:
        raise SgnavError("--houses must be >= 1")
    tables = estimate_priors(options.houses, options.seed)
    out = Path(options.out)
    write_priors(tables, out)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.1f} kB, {tables['source']['rooms']} rooms of "
          f"{options.houses} train houses); select it with priors=learned")
    return 0
