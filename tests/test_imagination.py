"""Imagination: the prompt, the predictors (commonsense, VLM on the fake server, oracle), hallucination handling,
the schedule's triggers, and an agent that keeps moving while the model thinks."""

from __future__ import annotations

import re
import threading

import numpy as np
import pytest

from sgnav.commonsense import ROOM_NEIGHBOURS
from sgnav.context import BuildContext
from sgnav.grid import GridSpec
from sgnav.imagination.prompt import prediction_prompt, read_prediction
from sgnav.imagination.scheduler import PredictionConfig, PredictionScheduler
from sgnav.imagination.unknown_regions import NearbyRegion, UnknownRegion
from sgnav.interfaces import PredictedRegion, PredictionRequest
from sgnav.registry import default_registry
from sgnav.scene_graph.bev import BevFrame
from sgnav.scene_graph.nodes import PredictedObject
from sgnav.testing import Box, BoxWorld, BoxWorldEnv, PictureWorld, room
from sgnav.types import REGION_TYPES, Pose
from sgnav.world_model import WorldUpdate
from sgnav_plugins.predictors import (
    CooccurrencePredictor,
    CooccurrencePredictorConfig,
    VlmPredictor,
    VlmPredictorConfig,
)
from tests.conftest_llm import FAKE_KEY, FAKE_KEY_ENV, fake_server, fake_server_config, make_client  # noqa: F401
from tests.fake_openai_server import Reply

GRID = GridSpec(0.05, -10.0, -10.0, (400, 400))
FRAME = BevFrame(GRID, (100, 100, 300, 300), 2)
BEDROOM = NearbyRegion(6, {"bedroom": 0.6, "wardrobe area": 0.3}, (1.0, 0.0, 1.0), 1.5, ("bed", "nightstand"))
UNKNOWN = [
    UnknownRegion(0, (220, 230), (1.5, 0.0, 2.0), 900, (0,), (BEDROOM,)),
    UnknownRegion(1, (150, 160), (-2.0, 0.0, -2.5), 1200, (1,), ()),
]


def request(unknown=UNKNOWN, target="toilet") -> PredictionRequest:
    return PredictionRequest({"floors": []}, unknown, np.zeros((40, 40, 3), np.uint8), target, 0, 25, FRAME)


def test_the_prompt_holds_the_target_hints_choices_regions_and_the_output_format():
    prompt = prediction_prompt("tv_monitor", UNKNOWN, FRAME, ROOM_NEIGHBOURS)
    assert "that can help find {tv monitor}" in prompt
    assert "- kitchen is usually near dining room" in prompt and "is usually NOT near" in prompt
    assert "**Available region choices**: living room, study room" in prompt and "garage, unknown." in prompt
    x, y = FRAME.to_pixel(1.5, 2.0)
    assert f"Unknown region 0, center: [{x:.0f} {y:.0f}], nearby regions:" in prompt
    assert "Region 6: {'bedroom': 0.6, 'wardrobe area': 0.3}" in prompt and "['bed', 'nightstand']" in prompt
    assert "Unknown region 1" in prompt and "None" in prompt
    assert "# Start\n```json\n```\n# End" in prompt and "20-words-max reasoning" in prompt
    code = prediction_prompt("bed", UNKNOWN, FRAME, ROOM_NEIGHBOURS, choices=("bedroom", "kitchen"),
                             hint_style="percentages")
    assert "**Available region choices**: bedroom, kitchen, unknown." in code and "%)" in code


def test_an_answer_becomes_predicted_regions_at_the_unknown_centres():
    answer = {"regions": [
        {"id": "pred_1", "caption": {"Bathroom": 0.6, "laundry_room": 0.2, "attic": 0.2}, "reasoning": "near beds",
         "center": [1, 2], "objects": [{"caption": "toilet", "center": [10, 20], "confidence": 0.9, "corr_score": 1}]},
        {"id": "U0", "caption": {"bedroom": 1.0}},
        {"id": 7, "caption": {"kitchen": 1.0}},  # names no unknown region: dropped
        {"id": "pred_0", "caption": {"kitchen": 1.0}},  # a second answer for region 0: dropped
    ]}
    regions = read_prediction(answer, UNKNOWN, FRAME, floor=0)
    assert [r.region_id for r in regions] == ["pred_0", "pred_1"]
    bathroom = regions[1]
    assert bathroom.caption == pytest.approx({"bathroom": 0.75, "laundry room": 0.25})  # attic is no choice
    assert tuple(bathroom.center) == UNKNOWN[1].center
    (toilet,) = bathroom.objects
    assert toilet.label == "toilet" and toilet.confidence == 0.9
    assert toilet.center[[0, 2]] == pytest.approx(FRAME.to_world(10, 20))


