"""Run names from a sweep's varying keys, metric names, dataset names and protocol tags (no MLflow store)."""

from __future__ import annotations

from omegaconf import OmegaConf

from sgnav.sweep import SweepRecord, joined_name, quote_override_value, read_sweep
from sgnav.types import EpisodeInfo
from sgnav.variants import override_values, run_label, short_keys, swept_keys, variant_name
from sgnav_plugins.measures import FailureDiagnosis, FailureDiagnosisConfig
from sgnav_plugins.tracking import (
    dataset_name,
    episodes_digest,
    protocol_tags,
    rounded,
    runs_view,
    summary_metric_names,
    sweep_view,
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
    assert summary_metric_names("sr") == ["SR"]  # one spelling
    assert summary_metric_names("soft_spl") == ["SoftSPL"]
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


def test_run_labels_read_in_the_run_name_column():
    values = override_values(["experiment=imagine_explore", "env.seed=1", "detector.noise=off", "episodes.limit=2"])
    assert run_label(values, ["experiment"], ["experiment"]) == "imagine_explore"  # the swept preset alone
    assert run_label(values, ["detector.noise"], []) == "off"  # one key varies: its value alone
    assert run_label(values, ["env.seed", "experiment"], ["experiment"]) == "imagine_explore,seed=1"
    two_groups = override_values(["score=llm", "predictor=cooccurrence"])
    assert run_label(two_groups, ["predictor", "score"], ["predictor", "score"]) == "predictor=cooccurrence,score=llm"
    assert run_label(values, [], []) == "default"
    names = {run_label({"experiment": e}, ["experiment"], ["experiment"]) for e in ("imagine", "imagine_explore")}
    assert names == {"imagine", "imagine_explore"}  # distinct, no key eating the column


def test_sweep_names_and_records(tmp_path):
    assert joined_name(["baseline", "sgimaginenav", "baseline"]) == "baseline-vs-sgimaginenav"
    assert joined_name(["a" * 50, "b" * 50]) is None  # too long: the sweep stops asking for name=
    assert quote_override_value("runs/it's/multirun") == "'runs/it\\'s/multirun'"
    SweepRecord(name="cmp", experiment="cmp", overrides=["experiment=a,b"], groups=["experiment"]).write(tmp_path)
    assert read_sweep(tmp_path) == SweepRecord("cmp", "cmp", ["experiment=a,b"], ["experiment"], 0)
    assert read_sweep(tmp_path / "none") is None and read_sweep(None) is None


def test_metrics_are_rounded_and_failure_counts_are_zero_when_none():
    assert rounded(0.11359431) == 0.1136 and rounded(0.000161234) == 0.0001612 and rounded(123456.0) == 123456.0
    assert rounded(2) == 2.0 and rounded(float("nan")) != rounded(float("nan"))
    summary = FailureDiagnosis(FailureDiagnosisConfig()).summary(
        [{"success": 0, "failure_reason": "stuck"}, {"success": 1, "failure_reason": ""}])
    assert summary["failures_stuck"] == 1.0 and summary["failures_step_budget"] == 0.0
    assert summary["failures_stop_off_viewpoint"] == 0.0


def test_shared_views_lead_with_the_headline():
    view = runs_view()
    assert view["selectedColumns"][1:] == ["metrics.`SR`", "metrics.`SPL`", "metrics.`SoftSPL`"]
    assert [c["metricKey"] for c in view["compareRunCharts"]] == ["SR", "SPL", "SoftSPL"]
    assert [s["name"] for s in view["compareRunSections"]] == ["Model metrics", "episode", "diag"]
    assert view["isAccordionReordered"] is True and "searchFilter" not in view
    sweep = sweep_view("abc")
    assert sweep["searchFilter"] == "tags.`sgnav.sweep_id` = 'abc' and tags.`sgnav.role` = 'job'"
