"""Time of the frontier gains of one decision: 10 frontiers on a 480 x 480 map (24 m at 5 cm), run by hand.

    python benchmarks/bench_gains.py                   # 200 repeats, house seed 0
    python benchmarks/bench_gains.py --repeats 50 --seed 1
    python benchmarks/bench_gains.py --quick           # smoke run: 2 repeats (1 of the slow references)

The map is a partly explored house, generated deterministically from ``--seed``: a 4 x 4 grid of 6 m rooms
(0.15 m walls, a 0.9 m door in most wall segments, furniture blocks); the agent has looked around (720 rays of
5 m, stopped by walls and furniture) from 8 points of its room and the two rooms beside it, so it knows those
partly and has glimpsed others through doors; its occupancy map holds only the walls and furniture of the cells
it has seen, as a mapper's would. The frontiers come from :func:`sgnav.frontiers.detect_frontiers`, the
paths from the ``fmm`` planner's distance field (descent from each frontier back to the agent); the 10 largest
frontiers are used.

Rows (median per decision, all frontiers together; the reference and the fast version timed in the same run):

- ``exploration gain (fast)`` / ``(reference)``: :func:`sgnav.decision.exploration.exploration_gains` and
  :func:`~sgnav.decision.exploration.reference_exploration_gain` (paper form; the code form has the same cost);
- ``unknown regions (fast)``: :func:`sgnav.imagination.unknown_regions.identify_unknown_regions` for the same
  frontiers (600 rays of 3.2 m each);
- ``exploitation gain (fast)`` / ``(reference)``: :func:`sgnav.decision.exploitation.exploitation_gains` and
  :func:`~sgnav.decision.exploitation.reference_exploitation_gains` over the scene graph's views (the observed
  regions, three objects in each, a predicted region per unknown region), the scores given (the score
  function's own time is not the gain's).

Each ``time_*`` function returns its rows; ``main`` joins them into one table and prints reference / fast
ratios below it.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from timing_table import print_timing_table

from sgnav.decision.exploitation import (
    ExploitationConfig,
    GraphViews,
    exploitation_gains,
    reference_exploitation_gains,
)
from sgnav.decision.exploration import exploration_gains, reference_exploration_gain
from sgnav.frontiers import Frontier, detect_frontiers
from sgnav.grid import GridSpec
from sgnav.imagination.unknown_regions import UnknownRegion, identify_unknown_regions
from sgnav.interfaces import NodeView
from sgnav.mapping import disk
from sgnav.scene_graph.nodes import RegionNode
from sgnav_plugins.fmm_planner import descend, fmm_distance

RES = 0.05
SIZE = 480
ROOMS = 4
WALL = 3  # [cells], 0.15 m
DOOR = 18  # [cells], 0.9 m
AGENT_RADIUS = 0.18  # [m]
FRONTIERS = 10
VIEW_RANGE = 100  # [cells], 5 m of depth
QUICK_REPEATS = 2
TARGETS = {"exploration gain (fast)": 0.002, "unknown regions (fast)": 0.005, "exploitation gain (fast)": 0.002}


@dataclass
class Decision:
    """The inputs of one frontier decision."""

    grid: GridSpec
    occupied: np.ndarray
    unknown: np.ndarray
    frontier_cells: np.ndarray  # (k, 2)
    paths: list[np.ndarray]
    regions: list[RegionNode]
    object_labels: dict[int, str]


def house_walls(rng: np.random.Generator) -> np.ndarray:
    """(SIZE, SIZE) bool obstacles of the whole house: walls with doors, furniture blocks."""
    walls = np.zeros((SIZE, SIZE), bool)
    room = SIZE // ROOMS
    for k in range(ROOMS + 1):
        line = min(k * room, SIZE - WALL)
        walls[line : line + WALL, :] = True
        walls[:, line : line + WALL] = True
    for k in range(1, ROOMS):
        for m in range(ROOMS):
            for horizontal in (True, False):
                if rng.random() < 0.2:
                    continue  # a closed wall segment
                start = m * room + int(rng.integers(WALL + 4, room - DOOR - 4))
                if horizontal:
                    walls[k * room : k * room + WALL, start : start + DOOR] = False
                else:
                    walls[start : start + DOOR, k * room : k * room + WALL] = False
    for _ in range(40):
        r, c = rng.integers(WALL + 2, SIZE - 30, 2)
        h, w = rng.integers(8, 24, 2)
        walls[r : r + h, c : c + w] = True
    return walls


def explored_area(walls: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, tuple[int, int]]:
    """(SIZE, SIZE) bool cells the agent has observed, and the agent's cell.

    The agent looked around (720 rays of 5 m, stopped by walls and furniture) from 8 random free points of its
    room and the two rooms beside it, so it has seen those rooms partly and glimpsed others through doors.
    """
    room = SIZE // ROOMS
    explored = np.zeros((SIZE, SIZE), bool)
    angles = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    steps = np.arange(VIEW_RANGE + 1)
    d_row = np.round(np.sin(angles)[:, None] * steps).astype(int)
    d_col = np.round(np.cos(angles)[:, None] * steps).astype(int)
    viewpoints: list[tuple[int, int]] = []
    while len(viewpoints) < 8:
        r_room, c_room = ((1, 1), (1, 2), (2, 1))[len(viewpoints) % 3]
        r, c = rng.integers(WALL + 10, room - 10, 2) + (r_room * room, c_room * room)
        if not walls[r - 5 : r + 6, c - 5 : c + 6].any():
            viewpoints.append((int(r), int(c)))
    for r, c in viewpoints:
        rows, cols = np.clip(r + d_row, 0, SIZE - 1), np.clip(c + d_col, 0, SIZE - 1)
        hit = walls[rows, cols]
        before_hit = np.cumsum(hit, axis=1) - hit == 0  # up to and including the first obstacle
        explored[rows[before_hit], cols[before_hit]] = True
    return explored, viewpoints[0]


def make_decision(seed: int) -> Decision:
    rng = np.random.default_rng(seed)
    grid = GridSpec(RES, 0.0, 0.0, (SIZE, SIZE))
    walls = house_walls(rng)
    explored, agent = explored_area(walls, rng)
    occupied = walls & explored
    free = explored & ~occupied
    near_obstacle = np.zeros_like(free)
    radius = int(np.ceil(AGENT_RADIUS / RES))
    for dr, dc in np.argwhere(disk(radius)) - radius:
        near_obstacle |= np.roll(np.roll(occupied, dr, axis=0), dc, axis=1)
    navigable = free & ~near_obstacle
    field = fmm_distance(navigable, agent, RES)
    frontiers = detect_frontiers(navigable, explored, field, grid, 0.0, min_size=5)
    frontiers = sorted(frontiers, key=lambda f: -f.size)[:FRONTIERS]
    if len(frontiers) < FRONTIERS:
        raise SystemExit(f"house seed {seed} has {len(frontiers)} frontiers; the benchmark needs {FRONTIERS}")
    paths = [descend(field, *f.cell, 4 * SIZE)[::-1] for f in frontiers]
    regions, labels = observed_regions(grid, explored, rng)
    return Decision(grid, occupied, ~explored, np.array([f.cell for f in frontiers]), paths, regions, labels)


def observed_regions(grid: GridSpec, explored: np.ndarray, rng: np.random.Generator) -> tuple[list[RegionNode], dict[int, str]]:
    """One observed region per explored room quarter with a few objects, as the scene graph would hold."""
    regions: list[RegionNode] = []
    labels: dict[int, str] = {}
    quarter = SIZE // (2 * ROOMS)
    next_object = 0
    for r in range(quarter // 2, SIZE, quarter):
        for c in range(quarter // 2, SIZE, quarter):
            if not explored[r, c]:
                continue
            ids = tuple(range(next_object, next_object + 3))
            for i in ids:
                labels[i] = str(rng.choice(["bed", "chair", "sofa", "toilet", "plant", "tv_monitor"]))
            next_object += 3
            x, z = grid.cell_to_world(r, c)
            regions.append(RegionNode(
                region_id=len(regions), floor=0, object_ids=ids, center=np.array([float(x), 0.0, float(z)]),
                grid_bbox=np.zeros((4, 2)), caption={"bedroom": 0.6, "hallway": 0.4}, confidence=0.8,
            ))
    return regions, labels


def median_times(function: Callable[[], object], repeats: int) -> list[float]:
    function()  # warm-up: compiles or loads the numba kernels
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return times


def reference_repeats(repeats: int, fraction: int) -> int:
    """Timed calls of a slow reference version: ``repeats / fraction``, at least 3 (1 in a ``--quick`` run)."""
    return max(1 if repeats <= QUICK_REPEATS else 3, repeats // fraction)


def time_exploration_gain(decision: Decision, repeats: int) -> dict[str, list[float]]:
    fast = exploration_gains(decision.occupied, decision.unknown, decision.paths)
    reference = np.array([reference_exploration_gain(decision.occupied, decision.unknown, p) for p in decision.paths])
    if not np.allclose(fast, reference, rtol=1e-12, atol=0.0):
        raise SystemExit(f"fast and reference gains differ: {fast} vs {reference}")
    print("exploration gains (paper form): " + " ".join(f"{g:.4f}" for g in fast))
    return {
        "exploration gain (fast)": median_times(
            lambda: exploration_gains(decision.occupied, decision.unknown, decision.paths), repeats
        ),
        "exploration gain (reference)": median_times(
            lambda: [reference_exploration_gain(decision.occupied, decision.unknown, p) for p in decision.paths],
            reference_repeats(repeats, 20),
        ),
    }


def time_unknown_regions(decision: Decision, repeats: int) -> dict[str, list[float]]:
    def identify() -> list[UnknownRegion]:
        return identify_unknown_regions(
            decision.occupied, decision.unknown, decision.frontier_cells, decision.grid, decision.regions,
            decision.object_labels,
        )

    found = identify()
    print(f"unknown regions: {len(found)} from {len(decision.frontier_cells)} frontiers, areas "
          f"{[r.area for r in found]} [cells], nearby regions {[len(r.nearby) for r in found]}")
    return {"unknown regions (fast)": median_times(identify, repeats)}


def graph_of(decision: Decision, rng: np.random.Generator) -> GraphViews:
    """Node views as the frontier policy would score them: each observed region with its objects, predicted
    regions at the unknown regions' centres."""
    views: list[NodeView] = []
    region_of: list[int] = []
    for region in decision.regions:
        views.append(NodeView("region", region.region_id, dict(region.caption), region.center, 0.8))
        region_of.append(-1)
        holder = len(views) - 1
        for k in range(3):
            position = region.center + np.array([rng.uniform(-1.5, 1.5), 0.0, rng.uniform(-1.5, 1.5)])
            views.append(NodeView("object", f"{region.region_id}.{k}", {"chair": 1.0}, position, 0.9))
            region_of.append(holder)
    unknown = identify_unknown_regions(decision.occupied, decision.unknown, decision.frontier_cells, decision.grid,
                                       decision.regions, decision.object_labels)
    for region in unknown:
        views.append(NodeView("region", f"pred_{region.region_id}", {"bedroom": 0.6, "bathroom": 0.4},
                              np.array(region.center), 0.6, predicted=True))
        region_of.append(-1)
    return GraphViews.of(views, region_of, [])


