"""Speed of the embedded simulator: house generation and one env step (move + RGB-D + semantic render).

Run by hand: ``python benchmarks/bench_proc_house.py [--houses 20] [--steps 300]`` (``--quick``: a smoke run,
1 house and 5 steps). Prints a table of median,
target and p95 per operation; targets on a 2-core machine: generation <= 0.5 s per house, a step <= 10 ms at
the default resolution and <= 40 ms at 640x480 (median). "house ready to run" is the whole build of one house
as the env does it (generation + navigation grids + goals, fields and episodes). JIT warm-up (numba, loaded
from its on-disk cache after the first run) is timed separately and kept out of the per-step figures.
"""

from __future__ import annotations

import argparse
import functools
import time

import numpy as np
from timing_table import print_timing_table

from sgnav_plugins.proc_house.env import ProcHouseConfig, ProcHouseEnv, World, house_plan, scene_id_of
from sgnav_plugins.proc_house.episodes import GoalFields, goal_objects, sample_episodes
from sgnav_plugins.proc_house.house import generate_house
from sgnav_plugins.proc_house.navmesh import build_navmesh

TARGETS = {"house generation": 0.5, "step 160x120 (default)": 0.010, "step 640x480": 0.040}


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def bench_generation(houses: int) -> dict[str, list[float]]:
    """Per house: each stage on the previous stage's output, and the whole build as the env does it."""
    config = ProcHouseConfig()
    rows: dict[str, list[float]] = {
        "house generation": [], "navigation grids": [], "episodes (goals, fields)": [], "house ready to run": [],
    }
    for index in range(houses):
        for stage, seconds in bench_house(config, index).items():
            rows[stage].append(seconds)
    return rows


def bench_house(config: ProcHouseConfig, index: int) -> dict[str, float]:
    """[s] each stage of building house ``index`` of the config's split, and the whole build."""
    house_seed, floors = house_plan(config, index)
    scene_id = scene_id_of(house_seed, floors, config.table_noise)
    built = {}

    def generate():
        built["house"] = generate_house(house_seed, floors, config.table_noise)

    def navigation_grids():
        built["navmesh"] = build_navmesh(built["house"], config.agent_radius, config.agent_height, config.max_climb,
                                         config.forward_step, config.turn_angle)

    def episodes(house, navmesh, fields):
        sample_episodes(house, navmesh, fields, np.random.default_rng(index), config.episodes_per_house, scene_id,
                        "bench", config.min_geodesic, config.max_geodesic, config.cross_floor_share)

    def goals_and_episodes():
        house, navmesh = built["house"], built["navmesh"]
        episodes(house, navmesh, GoalFields(navmesh, goal_objects(house, navmesh, config.camera_height)))

    def ready_to_run():
        world = World(scene_id, config)  # generation, grids, goals, fields, renderer
        episodes(world.house, world.navmesh, world.fields)

    return {
        "house generation": timed(generate),
        "navigation grids": timed(navigation_grids),
        "episodes (goals, fields)": timed(goals_and_episodes),
        "house ready to run": timed(ready_to_run),
    }


def bench_steps(width: int, height: int, steps: int, houses: int = 3) -> tuple[list[float], float]:
    env = ProcHouseEnv(ProcHouseConfig(num_houses=houses, episodes_per_house=2, width=width, height=height))
    rng = np.random.default_rng(0)
    episodes = env.episodes()
    warm_up = timed(lambda: env.reset(episodes[0].episode_id))
    times = []
    while len(times) < steps:
        env.reset(episodes[len(times) % len(episodes)].episode_id)
        for action in rng.choice([1, 1, 1, 2, 3, 4, 5], size=60):
            if env.done:
                break
            times.append(timed(functools.partial(env.step, int(action))))
    return times[:steps], warm_up


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--houses", type=int, default=20)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: --houses 1 --steps 5, the stepped envs of 1 house (else 3)")
    args = parser.parse_args()
    step_houses = 3
    if args.quick:
        args.houses, args.steps, step_houses = 1, 5, 1
    warm = timed(lambda: bench_steps(64, 48, 1, step_houses))  # numba kernels: compile or load from cache
    rows = bench_generation(args.houses)
    default_steps, _ = bench_steps(160, 120, args.steps, step_houses)
    large_steps, _ = bench_steps(640, 480, args.steps, step_houses)
    rows["step 160x120 (default)"] = default_steps
    rows["step 640x480"] = large_steps
    print(f"numba warm-up (first env + first frame in this process): {warm:.2f} s")
    print_timing_table(rows, TARGETS, "operation")


if __name__ == "__main__":
    main()
