"""Cost of the learned imagination predictor (``predictor=learned``): training, inference per round, memory.

    python benchmarks/bench_imagination.py              # the shipped checkpoint's training (24 epochs) + every val round
    python benchmarks/bench_imagination.py --epochs 5 --requests 100
    python benchmarks/bench_imagination.py --quick      # smoke run: 1 epoch, 5 rounds, 2 checkpoint loads

Run by hand from the repository root; one run prints one table (median and p95 per row, in ms) and the memory
figures beneath it, all measured in that run. It needs torch (``pip install 'sgnav[learned]'``).

Data: the examples of ``sgnav imagination-data`` given by ``--data`` (default: the shipped checkpoint's,
``dataset.SHIPPED_TRAIN_DATA``) and ``--val-data`` (default ``runs/imagination/val``;
``none``: hold out every 5th train house). Without them the script stops with one line naming the commands
that write them; ``--quick`` instead writes a tiny dataset itself into a temporary folder (the configured agent
on 1 train house and 1 val house, 1 episode each, 60 steps: ``write_dataset`` as ``sgnav imagination-data``
runs it) and says so.

Rows:

- ``load train examples`` / ``load val examples``: :func:`load_training_examples` / :func:`load_validation`
  as :func:`train` calls them (gzip JSON lines -> features), once each;
- ``training epoch (wall)``: one epoch of :func:`train` as it runs: the optimiser pass, the validation, the
  resumable state saved beside the checkpoint; ``train_epoch (optimiser pass)``: the pass alone;
- ``training run (train() total)``: the whole call, loading included, once; tracking off (``tracking_uri
  none``), the checkpoint written into a temporary folder (never over the shipped one); ``the rest``: the
  total less the loading and the epochs (the model and optimiser built, the checkpoint written; building the
  first ``torch.optim.Adam`` of a process imports ``torch._dynamo``, about 2 s on a 2-core machine);
- ``load_checkpoint (shipped)``: :func:`load_checkpoint` of ``sgnav_plugins/data/imagination_learned.pt``
  (``--loads`` times; the first is in the row);
- ``predict round (whole call)``: :meth:`LearnedPredictor.predict` on real prediction requests: the rounds
  stored in the example shards (``--val-data``, else the first ``--data``), turned back into
  :class:`~sgnav.interfaces.PredictionRequest` objects (:func:`request_of`; the record written again from it
  is checked to equal the stored one); each round once, after one warm-up call. Within that call, as the code
  splits it: ``request_record`` (request -> record), ``record_features`` (record -> features), ``model forward``
  (:meth:`LoadedModel.predict`: float64 MLP, softmax / sigmoid, snapped), and ``answer`` (the rest: captions,
  imagined objects, ``PredictedRegion`` objects). Target: the predictor's docstring, "a few milliseconds a
  round" (5 ms), as it runs in the step.

Memory: the training runs in a child process (multiprocessing, spawn: a fresh interpreter), so its peak
resident set size (``getrusage(RUSAGE_CHILDREN).ru_maxrss`` after it ends) is its own, the interpreter and torch
included; the child also reports its RSS after its imports, before loading any example. The loaded predictor:
the RSS delta (``/proc/self/status`` VmRSS) of this process around the first ``load_checkpoint``, torch already
imported; the import of torch and the model module is shown apart.

Torch runs on ``--threads`` CPU threads (default 2, as ``sgnav imagination-train``), in both processes.
"""

from __future__ import annotations

import argparse
import io
import multiprocessing
import os
import resource
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from timing_table import print_timing_table

from sgnav.grid import GridSpec
from sgnav.imagination.unknown_regions import NearbyRegion, UnknownRegion
from sgnav.interfaces import PredictionRequest
from sgnav.scene_graph.bev import BevFrame
from sgnav_plugins.learned_imagination import dataset

DEFAULT_DATA = list(dataset.SHIPPED_TRAIN_DATA)
DEFAULT_VAL = next(iter(dataset.SHIPPED_VAL_DATA))
WRITE_COMMANDS = {**dataset.SHIPPED_TRAIN_DATA, **dataset.SHIPPED_VAL_DATA}
"""README "Learned imagination": the commands that write the default datasets."""
TINY_OVERRIDES = ["env.max_steps=60", "env.max_floors=1"]
QUICK = {"epochs": 1, "requests": 5, "loads": 2}
TARGETS = {"predict round (whole call)": 0.005}
ROUND_ROWS = ("request_record", "record_features", "model forward", "answer (the rest)")


