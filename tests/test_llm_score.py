"""The ``score`` kind (``none``, ``llm``) and the ``llm`` config group: presets, composition, validation."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from sgnav.errors import ConfigError
from sgnav.interfaces import Score
from sgnav.llm import LLMConfig
from sgnav.schema import validate_config
from sgnav.telemetry import Telemetry
from sgnav_plugins.scores import LLMScore, LLMScoreConfig, NoScore, build_llm
from tests.conftest import REPO
from tests.conftest_llm import (  # noqa: F401 (fixtures)
    FakeContext,
    asked_labels,
    dead_port_url,
    fake_server,
    make_client,
    relevance_of,
    scoring_server_reply,
)
from tests.fake_openai_server import Reply
from tests.llm_probe_plugin import label_node

PRESETS = ("gpt4o_mini", "gpt4o", "ollama_qwen", "openai_compatible")


def nodes(labels):
    """Object nodes with these labels: the LLM score rates a node by its label."""
    return [label_node(label) for label in labels]


def test_none_scores_zero():
    scorer = NoScore()
    assert isinstance(scorer, Score)
    assert scorer.score(nodes(["bed", "bedroom", "sink"]), "bed") == [0.0, 0.0, 0.0]


def test_llm_scores_in_label_order_in_one_batched_call(make_client, fake_server):
    client, telemetry = make_client()
    scorer = LLMScore(client, labels_per_request=40)
    assert isinstance(scorer, Score)
    fake_server.default = scoring_server_reply
    labels = ["pillow", "bedroom", "sink", "pillow"]
    expected = relevance_of(labels)
    assert scorer.score(nodes(labels), "bed") == [expected[label] for label in labels]
    (request,) = fake_server.requests
    assert asked_labels(request) == ["bedroom", "pillow", "sink"]  # deduplicated, stable order
    assert "bed" in request.text_parts()[-1] and request.body["response_format"] == {"type": "json_object"}
    assert telemetry.usage.calls == 1 and not telemetry.fallbacks


def test_llm_asks_only_for_labels_not_scored_yet_in_the_run(make_client, fake_server):
    client, _ = make_client()
    scorer = LLMScore(client, labels_per_request=40)
    fake_server.default = scoring_server_reply
    scorer.score(nodes(["sink", "towel"]), "toilet")
    scorer.score(nodes(["towel", "sink"]), "toilet")
    scorer.score(nodes(["towel", "bathtub"]), "toilet")
    scorer.score(nodes(["towel"]), "bed")  # another target is another question
    assert [asked_labels(r) for r in fake_server.requests] == [["sink", "towel"], ["bathtub"], ["towel"]]


def test_many_new_labels_are_split_over_several_requests(make_client, fake_server):
    client, _ = make_client()
    fake_server.default = scoring_server_reply
    labels = [f"object {i:02d}" for i in range(7)]
    scores = LLMScore(client, labels_per_request=3).score(nodes(labels), "sofa")
    assert scores == [relevance_of(labels)[label] for label in labels]
    assert [len(asked_labels(r)) for r in fake_server.requests] == [3, 3, 1]


def test_tv_monitor_is_spoken_as_words(make_client, fake_server):
    client, _ = make_client()
    fake_server.default = scoring_server_reply
    LLMScore(client, labels_per_request=40).score(nodes(["tv_stand"]), "tv_monitor")
    prompt = fake_server.requests[0].text_parts()[-1]
    assert "looking for a tv monitor" in prompt and '["tv_stand"]' in prompt


@pytest.mark.parametrize(
    ("reply", "kind"),
    [
        (Reply(status=500), "server_error"),
        (Reply(status=429), "rate_limit"),
        (Reply(content="I think beds are in bedrooms."), "parse_error"),
        (Reply(content='{"scores": {"bedroom": 7}}'), "parse_error"),
        (Reply(content=""), "empty"),
    ],
)
def test_llm_fault_falls_back_to_no_semantic_information(make_client, fake_server, reply, kind):
    client, telemetry = make_client()
    scorer = LLMScore(client, labels_per_request=40)
    fake_server.script(reply)
    fake_server.default = scoring_server_reply
    assert scorer.score(nodes(["bedroom", "sink"]), "bed") == [0.0, 0.0]
    assert telemetry.fallbacks == {kind: 1}
    labels = ["bedroom", "sink", "towel"]  # the unscored labels are asked again with the next request
    assert scorer.score(nodes(labels), "bed") == [relevance_of(labels)[label] for label in labels]
    assert asked_labels(fake_server.requests[-1]) == labels


def test_llm_partial_answer_scores_the_rest_zero_and_counts_it(make_client, fake_server):
    client, telemetry = make_client()
    fake_server.script(Reply(content='{"scores": {"Bedroom": 0.8}}'))
    assert LLMScore(client, labels_per_request=40).score(nodes(["bedroom", "sink"]), "bed") == [0.8, 0.0]
    assert telemetry.fallbacks == {"parse_error": 1}


@pytest.mark.parametrize(
    "answer",
    [
        '{"scores": {}}\n{"scores": {"bedroom": 0.8, "sink": 0.3}}',  # an empty block is no answer
        '{"scores": {"bedroom": 0.1}}\n{"scores": {"bedroom": 0.8, "sink": 0.3}}',  # a complete one beats a partial one
    ],
)
def test_llm_takes_the_first_complete_block_of_the_answer(make_client, fake_server, answer):
    client, telemetry = make_client()
    fake_server.script(Reply(content=answer))
    assert LLMScore(client, labels_per_request=40).score(nodes(["bedroom", "sink"]), "bed") == [0.8, 0.3]
    assert not telemetry.fallbacks


def test_llm_leaves_a_label_scored_twice_differently_unscored(make_client, fake_server):
    client, telemetry = make_client()
    fake_server.script(Reply(content='{"scores": {"Bedroom": 0.1, "bedroom": 0.9, "sink": 0.3, "Sink": 0.3}}'))
    assert LLMScore(client, labels_per_request=40).score(nodes(["bedroom", "sink"]), "bed") == [0.0, 0.3]
    assert telemetry.fallbacks == {"parse_error": 1}


@pytest.mark.parametrize("content", ['{"scores": {"bedroom": 0x1}}', '{"scores": {"bedroom": 0.1, "bedroom": 0.9}}'])
def test_llm_refuses_hex_scores_and_one_label_with_two_scores(make_client, fake_server, content):
    client, telemetry = make_client()
    fake_server.script(Reply(content=content))
    assert LLMScore(client, labels_per_request=40).score(nodes(["bedroom"]), "bed") == [0.0]
    assert telemetry.fallbacks == {"parse_error": 1}


def test_llm_score_with_a_dead_server_keeps_going(tmp_path):
    config = LLMConfig(
        model="openai/x", api_base=dead_port_url(), api_key_env=None, timeout_s=1.0, retries=0,
        cache="off", calls_per_episode=2,
    )
    telemetry = Telemetry()
    scorer = build_llm(LLMScoreConfig(llm=config), FakeContext(telemetry))
    for step in range(4):
        assert scorer.score(nodes([f"thing {step}"]), "bed") == [0.0]
    assert telemetry.fallbacks == {"connection": 2, "budget_exhausted": 2}


# -- the llm config group --------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", PRESETS)
def test_presets_hold_every_field_and_validate(preset):
    values = yaml.safe_load((REPO / "conf" / "llm" / f"{preset}.yaml").read_text())
    assert set(values) == {f.name for f in dataclasses.fields(LLMConfig)}
    config = validate_config(LLMConfig, values, f"llm/{preset}")
    assert config.cache_path.startswith("runs/")


def test_score_yaml_matches_its_schemas():
    none = yaml.safe_load((REPO / "conf" / "score" / "none.yaml").read_text())
    assert none == {"name": "none"}
    llm = yaml.safe_load((REPO / "conf" / "score" / "llm.yaml").read_text())
    assert llm["name"] == "llm" and llm["defaults"][0] == {"/llm@llm": "gpt4o_mini"}
    assert llm["labels_per_request"] == LLMScoreConfig().labels_per_request
    assert yaml.safe_load((REPO / "conf" / "llm" / "gpt4o_mini.yaml").read_text()) == dataclasses.asdict(LLMConfig())


@pytest.fixture(scope="module")
def score_conf_dir(tmp_path_factory) -> Path:
    """A primary config with only the score default, over this repository's ``conf/score`` and ``conf/llm``."""
    conf = tmp_path_factory.mktemp("conf")
    (conf / "config.yaml").write_text("defaults:\n  - score: none\n  - _self_\n")
    for group in ("score", "llm"):
        (conf / group).symlink_to(REPO / "conf" / group)
    return conf


