"""Per-step time of the navigation stack over the steps of real episodes (run by hand, never in tests).

    python benchmarks/bench_nav.py                     # 4 episodes, 480 x 480 map (24 m at 5 cm)
    python benchmarks/bench_nav.py --episodes 10 --map-size 40 --noise off
    python benchmarks/bench_nav.py --quick              # smoke run: 1 short episode of a 1-house env, 8 m map

Runs the ``sgnav`` agent of the vanilla baseline (``experiment=baseline``, composed from ``conf/`` as ``sgnav``
composes it) on ``proc_house`` val episodes and prints, per module, the
median and 95th percentile of its time per step [ms], and the same for the sum of mapping + frontiers +
association + planning next to the issue's target (<= 15 ms median). Detections come from ``sim_semantic``
with its default noise model (misses, confusions, false positives: association sees more detections than
with ground truth); ``--noise off`` gives ground-truth detections.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from timing_table import print_timing_table

from sgnav.context import BuildContext
from sgnav.registry import default_registry
from sgnav_plugins.sim_semantic import SimSemanticConfig

MODULES = ("mapping", "frontiers", "association", "planning")
TOTAL_TARGET_MS = 15.0  # median of the four modules' sum per step
QUICK = {"episodes": 1, "map_size": 8.0, "env": ["env.num_houses=1", "env.episodes_per_house=1", "env.max_steps=25"]}


def baseline_config(overrides: list[str]) -> dict[str, Any]:
    """The baseline experiment's config as ``sgnav experiment=baseline <overrides>`` composes it."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from sgnav.cli import find_config_dir, register_resolvers, store_plugin_defaults

    config_dir = find_config_dir()
    store_plugin_defaults(default_registry(), config_dir)
    register_resolvers()
    with initialize_config_dir(str(config_dir), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=baseline", "tracking=none", *overrides])
    config = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(config, dict)
    return config


def build_context(map_size: float, noise: str, run_dir: Path, env_overrides: Sequence[str] = ()) -> BuildContext:
    config = baseline_config([f"agent.mapping.map_size={map_size}", f"detector.noise={noise}", *env_overrides])
    ctx = BuildContext(default_registry(), config, run_dir)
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
    parser.add_argument("--quick", action="store_true",
                        help=f"smoke run at tiny sizes: {QUICK['episodes']} episode of a 1-house env (25 steps), "
                             f"{QUICK['map_size']:.0f} m map")
    args = parser.parse_args()
    env_overrides: list[str] = []
    if args.quick:
        args.episodes, args.map_size, env_overrides = QUICK["episodes"], QUICK["map_size"], QUICK["env"]
    with tempfile.TemporaryDirectory() as run_dir:
        ctx = build_context(args.map_size, args.noise, Path(run_dir), env_overrides)
        start = time.perf_counter()
        times = step_times(ctx, args.episodes)
        cells = int(round(args.map_size / 0.05))
        elapsed = time.perf_counter() - start
        print_table(times, f"map {cells} x {cells} cells, detector noise {args.noise}, {args.episodes} episodes, "
                           f"{elapsed:.0f} s")


if __name__ == "__main__":
    main()
