"""Refactors keep behaviour: the per-episode outcomes of a few seed-0 val episodes are pinned.

The decision-layer split changed none of the 100 baseline episodes of ``env.seed=0`` with detector noise on and
off, nor 150 of ``env.seed=1``; the values were last updated when the simulator's houses changed (hashed house
seeds, the disc-fit navigation mesh, perturbed tables), when the default became the method, and when the
method's target policy (undecided candidates inspected, goals retried) and its stair policy (floor-change strategies;
only the cross-floor episode 04 moved) landed, and when the planner stopped going to and fro at pinches (every
episode's path moved; with it the climbing fixes), and when a stuck verdict stopped failing a stair approach
younger than the stuck window (episode 04's same path ends stuck, no stair attempt failed), and when every value a
decision is taken from became the same on every CPU (``sgnav.portable``: numpy's AVX-512 and AVX2 kernels for sin,
cos and arctan2 disagreed in the last bits, a view fan's edge cell flipped, and baseline episode 03 ended after 139
steps with AVX-512 and after 123 without; now 150 on both, and the method's episode 00 explores in 410). A change of the
simulator, the detector's noise or the agent's decisions changes them on purpose; then rerun
``sgnav [experiment=baseline] env.num_houses=1 tracking=none`` and update the table in the same commit, saying
why.
"""

from __future__ import annotations

import json

import pytest

from sgnav.registry import default_registry
from sgnav.runner import JobInfo, run_job
from tests.test_core_configs import compose_config

# episode id -> (success, steps, path length [m], failure reason), detector noise on
PINNED = {
    "baseline": {
        "val_0_0000_00": (1, 355, 48.0, ""),
        "val_0_0000_01": (0, 56, 5.0, "false_positive_stop"),
        "val_0_0000_02": (1, 100, 12.5, ""),
        "val_0_0000_03": (0, 150, 17.75, "false_positive_stop"),
        "val_0_0000_04": (0, 35, 3.75, "false_positive_stop"),
    },
    "default": {  # the method (row e, offline plugins)
        "val_0_0000_00": (0, 410, 51.5, "explored_all"),
        "val_0_0000_01": (1, 307, 47.5, ""),
        "val_0_0000_02": (1, 297, 41.0, ""),
        "val_0_0000_03": (1, 166, 22.0, ""),
        # the budget ran out with stuck spells behind it (stuck_events), not stuck at the end: step_budget since
        # `stuck` is kept for an agent that stopped moving (issue 23's diagnosis); the same 500 steps and path
        "val_0_0000_04": (0, 500, 72.654326, "step_budget"),
    },
}


@pytest.mark.parametrize("experiment", ["baseline", None], ids=["baseline", "default"])
def test_pinned_episode_outcomes(experiment, tmp_path):
    overrides = ["env.num_houses=1", "tracking=none"] + ([f"experiment={experiment}"] if experiment else [])
    config = compose_config(overrides)
    run_job(config, JobInfo(run_dir=tmp_path, run_name="pinned"), default_registry())
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    outcomes = {r["episode_id"]: (r["success"], r["steps"], round(r["path_length"], 6), r["failure_reason"]) for r in rows}
    assert outcomes == PINNED[experiment or "default"]