def time_exploitation_gain(decision: Decision, repeats: int) -> dict[str, list[float]]:
    rng = np.random.default_rng(0)
    graph = graph_of(decision, rng)
    scores = rng.random(len(graph.views))
    x, z = decision.grid.cell_to_world(decision.frontier_cells[:, 0], decision.frontier_cells[:, 1])
    frontiers = [Frontier((int(r), int(c)), (float(fx), 0.0, float(fz)), 10, 1.0, np.zeros((10, 2), int))
                 for (r, c), fx, fz in zip(decision.frontier_cells, x, z)]
    config = ExploitationConfig()
    fast = exploitation_gains(frontiers, graph, scores, config)
    if not np.allclose(fast, reference_exploitation_gains(frontiers, graph, scores, config)):
        raise SystemExit("fast and reference exploitation gains differ")
    print(f"exploitation gains over {len(graph.views)} nodes: " + " ".join(f"{g:.3f}" for g in fast))
    return {
        "exploitation gain (fast)": median_times(lambda: exploitation_gains(frontiers, graph, scores, config), repeats),
        "exploitation gain (reference)": median_times(
            lambda: reference_exploitation_gains(frontiers, graph, scores, config), reference_repeats(repeats, 10)
        ),
    }


def print_ratios(rows: dict[str, list[float]], pairs: list[tuple[str, str]]) -> None:
    for fast, reference in pairs:
        ratio = np.median(rows[reference]) / np.median(rows[fast])
        print(f"{reference} / {fast}: {ratio:.0f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=200, help="timed calls of the fast versions")
    parser.add_argument("--seed", type=int, default=0, help="house seed")
    parser.add_argument("--quick", action="store_true",
                        help=f"smoke run: --repeats {QUICK_REPEATS}, one timed call of each reference version")
    args = parser.parse_args()
    if args.quick:
        args.repeats = QUICK_REPEATS
    decision = make_decision(args.seed)
    print(f"house seed {args.seed}: {SIZE} x {SIZE} cells, {len(decision.paths)} frontiers, "
          f"path lengths {[len(p) for p in decision.paths]} [cells], "
          f"{decision.unknown.mean():.0%} unknown")
    rows = (time_exploration_gain(decision, args.repeats) | time_unknown_regions(decision, args.repeats)
            | time_exploitation_gain(decision, args.repeats))
    print()
    print_timing_table(rows, TARGETS, "operation (10 frontiers)")
    print_ratios(rows, [("exploration gain (fast)", "exploration gain (reference)"),
                        ("exploitation gain (fast)", "exploitation gain (reference)")])


if __name__ == "__main__":
    main()
