"""Per-step cost of the whole agent per module, for the module table's rows a, e and f: the code before the
speed work against this checkout, on the same episodes (run by hand).

    python benchmarks/bench_agent_rows.py                   # rows a, e, f; 4 episodes each of 1 val house
    python benchmarks/bench_agent_rows.py --episodes 10 --houses 2 --rows e
    python benchmarks/bench_agent_rows.py --before references   # this checkout, fast paths switched off
    python benchmarks/bench_agent_rows.py --quick           # smoke run: 1 short episode per row

``--before`` names the code measured first: ``pre-speed`` (the default, :data:`PRE_SPEED`): the agent before the
speed work, built in a temporary git worktree as commit f05fdf5 (the parent of the first speed commit, 83f00b1)
with the later commits that change the agent's behaviour but are not speed work replayed on it
(:data:`PRE_SPEED_REPLAYED`: the strict cross-floor episodes, the stairwell re-look, ...), so that both sides take
the same actions; a git commit as it is; or ``references``: this checkout with every fast path switched to its
plain reference (``fast_paths.references()``; changes outside the switch, such as a cache, stay on).
Each side runs in its own worker process (its code first on the path), warmed up
untimed on the first episode; then every episode runs once on each side, in alternating order (the first
episode before first, the next after first, ...), so that a load change on a shared machine falls on both
alike. The table gives, per module (the telemetry's exclusive ``time_<module>_s``, and ``agent``: the whole
``act``), the median over episodes of the episode's seconds per step [ms], before and after, and the ratio, and
each worker's peak resident memory [MB] (a job of a sweep runs one such agent). Both
sides must take the same actions (the speed work changes no outcome): the script says so, and exits 1 when they
do not.

Rows: ``a`` = ``experiment=baseline``, ``e`` = the default experiment (SGImagineNav offline), ``f`` =
``experiment=gt_graph`` (ground-truth graph and imagination). Detector noise is the detector's default.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ROWS = {"a": ["experiment=baseline"], "e": [], "f": ["experiment=gt_graph"]}
PRE_SPEED = "pre-speed"
PRE_SPEED_BASE = "f05fdf5c3e307e2419ad74971a48b8eedc35d206"
"""The parent of 83f00b1, the first speed commit: the platform-independent agent, none of the fast paths."""
PRE_SPEED_REPLAYED = ["8411a70", "e9e5309", "022cae3", "1267d70", "b9bd775", "d8d60fe", "487d8cd", "d0cbbb9",
                      "9b2582e", "e2bd1d3", "a07739c"]
"""The commits since 83f00b1 that are not speed work and change what the agent does (run names, splits, tracking,
the strict cross-floor episodes, learned imagination, the stairwell re-look, floor priors, the escape policy), in
order."""
REFERENCES = "references"
WARM_UP_STEPS = 10
QUICK_ENV = ["env.num_houses=1", "env.episodes_per_house=1", "env.max_steps=25"]


def row_config(overrides: list[str]) -> dict[str, Any]:
    """The config as ``sgnav <overrides> tracking=none`` composes it."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from sgnav.cli import find_config_dir, register_resolvers, store_plugin_defaults
    from sgnav.registry import default_registry

    config_dir = find_config_dir()
    store_plugin_defaults(default_registry(), config_dir)
    register_resolvers()
    with initialize_config_dir(str(config_dir), version_base="1.3"):
        cfg = compose("config", overrides=["tracking=none", *overrides])
    config = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(config, dict)
    return config


def run_episode(ctx: Any, agent: Any, info: Any, max_steps: int | None = None) -> dict[str, Any]:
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
    return {"seconds": seconds, "steps": steps, "actions": actions.hexdigest()}