def test_the_commonsense_prior_imagines_bathrooms_next_to_bedrooms():
    predicted = CooccurrencePredictor(CooccurrencePredictorConfig()).predict(request())
    next_to_bedroom, alone = predicted
    assert set(next_to_bedroom.caption) <= set(REGION_TYPES) and sum(next_to_bedroom.caption.values()) == pytest.approx(1)
    assert {"bathroom", "wardrobe area", "bedroom"} & set(next_to_bedroom.caption)
    assert "kitchen" not in next_to_bedroom.caption
    assert len(next_to_bedroom.objects) == 3 and all(0 <= o.corr_score <= 1 for o in next_to_bedroom.objects)
    again = CooccurrencePredictor(CooccurrencePredictorConfig()).predict(request())
    assert [(r.caption, [o.label for o in r.objects]) for r in again] == [
        (r.caption, [o.label for o in r.objects]) for r in predicted]  # deterministic


def answer_for(request_text: str) -> str:
    ids = [int(i) for i in re.findall(r"Unknown region (\d+), center", request_text)]
    regions = ",".join(
        f"dict('id': 'pred_{i}', 'caption': dict('bathroom': 0.7, 'bedroom': 0.3), 'reasoning': 'beds nearby', "
        f"'center': [0, 0], 'objects': [dict('caption': 'toilet', 'center': [0, 0], 'confidence': 0.8, "
        f"'corr_score': 1.0)])" for i in ids
    )
    return f"Reasoning first.\n# Start\n```json\ndict('regions': [{regions}])\n```\n# End"


def vlm(make_client, **config) -> VlmPredictor:
    client, telemetry = make_client()
    predictor = VlmPredictor(VlmPredictorConfig(**config), client)
    predictor.telemetry = telemetry
    return predictor


def test_the_vlm_predictor_sends_the_image_and_reads_the_paper_format(make_client, fake_server):
    predictor = vlm(make_client)
    fake_server.script(lambda req: Reply(content=answer_for(req.text_parts()[-1])))
    regions = predictor.predict(request())
    assert [r.region_id for r in regions] == ["pred_0", "pred_1"]
    assert regions[0].caption == pytest.approx({"bathroom": 0.7, "bedroom": 0.3})
    assert regions[0].objects[0].label == "toilet"
    assert len(fake_server.requests[-1].image_urls()) == 1
    text_only = vlm(make_client, include_image=False)
    fake_server.script(lambda req: Reply(content=answer_for(req.text_parts()[-1])))
    assert text_only.predict(request()) and fake_server.requests[-1].image_urls() == []


@pytest.mark.parametrize("replies, fault", [
    ([Reply(content="I think it is a bedroom.")] * 3, "parse_error"),
    ([Reply(content='{"regions": [{"id": "pred_9", "caption": {"bedroom": 1}}]}')] * 3, "parse_error"),
    ([Reply(status=503)] * 3, "server_error"),
    ([Reply(content="")] * 3, "empty"),
])
def test_malformed_or_failing_answers_imagine_nothing_and_are_counted(replies, fault, make_client, fake_server):
    predictor = vlm(make_client, tries=3)
    fake_server.script(*replies)
    assert predictor.predict(request()) == []
    assert predictor.telemetry.fallbacks[fault] == 3 and fake_server.hits == 3


def test_a_later_try_can_succeed(make_client, fake_server):
    predictor = vlm(make_client, tries=3)
    fake_server.script(Reply(content="no json here"), lambda req: Reply(content=answer_for(req.text_parts()[-1])))
    assert len(predictor.predict(request())) == 2 and predictor.telemetry.fallbacks["parse_error"] == 1


# -- hallucination handling and the schedule -----------------------------------------------------------------

HALL = """
    ############
    #A.........
    #..........
    #.........#
    ############
"""


def predicted_at(x: float, z: float, label: str = "bedroom") -> PredictedRegion:
    return PredictedRegion("pred_0", 0, {label: 1.0}, np.array([x, 0.0, z]), "", (
        PredictedObject("bed", np.array([x, 0.0, z]), 0.9, 1.0),))


