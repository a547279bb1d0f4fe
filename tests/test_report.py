"""The report's grouping, naming, tables, calls summary and figures, on runs built in memory (no MLflow)."""

from __future__ import annotations

import csv
import io
import json

import pytest

from sgnav.errors import ConfigError, SgnavError
from sgnav.report.calls import parse_calls, summarize_calls
from sgnav.report.plots import metric_bars, sweep_lines
from sgnav.report.runs import TrackedRun, group_variants, numeric_keys, protocol_groups
from sgnav.report.stats import mcnemar_exact
from sgnav.report.table import build_table, csv_text, markdown

PROTOCOL = {"sgnav.protocol.env": "toy", "sgnav.protocol.dataset": "toy/val/seed0"}


def run(overrides: dict[str, str], successes: list[int], shard: str = "0/1", protocol: dict | None = None,
        first_episode: int = 0, calls: list[dict] | None = None) -> TrackedRun:
    params = {"agent.name": "walker", "episodes.shard": shard, "tracking.uri": "sqlite:///x.db", **overrides}
    rows = [
        {"episode_id": f"ep{first_episode + i}", "success": s, "spl": 0.8 * s, "soft_spl": 0.5 + 0.4 * s,
         "llm_calls": 2, "prompt_tokens": 100, "completion_tokens": 10, "cost_usd": 0.001, "wall_time_s": 1.5}
        for i, s in enumerate(successes)
    ]
    text = " ".join(f"{k}={v}" for k, v in {**overrides, "episodes.shard": shard, "tracking.uri": "u"}.items())
    tags = {**(PROTOCOL if protocol is None else protocol), "sgnav.overrides": text}
    return TrackedRun(f"run{id(rows)}", text, "FINISHED", params, tags, rows, calls or [])


def test_shards_merge_and_variants_are_named_by_what_varies():
    runs = [
        run({"fusion.threshold": "0.3"}, [1, 0], shard="0/2", first_episode=0),
        run({"fusion.threshold": "0.3"}, [1, 1], shard="1/2", first_episode=2),
        run({"fusion.threshold": "0.1"}, [0, 0, 1, 1]),
        run({"fusion.threshold": "1.0"}, [1, 1, 1, 0]),
    ]
    variants = group_variants(runs)
    assert [v.label for v in variants] == ["threshold=0.1", "threshold=0.3", "threshold=1.0"]  # sorted as numbers
    merged = variants[1]
    assert len(merged.runs) == 2 and sorted(r["episode_id"] for r in merged.rows) == ["ep0", "ep1", "ep2", "ep3"]
    assert numeric_keys(variants) == ["fusion.threshold"]


def test_a_variant_missing_an_override_shows_the_config_value():
    base = run({}, [1, 0])
    base.params["detector.noise"] = "on"
    variants = group_variants([base, run({"detector.noise": "off"}, [1, 1])])
    assert sorted(v.label for v in variants) == ["noise=off", "noise=on"]
    alone = group_variants([run({"fusion": "nearest", "seed": "1"}, [1])])
    assert alone[0].label == "fusion=nearest,seed=1"


def test_protocols_are_not_mixed_unless_asked():
    other = {**PROTOCOL, "sgnav.protocol.dataset": "toy/val/seed1"}
    variants = group_variants([run({"env.seed": "0"}, [1]), run({"env.seed": "1"}, [0], protocol=other)])
    assert len(protocol_groups(variants, mix=False)) == 2
    assert len(protocol_groups(variants, mix=True)) == 1


def test_table_intervals_usage_and_paired_tests():
    base_successes = [1, 1, 0, 0, 1, 0, 1, 0, 0, 0]
    better_successes = [1, 1, 1, 1, 1, 1, 1, 1, 1, 0]
    variants = group_variants([run({"fusion": "nearest"}, base_successes), run({"fusion": "gains"}, better_successes)])
    table = build_table({"env": "toy"}, variants, baseline="fusion=nearest", resamples=2000)
    rows = {r.variant: r for r in table.rows}
    base, better = rows["fusion=nearest"], rows["fusion=gains"]
    assert base.paired is None and better.paired is not None
    assert base.metrics["sr"].mean == pytest.approx(0.4)
    assert base.metrics["sr"].low < 0.4 < base.metrics["sr"].high
    assert better.calls_per_episode == 2 and better.tokens_per_episode == 110
    assert better.cost_per_episode == pytest.approx(0.001) and better.seconds_per_episode == 1.5
    assert better.paired.episodes == 10 and better.paired.sr == pytest.approx(0.5)
    assert (better.paired.mcnemar.b, better.paired.mcnemar.c) == (0, 5)
    assert better.paired.mcnemar.p_value == pytest.approx(mcnemar_exact(0, 5).p_value)
    assert better.paired.spl.difference == pytest.approx(0.4)
    text = markdown(table)
    assert "| fusion=gains | 1 | 10 | 90.0 [" in text and "(baseline)" in text and "p (McNemar)" in text
    records = list(csv.DictReader(io.StringIO(csv_text([table]))))
    gains = next(r for r in records if r["variant"] == "fusion=gains")
    assert float(gains["sr"]) == pytest.approx(0.9) and gains["mcnemar_c"] == "5"
    assert float(gains["mcnemar_p"]) == pytest.approx(0.0625)


def test_paired_columns_use_only_shared_episodes():
    variants = group_variants([run({"fusion": "a"}, [1, 1, 1, 1]), run({"fusion": "b"}, [0, 0])])
    table = build_table({}, variants, baseline="fusion=a", resamples=200)
    paired = next(r for r in table.rows if r.variant == "fusion=b").paired
    assert paired is not None and paired.episodes == 2 and (paired.mcnemar.b, paired.mcnemar.c) == (2, 0)


