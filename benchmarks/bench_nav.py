"""Per-step time of the navigation stack over the steps of real episodes (run by hand, never in tests).

    python benchmarks/bench_nav.py                     # 4 episodes, 480 x 480 map (24 m at 5 cm)
    python benchmarks/bench_nav.py --episodes 10 --map-size 40 --noise off

Runs the ``sgnav`` agent (baseline components) on ``proc_house`` val episodes and prints, per module, the
median and 95th percentile of its time per step [ms], and the same for the sum of mapping + frontiers +
association + planning next to the issue's target (<= 15 ms median). Detections come from ``sim_semantic``
with its default noise model (misses, confusions, false positives: association sees more detections than
with ground truth); ``--noise off`` gives ground-truth detections.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from timing_table import print_timing_table

from sgnav.context import BuildContext
from sgnav.registry import load_registry
from sgnav_plugins.sim_semantic import SimSemanticConfig

MODULES = ("mapping", "frontiers", "association", "planning")
TOTAL_TARGET_MS = 15.0  # median of the four modules' sum per step


def build_context(map_size: float, noise: str, run_dir: Path) -> BuildContext:
    config = {
        "env": {"name": "proc_house"},
        "agent": {"name": "sgnav", "build_scene_graph": False, "mapping": {"map_size": map_size}},
        "detector": {"name": "sim_semantic", "noise": noise},
        "planner": {"name": "fmm"},
        "fusion": {"name": "nearest"},
        "verifier": {"name": "none"},
        "predictor": {"name": "none"},
    }
    ctx = BuildContext(load_registry(), config, run_dir)
    ctx.env = ctx.build("env")
    return ctx


def step_times(ctx: BuildContext, episodes: int) -> dict[str, list[float]]:
    """Per-step seconds of each module (and ``total`` of the four) over ``episodes`` episodes."""
    agent = ctx.build("agent")
    times: dict[str, list[float]] = {m: [] for m in (*MODULES, "total")}
    for info in ctx.env.episodes()[:episodes]:
        ctx.telemetry.reset()
        obs = ctx.env.reset(info.episode_id)
        agent.reset(info, obs)
        before = {m: 0.0 for m in MODULES}
        while not obs.done:
            action = agent.act(obs)
            now = {m: ctx.telemetry.module_seconds.get(m, 0.0) for m in MODULES}
            for m in MODULES:
                times[m].append(now[m] - before[m])
            times["total"].append(sum(now[m] - before[m] for m in MODULES))
            before = now
            obs = ctx.env.step(action)
    return times


def print_table(times: dict[str, list[float]], title: str) -> None:
    print(f"\n{title}  ({len(times['total'])} steps)")
    print_timing_table(times, {"total": TOTAL_TARGET_MS / 1000.0}, "module")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--map-size", type=float, default=24.0, help="side of the agent's map [m]")
    parser.add_argument("--noise", choices=["on", "off"], default=SimSemanticConfig().noise,
                        help="sim_semantic detection noise (default: the detector's, %(default)s)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as run_dir:
        ctx = build_context(args.map_size, args.noise, Path(run_dir))
        start = time.perf_counter()
        times = step_times(ctx, args.episodes)
        cells = int(round(args.map_size / 0.05))
        elapsed = time.perf_counter() - start
        print_table(times, f"map {cells} x {cells} cells, detector noise {args.noise}, {args.episodes} episodes, "
                           f"{elapsed:.0f} s")


if __name__ == "__main__":
    main()