def test_predictions_never_reach_the_observed_graph_or_the_maps_and_vanish_once_observed():
    from sgnav_plugins.captioners import CooccurrenceCaptioner, CooccurrenceConfig

    world = PictureWorld(HALL, block=0.5, captioner=CooccurrenceCaptioner(CooccurrenceConfig()))
    model = world.world
    model.scene_graph.update([], model.active_floor.height, model.active_floor.grid, 0, 1)
    floor = model.active_floor
    maps = floor.explored.copy(), floor.occupancy.copy(), floor.height.copy()
    unseen = predicted_at(20.0, 20.0)  # far beyond the drawn house: unknown space
    model.set_predictions([unseen])
    assert model.predictions == (unseen,) and model.scene_graph.regions == {}
    assert [r.region_id for r in model.scene_graph.predicted[0]] == ["pred_0"]
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(maps, (floor.explored, floor.occupancy, floor.height)))
    seen = predicted_at(*world.find("A"))  # its centre lies in explored space: dropped at once, and logged
    model.set_predictions([seen])
    assert model.predictions == () and model.scene_graph.predicted[0] == []
    assert model.retired_predictions[-1]["caption"] == {"bedroom": 1.0}


class CountingPredictor:
    imagines = True
    slow = False

    def __init__(self):
        self.requests: list[PredictionRequest] = []

    def reset(self, episode):
        pass

    def predict(self, request: PredictionRequest) -> list[PredictedRegion]:
        self.requests.append(request)
        return []


def schedule(world: PictureWorld, steps: int, config: PredictionConfig, events=()) -> list[int]:
    predictor = CountingPredictor()
    scheduler = PredictionScheduler(config, predictor, world.world, world.telemetry)
    for step in range(1, steps + 1):
        update = WorldUpdate(mapping=None)
        if step in events:
            from sgnav.scene_graph.graph import GraphChanges

            update.graph = GraphChanges(new_regions=[step])
        scheduler.tick(world.situation(step=step), update)
    return [r.step for r in predictor.requests]


def test_the_paper_asks_every_20_steps_or_on_a_region_event_and_the_code_every_10_from_30_on_change():
    world = PictureWorld(HALL, block=0.5)
    paper = PredictionConfig(mode="sync")
    assert schedule(world, 50, paper) == [1, 21, 41]
    assert schedule(world, 50, paper, events={7}) == [1, 7, 27, 47]
    code = PredictionConfig(interval=10, start_step=30, on_region_event=False, only_when_changed=True, mode="sync")
    assert schedule(world, 50, code) == [30]  # the graph never changed after the first round
    world.add_object("bed", world.blocks(".")[3])
    assert schedule(world, 45, code) == [30]


def test_the_agent_keeps_moving_while_the_model_thinks_and_uses_the_answer_when_it_comes(
    tmp_path, fake_server, monkeypatch
):
    monkeypatch.setenv(FAKE_KEY_ENV, FAKE_KEY)
    release, asked = threading.Event(), threading.Event()

    def held(req):
        asked.set()
        release.wait(timeout=60)
        return Reply(content=answer_for(req.text_parts()[-1]))

    fake_server.script(held)
    llm = {k: v for k, v in vars(fake_server_config(fake_server, cache="off", timeout_s=60.0)).items()}
    walls = room(8.0, 6.0)[:3] + [Box((8.0, 0, 0), (8.1, 2.5, 2.5)), Box((8.0, 0, 3.5), (8.1, 2.5, 6.0))]
    env = BoxWorldEnv(BoxWorld(walls), Pose((5.0, 0.0, 3.0), 0.0), goal_category="bed", max_steps=120)
    config = {
        "agent": {"name": "sgnav", "prediction": {"interval": 5, "mode": "async"}},
        "detector": {"name": "sim_semantic", "noise": "off"}, "planner": {"name": "fmm"},
        "fusion": {"name": "fallback"}, "verifier": {"name": "none"}, "score": {"name": "cooccurrence"},
        "captioner": {"name": "cooccurrence"}, "predictor": {"name": "vlm", "llm": llm},
    }
    agent = BuildContext(default_registry(), config, tmp_path, env=env).build("agent")
    obs = env.reset()
    agent.reset(env.episode, obs)
    while not asked.is_set() and not obs.done:
        obs = env.step(agent.act(obs))
    assert asked.is_set(), "no prediction round was started"
    steps_when_asked = env.step_count
    for _ in range(5):  # the model holds its answer: the agent goes on
        obs = env.step(agent.act(obs))
    assert env.step_count == steps_when_asked + 5 and agent.world.predictions == ()
    release.set()
    for _ in range(50):
        obs = env.step(agent.act(obs))
        if agent.world.predictions or agent.world.retired_predictions:
            break
    assert agent.world.predictions or agent.world.retired_predictions, "the answer never reached the world model"
    assert agent.prediction.rounds >= 1 and agent.prediction.columns()["prediction_latency_s"] > 0
