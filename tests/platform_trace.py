"""Run the pinned episodes and print, per episode, a digest of the agent's state after every step (one JSON line).

Run in a subprocess by ``tests/test_platform_independence.py`` under restricted CPU dispatch: every step's
floor maps (explored, height, obstacles, ...) and pose are hashed, so two processes that part anywhere, even in
one map cell that changes no decision yet, print different digests, and the first differing step names where.

    python -m tests.platform_trace OUT_DIR [HYDRA_OVERRIDE ...]
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import sgnav.world_model as world_model
from sgnav.registry import default_registry
from sgnav.runner import JobInfo, run_job
from tests.test_core_configs import compose_config


def state_digest(world: world_model.WorldModel, pose: object) -> str:
    """blake2b of the active floor's map arrays and the pose's repr."""
    digest = hashlib.blake2b(repr(pose).encode(), digest_size=8)
    for name, value in sorted(vars(world.active_floor).items()):
        if isinstance(value, np.ndarray):
            digest.update(name.encode())
            digest.update(np.ascontiguousarray(value).tobytes())
    return digest.hexdigest()


def main(out: Path, overrides: list[str]) -> None:
    episodes: list[list[str]] = []
    reset, update = world_model.WorldModel.reset, world_model.WorldModel.update

    def traced_reset(self, observation):
        episodes.append([])
        return reset(self, observation)

    def traced_update(self, observation, detections):
        result = update(self, observation, detections)
        episodes[-1].append(state_digest(self, observation.pose))
        return result

    world_model.WorldModel.reset = traced_reset  # type: ignore[method-assign]
    world_model.WorldModel.update = traced_update  # type: ignore[method-assign]
    config = compose_config(["tracking=none", *overrides])
    run_job(config, JobInfo(run_dir=out, run_name="platform"), default_registry())
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == len(episodes), f"{len(episodes)} world-model resets for {len(rows)} episodes"
    print(json.dumps({row["episode_id"]: steps for row, steps in zip(rows, episodes)}))


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2:])
