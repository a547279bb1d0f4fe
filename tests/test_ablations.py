"""The paper's tables as sweep presets (``conf/ablation/``): every job of every preset composes and validates, and
each preset runs as a smoke sweep (2 episodes a job; the module table in the default run, the others marked
slow). ``scores`` is composed only: CLIP-T and CLIP-V need real open_clip weights and the LLM score a key
(``scores_offline`` runs the offline ones); ``predictors`` runs against a local OpenAI-compatible fake server."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from sgnav.cli import register_resolvers, store_plugin_defaults
from sgnav.context import BuildContext
from sgnav.registry import default_registry
from tests.conftest import run_sgnav
from tests.conftest_llm import FAKE_KEY, FAKE_KEY_ENV, fake_server  # noqa: F401 (fixture)
from tests.test_core_configs import CONF

PRESETS = sorted(p.stem for p in (CONF / "ablation").glob("*.yaml"))
OFFLINE_JOBS = ["env.num_houses=1", "episodes.limit=2", "tracking=none"]


def sweep_of(preset: str) -> dict[str, list[str]]:
    """The preset's swept keys and their values (an Optuna interval gives its two ends)."""
    store_plugin_defaults(default_registry(), CONF)
    register_resolvers()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"+ablation={preset}"], return_hydra_config=True)
    params = OmegaConf.to_container(cfg.hydra.sweeper.params)
    sweep = {}
    for key, values in params.items():
        interval = re.fullmatch(r"interval\(\s*([\d.]+)\s*,\s*([\d.]+)\s*\)", str(values))
        sweep[key] = list(interval.groups()) if interval else [v.strip() for v in str(values).split(",")]
    return sweep


def jobs_of(preset: str) -> list[list[str]]:
    sweep = sweep_of(preset)
    return [[f"{k}={v}" for k, v in zip(sweep, values)] for values in itertools.product(*sweep.values())]


def test_every_preset_sweeps_something():
    assert {"modules", "scores", "scores_offline", "hierarchy", "threshold", "predictors", "tune_threshold",
            "multi_floor"} <= set(PRESETS)
    assert sweep_of("modules") == {
        "experiment": ["baseline", "exploit", "imagine", "imagine_explore", "sgimaginenav", "gt_graph"]
    }
    assert sweep_of("multi_floor") == {"agent.stairs.strategy": ["exhaust", "floor_score", "budget", "score_or_budget"]}
    assert sweep_of("threshold")["fusion.threshold"] == ["0.1", "0.2", "0.3", "0.4", "0.5", "0.6", "0.8", "1.0"]


@pytest.mark.parametrize("preset", PRESETS)
def test_every_job_of_every_sweep_preset_composes_and_validates(preset, tmp_path):
    store_plugin_defaults(default_registry(), CONF)
    register_resolvers()
    episodes = set()
    for job in jobs_of(preset):
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            cfg = compose(config_name="config", overrides=[f"+ablation={preset}", *job])
        config = OmegaConf.to_container(cfg, resolve=True)
        BuildContext(default_registry(), config, tmp_path).validate_all()
        assert config["name"] == preset  # one sweep, one MLflow experiment, one parent run
        episodes.add(json.dumps({k: v for k, v in config["env"].items()}, sort_keys=True))
        episodes.add(json.dumps(config["episodes"], sort_keys=True))
    assert len(episodes) == 2, "every job of a sweep runs the same episodes"


def smoke(preset: str, workdir: Path, *extra: str, **env: str) -> list[dict]:
    result = run_sgnav([f"+ablation={preset}", *OFFLINE_JOBS, *extra], workdir, timeout=900, SGNAV_PLUGINS="", **env)
    assert result.returncode == 0, result.stderr[-3000:]
    jobs = [p for p in (workdir / "runs" / preset / "multirun").iterdir() if (p / "results.jsonl").is_file()]
    assert len(jobs) == len(jobs_of(preset))
    rows = [json.loads(line) for job in jobs for line in (job / "results.jsonl").read_text().splitlines()]
    assert len({r["episode_id"] for r in rows}) == 2 and len(rows) == 2 * len(jobs)
    return rows


def test_the_module_table_runs_as_a_smoke_sweep(workdir):
    smoke("modules", workdir)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["scores_offline", "hierarchy", "threshold", "multi_floor"])
def test_offline_presets_run_as_smoke_sweeps(preset, workdir):
    smoke(preset, workdir)


def test_optuna_tunes_lambda_for_sr_in_memory(workdir):
    result = run_sgnav(["+ablation=tune_threshold", "env.num_houses=1", "episodes.limit=1", "tracking=none",
                        "hydra.sweeper.n_trials=2"], workdir, SGNAV_PLUGINS="", timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    import yaml

    best = yaml.safe_load((workdir / "runs" / "tune_threshold" / "multirun" / "optimization_results.yaml").read_text())
    assert 0.05 <= best["best_params"]["fusion.threshold"] <= 1.0 and 0.0 <= best["best_value"] <= 1.0
    trials = [p for p in (workdir / "runs" / "tune_threshold" / "multirun").iterdir() if (p / "results.jsonl").is_file()]
    assert len(trials) == 2


@pytest.mark.slow
def test_the_prediction_backends_sweep_runs_against_a_local_openai_compatible_server(workdir, fake_server, monkeypatch):
    """Both presets' jobs (gpt4o_mini, gpt4o) talk to the fake server: its default answer is unusable, so every
    round imagines nothing and is counted, and the sweep still finishes."""
    rows = smoke("predictors", workdir, f"predictor.llm.api_base={fake_server.url}",
                 f"predictor.llm.api_key_env={FAKE_KEY_ENV}", **{FAKE_KEY_ENV: FAKE_KEY})
    assert fake_server.hits > 0 and {r["target"] for r in rows}
    assert all(r.get("prediction_rounds", 0) == r.get("prediction_empty_rounds", 0) for r in rows)


@pytest.mark.parametrize("preset", PRESETS)
def test_the_paper_protocol_gives_every_variant_of_every_preset_the_same_400_episodes(preset, tmp_path):
    """``+protocol=paper`` composes with every ablation preset: each job validates, has 400 episodes (80 houses
    of 5), and every job of the sweep has the same env and episode settings, hence the same episodes."""
    store_plugin_defaults(default_registry(), CONF)
    register_resolvers()
    settings = set()
    for job in jobs_of(preset):
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            cfg = compose(config_name="config", overrides=[f"+ablation={preset}", "+protocol=paper", *job])
        config = OmegaConf.to_container(cfg, resolve=True)
        BuildContext(default_registry(), config, tmp_path).validate_all()
        env, episodes = config["env"], config["episodes"]
        assert config["name"] == preset
        assert env["num_houses"] * env["episodes_per_house"] == 400 and env["episodes_path"] == ""
        assert episodes["limit"] is None and episodes["ids"] == [] and episodes["shard"] == "0/1"
        settings.add(json.dumps([env, episodes], sort_keys=True))
    assert len(settings) == 1, "every job of the sweep runs the same episodes"
