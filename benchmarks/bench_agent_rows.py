"""Per-step cost of the whole agent per module, for the module table's rows a, e and f: plain references vs the
compiled fast paths (:mod:`sgnav.fast_paths`), in one process, on the same episodes (run by hand).

    python benchmarks/bench_agent_rows.py                   # rows a, e, f; 4 episodes each of 1 val house
    python benchmarks/bench_agent_rows.py --episodes 10 --houses 2 --rows e
    python benchmarks/bench_agent_rows.py --quick           # smoke run: 1 short episode per row

After a short untimed warm-up in both modes, each episode runs twice with one agent, once with every fast path switched to its reference
(``fast_paths.references()``) and once with the fast paths, in alternating order (the first episode reference
first, the next fast first, ...) so that a load change on a shared machine falls on both alike. The table gives,
per module (the telemetry's exclusive ``time_<module>_s``, and ``agent``: the whole ``act``), the median over
episodes of the episode's seconds per step [ms], before (references) and after (fast paths), and the ratio.
The two runs of an episode must take the same actions (the fast paths give the same bits): the script says so,
and exits 1 when they do not.

Rows: ``a`` = ``experiment=baseline``, ``e`` = the default experiment (SGImagineNav offline), ``f`` =
``experiment=gt_graph`` (ground-truth graph and imagination). Detector noise is the detector's default.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from sgnav import fast_paths
from sgnav.context import BuildContext
from sgnav.registry import default_registry

ROWS = {"a": ["experiment=baseline"], "e": [], "f": ["experiment=gt_graph"]}
WARM_UP_STEPS = 10
QUICK_ENV = ["env.num_houses=1", "env.episodes_per_house=1", "env.max_steps=25"]


def row_config(overrides: list[str]) -> dict[str, Any]:
    """The config as ``sgnav <overrides> tracking=none`` composes it."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from sgnav.cli import find_config_dir, register_resolvers, store_plugin_defaults

    config_dir = find_config_dir()
    store_plugin_defaults(default_registry(), config_dir)
    register_resolvers()
    with initialize_config_dir(str(config_dir), version_base="1.3"):
        cfg = compose("config", overrides=["tracking=none", *overrides])
    config = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(config, dict)
    return config


def run_episode(ctx: BuildContext, agent: Any, info: Any, max_steps: int | None = None) -> tuple[dict[str, float], int, str]:
    """One episode (its first ``max_steps`` steps when given): seconds per module (``agent``: the whole act),
    steps, a digest of the actions taken."""
    ctx.telemetry.reset()
    obs = ctx.env.reset(info.episode_id)
    agent.reset(info, obs)
    actions = hashlib.blake2b(digest_size=8)
    agent_seconds, steps = 0.0, 0
    while not obs.done and (max_steps is None or steps < max_steps):
        start = time.perf_counter()
        action = agent.act(obs)
        agent_seconds += time.perf_counter() - start
        actions.update(str(action).encode())
        steps += 1
        obs = ctx.env.step(action)
    seconds = {name: float(value) for name, value in ctx.telemetry.module_seconds.items()}
    seconds["agent"] = agent_seconds
    return seconds, steps, actions.hexdigest()


def bench_row(overrides: list[str], episodes: int, run_dir: Path) -> tuple[dict[str, dict[str, list[float]]], int, bool]:
    """Per mode (``before``: references, ``after``: fast paths), module -> per-episode ms per step; total steps;
    whether every episode took the same actions in both modes."""
    ctx = BuildContext(default_registry(), row_config(overrides), run_dir)
    ctx.env = ctx.build("env")
    agent = ctx.build("agent")
    per_step: dict[str, dict[str, list[float]]] = {"before": {}, "after": {}}
    same, total_steps = True, 0
    with fast_paths.references():  # warm-up, untimed: imports, compiled kernels loaded, caches filled
        run_episode(ctx, agent, ctx.env.episodes()[0], WARM_UP_STEPS)
    run_episode(ctx, agent, ctx.env.episodes()[0], WARM_UP_STEPS)
    for number, info in enumerate(ctx.env.episodes()[:episodes]):
        order = ("before", "after") if number % 2 == 0 else ("after", "before")
        results = {}
        for mode in order:
            if mode == "before":
                with fast_paths.references():
                    results[mode] = run_episode(ctx, agent, info)
            else:
                results[mode] = run_episode(ctx, agent, info)
        same &= results["before"][1:] == results["after"][1:]
        total_steps += results["after"][1]
        for mode, (seconds, steps, _) in results.items():
            for name, value in seconds.items():
                per_step[mode].setdefault(name, []).append(1000.0 * value / max(steps, 1))
    if hasattr(agent, "close"):
        agent.close()
    return per_step, total_steps, same


def print_row(name: str, overrides: list[str], per_step: dict[str, dict[str, list[float]]], steps: int,
              episodes: int, same: bool) -> float:
    """The row's table; returns the agent's before/after ratio of medians."""
    label = " ".join(overrides) or "default experiment"
    print(f"\nrow {name} ({label}): {episodes} episodes, {steps} steps each way; same actions before/after: "
          f"{'yes' if same else 'NO'}")
    modules = sorted(per_step["after"], key=lambda m: (m != "agent", -float(np.median(per_step["before"].get(m, [0])))))
    print(f"{'module':<14} {'before median [ms]':>19} {'after median [ms]':>18} {'ratio':>7}")
    ratio_agent = float("nan")
    for module in modules:
        before = float(np.median(per_step["before"].get(module, [0.0])))
        after = float(np.median(per_step["after"][module]))
        ratio = before / after if after > 0 else float("nan")
        if module == "agent":
            ratio_agent = ratio
        print(f"{module:<14} {before:>19.2f} {after:>18.2f} {ratio:>7.2f}")
    return ratio_agent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", default="a,e,f", help="rows of the module table: a, e, f (default %(default)s)")
    parser.add_argument("--episodes", type=int, default=4, help="episodes per row")
    parser.add_argument("--houses", type=int, default=1, help="val houses of env.seed 0")
    parser.add_argument("--quick", action="store_true", help="smoke run: 1 episode of 25 steps per row")
    args = parser.parse_args()
    env = QUICK_ENV if args.quick else [f"env.num_houses={args.houses}"]
    episodes = 1 if args.quick else args.episodes
    ratios, all_same = {}, True
    for name in args.rows.split(","):
        overrides = [*ROWS[name.strip()], *env]
        with tempfile.TemporaryDirectory() as run_dir:
            per_step, steps, same = bench_row(overrides, episodes, Path(run_dir))
        all_same &= same
        ratios[name] = print_row(name, ROWS[name.strip()], per_step, steps, episodes, same)
    print("\nagent per step, before / after (median over episodes): "
          + ", ".join(f"row {name} {ratio:.2f}x" for name, ratio in ratios.items()))
    return 0 if all_same else 1


if __name__ == "__main__":
    sys.exit(main())
