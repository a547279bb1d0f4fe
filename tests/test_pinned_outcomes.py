"""Refactors keep behaviour: the per-episode outcomes of a few seed-0 val episodes are pinned.

The values are those of the agent before the decision-layer split (and after it: the split changed none of
the 100 baseline episodes of ``env.seed=0`` with detector noise on and off, nor 50 of ``env.seed=1``). A change
of the simulator, the detector's noise or the baseline's decisions changes them on purpose; then rerun
``sgnav experiment=baseline env.num_houses=1 tracking=none`` and update the table in the same commit, saying why.
"""

from __future__ import annotations

import json

import pytest

from sgnav.registry import default_registry
from sgnav.runner import JobInfo, run_job
from tests.test_core_configs import compose_config

# episode id -> (success, steps, path length [m], failure reason), baseline preset, detector noise on
PINNED = {
    "val_0_0000_00": (1, 48, 6.0, ""),
    "val_0_0000_01": (0, 128, 9.75, "false_positive_stop"),
    "val_0_0000_02": (0, 27, 2.25, "false_positive_stop"),
    "val_0_0000_03": (1, 23, 2.0, ""),
    "val_0_0000_04": (0, 46, 3.0, "false_positive_stop"),
}


@pytest.mark.parametrize("experiment", ["baseline", None], ids=["baseline", "default"])
def test_pinned_episode_outcomes(experiment, tmp_path):
    overrides = ["env.num_houses=1", "tracking=none"] + ([f"experiment={experiment}"] if experiment else [])
    config = compose_config(overrides)
    run_job(config, JobInfo(run_dir=tmp_path, run_name="pinned"), default_registry())
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    outcomes = {r["episode_id"]: (r["success"], r["steps"], round(r["path_length"], 6), r["failure_reason"]) for r in rows}
    assert outcomes == PINNED
