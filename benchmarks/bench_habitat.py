"""Cost of one env step through ``env=habitat`` (habitat-lab's ``habitat.Env``, ObjectNav task, sensors and
measures on ``ProcHouseSim-v0``) against ``env=proc_house`` itself, on the same exported episodes and actions.

Run by hand (needs habitat-lab, see README: env=habitat): ``python benchmarks/bench_habitat.py [--houses 3]
[--steps 200] [--resolution 160x120]``. Each env replays one fixed action script per episode (forward moves with
turns and tilts, as an explorer does); the table gives the median and p95 per step [ms], one run, and the
overhead row the difference of the medians (habitat-lab's task, its sensors and measures, and the observation
mapping). Environment builds and resets are timed apart.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from timing_table import print_timing_table

from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv

SCRIPT = ["move_forward", "move_forward", "turn_left", "move_forward", "look_down", "move_forward", "turn_right",
          "look_up", "move_forward", "turn_right", "move_forward", "turn_left"]


def export(houses: int, directory: Path) -> Path:
    env = ProcHouseEnv(ProcHouseConfig(num_houses=houses, episodes_per_house=2))
    return env.export_habitat(directory / "bench.json.gz")


def bench(env, steps: int) -> tuple[list[float], list[float]]:
    """[s] per reset and per step of ``steps`` scripted actions in every episode."""
    resets, per_step = [], []
    for episode in env.episodes():
        start = time.perf_counter()
        env.reset(episode.episode_id)
        resets.append(time.perf_counter() - start)
        for index in range(steps):
            start = time.perf_counter()
            obs = env.step(SCRIPT[index % len(SCRIPT)])
            per_step.append(time.perf_counter() - start)
            if obs.done:
                break
    return resets, per_step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--houses", type=int, default=3)
    parser.add_argument("--steps", type=int, default=200, help="steps per episode")
    parser.add_argument("--resolution", default="160x120")
    options = parser.parse_args()
    width, height = (int(v) for v in options.resolution.split("x"))
    with tempfile.TemporaryDirectory() as folder:
        path = export(options.houses, Path(folder))
        start = time.perf_counter()
        proc_env = ProcHouseEnv(ProcHouseConfig(episodes_path=str(path), width=width, height=height, max_steps=10**6))
        proc_build = time.perf_counter() - start
        from sgnav_plugins.habitat.config import HabitatEnvConfig
        from sgnav_plugins.habitat.env import HabitatEnv

        start = time.perf_counter()
        habitat_env = HabitatEnv(HabitatEnvConfig(data_path=str(path), resolution=options.resolution,
                                                  overrides=["habitat.environment.max_episode_steps=1000000"]))
        habitat_build = time.perf_counter() - start
        bench(proc_env, 5), bench(habitat_env, 5)  # warm-up: numba kernels, first houses
        proc_resets, proc_steps = bench(proc_env, options.steps)
        habitat_resets, habitat_steps = bench(habitat_env, options.steps)
        habitat_env.close()
    import numpy as np

    rows = {
        f"step env=proc_house {options.resolution}": proc_steps,
        f"step env=habitat (ProcHouseSim-v0) {options.resolution}": habitat_steps,
        "reset env=proc_house": proc_resets,
        "reset env=habitat": habitat_resets,
        "build env=proc_house": [proc_build],
        "build env=habitat": [habitat_build],
    }
    print_timing_table(rows, {}, "operation")
    overhead = float(np.median(habitat_steps) - np.median(proc_steps)) * 1000.0
    print(f"habitat-lab overhead per step (difference of medians): {overhead:.2f} ms "
          f"({float(np.median(habitat_steps) / np.median(proc_steps)):.2f}x)")


if __name__ == "__main__":
    main()