def test_a_baseline_named_by_part_of_its_label_pairs_within_each_protocol_table():
    seed1 = {**PROTOCOL, "sgnav.protocol.dataset": "toy/val/seed1"}
    variants = group_variants([
        run({"env.seed": "0", "experiment": "baseline"}, [1, 0]), run({"env.seed": "0", "experiment": "method"}, [1, 1]),
        run({"env.seed": "1", "experiment": "baseline"}, [0, 0], protocol=seed1),
        run({"env.seed": "1", "experiment": "method"}, [1, 0], protocol=seed1),
    ])
    tables = [build_table(p, members, baseline="experiment=baseline", resamples=200)
              for p, members in protocol_groups(variants, mix=False)]
    assert sorted(t.baseline for t in tables) == ["seed=0,experiment=baseline", "seed=1,experiment=baseline"]
    assert all(r.paired is not None for t in tables for r in t.rows if "method" in r.variant)
    with pytest.raises(ConfigError, match="names several variants of one table"):
        build_table({}, variants, baseline="experiment=baseline")  # both seeds mixed in one table


CALL = {"episode_id": "ep0", "component": "score", "model": "openai/gpt-4o-mini", "prompt_hash": "ab12",
        "cached": False, "latency_s": 0.5, "prompt_tokens": 800, "completion_tokens": 60, "cost_usd": 0.0002,
        "parse": "ok", "fallback": ""}


def test_calls_records_are_checked_and_summarised():
    lines = [CALL, {**CALL, "cached": True, "latency_s": 0.01, "prompt_tokens": 0, "completion_tokens": 0,
                    "cost_usd": 0.0}, {**CALL, "parse": "error", "fallback": "parse_error", "latency_s": 1.5},
             {**CALL, "component": "verifier", "model": "ollama/qwen"}]
    records = parse_calls("\n".join(json.dumps(c) for c in lines) + "\n")
    score, verifier = summarize_calls(records)
    assert (score.component, score.calls, score.cached, score.parse_errors) == ("score", 3, 1, 1)
    assert score.fallbacks == {"parse_error": 1} and score.prompt_tokens == 1600
    assert score.mean_latency_s == pytest.approx((0.5 + 0.01 + 1.5) / 3)
    assert verifier.model == "ollama/qwen" and verifier.calls == 1
    with pytest.raises(SgnavError, match="line 2: 'cached' is 'no'; expected bool"):
        parse_calls(json.dumps(CALL) + "\n" + json.dumps({**CALL, "cached": "no"}))
    with pytest.raises(SgnavError, match="line 1: not JSON"):
        parse_calls("{oops")
    with pytest.raises(SgnavError, match="parse='maybe'"):
        parse_calls(json.dumps({**CALL, "parse": "maybe"}))


def test_calls_appear_in_the_markdown():
    variants = group_variants([run({"score": "llm"}, [1, 0], calls=[CALL, CALL])])
    text = markdown(build_table({}, variants, None, resamples=200))
    assert "Model calls:" in text and "| score=llm | score | openai/gpt-4o-mini | 2 | 0 |" in text


def test_figures_are_png_files(tmp_path):
    from PIL import Image

    variants = group_variants([run({"fusion.threshold": t, "score": s}, [1, 0, 1]) for t in ("0.1", "0.5")
                               for s in ("llm", "none")])
    table = build_table({}, variants, None, resamples=200)
    for path in (metric_bars(table, tmp_path / "bars.png"), sweep_lines(table, "fusion.threshold", tmp_path / "t.png")):
        with Image.open(path) as image:
            assert image.format == "PNG" and image.width > 300


def test_a_ratio_metric_divides_sums_over_episodes_with_an_interval():
    """``--metric NUM/DEN``: the sums' ratio (regions judged right over those judged, weighted by how many each
    episode judged, not the mean of per-episode ratios), its interval over episodes, in the Markdown and CSV."""
    variant = run({"predictor": "learned"}, [1, 0, 1, 1])
    for row, (correct, judged) in zip(variant.rows, [(9, 10), (0, 1), (1, 1), (2, 8)]):
        row |= {"predicted_correct@1": correct, "predicted_judged": judged}
    variant.rows.append({"episode_id": "ep9", "success": 0, "spl": 0.0, "soft_spl": 0.0})  # judged nothing
    table = build_table({"env": "toy"}, group_variants([variant]), baseline=None, resamples=2000,
                        metrics=["predicted_correct@1/predicted_judged"])
    estimate = table.rows[0].extra["predicted_correct@1/predicted_judged"]
    assert estimate.mean == pytest.approx(12 / 20)  # the mean of per-episode ratios would be 0.5625
    assert estimate.low < 0.6 < estimate.high
    assert "0.6 [" in markdown(table)
    record = next(csv.DictReader(io.StringIO(csv_text([table]))))
    assert float(record["metric:predicted_correct@1/predicted_judged"]) == pytest.approx(0.6)


def test_a_ratio_of_something_that_is_not_an_episode_column_is_refused():
    variants = group_variants([run({}, [1, 0])])
    for name, part in (("success/nope", "nope"), ("/success", "")):
        with pytest.raises(ConfigError, match=f"NUMERATOR/DENOMINATOR of two episode columns; {part!r} is not one"
                           if part == "" else f"--metric {part!r} is neither an episode column"):
            build_table({}, variants, baseline=None, resamples=100, metrics=[name])