def serve_episodes(overrides: list[str], references: bool, warm_up_steps: int | None) -> None:
    """The worker: build the row's agent, warm it up on the first episode, then run the episode whose index
    each stdin line names and answer with one JSON line; ``ready <episodes>`` once warmed up; at the end of stdin its peak
    resident memory [MB]."""
    import resource

    from sgnav.context import BuildContext
    from sgnav.registry import default_registry

    switch: contextlib.AbstractContextManager[Any] = contextlib.nullcontext()
    if references:
        from sgnav import fast_paths

        switch = fast_paths.references()
    with switch, tempfile.TemporaryDirectory() as run_dir:
        ctx = BuildContext(default_registry(), row_config(overrides), Path(run_dir))
        ctx.env = ctx.build("env")
        agent = ctx.build("agent")
        episodes = ctx.env.episodes()
        run_episode(ctx, agent, episodes[0], warm_up_steps)  # untimed: imports, kernels compiled, caches filled
        print(f"ready {len(episodes)}", flush=True)
        for line in sys.stdin:
            print(json.dumps(run_episode(ctx, agent, episodes[int(line)])), flush=True)
        if hasattr(agent, "close"):
            agent.close()
    print(json.dumps({"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}), flush=True)


class Worker:
    """A worker process running one side's code (``code``: the checkout whose ``sgnav`` it imports)."""

    def __init__(self, code: Path, overrides: list[str], references: bool, warm_up_steps: int | None):
        command = [sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(overrides)]
        if references:
            command.append("--references")
        if warm_up_steps is not None:
            command += ["--warm-up-steps", str(warm_up_steps)]
        env = {k: v for k, v in os.environ.items() if k not in {"SGNAV_CONFIG_DIR", "SGNAV_PLUGINS"}}
        env["PYTHONPATH"] = os.pathsep.join([str(code), str(code / "plugins"), env.get("PYTHONPATH", "")])
        env["LITELLM_LOCAL_MODEL_COST_MAP"] = "True"
        self.process = subprocess.Popen(command, cwd=code, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                        text=True)
        self.episodes = int(self.expect("ready").split()[1])
        """The row's episodes on this side."""

    def expect(self, word: str) -> str:
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line:
            raise SystemExit(f"bench_agent_rows: a worker exited (rc {self.process.wait()}); see its error above")
        if word and line.split()[0] != word:
            raise SystemExit(f"bench_agent_rows: a worker said {line.strip()!r}, expected {word!r}")
        return line

    def episode(self, index: int) -> dict[str, Any]:
        assert self.process.stdin is not None
        self.process.stdin.write(f"{index}\n")
        self.process.stdin.flush()
        return json.loads(self.expect(""))

    def close(self) -> float:
        """End the worker; its peak resident memory [MB]."""
        assert self.process.stdin is not None
        self.process.stdin.close()
        peak = json.loads(self.expect(""))["peak_rss_mb"]
        self.process.wait(timeout=60)
        return float(peak)


@contextlib.contextmanager
def checkout(before: str) -> Iterator[Path]:
    """The code of ``before``: this checkout for ``references``, else a temporary git worktree of the commit
    (``pre-speed``: :data:`PRE_SPEED_BASE` with :data:`PRE_SPEED_REPLAYED` applied)."""
    if before == REFERENCES:
        yield REPO
        return
    git = ["git", "-C", str(REPO)]
    with tempfile.TemporaryDirectory() as parent:
        tree = Path(parent) / "before"
        commit = PRE_SPEED_BASE if before == PRE_SPEED else before
        subprocess.run([*git, "worktree", "add", "--detach", "--quiet", str(tree), commit], check=True)
        try:
            for replayed in PRE_SPEED_REPLAYED if before == PRE_SPEED else []:
                patch = subprocess.run([*git, "show", "--format=", "--binary", replayed], check=True,
                                       capture_output=True).stdout
                subprocess.run(["git", "-C", str(tree), "apply", "--whitespace=nowarn"], input=patch, check=True)
            yield tree
        finally:
            subprocess.run([*git, "worktree", "remove", "--force", str(tree)], check=False)


def bench_row(overrides: list[str], episodes: int, before_code: Path, before_references: bool,
              warm_up_steps: int | None) -> tuple[dict[str, dict[str, list[float]]], int, bool, dict[str, float]]:
    """Per side, module -> per-episode ms per step; total steps; whether every episode took the same actions on
    both sides; per side, the worker's peak resident memory [MB]."""
    sides = {"before": Worker(before_code, overrides, before_references, warm_up_steps),
             "after": Worker(REPO, overrides, False, warm_up_steps)}
    per_step: dict[str, dict[str, list[float]]] = {"before": {}, "after": {}}
    same, total_steps = True, 0
    try:
        available = min(worker.episodes for worker in sides.values())
        if episodes > available:
            raise SystemExit(f"bench_agent_rows: --episodes {episodes} is more than the row's {available} episodes; "
                             f"give --houses more val houses (or fewer episodes)")
        for number in range(episodes):
            order = ("before", "after") if number % 2 == 0 else ("after", "before")
            results = {side: sides[side].episode(number) for side in order}
            same &= all(results["before"][key] == results["after"][key] for key in ("steps", "actions"))
            total_steps += results["after"]["steps"]
            for side, result in results.items():
                for name, value in result["seconds"].items():
                    per_step[side].setdefault(name, []).append(1000.0 * value / max(result["steps"], 1))
    finally:
        peak_mb = {side: worker.close() for side, worker in sides.items()}
    return per_step, total_steps, same, peak_mb


def print_row(name: str, overrides: list[str], per_step: dict[str, dict[str, list[float]]], steps: int,
              episodes: int, same: bool, peak_mb: dict[str, float]) -> float:
    """The row's table; returns the agent's before/after ratio of medians."""
    label = " ".join(overrides) or "default experiment"
    print(f"\nrow {name} ({label}): {episodes} episodes, {steps} steps each side; same actions before/after: "
          f"{'yes' if same else 'NO'}; peak memory per worker before {peak_mb['before']:.0f} MB, after "
          f"{peak_mb['after']:.0f} MB")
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
    parser.add_argument("--before", default=None,
                        help=f"{PRE_SPEED!r}, a git commit, or {REFERENCES!r} (default: {PRE_SPEED}; with --quick: "
                             f"{REFERENCES})")
    parser.add_argument("--quick", action="store_true", help="smoke run: 1 episode of 25 steps per row")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--references", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--warm-up-steps", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        serve_episodes(json.loads(args.worker), args.references, args.warm_up_steps)
        return 0
    unknown = [name for name in args.rows.split(",") if name.strip() not in ROWS]
    if unknown:
        parser.error(f"--rows: unknown row {unknown[0]!r}; choose from {', '.join(ROWS)}")
    before = args.before or (REFERENCES if args.quick else PRE_SPEED)
    env = QUICK_ENV if args.quick else [f"env.num_houses={args.houses}"]
    episodes = 1 if args.quick else args.episodes
    warm_up_steps = WARM_UP_STEPS if args.quick else None
    print(f"before: {before}; after: this checkout ({REPO})")
    ratios, all_same = {}, True
    with checkout(before) as before_code:
        for name in (name.strip() for name in args.rows.split(",")):
            per_step, steps, same, peak_mb = bench_row([*ROWS[name], *env], episodes, before_code, before == REFERENCES,
                                              warm_up_steps)
            all_same &= same
            ratios[name] = print_row(name, ROWS[name], per_step, steps, episodes, same, peak_mb)
    print("\nagent per step, before / after (median over episodes): "
          + ", ".join(f"row {name} {ratio:.2f}x" for name, ratio in ratios.items()))
    return 0 if all_same else 1


if __name__ == "__main__":
    sys.exit(main())
