"""predictor=learned: the train split, the example writer, training, the checkpoint and its errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from sgnav.errors import ConfigError, SgnavError  # noqa: E402
from sgnav.grid import GridSpec  # noqa: E402
from sgnav.imagination.scheduler import PredictionConfig, PredictionScheduler  # noqa: E402
from sgnav.imagination.unknown_regions import NearbyRegion, UnknownRegion  # noqa: E402
from sgnav.interfaces import PredictionRequest  # noqa: E402
from sgnav.scene_graph.bev import BevFrame  # noqa: E402
from sgnav.testing import PictureWorld, assert_conforms  # noqa: E402
from sgnav.types import REGION_TYPES  # noqa: E402
from sgnav.world_model import WorldUpdate  # noqa: E402
from sgnav_plugins.learned_imagination import dataset as ds  # noqa: E402
from sgnav_plugins.learned_imagination.features import FEATURE_DIM, record_features  # noqa: E402
from sgnav_plugins.learned_imagination.model import (  # noqa: E402
    REPRODUCE,
    SHIPPED_CHECKPOINT,
    TrainConfig,
    load_checkpoint,
    load_examples,
    train,
)
from sgnav_plugins.learned_imagination.predictor import LearnedPredictor, LearnedPredictorConfig  # noqa: E402
from sgnav_plugins.proc_house.env import TRAIN_SEED_BASE, house_seed_of, parse_scene_id, scene_id_of  # noqa: E402

GRID = GridSpec(0.05, -10.0, -10.0, (400, 400))
FRAME = BevFrame(GRID, (100, 100, 300, 300), 2)

# -- the train split ----------------------------------------------------------------------------------------


def test_train_houses_are_disjoint_from_val_and_test_and_those_did_not_move():
    assert house_seed_of("val", 0, 0) == 308495031835817426  # as before train existed
    assert house_seed_of("test", 0, 0) == 6101135821983221365
    seeds = {split: {house_seed_of(split, s, i) for s in range(4) for i in range(300)} for split in ("train", "val", "test")}
    assert all(len(v) == 1200 for v in seeds.values())
    assert not seeds["train"] & (seeds["val"] | seeds["test"]) and not seeds["val"] & seeds["test"]
    assert min(seeds["train"]) >= TRAIN_SEED_BASE > max(seeds["val"] | seeds["test"])
    assert all(s % 2 == 0 for s in seeds["val"]) and all(s % 2 == 1 for s in seeds["test"])


def test_the_generator_builds_a_train_house():
    from sgnav_plugins.proc_house.house import generate_house

    seed = house_seed_of("train", 0, 0)
    assert parse_scene_id(scene_id_of(seed, 1, 0.3)) == (seed, 1, 0.3)
    house = generate_house(seed, 1, 0.3)
    assert house.rooms and house.objects


# -- records, features, the writer --------------------------------------------------------------------------


class HandMadeTruth:
    """A hand-made house: a bathroom left of x = 0, a kitchen right of it."""

    class Room:
        def __init__(self, room_id, type_):
            self.room_id, self.type = room_id, type_

    class Obj:
        def __init__(self, room_id, category):
            self.room_id, self.category = room_id, category

    objects = [Obj(0, "toilet"), Obj(0, "sink"), Obj(1, "fridge"), Obj(1, "stove"), Obj(1, "sink")]

    def room_at(self, position):
        if abs(position[2]) > 5:
            return None
        return self.Room(0, "bathroom") if position[0] < 0 else self.Room(1, "kitchen")


class HandMadeEnv:
    def ground_truth(self):
        return HandMadeTruth()


BEDROOM = NearbyRegion(6, {"bedroom": 0.6, "wardrobe area": 0.3}, (-1.0, 0.0, 1.0), 1.5, ("bed", "nightstand"))
UNKNOWN = [UnknownRegion(0, (220, 180), (-1.0, 0.0, 1.0), 900, (0,), (BEDROOM,)),
           UnknownRegion(1, (150, 260), (3.0, 0.0, -2.5), 1200, (1,), ()),
           UnknownRegion(2, (150, 260), (3.0, 0.0, 9.0), 1200, (1,), ())]
GRAPH = {"floors": [{"id": "0", "regions": [
    {"id": 6, "caption": {"bedroom": 0.6, "wardrobe area": 0.3}, "center": [180.0, 220.0], "predicted": False,
     "objects": [{"id": 1, "caption": "bed", "center": [181.0, 222.0]}]}],
    "objects": [{"id": 2, "caption": "plant", "center": [260.0, 150.0]}]}]}


def request(unknown=UNKNOWN) -> PredictionRequest:
    return PredictionRequest(GRAPH, unknown, None, "toilet", 0, 25, FRAME)


def test_the_recorder_writes_the_request_and_the_truth_of_each_unknown_region():
    class Inner:
        imagines = False

        def reset(self, episode):
            pass

    recorder = ds.RecordingPredictor(Inner(), HandMadeEnv())
    assert recorder.predict(request()) == []
    (record,) = recorder.records
    assert record["truth"] == [{"room_type": "bathroom", "objects": ["sink", "toilet"]},
                               {"room_type": "kitchen", "objects": ["fridge", "sink", "stove"]},
                               {"room_type": None, "objects": []}]
    assert record["regions"][0]["nearby"][0]["contained_objects"] == ["bed", "nightstand"]
    assert record["grid"] == {"resolution": 0.05, "origin_x": -10.0, "origin_z": -10.0}
    json.dumps(record)  # plain JSON
    features = record_features(record)
    assert features.shape == (3, FEATURE_DIM) and np.isfinite(features).all()
    assert not np.array_equal(features[0], features[1])


def test_the_example_writer_shards_per_house_resumes_and_refuses_other_options(tmp_path):
    out = tmp_path / "examples"
    overrides = ["env.max_steps=40", "env.max_floors=1"]
    manifest = ds.write_dataset(out, houses=1, per_house=1, overrides=overrides, stream=open("/dev/null", "w"))
    assert list(manifest["shards"]) == ["house_0000.jsonl.gz"] and manifest["version"] == ds.FORMAT_VERSION
    records = [r for _, r in ds.iter_records(out)]
    assert records and all(len(r["truth"]) == len(r["regions"]) for r in records)
    assert all(t["room_type"] in (*REGION_TYPES, None) for r in records for t in r["truth"])
    assert records[0]["episode_id"] == "train_0_0000_00"
    shard = out / "house_0000.jsonl.gz"
    stamp = shard.stat().st_mtime_ns
    ds.write_dataset(out, houses=1, per_house=1, overrides=overrides, stream=open("/dev/null", "w"))
    assert shard.stat().st_mtime_ns == stamp  # finished shards are skipped
    with pytest.raises(SgnavError, match="per_house=1, not 2") as error:
        ds.write_dataset(out, houses=1, per_house=2, overrides=overrides)
    assert "\n" not in str(error.value)


def test_a_dataset_of_another_version_is_refused_in_one_line(tmp_path):
    (tmp_path / ds.MANIFEST).write_text(json.dumps({"format": ds.FORMAT, "version": 0, "shards": {}}))
    with pytest.raises(SgnavError, match=f"format version 0, this sgnav reads version {ds.FORMAT_VERSION}") as error:
        ds.read_manifest(tmp_path)
    assert "\n" not in str(error.value) and "sgnav imagination-data" in str(error.value)
    with pytest.raises(SgnavError, match="no imagination dataset"):
        ds.read_manifest(tmp_path / "nothing")


# -- training and the checkpoint ----------------------------------------------------------------------------

RULE = {"bedroom": ("bathroom", ["sink", "toilet"]), "kitchen": ("dining room", ["chair", "table"]),
        "garage": ("storage", ["box", "shelf"])}


def synthetic_dataset(directory: Path, houses: int = 5, rounds: int = 12, split: str = "train") -> Path:
    """Records whose unknown region's room follows its nearby room (RULE): learnable. Every other round's region
    is observed before the next round (judged)."""
    rng = np.random.default_rng(0)
    directory.mkdir(parents=True)
    manifest = {"format": ds.FORMAT, "version": ds.FORMAT_VERSION, "split": split, "seed": 0, "per_house": 1,
                "overrides": [], "shards": {}}
    for house in range(houses):
        records = []
        for step in range(rounds):
            near = list(RULE)[int(rng.integers(len(RULE)))]
            region = UnknownRegion(0, (200, 200), (0.5, 0.0, 0.5), int(rng.integers(500, 2000)), (0,),
                                   (NearbyRegion(1, {near: 0.9}, (0.0, 0.0, 0.0), float(rng.uniform(0.5, 3)), ()),))
            record = ds.request_record(PredictionRequest({"floors": []}, [region], None, "bed", 0, step, FRAME))
            record["truth"] = [{"room_type": RULE[near][0], "objects": RULE[near][1],
                                "observed_step": step if step % 2 else -1}]
            record["next_step"] = step + 1 if step + 1 < rounds else None
            records.append(record)
        ds.write_shard(directory / ds.shard_name(house), records)
        manifest["shards"][ds.shard_name(house)] = {"episodes": 1, "rounds": rounds, "regions": rounds}
    (directory / ds.MANIFEST).write_text(json.dumps(manifest))
    return directory


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("learned")
    data = synthetic_dataset(root / "data")
    out = root / "model.pt"
    meta = train(data, out, TrainConfig(epochs=30, batch_size=16, seed=1), tracking_uri="none",
                 stream=open("/dev/null", "w"))
    return data, out, meta


def test_training_lowers_the_loss_and_learns_the_rule(trained):
    data, out, meta = trained
    examples, _ = load_examples(data)
    assert len(examples.x) == 60
    loaded = load_checkpoint(out)
    rooms, _ = loaded.predict(examples.x)
    assert (rooms.argmax(axis=1) == examples.room).mean() == 1.0
    assert meta["metrics"]["val_accuracy_at_1"] == 1.0
    assert out.stat().st_size < 5e6


def test_a_training_step_lowers_the_loss_on_a_tiny_dataset(trained):
    from sgnav_plugins.learned_imagination.model import ImaginationMLP, evaluate, train_epoch

    data, _, _ = trained
    examples, _ = load_examples(data)
    config = TrainConfig(epochs=1, batch_size=60, lr=1e-2, dropout=0.0)
    torch.manual_seed(0)
    from sgnav_plugins.learned_imagination.features import OBJECT_LABELS

    model = ImaginationMLP(FEATURE_DIM, 32, len(REGION_TYPES), len(OBJECT_LABELS))
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    before = evaluate(model, examples, config.object_weight)["loss"]
    for epoch in range(3):
        train_epoch(model, optimizer, examples, config, epoch)
    assert evaluate(model, examples, config.object_weight)["loss"] < before


def test_an_interrupted_training_resumes_from_its_last_epoch_to_the_same_weights(trained, tmp_path, monkeypatch):
    from sgnav_plugins.learned_imagination import model as learned_model

    data, _, _ = trained
    config = TrainConfig(epochs=4, batch_size=16, seed=2)
    whole = tmp_path / "whole.pt"
    train(data, whole, config, tracking_uri="none", stream=open("/dev/null", "w"))
    resumed = tmp_path / "resumed.pt"
    done = learned_model.EpochProgress.epoch_done

    def interrupted(self, info):
        done(self, info)
        if self.done == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(learned_model.EpochProgress, "epoch_done", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train(data, resumed, config, tracking_uri="none", stream=open("/dev/null", "w"))
    assert not resumed.exists() and learned_model.state_path(resumed).exists()
    monkeypatch.setattr(learned_model.EpochProgress, "epoch_done", done)
    log = tmp_path / "log.txt"
    with open(log, "w") as stream:
        train(data, resumed, config, tracking_uri="none", stream=stream)
    assert "from epoch 2" in log.read_text()
    a, b = torch.load(whole, weights_only=True), torch.load(resumed, weights_only=True)
    assert all(torch.equal(a["state_dict"][k], b["state_dict"][k]) for k in a["state_dict"])


def test_a_checkpoint_loads_and_answers_a_prediction_request(trained):
    _, out, _ = trained
    predictor = LearnedPredictor(LearnedPredictorConfig(checkpoint=str(out)), load_checkpoint(out))
    assert_conforms("predictor", predictor)
    regions = predictor.predict(request())
    assert [r.region_id for r in regions] == ["pred_0", "pred_1", "pred_2"]
    for region in regions:
        assert len(region.caption) == 2 and set(region.caption) <= set(REGION_TYPES)
        assert sum(region.caption.values()) == pytest.approx(1.0)
        assert list(region.caption.values()) == sorted(region.caption.values(), reverse=True)
        assert len(region.objects) <= 3 and all(0 <= o.confidence <= 1 and 0 <= o.corr_score <= 1 for o in region.objects)
    assert next(iter(regions[0].caption)) == "bathroom"  # next to a bedroom, as the rule taught it
    assert [r.caption for r in predictor.predict(request())] == [r.caption for r in regions]  # deterministic


def test_learned_predictions_never_reach_the_observed_graph_or_the_maps(trained):
    from sgnav_plugins.captioners import CooccurrenceCaptioner, CooccurrenceConfig

    _, out, _ = trained
    world = PictureWorld("""
        ##########
        #A.......
        #........
        ######...
    """, block=0.5, captioner=CooccurrenceCaptioner(CooccurrenceConfig()))
    model = world.world
    model.scene_graph.update([], model.active_floor.height, model.active_floor.grid, 0, 1)
    floor = model.active_floor
    maps = floor.explored.copy(), floor.occupancy.copy(), floor.height.copy()
    predictor = LearnedPredictor(LearnedPredictorConfig(), load_checkpoint(out))
    scheduler = PredictionScheduler(PredictionConfig(mode="sync"), predictor, model, world.telemetry)
    scheduler.tick(world.situation(step=1), WorldUpdate(mapping=None))
    assert scheduler.rounds == 1 and model.predictions
    assert all(not str(r).startswith("pred_") for r in model.scene_graph.regions)
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(maps, (floor.explored, floor.occupancy, floor.height)))


def damaged(tmp_path: Path, source: Path, name: str, **changes) -> Path:
    data = torch.load(source, weights_only=True)
    data.update(changes)
    path = tmp_path / name
    torch.save(data, path)
    return path


def test_bad_checkpoints_are_refused_in_one_line_naming_the_file_and_what_to_run(trained, tmp_path):
    _, out, _ = trained
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(out.read_bytes()[: out.stat().st_size // 2])
    text = tmp_path / "notes.pt"
    text.write_text("not a model")
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    cases = {
        tmp_path / "missing.pt": "no such file",
        tmp_path: "is a folder",
        truncated: "not a readable torch checkpoint",
        text: "not a readable torch checkpoint",
        foreign: "not an sgnav learned-imagination checkpoint",
        damaged(tmp_path, out, "rooms.pt", room_types=["bedroom", "kitchen"]): "trained for other room types",
        damaged(tmp_path, out, "features.pt", feature_dim=FEATURE_DIM + 64): "trained on other features",
        damaged(tmp_path, out, "data.pt", dataset={"version": 0}): "imagination examples of format version 0",
        damaged(tmp_path, out, "old.pt", version=1): "checkpoint version 1",
    }
    for path, reason in cases.items():
        with pytest.raises(ConfigError) as error:
            load_checkpoint(path)
        message = str(error.value)
        assert reason in message and str(path) in message and "sgnav imagination-train" in message, message
        assert "\n" not in message


def test_the_shipped_checkpoint_is_small_and_loads():
    if not SHIPPED_CHECKPOINT.exists():
        pytest.skip("no shipped checkpoint")
    assert SHIPPED_CHECKPOINT.stat().st_size < 5e6
    loaded = load_checkpoint(SHIPPED_CHECKPOINT)
    assert loaded.meta["dataset"]["split"] == "train"


@pytest.mark.slow
def test_the_shipped_checkpoints_first_train_house_is_what_its_command_writes_today(tmp_path):
    """The examples follow the agent: once its behaviour changes, the commands the checkpoint names write other
    examples and no longer reproduce it (a checkpoint shipped once was trained on examples of an older agent).
    Its first train house, written again, must give the entry the checkpoint remembers."""
    part = load_checkpoint(SHIPPED_CHECKPOINT).meta["dataset"]["parts"][0]
    (name, entry), = part["first_shard"].items()
    manifest = ds.write_dataset(tmp_path / "examples", split=part["split"], seed=part["seed"], houses=1,
                                per_house=part["per_house"], overrides=part["overrides"], stream=open("/dev/null", "w"))
    assert manifest["shards"][name] == entry, (
        "the agent's behaviour changed since the shipped checkpoint's examples were written: write them again and "
        f"retrain: {REPRODUCE.format(path=SHIPPED_CHECKPOINT)}")


def test_registering_the_learned_predictor_imports_no_torch():
    code = ("import sys; from sgnav.registry import default_registry; r = default_registry(); "
            "r.get('predictor', 'learned'); assert 'torch' not in sys.modules, 'torch imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


# -- judged examples, model selection on val houses, map sizes ----------------------------------------------


def test_the_writer_marks_when_each_region_was_observed_and_which_predictions_are_judged():
    from types import SimpleNamespace

    steps = np.full(GRID.shape, -1, dtype=np.int32)
    row, col = GRID.world_to_cell(-1.0, 1.0)
    steps[int(row), int(col)] = 30  # the first unknown region's centre: mapped at step 30
    row, col = GRID.world_to_cell(3.0, -2.5)
    steps[int(row), int(col)] = 80
    floors = [SimpleNamespace(index=0, grid=GRID, explored_step=steps)]
    records = [ds.request_record(request()) for _ in range(2)]
    for record, step in zip(records, (25, 45)):
        record["step"] = step
        record["truth"] = [{"room_type": "bathroom", "objects": []} for _ in record["regions"]]
    ds.mark_observed(records, floors)
    assert [r["next_step"] for r in records] == [45, None]
    assert [t["observed_step"] for t in records[0]["truth"]] == [30, 80, -1]
    assert [ds.judged(records[0], t) for t in records[0]["truth"]] == [True, False, False]  # 80 > the next round
    assert [ds.judged(records[1], t) for t in records[1]["truth"]] == [True, True, False]  # the last round: any


def test_training_on_val_houses_keeps_the_best_epoch_and_test_examples_are_refused(trained, tmp_path):
    data, _, _ = trained
    val = synthetic_dataset(tmp_path / "val", houses=2, split="val")
    out = tmp_path / "selected.pt"
    meta = train(data, out, TrainConfig(epochs=6, batch_size=16, seed=1, judged_weight=3.0), tracking_uri="none",
                 stream=open("/dev/null", "w"), val_dir=val)
    assert meta["validation"]["split"] == "val" and meta["train_examples"] == 60 and meta["val_examples"] == 24
    assert 1 <= meta["selected_epoch"] <= 6 and "val_judged_accuracy_at_1" in meta["metrics"]
    assert load_checkpoint(out).meta["selected_epoch"] == meta["selected_epoch"]
    test = synthetic_dataset(tmp_path / "test", houses=1, split="test")
    with pytest.raises(SgnavError, match="model selection uses val houses") as error:
        train(data, tmp_path / "never.pt", TrainConfig(epochs=1), tracking_uri="none", val_dir=test)
    assert "\n" not in str(error.value) and str(test) in str(error.value)


def test_a_checkpoint_for_another_map_size_is_refused_in_one_line(trained):
    from types import SimpleNamespace

    from sgnav_plugins.learned_imagination.predictor import build_learned

    _, out, meta = trained
    assert meta["map_resolution"] == GRID.resolution
    assert load_checkpoint(out, map_resolution=0.05).meta["map_resolution"] == 0.05
    with pytest.raises(ConfigError, match="trained on maps of 0.05 m cells, this agent maps 0.1 m cells") as error:
        build_learned(LearnedPredictorConfig(checkpoint=str(out)),
                      SimpleNamespace(config={"agent": {"mapping": {"resolution": 0.1}}}))
    message = str(error.value)
    assert str(out) in message and "sgnav imagination-train" in message and "\n" not in message


# -- the layout reference ------------------------------------------------------------------------------------


def hand_made_house(floor_types: list[tuple[str, str, str]], floors: int = 1):
    """Per floor: a 6 m x 2 m corridor, a 4 m x 4 m room and a 2 m x 4 m room beside it (the types given), and a
    stair hall along their east side."""
    from types import SimpleNamespace

    from sgnav_plugins.proc_house.house import Room

    rooms = []
    for floor, (corridor, big, small) in enumerate(floor_types):
        for kind, rect in ((corridor, (0, 0, 6, 2)), (big, (0, 2, 4, 6)), (small, (4, 2, 6, 6)),
                           ("stair hall", (6, 0, 8, 6))):
            rooms.append(Room(len(rooms), kind, floor, rect, 3.0 * floor))
    return SimpleNamespace(rooms=rooms, num_floors=floors)


def test_the_layout_context_is_what_the_generator_draws_a_type_from():
    from sgnav_plugins.learned_imagination.layout_reference import CONTEXT, room_context

    features, types, rooms = room_context(hand_made_house([("hallway", "bedroom", "bathroom")]))
    assert types == ["hallway", "bedroom", "bathroom"] and [r.room_id for r in rooms] == [0, 1, 2]  # no stair hall
    get = {name: i for i, name in enumerate(CONTEXT)}
    corridor, bedroom, bathroom = features
    assert corridor[get["narrow"]] == 1.0 and bedroom[get["narrow"]] == 0.0
    assert corridor[get["exterior"]] == 1.0 and bathroom[get["exterior"]] == 1.0
    assert bedroom[get["area"]] == pytest.approx(16 / 40) and bedroom[get["ground_floor"]] == 1.0
    assert bedroom[get["wall_shared_with_hallway"]] == pytest.approx(1 / 3)
    assert bedroom[get["wall_shared_with_bathroom"]] == pytest.approx(1 / 3)
    assert bedroom[get["wall_shared_with_stair hall"]] == 0.0 and bathroom[get["wall_shared_with_stair hall"]] > 0
    assert bedroom[get["on_floor_bathroom"]] == 1.0 and bedroom[get["on_floor_bedroom"]] == 0.0  # not itself


def test_the_layout_classifier_learns_a_rule_that_decides_the_types_and_says_what_a_guess_gets():
    from sgnav_plugins.learned_imagination.layout_reference import JudgedRegion, layout_rows

    ground, upper = ("hallway", "living room", "kitchen"), ("hallway", "bedroom", "bathroom")
    houses = [hand_made_house([ground, upper], floors=2) for _ in range(40)]
    last = [JudgedRegion(houses[-1], r, {}, 0) for r in houses[-1].rooms if r.type != "stair hall"]
    rows = layout_rows(houses[:30], houses[30:], {"the last house": last})
    assert [r[0] for r in rows] == ["train houses (fitted)", "10 val houses", "judged regions of the last house"]
    for name, _, majority, layout, learned in rows:
        assert np.isnan(learned), name  # no checkpoint given
        assert layout == 1.0, name  # the floor and the shape decide every type here
        assert majority == pytest.approx(1 / 3), name  # hallway: one of three rooms per floor
    assert rows[1][1] == 60 and rows[2][1] == 6


def test_the_judged_rooms_hold_the_judged_regions_centres(tmp_path):
    from sgnav_plugins.learned_imagination.layout_reference import judged_rooms, learned_answers

    out = tmp_path / "examples"
    ds.write_dataset(out, houses=1, per_house=1, overrides=["env.max_steps=120", "env.max_floors=1"],
                     stream=open("/dev/null", "w"))
    judged = [(record, region, truth) for _, record in ds.iter_records(out)
              for region, truth in zip(record["regions"], record["truth"])
              if ds.judged(record, truth) and truth["room_type"] not in (None, "stair hall")]
    regions = judged_rooms([out])
    assert judged and len(regions) == len(judged)
    for (record, region, truth), found in zip(judged, regions):
        assert found.record == record and found.record["regions"][found.index] == region
        assert found.room.contains(region["center"][0], region["center"][2]) and found.room.type == truth["room_type"]
    answers = learned_answers(regions, load_checkpoint(SHIPPED_CHECKPOINT))
    assert len(answers) == len(regions) and set(answers) <= set(REGION_TYPES)


def test_the_layout_command_refuses_bad_sizes_in_one_line():
    from sgnav_plugins.learned_imagination.layout_reference import run_layout_command

    with pytest.raises(SgnavError, match="--houses must be >= 1") as error:
        run_layout_command(["--houses", "0"])
    assert "\n" not in str(error.value)
