"""Captioner plugins: co-occurrence, sentence embedding (real all-MiniLM-L6-v2) and CLIP (a tiny random model)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from sgnav.commonsense import ROOM_ANSWERS, room_posterior
from sgnav.errors import ConfigError
from sgnav.interfaces import Captioner
from sgnav.registry import default_registry
from sgnav.schema import schema_defaults, validate_config

CONF = Path(__file__).resolve().parents[1] / "conf" / "captioner"
BEDROOM = ["bed", "nightstand", "wardrobe"]
BATHROOM = ["toilet", "sink", "bathtub"]
TINY_CLIP = {
    "embed_dim": 32,
    "vision_cfg": {"image_size": 32, "layers": 1, "width": 64, "head_width": 32, "patch_size": 16},
    "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 32, "heads": 2, "layers": 1},
}


def build(name: str, **overrides):
    spec = default_registry().get("captioner", name)
    spec.check_requirements()
    return spec.factory(validate_config(spec.schema, overrides, "captioner"), None)


@pytest.fixture(scope="module")
def text_embedding():
    return build("text_embedding")


@pytest.fixture(scope="module")
def tiny_clip(tmp_path_factory):
    import open_clip

    folder = tmp_path_factory.mktemp("open_clip_config")
    (folder / "sgnav-tiny-clip.json").write_text(json.dumps(TINY_CLIP))
    open_clip.add_model_config(folder)
    return build("clip", model="sgnav-tiny-clip", pretrained=None, top_k=5)


@pytest.mark.parametrize("name", ["cooccurrence", "text_embedding", "clip"])
def test_yaml_matches_the_schema_defaults(name):
    spec = default_registry().get("captioner", name)
    values = yaml.safe_load((CONF / f"{name}.yaml").read_text())
    assert values.pop("name") == name
    assert values == schema_defaults(spec.schema)


@pytest.mark.parametrize("labels, room", [(BEDROOM, "bedroom"), (BATHROOM, "bathroom")])
def test_cooccurrence_ranks_the_typical_room_first(labels, room):
    caption = build("cooccurrence").caption(labels, [])
    assert list(caption)[0] == room and len(caption) == 3
    assert list(caption.values()) == sorted(caption.values(), reverse=True)


def test_cooccurrence_ignores_unknown_labels():
    assert room_posterior(["bed", "spaceship"]) == pytest.approx(room_posterior(["bed"]))
    assert sum(room_posterior(["toilet"]).values()) == pytest.approx(1.0)


@pytest.mark.parametrize("labels, room", [(BEDROOM, "bedroom"), (BATHROOM, "bathroom")])
def test_text_embedding_ranks_the_typical_room_first(text_embedding, labels, room):
    caption = text_embedding.caption(labels, [])
    assert list(caption)[0] == room and len(caption) == 3
    assert all(answer in ROOM_ANSWERS for answer in caption) and sum(caption.values()) <= 1.0 + 1e-9


def test_text_embedding_caches_embeddings_by_text(text_embedding):
    text_embedding.caption(BEDROOM, [])
    cached = len(text_embedding.embedder._cache)
    text_embedding.caption(list(reversed(BEDROOM)), [])  # same description: nothing new to embed
    assert len(text_embedding.embedder._cache) == cached


def test_every_captioner_is_a_captioner(text_embedding, tiny_clip):
    for captioner in (build("cooccurrence"), text_embedding, tiny_clip):
        assert isinstance(captioner, Captioner)


def test_clip_caption_has_the_right_shape_and_is_deterministic(tiny_clip):
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (48, 64, 3), dtype=np.uint8) for _ in range(3)]
    first = tiny_clip.caption(BEDROOM, frames)
    assert len(first) == 5 and all(answer in ROOM_ANSWERS for answer in first)
    assert list(first.values()) == sorted(first.values(), reverse=True)
    assert tiny_clip.caption(BEDROOM, frames) == first
    assert tiny_clip.caption(BEDROOM, []) == {"unknown": 1.0, "living room": 0.0, "study room": 0.0,
                                              "dining room": 0.0, "stair hall": 0.0}


def test_clip_names_a_missing_model():
    with pytest.raises(ConfigError, match="not an open_clip model"):
        build("clip", model="no-such-model", pretrained=None)


@pytest.mark.parametrize("name, values, message", [
    ("cooccurrence", {"top_k": 0}, "top_k=0"),
    ("text_embedding", {"temperature": 0.0}, "temperature=0.0"),
    ("clip", {"room_template": "a photo"}, "room_template"),
])
def test_bad_config_values_are_config_errors(name, values, message):
    with pytest.raises(ConfigError, match=message):
        validate_config(default_registry().get("captioner", name).schema, values, "captioner")
