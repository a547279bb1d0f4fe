"""Speed of the embedded simulator: house generation and one env step (move + RGB-D + semantic render).

Run by hand: ``python benchmarks/bench_proc_house.py [--houses 20] [--steps 300]``. Prints a table of median
and p95 per operation; targets on a 2-core machine: generation <= 0.5 s per house, a step <= 10 ms at the
default resolution and <= 40 ms at 640x480 (median). JIT warm-up (numba, loaded from its on-disk cache after
the first run) is timed separately and kept out of the per-step figures.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv, World, house_plan, scene_id_of
from sgnav_plugins.proc_house.episodes import sample_episodes
from sgnav_plugins.proc_house.house import generate_house
from sgnav_plugins.proc_house.navmesh import build_navmesh

TARGETS = {"house generation": 0.5, "step 160x120 (default)": 0.010, "step 640x480": 0.040}


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def bench_generation(houses: int) -> dict[str, list[float]]:
    config = ProcHouseConfig()
    rows: dict[str, list[float]] = {"house generation": [], "navigation grids": [], "episodes (goals, fields)": []}
    for index in range(houses):
        house_seed, floors = house_plan(config, index)
        house = None

        def generate():
            nonlocal house
            house = generate_house(house_seed, floors)

        rows["house generation"].append(timed(generate))
        rows["navigation grids"].append(timed(lambda: build_navmesh(house, 0.18, 1.5, 0.2)))

        def episodes():
            world = World(scene_id_of(house_seed, floors), config)
            sample_episodes(world.house, world.navmesh, world.fields, np.random.default_rng(index), 5, world.scene_id,
                            "bench", config.min_geodesic, config.max_geodesic, config.cross_floor_share)

        rows["episodes (goals, fields)"].append(timed(episodes))
    return rows


def bench_steps(width: int, height: int, steps: int) -> tuple[list[float], float]:
    env = ProcHouseEnv(ProcHouseConfig(num_houses=3, episodes_per_house=2, width=width, height=height))
    rng = np.random.default_rng(0)
    episodes = env.episodes()
    warm_up = timed(lambda: env.reset(episodes[0].episode_id))
    times = []
    while len(times) < steps:
        env.reset(episodes[len(times) % len(episodes)].episode_id)
        for action in rng.choice([1, 1, 1, 2, 3, 4, 5], size=60):
            if env.done:
                break
            times.append(timed(lambda: env.step(int(action))))
    return times[:steps], warm_up


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--houses", type=int, default=20)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    warm = timed(lambda: bench_steps(64, 48, 1))  # numba kernels: compile or load from cache
    rows = bench_generation(args.houses)
    default_steps, _ = bench_steps(160, 120, args.steps)
    large_steps, _ = bench_steps(640, 480, args.steps)
    rows["step 160x120 (default)"] = default_steps
    rows["step 640x480"] = large_steps
    print(f"numba warm-up (first env + first frame in this process): {warm:.2f} s")
    print(f"{'operation':<28} {'n':>5} {'median [ms]':>12} {'p95 [ms]':>10} {'target [ms]':>12}")
    for name, values in rows.items():
        values_ms = np.array(values) * 1000
        target = f"{TARGETS[name] * 1000:.0f}" if name in TARGETS else "-"
        print(f"{name:<28} {len(values):>5} {np.median(values_ms):>12.2f} {np.percentile(values_ms, 95):>10.2f} {target:>12}")


if __name__ == "__main__":
    main()
