"""Outcomes with the plain references vs the compiled fast paths (:mod:`sgnav.fast_paths`): the same episodes of
the module table's rows a, e and f, each run twice by one agent, once in each mode (run by hand).

    python benchmarks/compare_outcomes.py                        # rows a, e, f; 50 episodes of env.seed=0
    python benchmarks/compare_outcomes.py --rows e --episodes 5  # a quick look
    python benchmarks/compare_outcomes.py --quick                # smoke run: 25 steps of 1 episode per row

The episodes are the first ``--episodes`` of ``env.num_houses=10 env.seed=0`` (detector noise: the detector's
default). Per episode it compares the number of steps, the digest of every action taken (the simulator is
deterministic: the same actions are the same path, the same stop, the same SR / SPL / SoftSPL), and where
the episode ended (position, path length, the agent's stop reason). It prints one line per row and exits 1
when any episode differs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sgnav import fast_paths
from sgnav.context import BuildContext
from sgnav.registry import default_registry

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_agent_rows import ROWS, row_config, run_episode  # noqa: E402


def final_state(ctx: BuildContext, agent: Any) -> tuple:
    """Where the episode ended: the agent's position and path length in the simulator, its stop reason."""
    env = ctx.env
    return (
        tuple(getattr(env, "position", ()) or ()),
        getattr(env, "path_length", None),
        getattr(agent, "stop_reason", None),
    )


def compare_row(
    overrides: list[str], episodes: int, run_dir: Path, max_steps: int | None = None
) -> tuple[int, list[str]]:
    """Episodes compared, and the ids of those whose steps or actions differ between the two modes."""
    ctx = BuildContext(default_registry(), row_config(overrides), run_dir)
    ctx.env = ctx.build("env")
    agent = ctx.build("agent")
    differing = []
    infos = ctx.env.episodes()[:episodes]
    for info in infos:
        with fast_paths.references():
            before = run_episode(ctx, agent, info, max_steps)
            final_before = final_state(ctx, agent)
        after = run_episode(ctx, agent, info, max_steps)
        final_after = final_state(ctx, agent)
        if (before["steps"], before["actions"], final_before) != (after["steps"], after["actions"], final_after):
            differing.append(info.episode_id)
    if hasattr(agent, "close"):
        agent.close()
    return len(infos), differing


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", default="a,e,f", help="rows of the module table: a, e, f (default %(default)s)")
    parser.add_argument("--episodes", type=int, default=50, help="episodes per row")
    parser.add_argument("--houses", type=int, default=10, help="val houses of env.seed 0")
    parser.add_argument("--quick", action="store_true", help="smoke run: the first 25 steps of 1 episode per row")
    args = parser.parse_args()
    env = [f"env.num_houses={1 if args.quick else args.houses}", "env.seed=0"]
    episodes, max_steps = (1, 25) if args.quick else (args.episodes, None)
    all_same = True
    for name in args.rows.split(","):
        name = name.strip()
        start = time.perf_counter()
        with tempfile.TemporaryDirectory() as run_dir:
            compared, differing = compare_row([*ROWS[name], *env], episodes, Path(run_dir), max_steps)
        all_same &= not differing
        label = " ".join(ROWS[name]) or "default experiment"
        print(
            f"row {name} ({label}): {compared} episodes, references vs fast paths: {len(differing)} differ"
            + (f" ({', '.join(differing)})" if differing else "")
            + f" [{time.perf_counter() - start:.0f} s]",
            flush=True,
        )
    return 0 if all_same else 1


if __name__ == "__main__":
    sys.exit(main())
