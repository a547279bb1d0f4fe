"""Run names from a sweep's varying keys, metric names, dataset names and protocol tags (no MLflow store)."""

from __future__ import annotations

from omegaconf import OmegaConf

from sgnav.types import EpisodeInfo
from sgnav.variants import override_values, short_keys, swept_keys, variant_name
from sgnav_plugins.tracking import (
    dataset_name,
    episodes_digest,
    protocol_tags,
    summary_metric_names,
)


def test_short_keys_are_the_shortest_unambiguous_tails():
    keys = ["detector.noise", "fusion.threshold", "score.threshold", "fusion", "episodes.shard"]
    assert short_keys(keys) == {
        "detector.noise": "noise", "fusion.threshold": "fusion.threshold", "score.threshold": "score.threshold",
        "fusion": "fusion", "episodes.shard": "shard",
    }
    assert short_keys(["x", "a.x"]) == {"x": "x", "a.x": "a.x"}


def test_variant_name_uses_only_the_swept_keys():
    values = override_values(["++detector.noise=off", "episodes.limit=2", "env.api_token=abcd", "u=sqlite\\:///x"])
    assert variant_name(values, ["detector.noise"]) == "noise=off"
    assert variant_name(values, ["env.api_token", "detector.noise"]) == "noise=off,api_token=***"
    assert values["u"] == "sqlite:///x"
    assert variant_name(values, []) == "default"


def test_swept_keys_from_the_saved_sweep_config(tmp_path):
    sweep = {"hydra": {
        "overrides": {"task": ["++detector.noise=off,on", "episodes.limit=2", "hydra/launcher=joblib",
                               "tracking.uri=sqlite:////tmp/x.db", "fusion.threshold=range(1,3)"]},
        "sweeper": {"params": {"env.seed": "0,1"}},
    }}
    OmegaConf.save(OmegaConf.create(sweep), tmp_path / "multirun.yaml")
    assert swept_keys(tmp_path) == ["detector.noise", "env.seed", "fusion.threshold"]
    assert swept_keys(tmp_path / "missing") == []
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "multirun.yaml").write_text("hydra: {overrides: {task: ['a=(']}, sweeper: {}}")
    assert swept_keys(tmp_path / "bad") == []


def test_summary_metric_names():
    assert summary_metric_names("sr") == ["SR", "sr"]
    assert summary_metric_names("soft_spl") == ["SoftSPL", "soft_spl"]
    assert summary_metric_names("episodes") == ["episodes"]
    assert summary_metric_names("cost_usd") == ["cost_usd"]
    assert summary_metric_names("region_r@1") == ["diag/region_r_at_1"]
    assert sorted(["SR", "SPL", "SoftSPL", "diag/mean_steps", "episodes", "cost_usd"])[:3] == ["SPL", "SR", "SoftSPL"]


def test_dataset_name_and_digest():
    assert dataset_name({"name": "proc_house", "split": "val", "seed": 1, "episodes_path": ""}) == "proc_house/val/seed1"
    assert dataset_name({"name": "proc_house", "split": "val", "seed": 1,
                         "episodes_path": "/data/objectnav_val.json.gz"}) == "proc_house/objectnav_val.json.gz"
    assert dataset_name({"name": "toy_line"}) == "toy_line"
    one = [EpisodeInfo("a", "s", "chair"), EpisodeInfo("b", "s", "bed")]
    assert episodes_digest(one) == episodes_digest(list(one)) != episodes_digest(one[:1])
    assert len(episodes_digest(one)) == 10


def test_protocol_tags_from_the_resolved_config():
    config = {
        "env": {"name": "proc_house", "split": "val", "seed": 0, "success_distance": 0.1, "max_steps": 500,
                "width": 160, "height": 120},
        "score": {"name": "llm", "llm": {"model": "openai/gpt-4o-mini"}},
        "predictor": {"name": "vlm", "llm": {"model": "ollama/qwen2.5vl"}},
        "captioner": {"name": "cooccurrence"},
    }
    tags = protocol_tags(config, [EpisodeInfo(f"e{i}", "s", "chair") for i in range(3)])
    assert tags == {
        "sgnav.protocol.env": "proc_house", "sgnav.protocol.dataset": "proc_house/val/seed0",
        "sgnav.protocol.success_distance": "0.1", "sgnav.protocol.max_steps": "500",
        "sgnav.protocol.resolution": "160x120", "sgnav.episodes": "3",
        "sgnav.model.score": "openai/gpt-4o-mini", "sgnav.model.predictor": "ollama/qwen2.5vl",
    }
    toy = protocol_tags({"env": {"name": "toy"}}, [EpisodeInfo("a", "s", "chair", max_steps=40)])
    assert toy["sgnav.protocol.max_steps"] == "40"  # the episodes' budget when the env config has none
