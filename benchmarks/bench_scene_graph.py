"""Scene-graph update time per step at 50 and 150 objects (target: <= 5 ms median at 150; the paper: 0.089 s),
and region caption quality (R@1/@3, P@1/@3) of the ``sgnav`` agent's graphs on ``proc_house`` val episodes.

Speed:

A synthetic 20 x 20 m floor at 5 cm (400 x 400 cells) with a 4 x 4 grid of rooms, walls and 0.9 m doors;
objects spread over the rooms. Three step kinds, timed separately:

- ``steady``: objects re-detected (confidences grow, centres jitter below ``move_tolerance``): no regrouping;
- ``regroup``: a new object appears every step (the worst case: grouping and captioning each step);
- ``mixed``: a new object every 10th step, re-detections otherwise (a typical exploration rate);
- ``stream``: regrouping every step as in exploration: one to three objects per step appear or move by more
  than ``move_tolerance``, and the mapper reveals a patch of the height map (changed in place, as the floor
  map does), so wall normals are kept current and cached wall counts near the patch are dropped.

Quality: the default ``sgnav`` agent explores each episode; after every step its object nodes and the active
floor's height map feed one graph per captioner; at the episode's end each graph is judged against the env's
ground truth (:func:`sgnav.scene_graph.quality.region_caption_quality`); the table gives the micro averages.

Run by hand:
    python benchmarks/bench_scene_graph.py speed [--steps 200] [--captioner cooccurrence]
    python benchmarks/bench_scene_graph.py quality [--episodes 50] [--noise off on]
        [--captioners cooccurrence text_embedding] [hydra overrides...]
    python benchmarks/bench_scene_graph.py --quick [speed | quality]   # smoke run at tiny sizes (both: no command)
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np

from sgnav.grid import GridSpec
from sgnav.registry import default_registry
from sgnav.scene_graph import HierarchicalSceneGraph
from sgnav.scene_graph.quality import aggregate_caption_quality, region_caption_quality
from sgnav.schema import validate_config
from sgnav.types import ObjectNode

RES = 0.05
GRID = GridSpec(RES, 0.0, 0.0, (400, 400))
QUICK_STEPS = 3  # speed: steps per row
QUICK_QUALITY = ["env.num_houses=1", "env.episodes_per_house=1", "env.max_steps=25"]  # 1 episode of 25 steps
LABELS = ["bed", "nightstand", "lamp", "toilet", "sink", "towel", "sofa", "table", "chair", "tv_monitor", "plant"]


def house_heights(rooms: int = 4, door: float = 0.9) -> np.ndarray:
    """Height map [m] of ``rooms`` x ``rooms`` rooms with 0.1 m walls, 1.6 m tall, one door per wall segment."""
    heights = np.zeros(GRID.shape, np.float32)
    size = GRID.shape[0] // rooms
    for k in range(1, rooms):
        heights[k * size : k * size + 2, :] = 1.6
        heights[:, k * size : k * size + 2] = 1.6
        for m in range(rooms):
            start = m * size + size // 2 - int(door / RES / 2)
            heights[k * size : k * size + 2, start : start + int(door / RES)] = 0.0
            heights[start : start + int(door / RES), k * size : k * size + 2] = 0.0
    return heights


def random_objects(n: int, rng: np.random.Generator) -> list[ObjectNode]:
    nodes = []
    for i in range(n):
        x, z = rng.uniform(0.5, 19.5, size=2)
        half = rng.uniform(0.15, 0.5)
        nodes.append(ObjectNode(
            node_id=i, category=str(rng.choice(LABELS)), center=np.array([x, 0.5, z]),
            extent_min=np.array([x - half, 0.0, z - half]), extent_max=np.array([x + half, 1.0, z + half]),
            confidence=0.8, num_detections=1, frames=[0], frame_scores={0: 0.8},
        ))
    return nodes


def redetect(nodes: list[ObjectNode], rng: np.random.Generator, step: int) -> list[ObjectNode]:
    """A tenth of the objects seen again: more confidence, sub-tolerance jitter of the centre."""
    out = []
    for node in nodes:
        if rng.random() < 0.1:
            node = dataclasses.replace(
                node, confidence=node.confidence + 0.8, num_detections=node.num_detections + 1,
                center=node.center + rng.normal(0, 0.005, 3), frame_scores={**node.frame_scores, step: 0.8},
            )
        out.append(node)
    return out


def time_steps(n_objects: int, kind: str, steps: int, captioner_name: str, seed: int = 0) -> list[float]:
    """Per-step ``update`` wall times [s] with ``n_objects`` objects present."""
    rng = np.random.default_rng(seed)
    graph = HierarchicalSceneGraph(build_captioner(captioner_name))
    heights = house_heights()
    pool = random_objects(n_objects + 3 * steps, rng)
    nodes = pool[:n_objects]
    truth = heights.copy()
    if kind == "stream":
        heights[:, GRID.shape[1] // 2 :] = np.nan  # the east half not yet mapped
    graph.update(nodes, heights, GRID, floor=0, step=0)  # warm-up: compiles the corridor kernel
    times = []
    fresh = n_objects
    for step in range(1, steps + 1):
        appear = kind == "regroup" or (kind == "mixed" and step % 10 == 0)
        if kind == "stream":
            nodes = list(nodes)
            for _ in range(int(rng.integers(1, 4))):
                if rng.random() < 0.5:
                    nodes = nodes[1:] + [pool[fresh]]  # one new, one dropped: the count stays n
                    fresh += 1
                else:
                    i = int(rng.integers(len(nodes)))
                    shift = np.array([*rng.uniform(-0.3, 0.3, 1), 0.0, *rng.uniform(-0.3, 0.3, 1)])
                    nodes[i] = dataclasses.replace(nodes[i], center=nodes[i].center + shift,
                                                   extent_min=nodes[i].extent_min + shift,
                                                   extent_max=nodes[i].extent_max + shift)
            r, c = rng.integers(0, GRID.shape[0] - 40), rng.integers(GRID.shape[1] // 2 - 20, GRID.shape[1] - 40)
            heights[r : r + 40, c : c + 40] = truth[r : r + 40, c : c + 40]
        elif appear:
            nodes = nodes[1:] + [pool[n_objects + step - 1]]  # one new, one dropped: the count stays n
        else:
            nodes = redetect(nodes, rng, step)
        start = time.perf_counter()
        graph.update(nodes, heights, GRID, floor=0, step=step)
        times.append(time.perf_counter() - start)
    return times


def build_captioner(name: str):
    spec = default_registry().get("captioner", name)
    spec.check_requirements()
    return spec.factory(validate_config(spec.schema, {}, "captioner"), None)


def speed_table(steps: int, captioner: str) -> None:
    print(f"scene-graph update per step, captioner={captioner}, {steps} steps each [ms]")
    print(f"{'objects':>7} {'kind':>8} {'median':>8} {'p95':>8} {'max':>8}")
    for n in (50, 150):
        for kind in ("steady", "mixed", "regroup", "stream"):
            ms = np.array(time_steps(n, kind, steps, captioner)) * 1e3
            print(f"{n:>7} {kind:>8} {statistics.median(ms):>8.3f} {np.percentile(ms, 95):>8.3f} {ms.max():>8.3f}")


def agent_context(noise: str, overrides: list[str]):
    """A build context of the default experiment (``conf/config.yaml``) with ``detector.noise=<noise>``."""
    import tempfile

    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from sgnav.context import BuildContext

    with initialize_config_dir(str(Path(__file__).resolve().parents[1] / "conf"), version_base=None):
        composed = compose("config", overrides=[f"detector.noise={noise}", *overrides])
    config = OmegaConf.to_container(composed, resolve=True)
    return BuildContext(default_registry(), config, Path(tempfile.mkdtemp(prefix="sgnav_bench_")))


def quality_rows(episodes: int, noise: str, captioners: list[str], overrides: list[str]) -> dict[str, list[dict]]:
    """Per-episode caption quality rows of one graph per captioner, fed by the same agent run."""
    ctx = agent_context(noise, overrides)
    env = ctx.build("env")
    ctx.env = env
    agent = ctx.build("agent")
    graphs = {name: HierarchicalSceneGraph(build_captioner(name)) for name in captioners}
    rows: dict[str, list[dict]] = {name: [] for name in captioners}
    for episode in env.episodes()[:episodes]:
        obs = env.reset(episode.episode_id)
        agent.reset(episode, obs)
        for graph in graphs.values():
            graph.reset()
        while not obs.done:
            action = agent.act(obs)
            world = agent.world
            floors = world.floors
            for graph in graphs.values():
                graph.update(list(world.objects.nodes.values()), floors.active.height, floors.grid, floors.current,
                             obs.step, rgb=obs.rgb)
            obs = env.step(action)
        truth = env.ground_truth()
        for name, graph in graphs.items():
            rows[name].append(region_caption_quality(graph, truth))
        print(f"  {episode.episode_id}: " + ", ".join(
            f"{name} P@1={rows[name][-1]['region_p@1']:.2f} R@1={rows[name][-1]['region_r@1']:.2f}" for name in graphs
        ), flush=True)
    return rows


def quality_table(episodes: int, noises: list[str], captioners: list[str], overrides: list[str]) -> None:
    results = {noise: quality_rows(episodes, noise, captioners, overrides) for noise in noises}
    print(f"region caption quality, {episodes} proc_house val episodes, sgnav agent (micro averages)")
    print(f"{'noise':>5} {'captioner':>15} {'R@1':>6} {'R@3':>6} {'P@1':>6} {'P@3':>6} {'regions':>8} {'rooms':>6}")
    for noise, by_captioner in results.items():
        for name, rows in by_captioner.items():
            q = aggregate_caption_quality(rows)
            print(f"{noise:>5} {name:>15} {q['region_r@1']:>6.3f} {q['region_r@3']:>6.3f} {q['region_p@1']:>6.3f} "
                  f"{q['region_p@3']:>6.3f} {q['region_n']:>8} {q['region_rooms_seen']:>6}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"smoke run at tiny sizes: speed with {QUICK_STEPS} steps per row, quality on one "
                             "25-step episode without noise, cooccurrence captioner; without a command, both")
    commands = parser.add_subparsers(dest="command")
    speed = commands.add_parser("speed", help="update time per step at 50 and 150 objects")
    speed.add_argument("--steps", type=int, default=200)
    speed.add_argument("--captioner", default="cooccurrence")
    quality = commands.add_parser("quality", help="region caption R@K / P@K on proc_house val episodes")
    quality.add_argument("--episodes", type=int, default=50)
    quality.add_argument("--noise", nargs="+", default=["off", "on"], choices=["off", "on"])
    quality.add_argument("--captioners", nargs="+", default=["cooccurrence", "text_embedding"])
    quality.add_argument("overrides", nargs="*", help="extra Hydra overrides, e.g. env.num_houses=20")
    args = parser.parse_args()
    if args.command is None and not args.quick:
        parser.error("a command is required (speed or quality), or --quick")
    if args.quick:
        if args.command in (None, "speed"):
            speed_table(QUICK_STEPS, "cooccurrence" if args.command is None else args.captioner)
        if args.command in (None, "quality"):
            overrides = [] if args.command is None else args.overrides
            quality_table(1, ["off"], ["cooccurrence"], [*QUICK_QUALITY, *overrides])
    elif args.command == "speed":
        speed_table(args.steps, args.captioner)
    else:
        quality_table(args.episodes, args.noise, args.captioners, args.overrides)


if __name__ == "__main__":
    main()