# -- data ---------------------------------------------------------------------------------------------------


def has_dataset(directory: Path) -> bool:
    return (directory / dataset.MANIFEST).is_file()


def write_command(directory: str, val: bool) -> str:
    if directory in WRITE_COMMANDS:
        return WRITE_COMMANDS[directory]
    split = "--split val --allow-eval-split " if val else ""
    return f"sgnav imagination-data {split}--out {directory}"


def tiny_dataset(root: Path) -> tuple[list[Path], Path]:
    """A train and a val dataset of one house each (1 episode, :data:`TINY_OVERRIDES`), written by the example
    writer into ``root``."""
    quiet = io.StringIO()
    train_dir, val_dir = root / "train", root / "val"
    dataset.write_dataset(train_dir, houses=1, per_house=1, overrides=TINY_OVERRIDES, stream=quiet)
    dataset.write_dataset(val_dir, split="val", houses=1, per_house=1, overrides=TINY_OVERRIDES, stream=quiet)
    return [train_dir], val_dir


def request_of(record: dict[str, Any]) -> PredictionRequest:
    """A stored round (a record of :func:`~sgnav_plugins.learned_imagination.features.request_record`) as the
    :class:`PredictionRequest` it was written from: the graph as stored, the unknown regions and their nearby
    regions as dataclasses, the floor's grid in a frame (only the grid's cell size and origin are recorded; the
    BEV image is not, and ``predictor=learned`` reads neither)."""
    grid = record.get("grid")
    frame = None
    if grid is not None:
        frame = BevFrame(GridSpec(float(grid["resolution"]), float(grid["origin_x"]), float(grid["origin_z"]), (0, 0)),
                         (0, 0, 0, 0), 1)
    regions = [
        UnknownRegion(
            region["region_id"], (int(region["cell"][0]), int(region["cell"][1])),
            (float(region["center"][0]), float(region["center"][1]), float(region["center"][2])),
            int(region["area"]), tuple(int(f) for f in region["frontiers"]),
            tuple(NearbyRegion(near["region_id"], dict(near["caption"]),
                               (float(near["center"][0]), float(near["center"][1]), float(near["center"][2])),
                               float(near["distance"]), tuple(near["contained_objects"]))
                  for near in region["nearby"]),
        )
        for region in record["regions"]
    ]
    return PredictionRequest(record["graph"], regions, None, record["target"], int(record["floor"]),
                             int(record["step"]), frame)


def stored_rounds(directory: Path, limit: int | None) -> list[dict[str, Any]]:
    """The rounds of ``directory``'s shards, all or ``limit`` of them evenly spread, in shard order."""
    records = [record for _, record in dataset.iter_records(directory)]
    if limit is not None and limit < len(records):
        records = [records[i] for i in np.linspace(0, len(records) - 1, limit).round().astype(int)]
    return records


# -- memory -------------------------------------------------------------------------------------------------