@pytest.fixture
def compose_score(score_conf_dir):
    """``compose_score(*overrides)``: the ``score`` node as Hydra composes it from the command-line overrides."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    def compose_node(*overrides: str) -> dict:
        with initialize_config_dir(config_dir=str(score_conf_dir), version_base=None):
            return OmegaConf.to_container(compose("config", overrides=list(overrides)).score, resolve=True)

    return compose_node


def validate_score(node: dict) -> LLMScoreConfig:
    return validate_config(LLMScoreConfig, {k: v for k, v in node.items() if k != "name"}, "score")


def test_composed_score_llm_validates_with_its_nested_llm_config(compose_score):
    config = validate_score(compose_score("score=llm"))
    assert isinstance(config.llm, LLMConfig) and config.llm == LLMConfig()


@pytest.mark.parametrize(
    ("override", "model"),
    [
        ("llm@score.llm=gpt4o", "openai/gpt-4o"),
        ("llm@score.llm=ollama_qwen", "ollama_chat/qwen2.5vl:7b"),
        ("llm@score.llm=openai_compatible", "openai/Qwen/Qwen2.5-VL-7B-Instruct"),
        ("score.llm.model=openai/gpt-4.1-mini", "openai/gpt-4.1-mini"),
    ],
)
def test_presets_and_fields_swap_from_the_command_line(compose_score, override, model):
    assert validate_score(compose_score("score=llm", override)).llm.model == model


def test_bad_llm_values_fail_with_one_line_naming_them(compose_score):
    with pytest.raises(ConfigError, match=r"score\.llm.*temperature=5\.0.*0 <= temperature <= 2"):
        validate_score(compose_score("score=llm", "score.llm.temperature=5"))
    with pytest.raises(ConfigError, match=r"score\.llm\.cache='sometimes'.*read_write, read_only, off"):
        validate_score(compose_score("score=llm", "score.llm.cache=sometimes"))
    with pytest.raises(ConfigError, match=r"unknown key 'score\.llm\.modle'"):
        validate_score({"llm": {"modle": "x"}})


def test_a_key_pasted_into_api_key_env_is_refused_without_echoing_it():
    with pytest.raises(ConfigError) as error:
        validate_score({"llm": {"api_key_env": "sk-proj-abc123DEF456"}})
    assert "NAME of an environment variable" in str(error.value) and "abc123" not in str(error.value)
