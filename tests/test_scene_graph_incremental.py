"""Incremental regrouping: cached wall counts and tiled wall normals give exactly the from-scratch grouping."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sgnav.scene_graph.graph import HierarchicalSceneGraph, SceneGraphConfig
from sgnav.scene_graph.regions import (
    IncrementalLinks,
    candidate_pairs,
    corridor_wall_cells,
    neighbour_links,
    object_footprints,
    wall_normals,
)
from tests.test_scene_graph_regions import GRID, RES, WALL_HEIGHT, Counter, add_wall_x, node, open_floor

LABELS = ["bed", "nightstand", "lamp", "toilet", "sink", "sofa", "table", "chair", "stairs"]


def reference_links(nodes, heights, config: SceneGraphConfig) -> np.ndarray:
    """The links by their definition: full-map wall normals and one corridor count per k-NN pair."""
    centers = np.array([n.center for n in nodes])[:, [0, 2]]
    footprints = object_footprints(np.array([n.extent_min for n in nodes]), np.array([n.extent_max for n in nodes]),
                                   GRID, config.footprint_margin)
    pairs = candidate_pairs(centers, config.k_neighbours, config.max_link_distance)
    normals = wall_normals(heights, config.wall_threshold)
    rows = (centers[:, 1] - GRID.origin_z) / RES - 0.5
    cols = (centers[:, 0] - GRID.origin_x) / RES - 0.5
    halfwidth = max(1, int(round(config.corridor_halfwidth / RES)))
    kept = [
        (i, j) for i, j in pairs
        if corridor_wall_cells(normals, rows[i], cols[i], rows[j], cols[j], halfwidth, footprints[i], footprints[j],
                               config.max_wall_cells) < config.max_wall_cells
    ]
    return np.array(kept, dtype=np.int64).reshape(-1, 2)


def random_stream(rng: np.random.Generator, steps: int):
    """(objects, heights) per step: objects appear, move (some below the move tolerance), vanish and are
    relabelled a few at a time, while walls are built, doors opened and unknown space revealed."""
    heights = add_wall_x(open_floor(), 5.0, door=(2.5, 3.4))
    heights[:, 150:] = np.nan
    objects: dict[int, object] = {}
    next_id = 0
    for _ in range(steps):
        heights = heights.copy()
        event = rng.random()
        if event < 0.15:  # reveal or change a patch (a wall segment, a door, a step, unknown space)
            r, c = rng.integers(0, GRID.shape[0] - 10), rng.integers(0, GRID.shape[1] - 10)
            h, w = rng.integers(2, 30), rng.integers(2, 30)
            heights[r : r + h, c : c + w] = rng.choice([0.0, 0.5, WALL_HEIGHT, np.nan])
        for _ in range(rng.integers(1, 4)):
            kind = rng.random()
            if kind < 0.5 or len(objects) < 4:
                x, z = rng.uniform(0.3, 9.7), rng.uniform(0.3, 5.7)
                objects[next_id] = node(next_id, str(rng.choice(LABELS)), x, z, size=rng.uniform(0.2, 0.8))
                next_id += 1
            elif kind < 0.8:
                key = int(rng.choice(list(objects)))
                shift = rng.normal(0, rng.choice([0.02, 0.5]), 3) * [1, 0, 1]
                o = objects[key]
                objects[key] = dataclasses.replace(o, center=o.center + shift, extent_min=o.extent_min + shift,
                                                   extent_max=o.extent_max + shift)
            elif kind < 0.9:
                del objects[int(rng.choice(list(objects)))]
            else:
                key = int(rng.choice(list(objects)))
                objects[key] = dataclasses.replace(objects[key], category=str(rng.choice(LABELS)))
        yield list(objects.values()), heights


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_incremental_links_match_the_from_scratch_links(seed):
    config = SceneGraphConfig()
    linker = IncrementalLinks(GRID, config.k_neighbours, config.max_link_distance, config.max_wall_cells,
                              config.corridor_halfwidth, config.wall_threshold)
    rng = np.random.default_rng(seed)
    checked = 0
    for nodes, heights in random_stream(rng, 80):
        nodes = sorted(nodes, key=lambda n: n.node_id)
        centers = np.array([n.center for n in nodes])[:, [0, 2]]
        footprints = object_footprints(np.array([n.extent_min for n in nodes]),
                                       np.array([n.extent_max for n in nodes]), GRID, config.footprint_margin)
        args = (config.k_neighbours, config.max_link_distance, config.max_wall_cells, config.corridor_halfwidth,
                config.wall_threshold)
        incremental = linker.links(np.array([n.node_id for n in nodes]), centers, footprints, heights)
        expected = reference_links(nodes, heights, config)
        np.testing.assert_array_equal(incremental, expected)
        np.testing.assert_array_equal(neighbour_links(centers, footprints, heights, GRID, *args), expected)
        # The tiled normals the linker keeps match the height map it last synced, tile by tile.
        synced = np.repeat(np.repeat(linker._valid, 8, 0), 8, 1)[: GRID.shape[0], : GRID.shape[1]]
        full = wall_normals(linker._stored, config.wall_threshold)
        np.testing.assert_array_equal(linker._normals[synced], full[synced])
        checked += len(incremental)
    assert checked > 100


@pytest.mark.parametrize("seed", [0, 1])
def test_incremental_regrouping_gives_the_from_scratch_regions(seed):
    graph = HierarchicalSceneGraph(Counter())
    rng = np.random.default_rng(seed)
    for step, (nodes, heights) in enumerate(random_stream(rng, 80)):
        ids_before = {frozenset(r.object_ids): r.region_id for r in graph.regions.values()}
        changes = graph.update(nodes, heights, GRID, floor=0, step=step)
        if not changes.regrouped:
            continue
        fresh = HierarchicalSceneGraph(Counter())
        fresh.update(nodes, heights, GRID, floor=0, step=step)
        regions = sorted((r.object_ids, r.center.tolist(), r.grid_bbox.tolist(), r.confidence, r.caption)
                         for r in graph.regions.values())
        expected = sorted((r.object_ids, r.center.tolist(), r.grid_bbox.tolist(), r.confidence, r.caption)
                          for r in fresh.regions.values())
        assert regions == expected
        for region in graph.regions.values():  # unchanged member sets keep their ids
            if frozenset(region.object_ids) in ids_before:
                assert region.region_id == ids_before[frozenset(region.object_ids)]