def rss_mb() -> float:
    """This process's resident set size now [MB] (Linux ``/proc``; elsewhere its peak so far)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return maxrss_mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def maxrss_mb(ru_maxrss: int) -> float:
    """``ru_maxrss`` [MB]: kilobytes on Linux, bytes on macOS."""
    return ru_maxrss / (1024.0 * 1024.0 if sys.platform == "darwin" else 1024.0)


# -- training (in a child process) --------------------------------------------------------------------------


class EpochStamps(io.TextIOBase):
    """The stream :func:`train` prints its progress to: the time each ``epoch k/N`` line arrives."""

    def __init__(self) -> None:
        self.done: list[float] = []
        self.lines: list[str] = []

    def isatty(self) -> bool:
        return False  # plain lines, no progress bar

    def write(self, text: str) -> int:
        if text.startswith("[imagination-train] epoch"):
            self.done.append(time.perf_counter())
        if text.strip():
            self.lines.append(text.strip())
        return len(text)


def timed_calls(function: Callable[..., Any], log: list[tuple[float, float]]) -> Callable[..., Any]:
    """``function``, appending ``(start, end)`` of each call to ``log``."""
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            log.append((start, time.perf_counter()))
    return wrapper


def training_child(options: dict[str, Any], connection: Any) -> None:
    """Run one :func:`train` as ``sgnav imagination-train`` would (tracking off, checkpoint in a temporary folder)
    and send back its timings: the loading, each epoch's pass and end, the whole call."""
    import torch

    from sgnav_plugins.learned_imagination import model

    torch.set_num_threads(max(1, options["threads"]))
    rss_imported = rss_mb()
    logs: dict[str, list[tuple[float, float]]] = {"train": [], "val": [], "epoch": []}
    sizes: dict[str, int] = {}

    def counted(name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            out = function(*args, **kwargs)
            sizes[name] = len(out[0].x)
            return out
        return timed_calls(wrapper, logs[name])

    # train() looks these up in its module at each call: wrapped, they time the run itself.
    model.load_training_examples = counted("train", model.load_training_examples)
    model.load_validation = counted("val", model.load_validation)
    model.train_epoch = timed_calls(model.train_epoch, logs["epoch"])
    stream = EpochStamps()
    with tempfile.TemporaryDirectory(prefix="bench_imagination_") as tmp:
        out = Path(tmp) / "learned.pt"
        start = time.perf_counter()
        config = model.TrainConfig() if options["epochs"] is None else model.TrainConfig(epochs=options["epochs"])
        meta = model.train([Path(d) for d in options["data"]], out, config,
                           tracking_uri="none", stream=stream,
                           val_dir=None if options["val_data"] is None else Path(options["val_data"]))
        total = time.perf_counter() - start
        checkpoint_bytes = out.stat().st_size
    connection.send({
        "load_train": [end - begin for begin, end in logs["train"]],
        "load_val": [end - begin for begin, end in logs["val"]],
        "loaded_examples": sizes.get("train", 0), "train_examples": meta["train_examples"],
        "val_examples": meta["val_examples"], "epochs": config.epochs,
        "pass": [end - begin for begin, end in logs["epoch"]],
        "epoch": [done - begin for (begin, _), done in zip(logs["epoch"], stream.done)],
        "total": total, "rss_imported_mb": rss_imported, "checkpoint_bytes": checkpoint_bytes,
        "selected_epoch": meta["selected_epoch"], "metrics": meta["metrics"],
    })
    connection.close()


def run_training(options: dict[str, Any]) -> dict[str, Any]:
    """:func:`training_child` in a spawned process; its result with its peak RSS (``peak_rss_mb``)."""
    context = multiprocessing.get_context("spawn")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=training_child, args=(options, send), name="bench_imagination training")
    child.start()
    send.close()
    try:
        result = receive.recv()
    except EOFError:
        result = None
    child.join()
    if result is None or child.exitcode != 0:
        raise SystemExit(f"the training process failed (exit code {child.exitcode}); see its traceback above")
    result["peak_rss_mb"] = maxrss_mb(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    return result


# -- inference (in this process) ----------------------------------------------------------------------------


@contextmanager
def timing_the_round(module: Any, predictor: Any, log: dict[str, list[float]]) -> Iterator[None]:
    """While inside: the predictor's steps, as :meth:`LearnedPredictor.predict` calls them, append their times to
    ``log`` (its module's ``request_record`` and ``record_features``, its model's ``predict``)."""
    saved = module.request_record, module.record_features, predictor.loaded

    def timed(name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            out = function(*args, **kwargs)
            log[name].append(time.perf_counter() - start)
            return out
        return wrapper

    class TimedModel:
        meta = saved[2].meta
        predict = staticmethod(timed("model forward", saved[2].predict))

    module.request_record = timed("request_record", saved[0])
    module.record_features = timed("record_features", saved[1])
    predictor.loaded = TimedModel()
    try:
        yield
    finally:
        module.request_record, module.record_features, predictor.loaded = saved


def run_inference(rounds: list[dict[str, Any]], loads: int, threads: int) -> dict[str, Any]:
    """Load the shipped checkpoint (``loads`` times) and time :meth:`LearnedPredictor.predict` on each round."""
    rss_start = rss_mb()
    start = time.perf_counter()
    import torch

    from sgnav_plugins.learned_imagination import predictor as predictor_module
    from sgnav_plugins.learned_imagination.features import request_record
    from sgnav_plugins.learned_imagination.model import SHIPPED_CHECKPOINT, load_checkpoint
    from sgnav_plugins.learned_imagination.predictor import LearnedPredictor, LearnedPredictorConfig

    import_time = time.perf_counter() - start
    torch.set_num_threads(max(1, threads))
    rss_imported = rss_mb()
    resolutions = {float(r["grid"]["resolution"]) for r in rounds if r.get("grid")}
    map_resolution = resolutions.pop() if len(resolutions) == 1 else None
    load_times = []
    loaded = None
    rss_loaded = rss_imported
    for _ in range(loads):
        start = time.perf_counter()
        model = load_checkpoint(SHIPPED_CHECKPOINT, map_resolution)
        load_times.append(time.perf_counter() - start)
        if loaded is None:
            loaded, rss_loaded = model, rss_mb()
    assert loaded is not None
    learned = LearnedPredictor(LearnedPredictorConfig(), loaded)

    requests = [request_of(r) for r in rounds]
    keys = ("step", "floor", "target", "grid", "graph", "regions")
    for record, request in zip(rounds, requests):
        if request_record(request) != {k: record[k] for k in keys}:
            raise SystemExit(f"round {record.get('episode_id')} step {record.get('step')}: the request rebuilt from "
                             f"the shard does not write the stored record again; request_of is out of date")
    learned.predict(requests[0])  # warm-up (first-call allocations)
    log: dict[str, list[float]] = {name: [] for name in ("predict round (whole call)", *ROUND_ROWS)}
    right = labelled = 0
    with timing_the_round(predictor_module, learned, log):
        for record, request in zip(rounds, requests):
            calls_before = len(log["model forward"])
            start = time.perf_counter()
            answer = learned.predict(request)
            total = time.perf_counter() - start
            log["predict round (whole call)"].append(total)
            if len(log["model forward"]) == calls_before:  # a round without unknown regions: answered at once
                continue
            log["answer (the rest)"].append(total - log["request_record"][-1] - log["record_features"][-1]
                                            - log["model forward"][-1])
            for region, truth in zip(answer, record.get("truth", [])):
                if truth.get("room_type") is not None:
                    labelled += 1
                    right += next(iter(region.caption)) == truth["room_type"]
    return {"load": load_times, "rows": log, "import_time": import_time,
            "rss_start_mb": rss_start, "rss_imported_mb": rss_imported, "rss_loaded_mb": rss_loaded,
            "rss_after_mb": rss_mb(), "checkpoint": SHIPPED_CHECKPOINT,
            "regions": [len(r.unknown_regions) for r in requests], "right": right, "labelled": labelled,
            "map_resolution": map_resolution}


# -- the command --------------------------------------------------------------------------------------------


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", nargs="+", default=DEFAULT_DATA, help="train example folders (default: %(default)s)")
    parser.add_argument("--val-data", default=DEFAULT_VAL,
                        help="val example folder for model selection, and the rounds timed; 'none': hold out every "
                             "5th train house and time the first --data's rounds (default: %(default)s)")
    parser.add_argument("--epochs", type=int, default=None, help="training epochs (default: TrainConfig's, 24)")
    parser.add_argument("--requests", type=int, default=None,
                        help="prediction rounds timed, evenly spread over the shards (default: all)")
    parser.add_argument("--loads", type=int, default=10, help="timed loads of the shipped checkpoint")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2, as imagination-train)")
    parser.add_argument("--quick", action="store_true",
                        help=f"smoke run: --epochs {QUICK['epochs']}, --requests {QUICK['requests']}, --loads "
                             f"{QUICK['loads']}; without the datasets, a tiny one written into a temporary folder")
    args = parser.parse_args()
    if args.quick:
        args.epochs, args.requests, args.loads = QUICK["epochs"], QUICK["requests"], QUICK["loads"]
    val = None if args.val_data == "none" else args.val_data
    missing = [(d, False) for d in args.data if not has_dataset(Path(d))]
    missing += [(val, True)] if val is not None and not has_dataset(Path(val)) else []
    if (args.epochs is not None and args.epochs < 1) or args.loads < 1 or (args.requests is not None and args.requests < 1):
        raise SystemExit("--epochs, --loads and --requests must be >= 1")
    if missing and not args.quick:
        raise SystemExit(f"benchmarks/bench_imagination.py: no imagination examples in {', '.join(d for d, _ in missing)}; "
                         f"write them with: {' && '.join(write_command(d, v) for d, v in missing)} "
                         f"(or run with --quick, which writes a tiny dataset of its own)")
    val_dir: Path | None
    with tempfile.TemporaryDirectory(prefix="bench_imagination_data_") as tmp:
        if missing:
            start = time.perf_counter()
            data, val_dir = tiny_dataset(Path(tmp))
            print(f"data: {', '.join(d for d, _ in missing)} missing; wrote a tiny dataset instead ({time.perf_counter() - start:.1f} s): "
                  f"1 train house and 1 val house, 1 episode each, {' '.join(TINY_OVERRIDES)}, into {tmp}")
            data_names, val_name = ["tiny train"], "tiny val"
        else:
            data, val_dir = [Path(d) for d in args.data], None if val is None else Path(val)
            data_names, val_name = list(args.data), val or "none (every 5th train house)"
            print(f"data: train {' '.join(args.data)}; val {val_name}")
        rounds_dir = val_dir if val_dir is not None else data[0]
        rounds = stored_rounds(rounds_dir, args.requests)
        if not rounds:
            raise SystemExit(f"{rounds_dir}: no stored prediction round to time")
        training = run_training({"data": [str(d) for d in data], "val_data": None if val_dir is None else str(val_dir),
                                 "epochs": args.epochs, "threads": args.threads})
        inference = run_inference(rounds, args.loads, args.threads)

    rows: dict[str, list[float]] = {
        "load train examples": training["load_train"],
        "load val examples": training["load_val"],
        "training epoch (wall)": training["epoch"],
        "  train_epoch (optimiser pass)": training["pass"],
        "training run (train() total)": [training["total"]],
        "  the rest (setup, checkpoint write)": [training["total"] - sum(training["load_train"])
                                                 - sum(training["load_val"]) - sum(training["epoch"])],
        "load_checkpoint (shipped)": inference["load"],
        **{("  " + name if name in ROUND_ROWS else name): values for name, values in inference["rows"].items()},
    }
    rows = {name: values for name, values in rows.items() if values}
    targets = dict(TARGETS)
    regions = np.asarray(inference["regions"])
    print(f"training: {training['loaded_examples']} examples loaded ({' '.join(data_names)}), "
          f"{training['train_examples']} trained on, {training['val_examples']} validation ({val_name}), "
          f"{training['epochs']} epochs, {args.threads} threads, tracking "
          f"off; selected epoch {training['selected_epoch']}, val judged accuracy @1 "
          f"{training['metrics'].get('val_judged_accuracy_at_1', float('nan')):.3f}")
    print(f"inference: {len(regions)} rounds of {rounds_dir if not missing else val_name}, unknown regions per round "
          f"median {np.median(regions):.0f} (max {regions.max()}); the shipped checkpoint's top room right on "
          f"{inference['right']}/{inference['labelled']} labelled regions")
    print()
    print_timing_table(rows, targets, f"operation (torch threads: {args.threads})")
    print()
    size_mb = inference["checkpoint"].stat().st_size / 1e6
    print(f"memory [MB]   training process peak RSS {training['peak_rss_mb']:.0f} ({training['rss_imported_mb']:.0f} "
          f"of it after importing torch and the model, before any example: "
          f"{training['peak_rss_mb'] - training['rss_imported_mb']:+.0f} in the training)")
    print(f"              import torch + model {inference['rss_imported_mb'] - inference['rss_start_mb']:+.0f} "
          f"({inference['import_time']:.1f} s); loaded predictor {inference['rss_loaded_mb'] - inference['rss_imported_mb']:+.1f}; "
          f"after all rounds {inference['rss_after_mb'] - inference['rss_imported_mb']:+.1f} over the import")
    print(f"checkpoint    {inference['checkpoint'].name}: {size_mb:.2f} MB on disk; the trained one "
          f"{training['checkpoint_bytes'] / 1e6:.2f} MB")
    print(f"machine       load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min), "
          f"{os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
